"""Discrete curvature and surface operators on a closed, outward-oriented triangle mesh.

Discretisation:

* vertex areas: barycentric A_i (one third of the incident triangles; positive, sum = area)
  are the quadrature weights and the areas of the discrete energy; mixed Voronoi areas
  (Meyer et al. 2003) divide the pointwise operators (Laplace-Beltrami, K, Juelicher H).
  Circumcentric areas inside the energy were tried and rejected: they turn negative on
  obtuse triangles and the minimiser exploits that (measured W/8pi = 0.43 < 1).
* integrated mean curvature (Juelicher 1993): M_i = (1/4) sum over the edges e at i of
  l_e theta_e, theta_e the signed dihedral angle between the face normals (> 0 where
  convex); sum_i M_i = int H dA for a polyhedron. It defines the discrete energy
  (``helfrich``), whose exact gradient drives the relaxation.
* pointwise H, K, n and Delta_s H (default for H and for the force): local quartic fits over
  2-rings (below). Why: the edge/cotangent formulas are inconsistent pointwise on
  icosphere-derived meshes (measured: O(1) errors at the coarse-edge creases, and the
  variational force does not converge), as Guckenberger et al. (2016) and Bian, Litvinov &
  Koumoutsakos (2020) report for most discrete forces; local fitting converges (measured
  orders about 3 for H, 2-3 for the force; docs/surface_accuracy.md).
* Gaussian curvature: angle deficit K_i = (2 pi - sum of the angles at i) / A_i^Voronoi
  (Gauss-Bonnet: sum K_i A_i = 4 pi exactly on a genus-0 mesh);
* Laplace-Beltrami: the cotangent formula (Delta_s u)_i = (1/(2 A_i)) sum_j
  (cot a_ij + cot b_ij)(u_j - u_i) (first order pointwise on the icosphere, measured);
* surface gradient: P1 gradient on each triangle, area-weighted average to the vertices.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .geometry import face_areas, face_vectors, triangle_angles
from .mesh import per_triangulation


@dataclass(frozen=True)
class Topology:
    """Edge adjacency of a closed manifold triangle mesh.

    For edge e = (i, j): f1 is the face traversing i -> j (opposite vertex k), f2 the face
    traversing j -> i (opposite vertex l).
    """

    n_vertices: int
    i: np.ndarray
    j: np.ndarray
    k: np.ndarray
    l: np.ndarray
    f1: np.ndarray
    f2: np.ndarray


_TOPO_CACHE: dict[tuple, Topology] = {}


def topology(n_vertices: int, faces: np.ndarray) -> Topology:
    """Edge adjacency of ``faces`` (cached on the face array's contents)."""
    return per_triangulation(_TOPO_CACHE, n_vertices, faces, lambda f: _build_topology(n_vertices, f))


def _build_topology(n_vertices: int, f: np.ndarray) -> Topology:
    m = len(f)
    src = f.reshape(-1)                               # half-edge k of face q: f[q,k] -> f[q,k+1]
    dst = f[:, [1, 2, 0]].reshape(-1)
    opp = f[:, [2, 0, 1]].reshape(-1)
    face = np.repeat(np.arange(m), 3)
    fwd = src < dst
    key_f = src[fwd] * n_vertices + dst[fwd]
    key_b = dst[~fwd] * n_vertices + src[~fwd]
    of, ob = np.argsort(key_f), np.argsort(key_b)
    if len(key_f) != len(key_b) or not np.array_equal(key_f[of], key_b[ob]):
        raise ValueError("faces: mesh is not a closed, consistently oriented manifold")
    idx_f = np.flatnonzero(fwd)[of]
    idx_b = np.flatnonzero(~fwd)[ob]
    return Topology(n_vertices, src[idx_f], dst[idx_f], opp[idx_f], opp[idx_b], face[idx_f], face[idx_b])


def neighbour_mean(x: np.ndarray, topo: Topology) -> np.ndarray:
    """The mean position of each vertex's 1-ring neighbours (N, 3): the umbrella operator's
    target, towards which tangential smoothing moves a vertex."""
    n = len(x)
    deg = np.bincount(topo.i, minlength=n) + np.bincount(topo.j, minlength=n)
    c = np.empty_like(x)
    for d in range(3):
        c[:, d] = np.bincount(topo.i, x[topo.j, d], n) + np.bincount(topo.j, x[topo.i, d], n)
    return c / deg[:, None]


def corner_cotangents(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """cot of the interior angle at each corner (M, 3); corner q sits at vertex f[:, q]."""
    out = np.empty((len(f), 3))
    for q in range(3):
        a = v[f[:, (q + 1) % 3]] - v[f[:, q]]
        b = v[f[:, (q + 2) % 3]] - v[f[:, q]]
        out[:, q] = np.einsum("ij,ij->i", a, b) / np.linalg.norm(np.cross(a, b), axis=1)
    return out


def vertex_area_weights(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas A_i (N,): one third of every incident triangle.

    Always positive and summing exactly to the mesh area: the quadrature weights of vertex
    values (int g dA ~ sum_i g_i A_i) and the areas of the discrete bending energy.
    """
    a = face_areas(v, f) / 3.0
    return np.bincount(f.reshape(-1), np.repeat(a, 3), len(v))


def voronoi_areas(v: np.ndarray, f: np.ndarray, cot: np.ndarray | None = None,
                  af: np.ndarray | None = None) -> np.ndarray:
    """Mixed Voronoi vertex areas (Meyer et al. 2003), positive, summing to the mesh area.

    Non-obtuse triangle: corner q gets (|e_{q+1}|^2 cot_{q+1} + |e_{q+2}|^2 cot_{q+2}) / 8
    (e_m opposite corner m); obtuse triangle: A_f/2 to the obtuse corner, A_f/4 to the
    others. Used where pointwise values are divided by an area (Laplace-Beltrami, K).
    cot, af: the corner cotangents and face areas if already computed.
    """
    cot = corner_cotangents(v, f) if cot is None else cot
    L = np.stack([np.sum((v[f[:, (m + 2) % 3]] - v[f[:, (m + 1) % 3]]) ** 2, axis=1) for m in range(3)], axis=1)
    lc = L * cot
    part = np.stack([lc[:, 1] + lc[:, 2], lc[:, 2] + lc[:, 0], lc[:, 0] + lc[:, 1]], axis=1) / 8.0
    af = face_areas(v, f) if af is None else af
    obtuse = cot < 0
    bad = obtuse.any(axis=1)
    part[bad] = np.where(obtuse[bad], 0.5, 0.25) * af[bad, None]
    return np.bincount(f.reshape(-1), part.reshape(-1), len(v))


def dihedral_angles(v: np.ndarray, topo: Topology, fn: np.ndarray) -> np.ndarray:
    """Signed dihedral angle theta_e between unit face normals (> 0 on convex edges)."""
    n1, n2 = fn[topo.f1], fn[topo.f2]
    e = v[topo.j] - v[topo.i]
    e /= np.linalg.norm(e, axis=1)[:, None]
    s = np.einsum("ij,ij->i", np.cross(n1, n2), e)
    c = np.einsum("ij,ij->i", n1, n2)
    return np.arctan2(s, c)


def integrated_mean_curvature(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """M_i = (1/4) sum_{e at i} l_e theta_e (N,); sum_i M_i approximates int H dA."""
    topo = topology(len(v), f)
    fv = face_vectors(v, f)
    fn = fv / np.linalg.norm(fv, axis=1)[:, None]
    le = np.linalg.norm(v[topo.j] - v[topo.i], axis=1)
    w = 0.25 * le * dihedral_angles(v, topo, fn)
    return np.bincount(topo.i, w, len(v)) + np.bincount(topo.j, w, len(v))


def mean_curvature(v: np.ndarray, f: np.ndarray, method: str = "fit") -> np.ndarray:
    """Mean curvature H_i (N,), +1 on the unit sphere.

    ``method="fit"`` (default): local quartic fit (pointwise convergent, see below);
    ``"juelicher"``: M_i / A_i, the curvature inside the discrete energy (exact on a
    sphere-inscribed mesh, but O(1) errors at creases of stretched meshes).
    """
    if method == "fit":
        return fitted_curvature(v, f).H
    if method == "juelicher":
        return integrated_mean_curvature(v, f) / voronoi_areas(v, f)
    raise ValueError(f"method must be 'fit' or 'juelicher', got {method!r}")


def gaussian_curvature(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Gaussian curvature K_i = (2 pi - sum of angles at i) / A_i^Voronoi (N,); sum K_i A_i = 4 pi."""
    ang = triangle_angles(v, f)
    s = np.bincount(f.reshape(-1), ang.reshape(-1), len(v))
    return (2.0 * np.pi - s) / voronoi_areas(v, f)


def cotangent_weights(v: np.ndarray, f: np.ndarray) -> sp.csr_matrix:
    """Symmetric matrix C with C_ij = (cot a_ij + cot b_ij)/2 off the diagonal, rows summing to 0."""
    n = len(v)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = f[:, (k + 1) % 3], f[:, (k + 2) % 3], f[:, k]
        a, b = v[i] - v[o], v[j] - v[o]
        cot = np.einsum("ij,ij->i", a, b) / np.linalg.norm(np.cross(a, b), axis=1)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    diag = np.arange(n)
    # the diagonal makes every row sum to 0 (assembled in the same pass: no sparse sum)
    return sp.csr_matrix((np.concatenate([vals, -np.bincount(rows, vals, n)]),
                          (np.concatenate([rows, diag]), np.concatenate([cols, diag]))), shape=(n, n))


def laplace_beltrami_matrix(v: np.ndarray, f: np.ndarray) -> sp.csr_matrix:
    """Laplace-Beltrami operator (N, N): (L u)_i = (Delta_s u)_i, per unit area.

    L = diag(1/A_i) C with the cotangent matrix C and mixed Voronoi areas A_i; negative
    semi-definite in the A-weighted inner product, L @ const = 0. Units: 1/length^2.
    """
    C = cotangent_weights(v, f)
    C.data *= np.repeat(1.0 / voronoi_areas(v, f), np.diff(C.indptr))   # row i scaled by 1/A_i
    return C


def face_gradient_basis(v: np.ndarray, f: np.ndarray, fv: np.ndarray | None = None) -> np.ndarray:
    """Gradients of the three P1 hat functions on each face, (M, 3, 3): [face, corner, xyz].

    grad phi_k = n x (x_{k+2} - x_{k+1}) / (2 A_f), tangent to the face (fv: the face
    vectors ``geometry.face_vectors`` if already computed).
    """
    fv = face_vectors(v, f) if fv is None else fv
    dbl = np.linalg.norm(fv, axis=1)
    n = fv / dbl[:, None]
    out = np.empty((len(f), 3, 3))
    for k in range(3):
        e = v[f[:, (k + 2) % 3]] - v[f[:, (k + 1) % 3]]
        out[:, k, :] = np.cross(n, e) / dbl[:, None]
    return out


def surface_gradient_matrices(v: np.ndarray, f: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """Sparse (Gx, Gy, Gz), each (N, N): vertex surface gradient of a P1 scalar.

    (grad_s s)_i = sum_f A_f grad(s|_f) / sum_f A_f over the faces at i, so that
    grad_s sigma = stack(Gx@sigma, Gy@sigma, Gz@sigma) and
    div_s u = Gx@u[:,0] + Gy@u[:,1] + Gz@u[:,2]. Units: 1/length.
    """
    n = len(v)
    g = face_gradient_basis(v, f)
    af = face_areas(v, f)
    wsum = np.bincount(f.reshape(-1), np.repeat(af, 3), n)
    rows = np.repeat(f, 3, axis=1).reshape(-1)          # vertex receiving the average
    cols = np.tile(f, (1, 3)).reshape(-1)               # vertex whose value is differentiated
    out = []
    for d in range(3):
        vals = (af[:, None, None] * np.broadcast_to(g[:, None, :, d], (len(f), 3, 3))).reshape(-1)
        vals = vals / wsum[rows]
        out.append(sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr())
    return out[0], out[1], out[2]


# --------------------------------------------------------------------------------------
# Local surface fitting (pointwise-accurate H, K, n and Delta_s H)
# --------------------------------------------------------------------------------------
# Pointwise H from the Juelicher/cotangent formulas is inconsistent on meshes that are not
# locally symmetric (the icosphere's coarse-edge creases, stretched spheroids: measured O(1)
# errors at a few vertices), and the force, a fourth derivative of position, then diverges.
# Fitting a polynomial height function z = h(u, w) over the k-ring in the tangent frame of
# each vertex is consistent on any mesh: a degree-4 fit gives second derivatives to O(h^3);
# fitting the resulting H values with the same stencil gives Delta_s H to O(h).

_FIT_DEGREE = 4
_FIT_RINGS = 2
_FORCE_NUMPY = False   # tests flip this to compare the numba kernel with the numpy path


def _monomials(u: np.ndarray, w: np.ndarray, degree: int) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Design matrix of u^p w^q, p + q <= degree (last axis), and the exponent list."""
    exps = [(p, d - p) for d in range(degree + 1) for p in range(d, -1, -1)]
    up = [np.ones_like(u)]
    wp = [np.ones_like(w)]
    for _ in range(degree):
        up.append(up[-1] * u)
        wp.append(wp[-1] * w)
    out = np.empty(u.shape + (len(exps),))
    for k, (p, q) in enumerate(exps):
        np.multiply(up[p], wp[q], out=out[..., k])
    return out, exps


_RING_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


MAX_EXTRA_RINGS = 2   # a stencil with too few points grows by at most this many rings


def k_ring(n_vertices: int, faces: np.ndarray, rings: int, min_points: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Padded k-ring stencils: (idx (N, R) int, mask (N, R) bool); row i starts with i itself.
    A vertex whose k-ring has fewer than ``min_points`` points (low valences on a remeshed
    mesh) takes the (k+1)-ring, up to MAX_EXTRA_RINGS more; on the icosphere's meshes from
    level 1 on every 2-ring has 19 points, so they are unchanged."""
    topo = topology(n_vertices, faces)
    key = (n_vertices, faces.shape, hash(np.ascontiguousarray(faces).tobytes()), rings, min_points)
    hit = _RING_CACHE.get(key)
    if hit is not None:
        return hit
    n = n_vertices
    adj = sp.coo_matrix((np.ones(2 * len(topo.i)), (np.r_[topo.i, topo.j], np.r_[topo.j, topo.i])), shape=(n, n)).tocsr()
    reach = sp.identity(n, format="csr")
    step = (adj + sp.identity(n)).tocsr()
    for _ in range(rings):
        reach = (reach @ step).tocsr()
    for _ in range(MAX_EXTRA_RINGS):
        short = np.diff(reach.indptr) < min_points
        if not short.any():
            break
        grown = (reach @ step).tocsr()
        keep = sp.diags((~short).astype(float))
        reach = (keep @ reach + sp.diags(short.astype(float)) @ grown).tocsr()
        reach.data[:] = 1.0
    reach.sort_indices()
    counts = np.diff(reach.indptr)
    R = int(counts.max())
    idx = np.repeat(np.arange(n)[:, None], R, axis=1)
    mask = np.zeros((n, R), dtype=bool)
    for i in range(n):
        nb = reach.indices[reach.indptr[i]:reach.indptr[i + 1]]
        nb = np.r_[i, nb[nb != i]]
        idx[i, :len(nb)] = nb
        mask[i, :len(nb)] = True
    if len(_RING_CACHE) > 16:
        _RING_CACHE.clear()
    _RING_CACHE[key] = (idx, mask)
    return idx, mask


@dataclass(frozen=True)
class FittedCurvature:
    """Pointwise differential geometry from local fits: H, K, outward n and Delta_s H."""

    H: np.ndarray
    K: np.ndarray
    normals: np.ndarray
    laplacian_H: np.ndarray


@dataclass(frozen=True)
class LocalFits:
    """Weighted least-squares height fits z = h(u, w) in each vertex's tangent frame."""

    t1: np.ndarray          # (N, 3) frame
    t2: np.ndarray
    n0: np.ndarray
    scale: np.ndarray       # (N,) stencil length scale (coordinates are divided by it)
    idx: np.ndarray         # (N, R) stencil
    Xt: np.ndarray          # (N, P, R) X^T W
    Minv: np.ndarray        # (N, P, P)
    exps: list
    height: np.ndarray      # (N, P) coefficients of the height fit (scaled coordinates)
    Minv_smooth: np.ndarray | None = None   # (N, P, P) with the ridge on the degree-4 block

    def solve(self, values: np.ndarray) -> np.ndarray:
        """Coefficients (N, P) of the fit of stencil values (N, R)."""
        return (self.Minv @ (self.Xt @ values[..., None]))[..., 0]

    def solve_smooth(self, values: np.ndarray) -> np.ndarray:
        """As ``solve``, with the fits' ridge on the top-degree coefficients (the fit of
        derived fields such as H, whose second derivatives are wanted)."""
        Minv = self.Minv if self.Minv_smooth is None else self.Minv_smooth
        return (Minv @ (self.Xt @ values[..., None]))[..., 0]

    def evaluate_height(self, u: np.ndarray, w: np.ndarray, at: np.ndarray | None = None) -> np.ndarray:
        """h_k(u, w) for tangential offsets (unscaled coordinates) in the fits of vertices
        ``at`` (one offset each; default: one per vertex, k = 0 ... N - 1)."""
        scale, height = (self.scale, self.height) if at is None else (self.scale[at], self.height[at])
        X, _ = _monomials(u / scale, w / scale, len(self.exps) and max(p + q for p, q in self.exps))
        return np.sum(X * height, axis=1)


def _tangent_frames(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal frames (n0, t1, t2) per vertex: the area-weighted normal and two tangents."""
    from .geometry import vertex_normals

    n0 = vertex_normals(v, f)
    helper = np.where(np.abs(n0[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(n0, helper)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(n0, t1)
    return n0, t1, t2


def local_fits(v: np.ndarray, f: np.ndarray, degree: int = _FIT_DEGREE, rings: int = _FIT_RINGS,
               ridge: float = 0.0) -> LocalFits:
    """Height fits over the k-ring of every vertex in the frame of the area-weighted normal
    (``ridge``: see ``fitted_curvature``; it enters ``solve_smooth`` only)."""
    n = len(v)
    # a stencil grows where a remeshed vertex has too few points for the fit: 2-rings and wider
    # below n_coef + 1 points, 1-rings (the guard's quadratic fallback, the tiny meshes', which
    # interpolate at valence 5 as they always did) below n_coef
    n_coef = (degree + 1) * (degree + 2) // 2
    idx, mask = k_ring(n, f, rings, n_coef + 1 if rings >= 2 else n_coef)
    n0, t1, t2 = _tangent_frames(v, f)
    d = v[idx] - v[:, None, :]                              # (N, R, 3)
    u = np.einsum("nrk,nk->nr", d, t1)
    w = np.einsum("nrk,nk->nr", d, t2)
    z = np.einsum("nrk,nk->nr", d, n0)
    hs = np.sqrt(np.sum(mask * (u * u + w * w), axis=1) / np.maximum(mask.sum(axis=1) - 1, 1))
    us, ws = u / hs[:, None], w / hs[:, None]
    X, exps = _monomials(us, ws, degree)                    # (N, R, P)
    wt = np.where(mask, np.exp(-0.125 * (us * us + ws * ws)), 0.0)
    wt[:, 0] = 10.0                                         # anchor the fit at the vertex itself
    Xt = (X * wt[..., None]).transpose(0, 2, 1)             # X^T W, (N, P, R)
    M = Xt @ X                                              # weighted normal equations, (N, P, P)
    Minv = np.linalg.inv(M)
    # the ridge is meant for the top-degree terms of a quartic (or cubic) fit, never the quadratic ones
    ridge_diagonal = _ridge_diagonal(exps, degree, ridge)
    Minv_smooth = np.linalg.inv(M + np.diag(ridge_diagonal)) if ridge > 0 and degree >= 3 else Minv
    fits = LocalFits(t1, t2, n0, hs, idx, Xt, Minv, exps, np.zeros((n, len(exps))), Minv_smooth)
    return LocalFits(t1, t2, n0, hs, idx, Xt, Minv, exps, fits.solve(z), Minv_smooth)


def _ridge_diagonal(exps: list, degree: int, ridge: float) -> np.ndarray:
    """Diagonal (P,) of the ridge: ``ridge`` on the coefficients of total degree ``degree``.

    The ridge is added to the normal matrix of the second fit (of the H values, in
    stencil-scaled coordinates); 0 (default) gives the plain fits. The plain quartic over a
    2-ring (19 points, 15 coefficients) nearly interpolates; on the anisotropic tip triangles
    of a stretched level-4 vesicle the force's Jacobian then has modes that do negative work
    (symmetric part of W df_n/dz down to -147, +16 at the least on regular parts; measured)
    and the semi-discrete dynamics grew there at ~220 per unit time. A ridge of 1e-3 makes it
    positive (+49) and 3.5x less stiff, at a cost in accuracy on strongly curved rims (oblate
    nu = 0.8 spheroid, level 4: max force error 0.015 -> 0.058; prolate unchanged;
    docs/solver.md). The bias on Delta_s H is O(ridge h^2).
    """
    if not (np.isfinite(ridge) and 0.0 <= ridge <= 1.0):
        raise ValueError(f"fit ridge must be in [0, 1], got {ridge}")
    return np.array([ridge if p + q == degree else 0.0 for p, q in exps])


def fitted_curvature(v: np.ndarray, f: np.ndarray, degree: int = _FIT_DEGREE, rings: int = _FIT_RINGS,
                     ridge: float = 0.0) -> FittedCurvature:
    """H, K, n and Delta_s H at every vertex by weighted least-squares polynomial fits.

    Height fit z = h(u, w) in the frame (t1, t2, n0) of the area-weighted vertex normal n0;
    H = -div(grad h / sqrt(1 + |grad h|^2)) / 2 and K = det(Hess h) / (1 + |grad h|^2)^2 at
    the vertex (H = +1 on the unit sphere, outward normals). Delta_s H: the same fit of the
    H values (``ridge`` > 0: a ridge on its degree-4 coefficients, a stabilisation for
    anisotropic stencils; ``_ridge_diagonal``); at the origin of a height-function chart with
    grad h = 0 the metric is flat to first order, so Delta_s F = F_uu + F_ww (the small tilt
    of n0 is corrected for below).
    The default degree/rings run in a numba kernel (``fitted_curvature_fast``, ~4 ms at
    level 3); other settings use the vectorised numpy path, the reference of the tests.
    """
    n_coef = (degree + 1) * (degree + 2) // 2
    if k_ring(len(v), f, rings, n_coef + 1)[1].sum(axis=1).min() <= n_coef:
        degree, rings, ridge = 2, 1, 0.0   # tiny meshes (level 0): the 2-ring wraps the surface; quadratic on 1-rings
    elif degree == _FIT_DEGREE and rings == _FIT_RINGS and not _FORCE_NUMPY:
        return fitted_curvature_fast(v, f, ridge)
    fits = local_fits(v, f, degree, rings, ridge)
    idx, hs, t1, t2, n0 = fits.idx, fits.scale, fits.t1, fits.t2, fits.n0
    col = {e: k for k, e in enumerate(fits.exps)}

    def derivs(values: np.ndarray | None) -> tuple[np.ndarray, ...]:
        c = fits.height if values is None else fits.solve_smooth(values)
        s1, s2 = 1.0 / hs, 1.0 / hs ** 2
        return (c[:, col[(1, 0)]] * s1, c[:, col[(0, 1)]] * s1,
                2.0 * c[:, col[(2, 0)]] * s2, c[:, col[(1, 1)]] * s2, 2.0 * c[:, col[(0, 2)]] * s2)

    hu, hw, huu, huw, hww = derivs(None)
    g = 1.0 + hu * hu + hw * hw
    H = -((1.0 + hw * hw) * huu - 2.0 * hu * hw * huw + (1.0 + hu * hu) * hww) / (2.0 * g ** 1.5)
    K = (huu * hww - huw * huw) / g ** 2
    nrm = (-hu[:, None] * t1 - hw[:, None] * t2 + n0) / np.sqrt(g)[:, None]
    Fu, Fw, Fuu, Fuw, Fww = derivs(H[idx])
    # metric of the chart at the origin: g_ab = delta_ab + h_a h_b (tilt O(h^3) after fitting);
    # Delta_s F = g^{ab} F_ab - g^{ab} Gamma^c_ab F_c with Gamma^c_ab = h_c h_ab / g
    gi = np.array([[1.0 + hw * hw, -hu * hw], [-hu * hw, 1.0 + hu * hu]]) / g
    trace = gi[0, 0] * Fuu + 2.0 * gi[0, 1] * Fuw + gi[1, 1] * Fww
    mean_h = gi[0, 0] * huu + 2.0 * gi[0, 1] * huw + gi[1, 1] * hww
    lap = trace - mean_h * (hu * Fu + hw * Fw) / g
    return FittedCurvature(H=H, K=K, normals=nrm, laplacian_H=lap)


# --------------------------------------------------------------------------------------
# numba kernel of fitted_curvature (same maths, one small Cholesky solve per vertex)
# --------------------------------------------------------------------------------------
import numba as _nb  # noqa: E402


@_nb.njit(cache=True)
def _chol_solve(L, b):
    n = b.shape[0]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@_nb.njit(cache=True)
def _cholesky(M):
    """Lower Cholesky factor of a small symmetric positive-definite matrix."""
    P = M.shape[0]
    L = np.zeros((P, P))
    for k in range(P):
        for l in range(k + 1):
            s = M[k, l]
            for q in range(l):
                s -= L[k, q] * L[l, q]
            if k == l:
                L[k, k] = np.sqrt(s)
            else:
                L[k, l] = s / L[l, l]
    return L


@_nb.njit(cache=True, parallel=True)
def _fit_kernel(v, idx, counts, n0, t1, t2, pe, qe, i10, i01, i20, i11, i02, ridge):
    """H, K, n and Delta_s H per vertex; ``ridge`` (P,) is added to the diagonal of the
    normal matrix of the second (H-value) fit. Two parallel passes over the vertices (the
    second needs every H of the first); each vertex's arithmetic is that of a serial loop."""

    n = v.shape[0]
    R = idx.shape[1]
    P = pe.shape[0]
    deg = max(pe.max(), qe.max())
    has_ridge = np.any(ridge > 0.0)
    Ls = np.zeros((n, P, P))
    Xw = np.zeros((n, R, P))          # weighted design rows, W X
    hs_all = np.empty(n)
    H = np.empty(n)
    K = np.empty(n)
    nrm = np.empty((n, 3))
    der = np.empty((n, 5))            # hu, hw, huu, huw, hww
    for i in _nb.prange(n):
        m = counts[i]
        u = np.empty(m)
        w = np.empty(m)
        z = np.empty(m)
        acc = 0.0
        for r in range(m):
            j = idx[i, r]
            d0 = v[j, 0] - v[i, 0]
            d1 = v[j, 1] - v[i, 1]
            d2 = v[j, 2] - v[i, 2]
            u[r] = d0 * t1[i, 0] + d1 * t1[i, 1] + d2 * t1[i, 2]
            w[r] = d0 * t2[i, 0] + d1 * t2[i, 1] + d2 * t2[i, 2]
            z[r] = d0 * n0[i, 0] + d1 * n0[i, 1] + d2 * n0[i, 2]
            acc += u[r] * u[r] + w[r] * w[r]
        hs = np.sqrt(acc / max(m - 1, 1))
        hs_all[i] = hs
        M = np.zeros((P, P))
        b = np.zeros(P)
        X = np.empty(P)
        up = np.empty(deg + 1)        # powers us^0..us^deg, ws^0..ws^deg (no pow calls)
        wp = np.empty(deg + 1)
        for r in range(m):
            us = u[r] / hs
            ws = w[r] / hs
            wt = 10.0 if r == 0 else np.exp(-0.125 * (us * us + ws * ws))
            up[0] = 1.0
            wp[0] = 1.0
            for e in range(deg):
                up[e + 1] = up[e] * us
                wp[e + 1] = wp[e] * ws
            for k in range(P):
                X[k] = up[pe[k]] * wp[qe[k]]
            for k in range(P):
                xk = wt * X[k]
                Xw[i, r, k] = xk
                b[k] += xk * z[r]
                for l in range(k + 1):
                    M[k, l] += xk * X[l]
        for k in range(P):
            for l in range(k):
                M[l, k] = M[k, l]
        L = _cholesky(M)
        if has_ridge:
            for k in range(P):
                M[k, k] += ridge[k]
            Ls[i] = _cholesky(M)
        else:
            Ls[i] = L
        c = _chol_solve(L, b)
        hu = c[i10] / hs
        hw = c[i01] / hs
        huu = 2.0 * c[i20] / hs ** 2
        huw = c[i11] / hs ** 2
        hww = 2.0 * c[i02] / hs ** 2
        der[i, 0] = hu
        der[i, 1] = hw
        der[i, 2] = huu
        der[i, 3] = huw
        der[i, 4] = hww
        g = 1.0 + hu * hu + hw * hw
        H[i] = -((1.0 + hw * hw) * huu - 2.0 * hu * hw * huw + (1.0 + hu * hu) * hww) / (2.0 * g ** 1.5)
        K[i] = (huu * hww - huw * huw) / g ** 2
        sg = np.sqrt(g)
        for d in range(3):
            nrm[i, d] = (-hu * t1[i, d] - hw * t2[i, d] + n0[i, d]) / sg
    lap = np.empty(n)
    for i in _nb.prange(n):
        m = counts[i]
        b = np.zeros(P)
        for r in range(m):
            hv = H[idx[i, r]]
            for k in range(P):
                b[k] += Xw[i, r, k] * hv
        c = _chol_solve(Ls[i], b)
        hs = hs_all[i]
        Fu = c[i10] / hs
        Fw = c[i01] / hs
        Fuu = 2.0 * c[i20] / hs ** 2
        Fuw = c[i11] / hs ** 2
        Fww = 2.0 * c[i02] / hs ** 2
        hu, hw, huu, huw, hww = der[i, 0], der[i, 1], der[i, 2], der[i, 3], der[i, 4]
        g = 1.0 + hu * hu + hw * hw
        g00 = (1.0 + hw * hw) / g
        g01 = -hu * hw / g
        g11 = (1.0 + hu * hu) / g
        trace = g00 * Fuu + 2.0 * g01 * Fuw + g11 * Fww
        mean_h = g00 * huu + 2.0 * g01 * huw + g11 * hww
        lap[i] = trace - mean_h * (hu * Fu + hw * Fw) / g
    return H, K, nrm, lap


def fitted_curvature_fast(v: np.ndarray, f: np.ndarray, ridge: float = 0.0) -> FittedCurvature:
    """``fitted_curvature`` (degree 4, 2-rings, ``ridge`` on the H fit) by a numba kernel;
    same results to rounding."""
    n = len(v)
    exps = [(p, d - p) for d in range(_FIT_DEGREE + 1) for p in range(d, -1, -1)]
    idx, mask = k_ring(n, f, _FIT_RINGS, len(exps) + 1)
    n0, t1, t2 = _tangent_frames(v, f)
    pe = np.array([e[0] for e in exps], dtype=np.int64)
    qe = np.array([e[1] for e in exps], dtype=np.int64)
    col = {e: k for k, e in enumerate(exps)}
    H, K, nrm, lap = _fit_kernel(np.ascontiguousarray(v, dtype=np.float64), idx, mask.sum(axis=1).astype(np.int64),
                                 n0, t1, t2, pe, qe, col[(1, 0)], col[(0, 1)], col[(2, 0)], col[(1, 1)], col[(0, 2)],
                                 _ridge_diagonal(exps, _FIT_DEGREE, ridge))
    return FittedCurvature(H=H, K=K, normals=nrm, laplacian_H=lap)
