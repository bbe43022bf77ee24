"""Remeshing during a run: when to remesh, and carrying the time stepper's state over.

The stepper remeshes (``surface.remesh``) after an accepted step when the mesh's smallest
angle falls below ``RemeshSettings.floor_min_angle_deg`` (at once, however fresh the mesh)
or below ``trigger_min_angle_deg`` (once the mesh is check_every steps old), or, checked every
``resolution_every`` steps (default: check_every), when the edges stray from the size field by more than
``trigger_ratio`` (98th percentile) or one edge is longer than LONG_EDGE_TRIGGER x
trigger_ratio x its target (after a remesh that ``max_vertices`` held short of the size field,
both measured from where that remesh left the mesh, ``size_field_slack``: without it, a mesh
at the cap in a compression's wrinkles was remeshed every second step, each remesh restarting
the error estimate and the LU). Then:

* area and volume are restored exactly (``geometry.project_area_volume``; the relative
  corrections it makes are recorded: they measure how much the new mesh's flat triangles
  differ from the old ones');
* the fields the schemes carry are interpolated onto the new vertices from the closest
  points of the old mesh (barycentric on its triangles): the normal velocities of the last
  two steps (the error estimates) and, for sbdf2, the last step's displacement
  X^n - X^{n-1}, so that X^{n-1} of the new mesh is its X^n minus that displacement and the
  scheme stays second order through the remesh instead of restarting;
* the LU of the old mesh is dropped (its size is that of the old mesh), and so is the step
  ceiling (``SolverSettings.step_ceiling``: the stability limit it remembers was the old mesh's).

A remesh that leaves the mesh as it was, or worse than 15 deg after the projection (``futile``),
is dropped and the checks back off (``next_wait``); below the floor the back-off holds only
while the smallest angle stays within FUTILE_ANGLE_GAIN_DEG of the one the futile remesh saw,
so that a mesh that wears further (a tip through a flip) is remeshed again at the next step.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from time import perf_counter
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from ..surface.geometry import enclosed_volume, min_angle_deg, project_area_volume, total_area
from ..surface.remesh import (FALLBACK_BELOW_DEG, RESOLUTION_QUANTILE, RemeshSettings, edge_target_ratios, remesh,
                              target_edge_lengths)

if TYPE_CHECKING:
    from .step_loop import StepperState


LONG_EDGE_TRIGGER = 1.5   # any edge longer than this x trigger_ratio x its target remeshes: a few
                          # stretched edges at a tip hide below the 98th percentile of all edges
MAX_REMESH_WAIT = 160     # steps: the longest back-off after remeshes that did not help
FUTILE_ANGLE_GAIN_DEG = 1.0   # a remesh that keeps N and raises the smallest angle by less than this did not help


@dataclass(frozen=True)
class RemeshEvent:
    """One remesh: time, vertex counts, smallest angles (deg) before and after, the relative
    area and volume corrections the projection made, the edits, the wall time (s), and whether
    ``RemeshSettings.max_vertices`` left splits undone (1: the size field is not met; 0 also in
    files that predate the field)."""

    t: float
    n_before: int
    n_after: int
    min_angle_before_deg: float
    min_angle_deg: float
    area_correction: float
    volume_correction: float
    splits: int
    collapses: int
    flips: int
    seconds: float
    capped: int = 0


def needs_remesh(s: "StepperState", faces: np.ndarray, opts: RemeshSettings, max_edge: float,
                 steps_since: int) -> bool:
    """Whether the mesh after an accepted step should be remeshed (module docstring)."""
    worn_since_futile = s.min_angle_deg < s.futile_angle_deg - FUTILE_ANGLE_GAIN_DEG   # (False while nan)
    at_once = s.remesh_wait == 0 or worn_since_futile
    if s.min_angle_deg < opts.floor_min_angle_deg and steps_since >= (1 if at_once else opts.check_every):
        return True    # below the floor at once, unless the last remesh did not help and the mesh has
                       # not worn further since (then after check_every)
    if steps_since >= opts.check_every + s.remesh_wait and s.min_angle_deg < opts.trigger_min_angle_deg:
        return True    # a fresh mesh gets check_every steps (more after futile remeshes) before this trigger
    every = opts.resolution_cadence
    if steps_since < max(2, every) + s.remesh_wait or s.steps % every:
        return False
    return off_size_field(s.vertices, faces, opts, max_edge, s.resolution_slack)


def off_size_field(v: np.ndarray, f: np.ndarray, opts: RemeshSettings, max_edge: float, slack: float = 1.0) -> bool:
    """Whether the edges stray from the size field: the 98th percentile of max(|edge| / (slack x
    target), target / |edge|) above ``trigger_ratio``, or one edge longer than slack x
    LONG_EDGE_TRIGGER x trigger_ratio x its target (``slack``: ``size_field_slack`` of the last
    remesh, 1 where it met the field; it eases only the too-coarse side)."""
    L = target_edge_lengths(v, f, opts, max_edge)
    r = edge_target_ratios(v, f, L)
    coarse = r / slack   # (slack 1: exactly surface.remesh.resolution_ratio's spread)
    spread = float(np.quantile(np.maximum(coarse, 1.0 / r), RESOLUTION_QUANTILE))
    return spread > opts.trigger_ratio or float(coarse.max()) > LONG_EDGE_TRIGGER * opts.trigger_ratio


def size_field_slack(v: np.ndarray, f: np.ndarray, opts: RemeshSettings, max_edge: float) -> float:
    """How much coarser than its size field a mesh is that ``max_vertices`` held short of it: the
    largest of 1, the 98th percentile of |edge| / target and its maximum / LONG_EDGE_TRIGGER. With
    it ``off_size_field`` judges the mesh from where that remesh left it, and turns True when the
    shape has moved ``trigger_ratio`` further from what the cap allows (or the mesh is too fine)."""
    r = edge_target_ratios(v, f, target_edge_lengths(v, f, opts, max_edge))
    return max(1.0, float(np.quantile(r, RESOLUTION_QUANTILE)), float(r.max()) / LONG_EDGE_TRIGGER)


def futile(event: "RemeshEvent") -> bool:
    """Whether a remesh did not help: it left the mesh as it was (same N, smallest angle within
    FUTILE_ANGLE_GAIN_DEG), or the area and volume projection left it below both the input's
    smallest angle and FALLBACK_BELOW_DEG (the bound ``surface.remesh`` keeps before the
    projection). Its result is dropped and the next check waits longer, since a remesh restarts
    the error estimate and drops the LU for nothing."""
    same = event.n_after == event.n_before and event.min_angle_deg < event.min_angle_before_deg + FUTILE_ANGLE_GAIN_DEG
    # a Ca 1000 flip: 1800 -> 2823 vertices and 19.5 -> 11.95 deg after the projection (docs/solver.md)
    return same or event.min_angle_deg < min(event.min_angle_before_deg, FALLBACK_BELOW_DEG)


def next_wait(wait: int, check_every: int) -> int:
    """The back-off after a futile remesh: doubled, from check_every, at most MAX_REMESH_WAIT."""
    return min(MAX_REMESH_WAIT, max(check_every, 2 * wait))


def interpolate(v: np.ndarray, f: np.ndarray, values: np.ndarray, points: np.ndarray, k: int = 8) -> np.ndarray:
    """values (N, ...) given at the vertices of (v, f), linearly on its triangles, at the
    closest points of the mesh to ``points`` (M, 3) (found among the triangles of the k
    nearest vertices)."""
    values = np.asarray(values, dtype=float)
    vf_ptr, vf_idx = _vertex_faces(len(v), f)
    _, near = cKDTree(v).query(points, k=min(k, len(v)))
    best = np.full(len(points), np.inf)
    out = np.zeros((len(points),) + values.shape[1:])
    cand_faces = [np.unique(np.concatenate([vf_idx[vf_ptr[j]:vf_ptr[j + 1]] for j in row])) for row in near]
    for i, (p, qs) in enumerate(zip(points, cand_faces)):
        tri = v[f[qs]]                                   # (q, 3, 3)
        bary, dist = _closest_on_triangles(p, tri)
        j = int(np.argmin(dist))
        best[i] = dist[j]
        out[i] = np.tensordot(bary[j], values[f[qs[j]]], axes=1)
    return out


def _vertex_faces(n: int, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(f.reshape(-1), kind="stable")
    counts = np.bincount(f.reshape(-1), minlength=n)
    return np.concatenate([[0], np.cumsum(counts)]), order // 3


def _closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric coordinates (q, 3) of the closest point of each triangle to p, and the distances."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e0, e1 = b - a, c - a
    d = a - p
    A, B, C = np.einsum("ij,ij->i", e0, e0), np.einsum("ij,ij->i", e0, e1), np.einsum("ij,ij->i", e1, e1)
    D, E = np.einsum("ij,ij->i", e0, d), np.einsum("ij,ij->i", e1, d)
    det = np.maximum(A * C - B * B, 1e-300)
    s = np.clip((B * E - C * D) / det, 0.0, 1.0)
    t = np.clip((B * D - A * E) / det, 0.0, 1.0)
    over = s + t > 1.0
    s[over], t[over] = s[over] / (s[over] + t[over]), t[over] / (s[over] + t[over])
    # the clipped point is not always the closest on an edge: polish by projecting onto each edge
    cands = []
    for u0, u1 in ((a, b), (b, c), (c, a)):
        e = u1 - u0
        lam = np.clip(np.einsum("ij,ij->i", p - u0, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0, 1)
        cands.append(u0 + lam[:, None] * e)
    inside = a + s[:, None] * e0 + t[:, None] * e1
    pts = np.stack([inside] + cands, axis=1)          # (q, 4, 3)
    dist = np.linalg.norm(pts - p, axis=2)
    pick = np.argmin(dist, axis=1)
    q = np.take_along_axis(pts, pick[:, None, None], axis=1)[:, 0]
    # barycentric of the chosen point in its triangle
    dq = q - a
    D2, E2 = np.einsum("ij,ij->i", e0, dq), np.einsum("ij,ij->i", e1, dq)
    s2 = (C * D2 - B * E2) / det
    t2 = (A * E2 - B * D2) / det
    bary = np.stack([1.0 - s2 - t2, s2, t2], axis=1)
    return bary, dist[np.arange(len(dist)), pick]


def remesh_state(s: "StepperState", faces: np.ndarray, opts: RemeshSettings, max_edge: float
                 ) -> tuple["StepperState", np.ndarray, RemeshEvent]:
    """The state on a new mesh (module docstring): (new state, new faces, the event)."""
    t0 = perf_counter()
    res = remesh(s.vertices, faces, opts, max_edge=max_edge, t=s.t)
    x0, f_new = res.vertices, res.faces
    dA = total_area(x0, f_new) / s.area0 - 1.0
    dV = enclosed_volume(x0, f_new) / s.volume0 - 1.0
    x = project_area_volume(x0, f_new, s.area0, s.volume0, iters=12)   # (a larger correction than a step's)
    vertices_prev = None
    if s.vertices_prev is not None:   # sbdf2 history: X^{n-1} = X^n - (X^n - X^{n-1}) carried over
        vertices_prev = x - interpolate(s.vertices, faces, s.vertices - s.vertices_prev, x)
    angle = min_angle_deg(x, f_new)
    # the error estimates start again from the new mesh's own velocities (un_prev None): an
    # interpolated one differs from them by the two meshes' discretisation error, which the
    # step control would take for time error and answer with rejections
    slack = size_field_slack(x, f_new, opts, max_edge) if res.capped else 1.0
    # the step ceiling goes too: the stability limit it remembers was the old mesh's (a lambda 10
    # compression: a ceiling set at 1.7e-7 amid a burst of remeshes, rising 1 % per step, still held
    # the step at 3e-6 some 250 steps after the mesh was mended; docs/solver.md, "Step ceiling")
    new = replace(s, vertices=x, vertices_prev=vertices_prev, un_prev=None, un_prev2=None, factorization=None,
                  lagged_iterations=0, min_angle_deg=angle, resolution_slack=slack, dt_ceiling=float("inf"))
    event = RemeshEvent(s.t, len(s.vertices), len(x), res.min_angle_before_deg, angle, float(dA), float(dV),
                        res.splits, res.collapses, res.flips, perf_counter() - t0, int(res.capped))
    return new, f_new, event
