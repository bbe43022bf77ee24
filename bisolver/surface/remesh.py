"""Adaptive remeshing of the membrane: edge split, collapse and flip, and tangential smoothing,
driven by a target edge length that follows the local shape.

Target edge length at a vertex (units of a):

    L_i = clip(c R_i, L_min, L_max),    R_i = 1 / kappa_max,i,   kappa_max = |H| + sqrt(max(H^2 - K, 0)),

the smallest principal radius of curvature from the curvature fits (``curvature.
fitted_curvature``), c = ``RemeshSettings.curvature_fraction``; then limited in gradation,
L_i <= L_j + g |x_i - x_j| for neighbours (a few sweeps), so that element sizes change
smoothly. An edge's target is the mean of its ends'. One pass (Botsch & Kobbelt 2004,
"A remeshing approach to multiresolution modeling", with a size field): split the edges
longer than 4/3 of their target, collapse those shorter than 4/5 (unless that makes an edge
longer than 4/3, flips a triangle or breaks the link condition), flip edges towards the
Delaunay triangulation where the two triangles are nearly coplanar, and smooth tangentially.
Every new or moved vertex is put onto the smooth surface of the mesh the remesh started
from (``SurfaceProjector``: the quartic height fits of its nearest vertices), never onto a
flat triangle. The result is checked to be a closed, consistently oriented genus-0 manifold;
if it is not, ``SimulationError`` says why. Area and volume are restored by the caller
(``dynamics.remeshing``), which also carries the time stepper's fields over.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SimulationError
from .curvature import fitted_curvature, local_fits, topology
from .geometry import face_vectors, min_angle_deg
from .mesh import edges_of, euler_characteristic

SPLIT_ABOVE = 4.0 / 3.0     # an edge longer than this x its target is split
COLLAPSE_BELOW = 4.0 / 5.0  # an edge shorter than this x its target is collapsed
FLIP_COPLANAR_COS = math.cos(math.radians(25.0))   # flip only across nearly flat edges (keeps the shape)
MIN_VALENCE = 4             # no edit leaves a vertex with fewer neighbours (its curvature fit needs points)


@dataclass(frozen=True)
class RemeshSettings:
    """How the mesh follows the shape (lengths in units of a).

    curvature_fraction: target edge <= this x the smallest local radius of curvature.
    max_edge: the largest target edge (None: the mean edge of the mesh the run starts with).
    min_edge: the smallest target edge.
    gradation: the target may grow by at most this per unit distance (smooth size changes).
    max_vertices: a remesh that would exceed this stops refining (the finest features first).
    passes: split/collapse/flip/smooth passes per remesh.
    trigger_min_angle_deg: the stepper remeshes when a triangle angle falls below this.
    floor_min_angle_deg: ... and below this at once, without the wait after a remesh.
    trigger_ratio: ... or when an edge is longer than this x (or shorter than 1/this x) its target.
    step_angle_guard_deg: a step that takes the smallest angle from at least this to below it is retried
        shorter, at most three times (``dynamics.step_loop``), so that the remesher repairs the mesh before
        it wears below it (a flip sharpens a tip by several degrees in one step); 0 (default): off.
    check_every: steps a fresh mesh gets before the angle trigger judges it (the floor acts at once);
        the base of the back-off after remeshes that did not help.
    resolution_every: steps between the stepper's checks of the edges against the size field, from the
        max(2, resolution_every)-th step after a remesh (None: check_every); 1 (every step) with
        ``SolverSettings(conservation_tol=1e-4)`` carries the Ca 300 flips that 10 steps can miss, and needs
        it (docs/solver.md, "Conservation bound").
    """

    curvature_fraction: float = 0.35
    max_edge: float | None = None
    min_edge: float = 0.02
    gradation: float = 0.6
    max_vertices: int = 8000
    passes: int = 3
    trigger_min_angle_deg: float = 20.0
    floor_min_angle_deg: float = 17.0
    trigger_ratio: float = 1.7
    step_angle_guard_deg: float = 0.0
    check_every: int = 10
    resolution_every: int | None = None

    def __post_init__(self) -> None:
        def bad(name: str, rng: str, value: object) -> None:
            raise ValueError(f"remesh {name} must be {rng}, got {value!r}")
        if not (np.isfinite(self.curvature_fraction) and 0.05 <= self.curvature_fraction <= 2.0):
            bad("curvature_fraction", "in [0.05, 2]", self.curvature_fraction)
        if not (np.isfinite(self.min_edge) and self.min_edge > 0):
            bad("min_edge", "> 0", self.min_edge)
        if self.max_edge is not None and not (np.isfinite(self.max_edge) and self.max_edge >= self.min_edge):
            bad("max_edge", ">= min_edge", self.max_edge)
        if not (np.isfinite(self.gradation) and self.gradation > 0):
            bad("gradation", "> 0", self.gradation)
        if int(self.max_vertices) < 12:
            bad("max_vertices", ">= 12", self.max_vertices)
        if int(self.passes) < 1:
            bad("passes", ">= 1", self.passes)
        if not (0 <= self.trigger_min_angle_deg < 60):
            bad("trigger_min_angle_deg", "in [0, 60)", self.trigger_min_angle_deg)
        if not (0 <= self.floor_min_angle_deg <= self.trigger_min_angle_deg):
            bad("floor_min_angle_deg", "in [0, trigger_min_angle_deg]", self.floor_min_angle_deg)
        if not (0 <= self.step_angle_guard_deg < 60):
            bad("step_angle_guard_deg", "in [0, 60)", self.step_angle_guard_deg)
        if not self.trigger_ratio > 1:
            bad("trigger_ratio", "> 1", self.trigger_ratio)
        if int(self.check_every) < 1:
            bad("check_every", ">= 1", self.check_every)
        if self.resolution_every is not None and int(self.resolution_every) < 1:
            bad("resolution_every", ">= 1 or None", self.resolution_every)

    @property
    def resolution_cadence(self) -> int:
        """Steps between the size-field checks: resolution_every, or check_every if it is None."""
        return int(self.check_every if self.resolution_every is None else self.resolution_every)


def mean_edge_length(v: np.ndarray, f: np.ndarray) -> float:
    e = edges_of(f)
    return float(np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1).mean())


def target_edge_lengths(v: np.ndarray, f: np.ndarray, settings: RemeshSettings, max_edge: float) -> np.ndarray:
    """L_i (N,): c / kappa_max clipped to [min_edge, max_edge], gradation-limited (module docstring)."""
    fit = fitted_curvature(v, f)
    kmax = np.abs(fit.H) + np.sqrt(np.maximum(fit.H * fit.H - fit.K, 0.0))
    L = np.clip(settings.curvature_fraction / np.maximum(kmax, 1e-12), settings.min_edge, max_edge)
    e = edges_of(f)
    d = np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
    for _ in range(8):   # L_i <= L_j + g d_ij, both ways
        L_new = L.copy()
        np.minimum.at(L_new, e[:, 0], L[e[:, 1]] + settings.gradation * d)
        np.minimum.at(L_new, e[:, 1], L[e[:, 0]] + settings.gradation * d)
        if np.array_equal(L_new, L):
            break
        L = L_new
    return L


RESOLUTION_QUANTILE = 0.98   # the resolution check ignores the worst 2 % of the edges (a remesh cannot meet all)


def edge_target_ratios(v: np.ndarray, f: np.ndarray, L: np.ndarray) -> np.ndarray:
    """|edge| / target of every edge, the target the mean of its two vertices' L."""
    e = edges_of(f)
    d = np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
    return d / (0.5 * (L[e[:, 0]] + L[e[:, 1]]))


