"""Moving the mesh through a step: tangential relaxation, the area/volume projection and the
checks that reject a tangled result.

After the displacement of a scheme (``schemes``), X^{n+1} is relaxed tangentially (umbrella
operator projected on the tangent plane, a fraction relax_rate dt (1 + |E|) per step, at most
1/2) and projected onto the initial area and volume (Newton along their exact gradients; it
removes the O(dt^2) per-step error the linearised constraint leaves). A step whose new mesh
is tangled raises ``SimulationError`` and is retried shorter by the step loop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SimulationError
from ..surface.curvature import neighbour_mean, topology
from ..surface.geometry import area_volume_and_gradients, area_volume_projection, face_vectors, min_angle_deg


def relax_tangential(v: np.ndarray, f: np.ndarray, normals: np.ndarray, fraction: float) -> np.ndarray:
    """Move each vertex a ``fraction`` of the way to its neighbours' mean, tangentially."""
    if fraction <= 0:
        return v
    disp = neighbour_mean(v, topology(len(v), f)) - v
    disp -= np.einsum("ij,ij->i", disp, normals)[:, None] * normals
    return v + fraction * disp


def check_new_mesh(v_old: np.ndarray, v_new: np.ndarray, f: np.ndarray, area0: float, volume0: float,
                   t: float, dt: float, rel_tol: float = 1e-4) -> None:
    """Raise ``SimulationError`` if the step v_old -> v_new tangled the mesh: a non-finite
    vertex, a triangle whose normal reversed (n_old . n_new <= 0), or a relative area/volume
    error above ``rel_tol`` after the projection (it restores them to ~1e-15 on a valid mesh;
    the bound is loose because near nu = 1 the projection is only least squares)."""
    if not np.all(np.isfinite(v_new)):
        raise SimulationError(t, dt, "non-finite vertex positions")
    flipped = int(np.sum(np.einsum("ij,ij->i", face_vectors(v_old, f), face_vectors(v_new, f)) <= 0.0))
    if flipped:
        raise SimulationError(t, dt, f"{flipped} triangle(s) flipped in one step (step too large or shape unresolved)")
    area, volume, _, _ = area_volume_and_gradients(v_new, f)
    dA = abs(area / area0 - 1.0)
    dV = abs(volume / volume0 - 1.0)
    if dA > rel_tol or dV > rel_tol:
        raise SimulationError(t, dt, f"area/volume not restorable (relative errors {dA:.2g}, {dV:.2g}): tangled mesh")


@dataclass(frozen=True)
class MeshMove:
    """A moved mesh: the new vertices, the sbdf2 history shift v + (x - (v + displacement)), and
    the relative area and volume change the step left before the projection removed it
    (A(x*)/A0 - 1, V(x*)/V0 - 1 at the displaced, relaxed x*: the solver's own conservation
    error per step, docs/solver.md)."""

    vertices: np.ndarray
    history: np.ndarray
    area_change: float
    volume_change: float


def move_vertices(v: np.ndarray, f: np.ndarray, displacement: np.ndarray, normals: np.ndarray, grad: np.ndarray,
                  dt: float, area0: float, volume0: float, t: float, relax_rate: float) -> MeshMove:
    """v + displacement, then the tangential relaxation and the area/volume projection (a
    ``MeshMove``), or SimulationError if the new mesh is tangled (``check_new_mesh``)."""
    x_moved = v + displacement
    x = x_moved
    if relax_rate > 0:
        rate = np.abs(grad).max()
        x = relax_tangential(x, f, normals, min(0.5, relax_rate * dt * (1.0 + rate)))
    x, area, volume = area_volume_projection(x, f, area0, volume0)   # (the area and volume before it)
    check_new_mesh(v, x, f, area0, volume0, t, dt)
    return MeshMove(x, v + (x - x_moved), float(area / area0 - 1.0), float(volume / volume0 - 1.0))


def checked_min_angle(x: np.ndarray, f: np.ndarray, t: float, dt: float, stop_below_deg: float) -> float:
    """The accepted mesh's smallest angle (deg); SimulationError below ``stop_below_deg``, where
    the quadrature no longer holds (an unresolved shape would otherwise crawl on with ever
    shorter, retried steps: docs/solver.md)."""
    angle = min_angle_deg(x, f)
    if angle < stop_below_deg:
        raise SimulationError(t, dt, f"mesh degenerated: min angle {angle:.3g} deg < {stop_below_deg:g} "
                              f"deg (the mesh does not resolve the shape; a finer level may)")
    return angle
