"""Single- and double-layer operators on a closed triangle mesh (P1 collocation at vertices),
Wielandt deflation and the GMRES solve of the second-kind equation.

Discrete operators, for a density interpolated linearly on each flat triangle and evaluated
at the vertices x_i (paper's normalisation, see ``kernels``):

    (S f)(x_i) = (1/8 pi) int G(x, x_i) . f(x) dA(x)
    (K u)(x_i) = (1/8 pi) int (u(x) - u(x_i)) . T(x, x_i) . n(x) dA(x) - u(x_i) / 2

The double layer uses singularity subtraction with the principal-value identity
(1/8 pi) int T . n dA = -I/2, so constants are reproduced exactly; on the triangles that hold
the target, x~ . n = 0 (flat elements) and T . n vanishes. Quadrature: the vertex rule
(int phi_j K dA ~ A_j K(x_j)) everywhere, replaced on the triangles near the target by a
Duffy rule (triangles that contain the target), a subdivided 7-point rule (near) or Radon's
7-point rule (middle distance); see ``QuadratureConfig``.
Matrices are (3N, 3N) with index 3 i + component; assembly is numba-parallel over targets.

The boundary-integral equation of the paper, (1 + lam)/2 u - (1 - lam) K u = u_inf - S [[f]],
has the operator L = (1 + lam)/2 I - (1 - lam) K with eigenvalue 1 on rigid-body motions
(K psi = -psi/2) and lam on the normal mode (K* n = n/2). Wielandt deflation moves both to
mu = (1 + lam)/2, so that L'/mu has a spectrum clustered around 1 for any lam.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np

from ..surface.geometry import area_centroid, face_vectors, vertex_areas, vertex_normals
from . import krylov
from .kernels import stokeslet_nb, stresslet_n_nb
from .quadrature import duffy_rule, subdivided_rule, triangle_rule

INV8PI = 1.0 / (8.0 * np.pi)


@dataclass(frozen=True)
class QuadratureConfig:
    """Which rule integrates a triangle, by distance d from the target to its centroid in
    units of the triangle's longest edge h: Duffy n_duffy^2 points if it holds the target;
    subdivided (4**near_levels x 7 points) if d < near_factor h; Radon 7 points if
    d < mid_factor h; beyond, the vertex rule int phi_j K dA ~ A_j K(x_j) (A_j: vertex area)."""

    n_duffy: int = 6
    near_levels: int = 1
    near_factor: float = 1.5
    mid_factor: float = 3.0

    def __post_init__(self) -> None:
        if not 2 <= self.n_duffy <= 16:
            raise ValueError(f"n_duffy must be in 2..16, got {self.n_duffy}")
        if not 0 <= self.near_levels <= 4:
            raise ValueError(f"near_levels must be in 0..4, got {self.near_levels}")
        if not (0.0 <= self.near_factor <= self.mid_factor):
            raise ValueError(f"need 0 <= near_factor <= mid_factor, got {self.near_factor}, {self.mid_factor}")

    def rules(self):
        """((bary, w) Duffy, near, mid), built once per (n_duffy, near_levels) (0.8 ms each time)."""
        return _cached_rules(self.n_duffy, self.near_levels)


@lru_cache(maxsize=16)
def _cached_rules(n_duffy: int, near_levels: int):
    return duffy_rule(n_duffy), subdivided_rule(near_levels, 5), triangle_rule(5)


@nb.njit(cache=True, inline="always")
def _store_column(g, col, comps):
    """g[:, col] = the six kernel components ``comps`` (``kernels.stokeslet_nb`` or
    ``stresslet_n_nb``; inlined, so the loops that call it still vectorise)."""
    g[0, col] = comps[0]
    g[1, col] = comps[1]
    g[2, col] = comps[2]
    g[3, col] = comps[3]
    g[4, col] = comps[4]
    g[5, col] = comps[5]


@nb.njit(cache=True, error_model="numpy")
def _vertex_rule_kernels(g, Vx, Vy, Vz, vn, x0, kind):
    """g[m, j] = component m of G (kind 0) or T . n_j (kind 1) at x_j - x0, for every vertex
    j (branch-free, vectorised; the target's own column is not meaningful)."""
    for j in range(Vx.shape[0]):
        dx, dy, dz = Vx[j] - x0[0], Vy[j] - x0[1], Vz[j] - x0[2]
        if kind == 0:
            _store_column(g, j, stokeslet_nb(dx, dy, dz))
        else:
            _store_column(g, j, stresslet_n_nb(dx, dy, dz, vn[j, 0], vn[j, 1], vn[j, 2]))


@nb.njit(cache=True)
def _write_vertex_row(out, i, g, w):
    """Row block i: block (i, j) = w_j * (the symmetric block g[:, j]); block (i, i) = 0."""
    row = 3 * i
    for j in range(g.shape[1]):
        c = 3 * j
        wj = w[j]
        out[row, c] = wj * g[0, j]
        out[row, c + 1] = wj * g[1, j]
        out[row, c + 2] = wj * g[2, j]
        out[row + 1, c] = wj * g[1, j]
        out[row + 1, c + 1] = wj * g[3, j]
        out[row + 1, c + 2] = wj * g[4, j]
        out[row + 2, c] = wj * g[2, j]
        out[row + 2, c + 1] = wj * g[4, j]
        out[row + 2, c + 2] = wj * g[5, j]
    for a in range(3):
        for b in range(3):
            out[row + a, row + b] = 0.0


@nb.njit(cache=True, parallel=True)
def _vertex_rule(V, vn, varea, want_k, S, K):
    """Every block of S (and K) by the vertex rule  int phi_j Kern dA ~ A_j Kern(x_j - x_i),
    diagonal blocks zero; S and K need no initialisation (every entry is written). Row by
    row, each row's kernels in one vectorised pass (measured at level 3, 2 threads: S 5.8 ->
    3.2 ms in double, 2.6 ms in single, against visiting each pair i < j once, whose
    transposed writes go across rows)."""
    N = V.shape[0]
    s8 = 1.0 / (8.0 * np.pi)
    Vx, Vy, Vz = V[:, 0].copy(), V[:, 1].copy(), V[:, 2].copy()
    w = varea * s8
    n_chunks = min(N, 64)
    for chunk in nb.prange(n_chunks):
        g = np.empty((6, N))
        for i in range(chunk * N // n_chunks, (chunk + 1) * N // n_chunks):
            _vertex_rule_kernels(g, Vx, Vy, Vz, vn, V[i], 0)
            _write_vertex_row(S, i, g, w)
            if want_k:
                _vertex_rule_kernels(g, Vx, Vy, Vz, vn, V[i], 1)
                _write_vertex_row(K, i, g, w)


@nb.njit(cache=True, error_model="numpy")
def _rule_sums(acc, g, ax, nt, bq, wq, nrm, kind):
    """acc[6 k + m, p] = sum_q w_q phi_k(y_pq) Kern_m(y_pq - x0) for the triangles p < nt,
    y_pq = sum_k bq[q, k] (corner k of p); ax[3 k + d, p] holds corner k minus x0 and nrm[:, p]
    the normal (double layer). Kern: the six components of G (kind 0) or T . n (kind 1).
    Loops over p are innermost and branch-free so that they vectorise (measured at level 3:
    the near corrections 1.8x faster than one triangle at a time); g (6, >= nt) is scratch."""
    acc[:, :nt] = 0.0
    for q in range(bq.shape[0]):
        b0, b1, b2 = bq[q, 0], bq[q, 1], bq[q, 2]
        if kind == 0:
            for p in range(nt):
                dx = b0 * ax[0, p] + b1 * ax[3, p] + b2 * ax[6, p]
                dy = b0 * ax[1, p] + b1 * ax[4, p] + b2 * ax[7, p]
                dz = b0 * ax[2, p] + b1 * ax[5, p] + b2 * ax[8, p]
                _store_column(g, p, stokeslet_nb(dx, dy, dz))
        else:
            for p in range(nt):
                dx = b0 * ax[0, p] + b1 * ax[3, p] + b2 * ax[6, p]
                dy = b0 * ax[1, p] + b1 * ax[4, p] + b2 * ax[7, p]
                dz = b0 * ax[2, p] + b1 * ax[5, p] + b2 * ax[8, p]
                _store_column(g, p, stresslet_n_nb(dx, dy, dz, nrm[0, p], nrm[1, p], nrm[2, p]))
        for k in range(3):
            c = wq[q] * bq[q, k]
            for m in range(6):
                r = 6 * k + m
                for p in range(nt):
                    acc[r, p] += c * g[m, p]


@nb.njit(cache=True)
def _rule_on_triangles(vacc, cidx, nt, sc, nrm, x0, V, bq, wq, kind, ax, acc, g):
    """vacc[j] += sc_p sum_q w_q phi_k(y_q) Kern(y_q - x0) for the triangles p < nt with
    corners cidx[p] (j = cidx[p, k]); vacc (N, 6) collects per vertex, so that each block
    of the matrix row is written once."""
    for p in range(nt):
        for k in range(3):
            j = cidx[p, k]
            ax[3 * k, p] = V[j, 0] - x0[0]
            ax[3 * k + 1, p] = V[j, 1] - x0[1]
            ax[3 * k + 2, p] = V[j, 2] - x0[2]
    _rule_sums(acc, g, ax, nt, bq, wq, nrm, kind)
    for p in range(nt):
        s = sc[p]
        for k in range(3):
            j = cidx[p, k]
            for m in range(6):
                vacc[j, m] += s * acc[6 * k + m, p]


@nb.njit(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz"})
def _singular_on_triangles(vacc, cidx, nt, sc, x0, V, bqT, wb, g):
    """``_rule_on_triangles`` for the Stokeslet on the few triangles that hold the target,
    vectorised over the (many) quadrature points instead: bqT (3, Q) barycentric
    coordinates, wb (3, Q) = w_q phi_k(y_q), g (6, >= Q) scratch."""
    Q = bqT.shape[1]
    for p in range(nt):
        a0, a1, a2 = cidx[p, 0], cidx[p, 1], cidx[p, 2]
        e0x, e0y, e0z = V[a0, 0] - x0[0], V[a0, 1] - x0[1], V[a0, 2] - x0[2]
        e1x, e1y, e1z = V[a1, 0] - x0[0], V[a1, 1] - x0[1], V[a1, 2] - x0[2]
        e2x, e2y, e2z = V[a2, 0] - x0[0], V[a2, 1] - x0[1], V[a2, 2] - x0[2]
        for q in range(Q):
            b0, b1, b2 = bqT[0, q], bqT[1, q], bqT[2, q]
            dx = b0 * e0x + b1 * e1x + b2 * e2x
            dy = b0 * e0y + b1 * e1y + b2 * e2y
            dz = b0 * e0z + b1 * e1z + b2 * e2z
            _store_column(g, q, stokeslet_nb(dx, dy, dz))
        for k in range(3):
            j = cidx[p, k]
            for m in range(6):
                acc = 0.0
                for q in range(Q):
                    acc += wb[k, q] * g[m, q]
                vacc[j, m] += sc[p] * acc


@nb.njit(cache=True, inline="always")
def _add_block(out, row, col, g):
    """out[row:row+3, col:col+3] += the symmetric 3x3 block with components g."""
    out[row, col] += g[0]; out[row, col + 1] += g[1]; out[row, col + 2] += g[2]
    out[row + 1, col] += g[1]; out[row + 1, col + 1] += g[3]; out[row + 1, col + 2] += g[4]
    out[row + 2, col] += g[2]; out[row + 2, col + 1] += g[4]; out[row + 2, col + 2] += g[5]


@nb.njit(cache=True)
def _write_row(out, i, x0, V, vn, vacc, share, touched, n_touched, kind):
    """Row block i of S (kind 0) or K (kind 1): add the accurate parts vacc and subtract
    the vertex rule's shares of the zone triangles; vacc's rows are zeroed after use."""
    row = 3 * i
    _add_block(out, row, row, (vacc[i, 0], vacc[i, 1], vacc[i, 2], vacc[i, 3], vacc[i, 4], vacc[i, 5]))
    for m in range(6):
        vacc[i, m] = 0.0
    for q in range(n_touched):
        j = touched[q]
        dx, dy, dz = V[j, 0] - x0[0], V[j, 1] - x0[1], V[j, 2] - x0[2]
        if kind == 0:
            gj = stokeslet_nb(dx, dy, dz)
        else:
            gj = stresslet_n_nb(dx, dy, dz, vn[j, 0], vn[j, 1], vn[j, 2])
        w = share[j]
        _add_block(out, row, 3 * j, (vacc[j, 0] - w * gj[0], vacc[j, 1] - w * gj[1], vacc[j, 2] - w * gj[2],
                                      vacc[j, 3] - w * gj[3], vacc[j, 4] - w * gj[4], vacc[j, 5] - w * gj[5]))
        for m in range(6):
            vacc[j, m] = 0.0


@nb.njit(cache=True, parallel=True)
def _near_corrections(V, F, fn, vn, area, cen, h, want_k, rdT, wbd, rn, wn, rm, wm, near_f, mid_f, same_rule, n_chunks,
                      S, K):
    """On the triangles within mid_f * h of each target, replace the vertex rule by an
    accurate one: add the accurate rule and subtract the triangles' shares of the vertex
    rule (area/3 per corner, summed per vertex first, so one kernel evaluation per vertex);
    then K's diagonal block by singularity subtraction. Per target, the triangles are sorted
    into the three zones first and each zone's rule is applied to all of them at once
    (``_rule_on_triangles``; with same_rule, the near and middle zones share one rule and
    one batch; the triangles holding the target by ``_singular_on_triangles``, rdT and wbd
    the Duffy rule's points as rows); targets go in n_chunks chunks that share scratch arrays."""
    N = V.shape[0]
    M = F.shape[0]
    s8 = 1.0 / (8.0 * np.pi)
    nf2 = near_f * near_f
    mf2 = mid_f * mid_f
    pre2 = max(mid_f, 1.0) ** 2
    h2 = h * h
    cen_x, cen_y, cen_z = cen[:, 0].copy(), cen[:, 1].copy(), cen[:, 2].copy()
    for chunk in nb.prange(n_chunks):
        cidx = np.empty((3, M, 3), np.int64)   # per zone (0 Duffy, 1 near, 2 mid): corners
        sc = np.empty((3, M))                  # area / 8 pi
        nrm = np.empty((3, 3, M))              # normals
        cnt = np.zeros(3, np.int64)
        ax = np.empty((9, M))
        acc = np.empty((18, M))
        g = np.empty((6, M))
        gd = np.empty((6, rdT.shape[1]))
        vacc = np.zeros((N, 6))                # accurate rule per vertex (zeroed after use)
        share = np.zeros(N)                    # vertex-rule weight to remove, per vertex
        touched = np.empty(N, np.int64)
        d2 = np.empty(M)                       # squared distances target - centroids
        for i in range(chunk * N // n_chunks, (chunk + 1) * N // n_chunks):
            x0 = V[i]
            row = 3 * i
            cnt[:] = 0
            n_touched = 0
            for t in range(M):   # branch-free, vectorised
                d2[t] = (cen_x[t] - x0[0]) ** 2 + (cen_y[t] - x0[1]) ** 2 + (cen_z[t] - x0[2]) ** 2
            for t in range(M):
                if d2[t] >= pre2 * h2[t]:   # (a triangle's corners lie within h of its centroid)
                    continue
                a, b, c = F[t, 0], F[t, 1], F[t, 2]
                if a == i or b == i or c == i:
                    # rotate so that local vertex 0 is the target (Duffy collapses there)
                    z = 0
                    if a == i:
                        r0, r1, r2 = a, b, c
                    elif b == i:
                        r0, r1, r2 = b, c, a
                    else:
                        r0, r1, r2 = c, a, b
                else:
                    if d2[t] >= mf2 * h2[t]:
                        continue
                    z = 1 if d2[t] < nf2 * h2[t] and not same_rule else 2
                    r0, r1, r2 = a, b, c
                p = cnt[z]
                cidx[z, p, 0] = r0
                cidx[z, p, 1] = r1
                cidx[z, p, 2] = r2
                sc[z, p] = area[t] * s8
                nrm[z, 0, p] = fn[t, 0]
                nrm[z, 1, p] = fn[t, 1]
                nrm[z, 2, p] = fn[t, 2]
                cnt[z] = p + 1
                w3 = area[t] * s8 / 3.0
                for j in (a, b, c):
                    if j != i:   # the target's own block holds no vertex-rule term
                        if share[j] == 0.0:
                            touched[n_touched] = j
                            n_touched += 1
                        share[j] += w3
            for kind in range(2 if want_k else 1):
                if kind == 0:   # (K: a flat element through the target has T.n = 0 exactly)
                    _singular_on_triangles(vacc, cidx[0], cnt[0], sc[0], x0, V, rdT, wbd, gd)
                _rule_on_triangles(vacc, cidx[1], cnt[1], sc[1], nrm[1], x0, V, rn, wn, kind, ax, acc, g)
                _rule_on_triangles(vacc, cidx[2], cnt[2], sc[2], nrm[2], x0, V, rm, wm, kind, ax, acc, g)
                if kind == 0:
                    _write_row(S, i, x0, V, vn, vacc, share, touched, n_touched, 0)
                else:
                    _write_row(K, i, x0, V, vn, vacc, share, touched, n_touched, 1)
            for q in range(n_touched):
                share[touched[q]] = 0.0
            if want_k:
                # singularity subtraction: K_ii = -sum_j K_ij - I/2
                for p in range(3):
                    for q in range(3):
                        s = 0.0
                        for j in range(N):
                            s += K[row + p, 3 * j + q]
                        K[row + p, 3 * i + q] -= s
                    K[row + p, row + p] -= 0.5


def _triangle_data(v: np.ndarray, f: np.ndarray):
    fv = face_vectors(v, f)
    area = 0.5 * np.linalg.norm(fv, axis=1)
    fn = fv / (2.0 * area[:, None])
    cen = v[f].mean(axis=1)
    e = np.stack([v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 1]], v[f[:, 0]] - v[f[:, 2]]], axis=1)
    h = np.linalg.norm(e, axis=2).max(axis=1)
    return fn, area, cen, h


def assemble_layers(v: np.ndarray, f: np.ndarray, double_layer: bool = True,
                    quad: QuadratureConfig | None = None,
                    single_layer_dtype: type = np.float64,
                    double_layer_dtype: type = np.float64) -> tuple[np.ndarray, np.ndarray | None]:
    """Single-layer matrix S (3N, 3N) and, if asked, double-layer matrix K (3N, 3N).

    single_layer_dtype, double_layer_dtype: np.float64 or np.float32 (stored in single
    precision: entries rounded to 6e-8 relative, every entry computed in double; halves the
    memory traffic of each product, which is what a product costs)."""
    for name, dtype in (("single_layer_dtype", single_layer_dtype), ("double_layer_dtype", double_layer_dtype)):
        if dtype not in (np.float64, np.float32):
            raise ValueError(f"{name} must be numpy.float64 or numpy.float32, got {dtype!r}")
    quad = quad or QuadratureConfig()
    v = np.ascontiguousarray(v, dtype=np.float64)
    f = np.ascontiguousarray(f, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"vertices must be (N, 3) and faces (M, 3), got {v.shape}, {f.shape}")
    fn, area, cen, h = _triangle_data(v, f)
    vn = vertex_normals(v, f)
    varea = vertex_areas(v, f)
    (rd, wd), (rn, wn), (rm, wm) = quad.rules()
    n3 = 3 * len(v)
    S = np.empty((n3, n3), dtype=single_layer_dtype)   # every entry is written by _vertex_rule
    K = np.empty((n3, n3), dtype=double_layer_dtype) if double_layer else np.zeros((3, 3), dtype=double_layer_dtype)
    _vertex_rule(v, vn, varea, bool(double_layer), S, K)
    # Duffy points as (3, Q) rows: barycentric coordinates and w_q phi_k(y_q)
    rdT, wbd = np.ascontiguousarray(rd.T), np.ascontiguousarray((wd[:, None] * rd).T)
    _near_corrections(v, f, fn, vn, area, cen, h, bool(double_layer), rdT, wbd, rn, wn, rm, wm,
                      float(quad.near_factor), float(quad.mid_factor), bool(quad.near_levels == 0),
                      min(len(v), 4 * nb.get_num_threads()), S, K)
    return S, (K if double_layer else None)


def single_layer_matrix(v: np.ndarray, f: np.ndarray, quad: QuadratureConfig | None = None) -> np.ndarray:
    """S (3N, 3N): velocity at the vertices per unit nodal traction, (1/8 pi) int G phi_j dA."""
    return assemble_layers(v, f, False, quad)[0]


def double_layer_matrix(v: np.ndarray, f: np.ndarray, quad: QuadratureConfig | None = None) -> np.ndarray:
    """K (3N, 3N): principal-value double layer with singularity subtraction."""
    return assemble_layers(v, f, True, quad)[1]


def rigid_modes(v: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Six rigid-body motions (3 translations, 3 rotations about the area centroid) as
    columns (3N, 6), orthonormal in <a, b> = sum_i w_i a_i . b_i."""
    x = v - area_centroid(v, weights)
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        cols.append(np.tile(e, len(v)))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        cols.append(np.cross(e, x).reshape(-1))
    P = np.array(cols).T
    w3 = np.repeat(weights, 3)
    # weighted Gram-Schmidt (via Cholesky of the Gram matrix)
    G = P.T @ (w3[:, None] * P)
    Lc = np.linalg.cholesky(G)
    return np.linalg.solve(Lc, P.T).T


@dataclass(frozen=True)
class Deflation:
    """Wielandt deflation of L = (1+lam)/2 I - (1-lam) K: adds (mu - 1) Psi <Psi, u> +
    (mu - lam) nu <nu, u>, which moves the rigid-body eigenvalue (1) and the normal-mode
    eigenvalue (lam) to mu = (1+lam)/2; <a, b> = sum_i w_i a_i . b_i with vertex weights w,
    Psi the orthonormal rigid modes and nu the normalised normal field (3N,)."""

    Psi: np.ndarray   # (3N, 6)
    nu: np.ndarray    # (3N,)
    w3: np.ndarray    # (3N,) the weights repeated per component
    mu: float
    lam: float

    @classmethod
    def at(cls, v: np.ndarray, weights: np.ndarray, normals: np.ndarray, lam: float) -> "Deflation":
        """The deflation at shape v with vertex weights (N,) and unit normals (N, 3)."""
        w3 = np.repeat(weights, 3)
        nrm = normals.reshape(-1)
        return cls(rigid_modes(v, weights), nrm / np.sqrt(np.sum(w3 * nrm * nrm)), w3, 0.5 * (1.0 + float(lam)),
                   float(lam))

    def add_to(self, out: np.ndarray, u: np.ndarray) -> np.ndarray:
        """out += (mu - 1) Psi <Psi, u> + (mu - lam) nu <nu, u>, in place; returns out."""
        out += (self.mu - 1.0) * (self.Psi @ (self.Psi.T @ (self.w3 * u)))
        out += (self.mu - self.lam) * self.nu * np.dot(self.nu, self.w3 * u)
        return out

    def recover(self, u_prime: np.ndarray) -> np.ndarray:
        """The solution of the undeflated equation from the deflated one's: u' + (mu - 1) Psi <Psi, u'>
        (the normal-mode shift leaves it unchanged)."""
        return u_prime + (self.mu - 1.0) * (self.Psi @ (self.Psi.T @ (self.w3 * u_prime)))

    def recover_transpose(self, q: np.ndarray) -> np.ndarray:
        """g with g . u' = q . recover(u') for every u': q + (mu - 1) w Psi (Psi^T q)."""
        return q + (self.mu - 1.0) * self.w3 * (self.Psi @ (self.Psi.T @ q))


class DeflatedDoubleLayer:
    """L' u = mu^-1 [ (1+lam)/2 u - (1-lam) K u + (mu-1) Psi <Psi, u> + (mu-lam) nu <nu, u> ],
    mu = (1+lam)/2: the second-kind operator with its rigid-body eigenvalue (1) and
    normal-mode eigenvalue (lam) moved to mu (``Deflation``), scaled to have spectrum near 1.

    A solution u' of L' u' = b / mu (b with zero flux) gives the solution of L u = b as
    u = u' + (mu - 1) Psi <Psi, u'> (``recover``); the normal-mode shift leaves it unchanged.
    """

    def __init__(self, K: np.ndarray, lam: float, v: np.ndarray, f: np.ndarray, deflate: bool = True) -> None:
        if not np.isfinite(lam) or lam < 0:
            raise ValueError(f"lam must be a finite number >= 0, got {lam}")
        self.K = K
        self.lam = float(lam)
        self.mu = 0.5 * (1.0 + self.lam)
        self.deflate = deflate
        self.deflation = Deflation.at(v, vertex_areas(v, f), vertex_normals(v, f), self.lam)

    def matvec(self, u: np.ndarray) -> np.ndarray:
        """Apply L' (scaled by 1/mu) to a (3N,) vector."""
        out = 0.5 * (1.0 + self.lam) * u - (1.0 - self.lam) * (self.K @ u)
        if self.deflate:
            self.deflation.add_to(out, u)
        return out / self.mu

    def recover(self, u_prime: np.ndarray) -> np.ndarray:
        """Solution of the undeflated equation from that of the deflated one."""
        if not self.deflate:
            return u_prime
        return self.deflation.recover(u_prime)

    def solve(self, b: np.ndarray, rtol: float = 1e-10, maxiter: int = 200) -> tuple[np.ndarray, int]:
        """Solve (1+lam)/2 u - (1-lam) K u = b by GMRES on the deflated operator.

        Returns (u, iterations)."""
        res = krylov.gmres(self.matvec, b / self.mu, rtol=rtol, maxiter=maxiter)
        if not res.converged:
            raise RuntimeError(f"GMRES did not converge in {maxiter} iterations (lam = {self.lam})")
        return self.recover(res.x), res.iterations