def resolution_ratio(v: np.ndarray, f: np.ndarray, L: np.ndarray, quantile: float = RESOLUTION_QUANTILE,
                     ratios: np.ndarray | None = None) -> float:
    """The ``quantile`` of max(|edge| / target, target / |edge|) over the edges (1: as the size
    field asks); ``ratios``: ``edge_target_ratios`` if already computed."""
    r = edge_target_ratios(v, f, L) if ratios is None else ratios
    return float(np.quantile(np.maximum(r, 1.0 / r), quantile))


LIFT_SLOPE_LIMIT = 1.0   # a fit may move a point along its normal by at most this x its in-plane offset


class SurfaceProjector:
    """Points onto the smooth surface sampled by a mesh: lifted onto the quartic height fits of
    the two nearest vertices (``curvature.local_fits``) and averaged. A fit evaluated beyond
    where it holds (its normal move more than LIFT_SLOPE_LIMIT x the in-plane offset, or not
    finite: a point far off a coarse tip, where the quartic extrapolates wildly) is not used;
    a point with no usable fit stays where it is."""

    def __init__(self, v: np.ndarray, f: np.ndarray) -> None:
        self.v = np.asarray(v, dtype=float)
        self.fits = local_fits(self.v, f)
        self.tree = cKDTree(self.v)

    def _lift(self, p: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p lifted onto vertex k's fit, whether that fit holds there)."""
        fits, d = self.fits, p - self.v[k]
        u = np.einsum("ij,ij->i", d, fits.t1[k])
        w = np.einsum("ij,ij->i", d, fits.t2[k])
        h = fits.evaluate_height(u, w, at=k)
        move = np.abs(h - np.einsum("ij,ij->i", d, fits.n0[k]))
        ok = np.isfinite(h) & (move <= LIFT_SLOPE_LIMIT * np.hypot(u, w))
        return self.v[k] + u[:, None] * fits.t1[k] + w[:, None] * fits.t2[k] + h[:, None] * fits.n0[k], ok

    def project(self, points: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, dtype=float))
        _, k = self.tree.query(p, k=2)
        (a, ok_a), (b, ok_b) = self._lift(p, k[:, 0]), self._lift(p, k[:, 1])
        wa, wb = ok_a.astype(float), ok_b.astype(float)
        n = wa + wb
        out = p.copy()
        use = n > 0
        out[use] = (wa[use, None] * np.nan_to_num(a[use]) + wb[use, None] * np.nan_to_num(b[use])) / n[use, None]
        return out


def _norm(u: np.ndarray) -> float:
    """|u| of one vector: what np.linalg.norm computes (sqrt(u.dot(u)), bit for bit) without its
    dispatch, a third of the remesher's flip checks (profiled: 2.1 million calls in one remesh)."""
    return math.sqrt(u.dot(u))


def _cross3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u x v of two 3-vectors: the same products and differences as np.cross (bit for bit), at a
    twentieth of its cost on single vectors (the remesher's edits call it tens of thousands of
    times; np.cross was half of a remesh, profiled)."""
    u0, u1, u2 = u
    v0, v1, v2 = v
    return np.array((u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0))


class _Mesh:
    """A triangle mesh under local edits: faces as lists, vertex -> incident faces as sets."""

    def __init__(self, v: np.ndarray, f: np.ndarray) -> None:
        self.V = [np.array(x, dtype=float) for x in v]
        self.F: list[list[int] | None] = [list(map(int, t)) for t in f]
        self.vf: list[set[int]] = [set() for _ in range(len(v))]
        for q, t in enumerate(self.F):
            for a in t:
                self.vf[a].add(q)
        self.alive = [True] * len(v)

    # -- queries ------------------------------------------------------------------------
    def edge_faces(self, a: int, b: int) -> list[int]:
        return list(self.vf[a] & self.vf[b])

    def neighbours(self, a: int) -> set[int]:
        out: set[int] = set()
        for q in self.vf[a]:
            out.update(self.F[q])
        out.discard(a)
        return out

    def opposite(self, q: int, a: int, b: int) -> int | None:
        """The third vertex of face q if q traverses a -> b, else None."""
        t = self.F[q]
        for k in range(3):
            if t[k] == a and t[(k + 1) % 3] == b:
                return t[(k + 2) % 3]
        return None

    def normal(self, t: list[int], moved: dict[int, np.ndarray] | None = None) -> np.ndarray:
        p = [moved[x] if moved and x in moved else self.V[x] for x in t]
        return _cross3(p[1] - p[0], p[2] - p[0])

    def edges(self) -> list[tuple[int, int]]:
        out = set()
        for t in self.F:
            if t is not None:
                for k in range(3):
                    a, b = t[k], t[(k + 1) % 3]
                    out.add((a, b) if a < b else (b, a))
        return sorted(out)

    def length(self, a: int, b: int) -> float:
        return _norm(self.V[a] - self.V[b])

    def _set_face(self, q: int, t: list[int]) -> None:
        for x in self.F[q] or []:
            self.vf[x].discard(q)
        self.F[q] = t
        for x in t:
            self.vf[x].add(q)

    def _add_face(self, t: list[int]) -> int:
        self.F.append(t)
        q = len(self.F) - 1
        for x in t:
            self.vf[x].add(q)
        return q

    def _wing(self, a: int, b: int) -> tuple[int, int, int, int] | None:
        """(q1, q2, c, d): q1 traverses a -> b with opposite c, q2 b -> a with opposite d."""
        qs = self.edge_faces(a, b)
        if len(qs) != 2:
            return None
        q1, q2 = qs
        c = self.opposite(q1, a, b)
        if c is None:
            q1, q2 = q2, q1
            c = self.opposite(q1, a, b)
        d = self.opposite(q2, b, a)
        if c is None or d is None:
            return None
        return q1, q2, c, d

    # -- edits --------------------------------------------------------------------------
    def split(self, a: int, b: int, p: np.ndarray) -> bool:
        w = self._wing(a, b)
        if w is None:
            return False
        q1, q2, c, d = w
        m = len(self.V)
        self.V.append(np.array(p, dtype=float))
        self.vf.append(set())
        self.alive.append(True)
        self._set_face(q1, [a, m, c])
        self._add_face([m, b, c])
        self._set_face(q2, [b, m, d])
        self._add_face([m, a, d])
        return True

    def collapse(self, a: int, b: int, p: np.ndarray, longest: float) -> bool:
        """Merge b into a, at p, if the result stays a valid mesh and no edge at a gets longer
        than ``longest``."""
        w = self._wing(a, b)
        if w is None:
            return False
        q1, q2, c, d = w
        na, nb = self.neighbours(a), self.neighbours(b)
        if na & nb != {c, d} or len(self.neighbours(c)) <= MIN_VALENCE or len(self.neighbours(d)) <= MIN_VALENCE:
            return False   # link condition (else the surface pinches) and valences kept
        if len(na | nb) - 2 < MIN_VALENCE:
            return False
        if any(_norm(p - self.V[x]) > longest for x in nb - {a}):
            return False
        moved = {a: p, b: p}
        for q in (self.vf[a] | self.vf[b]) - {q1, q2}:
            t = self.F[q]
            new_t = [a if x == b else x for x in t]
            n_old, n_new = self.normal(t), self.normal(new_t, moved)
            if np.dot(n_old, n_new) <= 0.2 * _norm(n_old) * _norm(n_new):
                return False   # a triangle would flip or fold
        for q in (q1, q2):
            for x in self.F[q]:
                self.vf[x].discard(q)
            self.F[q] = None
        for q in list(self.vf[b]):
            self._set_face(q, [a if x == b else x for x in self.F[q]])
        self.vf[b] = set()
        self.alive[b] = False
        self.V[a] = np.array(p, dtype=float)
        return True

    def flip_improves(self, a: int, b: int) -> bool:
        """Whether flipping a-b makes the pair Delaunay (opposite angles sum above pi) across a
        nearly flat edge, without a duplicate edge or a valence below 3."""
        w = self._wing(a, b)
        if w is None:
            return False
        q1, q2, c, d = w
        # the checks are independent: the cheap ones that fail most (already Delaunay, curved) first
        def angle(o: int, x: int, y: int) -> float:
            u, v = self.V[x] - self.V[o], self.V[y] - self.V[o]
            return math.acos(max(-1.0, min(1.0, float(np.dot(u, v) / (_norm(u) * _norm(v))))))
        if angle(c, a, b) + angle(d, a, b) <= math.pi + 1e-9:
            return False
        n1, n2 = self.normal([a, b, c]), self.normal([b, a, d])
        if np.dot(n1, n2) < FLIP_COPLANAR_COS * _norm(n1) * _norm(n2):
            return False
        if d in self.neighbours(c) or len(self.neighbours(a)) <= MIN_VALENCE or len(self.neighbours(b)) <= MIN_VALENCE:
            return False
        m1, m2 = self.normal([a, d, c]), self.normal([d, b, c])
        n = n1 + n2
        return bool(np.dot(m1, n) > 0 and np.dot(m2, n) > 0)

    def flip(self, a: int, b: int) -> None:
        q1, q2, c, d = self._wing(a, b)
        self._set_face(q1, [a, d, c])
        self._set_face(q2, [d, b, c])

    def compact(self) -> tuple[np.ndarray, np.ndarray]:
        keep = np.flatnonzero(self.alive)
        new_index = -np.ones(len(self.V), dtype=np.int64)
        new_index[keep] = np.arange(len(keep))
        v = np.array([self.V[i] for i in keep])
        f = np.array([[new_index[x] for x in t] for t in self.F if t is not None], dtype=np.int64)
        return v, f


@dataclass(frozen=True)
class RemeshResult:
    """The new mesh and what the remesh did."""

    vertices: np.ndarray
    faces: np.ndarray
    splits: int
    collapses: int
    flips: int
    min_angle_before_deg: float
    min_angle_after_deg: float
    capped: bool = False   # a split was left undone because the mesh had max_vertices: the size field is not met


def _smooth(m: _Mesh, projector: SurfaceProjector, ids: list[int], amount: float = 0.5) -> None:
    """Vertices ``ids`` a fraction of the way to the area-weighted centroid of their 1-ring's
    triangles, tangentially, then back onto the smooth surface."""
    ids = [i for i in ids if m.alive[i]]
    if not ids:
        return
    targets = np.empty((len(ids), 3))
    normals = np.empty((len(ids), 3))
    for k, i in enumerate(ids):
        acc, wsum, nrm = np.zeros(3), 0.0, np.zeros(3)
        for q in m.vf[i]:
            t = m.F[q]
            p0, p1, p2 = (m.V[x] for x in t)
            cr = _cross3(p1 - p0, p2 - p0)
            area = 0.5 * _norm(cr)
            acc += area * (p0 + p1 + p2) / 3.0
            wsum += area
            nrm += cr
        targets[k] = acc / max(wsum, 1e-300)
        normals[k] = nrm / max(_norm(nrm), 1e-300)
    x = np.array([m.V[i] for i in ids])
    disp = amount * (targets - x)
    disp -= np.einsum("ij,ij->i", disp, normals)[:, None] * normals
    new = projector.project(x + disp)
    for k, i in enumerate(ids):
        m.V[i] = new[k]


QUALITY_ANGLE_DEG = 25.0   # the cleanup works on triangles with an angle below this
FALLBACK_BELOW_DEG = 15.0  # a remesh whose smallest angle ends below this is replaced by a repair of
                           # the old mesh's worst triangles, if that is better


def _triangle_min_angles(m: _Mesh) -> dict[int, float]:
    out = {}
    for q, t in enumerate(m.F):
        if t is None:
            continue
        p = [m.V[x] for x in t]
        best = 180.0
        for k in range(3):
            u, w = p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]
            c = float(np.dot(u, w) / (_norm(u) * _norm(w)))
            best = min(best, math.degrees(math.acos(max(-1.0, min(1.0, c)))))
        out[q] = best
    return out


def _improve_worst(m: _Mesh, projector: SurfaceProjector, target, sweeps: int = 4) -> None:
    """Around the triangles with an angle below QUALITY_ANGLE_DEG: flip the longest edge where
    that makes the pair Delaunay, else collapse the shortest edge (a needle's or a cap's short
    side) where that keeps the mesh valid, then smooth their vertices and 1-rings."""
    for _ in range(sweeps):
        bad = [q for q, a in _triangle_min_angles(m).items() if a < QUALITY_ANGLE_DEG]
        if not bad:
            return
        verts: set[int] = set()
        for q in bad:
            t = m.F[q]
            if t is None:
                continue
            edges = sorted(((m.length(t[k], t[(k + 1) % 3]), t[k], t[(k + 1) % 3]) for k in range(3)))
            (_, a0, b0), (_, a1, b1) = edges[0], edges[-1]
            verts.update(t)
            if m.flip_improves(a1, b1):
                m.flip(a1, b1)
                continue
            mid = 0.5 * (m.V[a0] + m.V[b0])
            tl = float(target(mid)[0])
            if m.length(a0, b0) < tl:
                m.collapse(a0, b0, projector.project(mid)[0], 2.0 * tl)
        ring = {i for i in verts if m.alive[i]}
        for i in list(ring):
            ring.update(m.neighbours(i))
        _smooth(m, projector, sorted(ring))


def _check_manifold(v: np.ndarray, f: np.ndarray, t: float) -> None:
    try:
        topology(len(v), f)
    except ValueError as exc:
        raise SimulationError(t, 0.0, f"remesh broke the surface ({exc})") from None
    if euler_characteristic(len(v), f) != 2:
        raise SimulationError(t, 0.0, f"remesh changed the topology (Euler characteristic "
                              f"{euler_characteristic(len(v), f)}, a closed genus-0 surface has 2)")
    if np.bincount(f.reshape(-1), minlength=len(v)).min() < 3:
        raise SimulationError(t, 0.0, "remesh left a vertex with fewer than three triangles")


def remesh(v: np.ndarray, f: np.ndarray, settings: RemeshSettings | None = None, max_edge: float | None = None,
           t: float = 0.0, retry: bool = True, gentler: bool = True) -> RemeshResult:
    """A new mesh of the surface that (v, f) samples, with edges that follow the size field
    (module docstring); ``max_edge`` overrides ``settings.max_edge`` (the caller passes the
    starting mesh's mean edge). A result whose smallest angle is below both the old mesh's and
    ``floor_min_angle_deg`` is remeshed once more (``retry``; its own fits and size field), and
    the better of the two kept. If that and the repair of the input both end below the input,
    the remesh is tried with fewer passes (``gentler``) before the input is returned as it was.
    Raises SimulationError (at time t) if it cannot keep a closed genus-0 manifold."""
    s = settings or RemeshSettings()
    v = np.asarray(v, dtype=float)
    f = np.asarray(f, dtype=np.int64)
    L_max = max_edge if max_edge is not None else (s.max_edge or mean_edge_length(v, f))
    L = target_edge_lengths(v, f, s, L_max)
    projector = SurfaceProjector(v, f)
    size_tree = cKDTree(v)

    def target(p: np.ndarray) -> np.ndarray:
        return L[size_tree.query(np.atleast_2d(p))[1]]

    m = _Mesh(v, f)
    splits = collapses = flips = 0
    capped = False
    touched: set[int] = set()   # vertices of edited triangles: only they are smoothed (the rest stays put)
    angle_before = min_angle_deg(v, f)
    for _ in range(int(s.passes)):
        # split the longest first, while the vertex budget lasts
        edges = m.edges()
        mids = np.array([0.5 * (m.V[a] + m.V[b]) for a, b in edges])
        lengths = np.array([m.length(a, b) for a, b in edges])
        ratio = lengths / target(mids)
        order = np.argsort(-ratio)
        long_ones = [edges[i] for i in order if ratio[i] > SPLIT_ABOVE]
        fresh: set[int] = set()   # vertices made by this pass's splits: their edges are not collapsed in it
        if long_ones:
            points = projector.project(np.array([0.5 * (m.V[a] + m.V[b]) for a, b in long_ones]))
            n_alive = sum(m.alive)
            for (a, b), p in zip(long_ones, points):
                if n_alive >= s.max_vertices:
                    capped = True
                    break
                if len(m.edge_faces(a, b)) == 2 and m.split(a, b, p):
                    splits += 1
                    n_alive += 1
                    fresh.add(len(m.V) - 1)
                    touched.update((a, b, len(m.V) - 1))
        # collapse the short ones, keeping the vertex nearer a high-curvature region
        edges = m.edges()
        for a, b in edges:
            if not (m.alive[a] and m.alive[b]) or a in fresh or b in fresh or len(m.edge_faces(a, b)) != 2:
                continue
            mid = 0.5 * (m.V[a] + m.V[b])
            tl = float(target(mid)[0])
            if m.length(a, b) < COLLAPSE_BELOW * tl:
                p = projector.project(mid)[0]
                if m.collapse(a, b, p, SPLIT_ABOVE * tl):
                    collapses += 1
                    touched.add(a)
        # flips towards Delaunay across flat edges
        for _sweep in range(3):
            changed = 0
            for a, b in m.edges():
                if m.flip_improves(a, b):
                    m.flip(a, b)
                    changed += 1
                    touched.update((a, b))
            flips += changed
            if not changed:
                break
        ring = set(touched)
        for i in touched:
            if m.alive[i]:
                ring.update(m.neighbours(i))
        _smooth(m, projector, sorted(ring))
    _improve_worst(m, projector, target)
    v2, f2 = m.compact()
    if not np.all(np.isfinite(v2)):
        raise SimulationError(t, 0.0, "remesh produced non-finite vertex positions")
    _check_manifold(v2, f2, t)
    if np.any(np.einsum("ij,ij->i", face_vectors(v2, f2), face_vectors(v2, f2)) <= 0):
        raise SimulationError(t, 0.0, "remesh left a degenerate triangle")
    angle_after = min_angle_deg(v2, f2)
    if retry and angle_after < min(angle_before, s.floor_min_angle_deg):
        # measured at Ca 300: 22.0 -> 13.9, 17.3 -> 8.3 deg, each mended by the next remesh (22.5, 25.1)
        again = remesh(v2, f2, s, L_max, t, retry=False)
        if again.min_angle_after_deg > angle_after:
            v2, f2, angle_after = again.vertices, again.faces, again.min_angle_after_deg
            splits, collapses, flips = splits + again.splits, collapses + again.collapses, flips + again.flips
            capped = capped or again.capped
    if angle_after < FALLBACK_BELOW_DEG:
        # the size field asked for more than the mesh can give somewhere (a crease the fits do
        # not resolve): keep the connectivity where it was and only repair the worst triangles,
        # if that ends better (measured at Ca 300: 6.7 deg -> remesh 6.9 or repair 25.1), and
        # the input itself if both end worse
        q = _Mesh(v, f)
        _improve_worst(q, projector, target)
        v3, f3 = q.compact()
        _check_manifold(v3, f3, t)
        angle_q = min_angle_deg(v3, f3)
        if angle_q > angle_after:
            v2, f2, angle_after, splits, collapses, flips = v3, f3, angle_q, 0, 0, 0
        if angle_before > angle_after:
            # neither remesh nor repair beats the input (measured at Ca 1000: 16.3 -> 4.3 deg)
            for passes in range(int(s.passes) - 1, 0, -1) if gentler else ():
                # a size field far finer than the mesh (wrinkles at a flip): the later passes refine
                # the earlier passes' slivers (Ca 1000: 3 passes 0.6 deg, 1 pass 16.3 from 15.7 deg)
                # and the next remesh goes on from the better mesh (21.1 deg); docs/solver.md
                fewer = remesh(v, f, replace(s, passes=passes), L_max, t, retry=retry, gentler=False)
                if fewer.min_angle_after_deg > angle_before:
                    return fewer
            # keep the input; the stepper takes the unchanged mesh for a futile remesh and waits
            return RemeshResult(v.copy(), f.copy(), 0, 0, 0, angle_before, angle_before, capped)
    return RemeshResult(v2, f2, splits, collapses, flips, angle_before, angle_after, capped)
