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

import numba as nb
import numpy as np
import scipy.sparse.linalg as spla

from .geometry import area_centroid, face_vectors, vertex_areas, vertex_normals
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
        return duffy_rule(self.n_duffy), subdivided_rule(self.near_levels, 5), triangle_rule(5)


@nb.njit(cache=True, inline="always")
def _accumulate(out, row, cols, corners, x0, bary, w, scale, normal, kind, acc):
    """Add scale * sum_q w_q phi_k(x_q) Kern(x_q - x0) into out[row:row+3, 3 cols[k]:+3]
    (``acc`` is a (3, 6) scratch buffer)."""
    acc[:] = 0.0
    for q in range(bary.shape[0]):
        b0, b1, b2 = bary[q, 0], bary[q, 1], bary[q, 2]
        dx = b0 * corners[0, 0] + b1 * corners[1, 0] + b2 * corners[2, 0] - x0[0]
        dy = b0 * corners[0, 1] + b1 * corners[1, 1] + b2 * corners[2, 1] - x0[1]
        dz = b0 * corners[0, 2] + b1 * corners[1, 2] + b2 * corners[2, 2] - x0[2]
        if kind == 0:
            g = stokeslet_nb(dx, dy, dz)
        else:
            g = stresslet_n_nb(dx, dy, dz, normal[0], normal[1], normal[2])
        wq = w[q] * scale
        for k in range(3):
            c = wq * bary[q, k]
            for m in range(6):
                acc[k, m] += c * g[m]
    for k in range(3):
        j = 3 * cols[k]
        a = acc[k]
        out[row, j] += a[0]; out[row, j + 1] += a[1]; out[row, j + 2] += a[2]
        out[row + 1, j] += a[1]; out[row + 1, j + 1] += a[3]; out[row + 1, j + 2] += a[4]
        out[row + 2, j] += a[2]; out[row + 2, j + 1] += a[4]; out[row + 2, j + 2] += a[5]


@nb.njit(cache=True, inline="always")
def _point_block(out, row, j, x0, y, wj, normal, kind):
    """Add wj * Kern(y - x0) into the 3x3 block (row, 3 j) (vertex rule)."""
    if kind == 0:
        g = stokeslet_nb(y[0] - x0[0], y[1] - x0[1], y[2] - x0[2])
    else:
        g = stresslet_n_nb(y[0] - x0[0], y[1] - x0[1], y[2] - x0[2], normal[0], normal[1], normal[2])
    c = 3 * j
    out[row, c] += wj * g[0]; out[row, c + 1] += wj * g[1]; out[row, c + 2] += wj * g[2]
    out[row + 1, c] += wj * g[1]; out[row + 1, c + 1] += wj * g[3]; out[row + 1, c + 2] += wj * g[4]
    out[row + 2, c] += wj * g[2]; out[row + 2, c + 1] += wj * g[4]; out[row + 2, c + 2] += wj * g[5]


@nb.njit(cache=True, inline="always")
def _set_block(out, row, col, g, w):
    """out[row:row+3, col:col+3] = w * (the symmetric 3x3 block with components g)."""
    out[row, col] = w * g[0]; out[row, col + 1] = w * g[1]; out[row, col + 2] = w * g[2]
    out[row + 1, col] = w * g[1]; out[row + 1, col + 1] = w * g[3]; out[row + 1, col + 2] = w * g[4]
    out[row + 2, col] = w * g[2]; out[row + 2, col + 1] = w * g[4]; out[row + 2, col + 2] = w * g[5]


@nb.njit(cache=True, inline="always")
def _vertex_rule_pair(V, vn, varea, s8, want_k, S, K, i, j):
    """Vertex-rule blocks (i, j) and (j, i) of S (and K): G is even in x~, so one kernel
    evaluation serves both; T . n is odd in x~ and takes the other vertex's normal."""
    dx, dy, dz = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    g = stokeslet_nb(dx, dy, dz)
    _set_block(S, 3 * i, 3 * j, g, varea[j] * s8)
    _set_block(S, 3 * j, 3 * i, g, varea[i] * s8)
    if want_k:
        _set_block(K, 3 * i, 3 * j, stresslet_n_nb(dx, dy, dz, vn[j, 0], vn[j, 1], vn[j, 2]), varea[j] * s8)
        _set_block(K, 3 * j, 3 * i, stresslet_n_nb(-dx, -dy, -dz, vn[i, 0], vn[i, 1], vn[i, 2]), varea[i] * s8)


@nb.njit(cache=True, inline="always")
def _vertex_rule_row(V, vn, varea, s8, want_k, S, K, i):
    """Row block i's diagonal (zero) and its pairs with every j > i."""
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    _set_block(S, 3 * i, 3 * i, zero, 0.0)
    if want_k:
        _set_block(K, 3 * i, 3 * i, zero, 0.0)
    for j in range(i + 1, V.shape[0]):
        _vertex_rule_pair(V, vn, varea, s8, want_k, S, K, i, j)


@nb.njit(cache=True, parallel=True)
def _vertex_rule(V, vn, varea, want_k, S, K):
    """Every block of S (and K) by the vertex rule  int phi_j Kern dA ~ A_j Kern(x_j - x_i),
    diagonal blocks zero; S and K need no initialisation (every entry is written). Pairs
    i < j are visited once; rows k and N - 1 - k go to the same thread to balance the work."""
    N = V.shape[0]
    s8 = 1.0 / (8.0 * np.pi)
    for k in nb.prange((N + 1) // 2):
        _vertex_rule_row(V, vn, varea, s8, want_k, S, K, k)
        if N - 1 - k != k:
            _vertex_rule_row(V, vn, varea, s8, want_k, S, K, N - 1 - k)


@nb.njit(cache=True, parallel=True)
def _near_corrections(V, F, fn, vn, area, cen, h, want_k, rd, wd, rn, wn, rm, wm, near_f, mid_f, S, K):
    """On the triangles within mid_f * h of each target, replace the vertex rule by an
    accurate one: add the accurate rule and subtract the triangles' shares of the vertex
    rule (area/3 per corner, summed per vertex first, so one kernel evaluation per vertex);
    then K's diagonal block by singularity subtraction."""
    N = V.shape[0]
    M = F.shape[0]
    s8 = 1.0 / (8.0 * np.pi)
    for i in nb.prange(N):
        x0 = V[i]
        row = 3 * i
        corners = np.empty((3, 3))
        cols = np.empty(3, np.int64)
        acc = np.empty((3, 6))
        share = np.zeros(N)              # vertex-rule weight to remove, per vertex
        touched = np.empty(N, np.int64)
        n_touched = 0
        for t in range(M):
            a, b, c = F[t, 0], F[t, 1], F[t, 2]
            scale = area[t] * s8
            if a == i or b == i or c == i:
                # rotate so that local vertex 0 is the target (Duffy collapses there)
                if a == i:
                    cols[0], cols[1], cols[2] = a, b, c
                elif b == i:
                    cols[0], cols[1], cols[2] = b, c, a
                else:
                    cols[0], cols[1], cols[2] = c, a, b
                for k in range(3):
                    for m in range(3):
                        corners[k, m] = V[cols[k], m]
                # (K: a flat element through the target has T.n = 0 exactly: no accurate part)
                _accumulate(S, row, cols, corners, x0, rd, wd, scale, fn[t], 0, acc)
            else:
                d = np.sqrt((cen[t, 0] - x0[0]) ** 2 + (cen[t, 1] - x0[1]) ** 2 + (cen[t, 2] - x0[2]) ** 2)
                if d >= mid_f * h[t]:
                    continue
                cols[0], cols[1], cols[2] = a, b, c
                for k in range(3):
                    for m in range(3):
                        corners[k, m] = V[cols[k], m]
                if d < near_f * h[t]:
                    bq, wq = rn, wn
                else:
                    bq, wq = rm, wm
                _accumulate(S, row, cols, corners, x0, bq, wq, scale, fn[t], 0, acc)
                if want_k:
                    _accumulate(K, row, cols, corners, x0, bq, wq, scale, fn[t], 1, acc)
            for k in range(3):
                j = cols[k]
                if j != i:   # the target's own block holds no vertex-rule term
                    if share[j] == 0.0:
                        touched[n_touched] = j
                        n_touched += 1
                    share[j] += scale / 3.0
        for q in range(n_touched):
            j = touched[q]
            _point_block(S, row, j, x0, V[j], -share[j], vn[j], 0)
            if want_k:
                _point_block(K, row, j, x0, V[j], -share[j], vn[j], 1)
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
                    quad: QuadratureConfig | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Single-layer matrix S (3N, 3N) and, if asked, double-layer matrix K (3N, 3N)."""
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
    S = np.empty((n3, n3))   # every entry is written by _vertex_rule
    K = np.empty((n3, n3)) if double_layer else np.zeros((3, 3))
    _vertex_rule(v, vn, varea, bool(double_layer), S, K)
    _near_corrections(v, f, fn, vn, area, cen, h, bool(double_layer), rd, wd, rn, wn, rm, wm,
                      float(quad.near_factor), float(quad.mid_factor), S, K)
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


class DeflatedDoubleLayer:
    """L' u = mu^-1 [ (1+lam)/2 u - (1-lam) K u + (mu-1) Psi <Psi, u> + (mu-lam) nu <nu, u> ],
    mu = (1+lam)/2: the second-kind operator with its rigid-body eigenvalue (1) and
    normal-mode eigenvalue (lam) moved to mu, scaled to have spectrum near 1.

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
        w = vertex_areas(v, f)
        self.w3 = np.repeat(w, 3)
        self.Psi = rigid_modes(v, w)
        nrm = vertex_normals(v, f).reshape(-1)
        self.nu = nrm / np.sqrt(np.sum(self.w3 * nrm * nrm))

    def _dot(self, A: np.ndarray, u: np.ndarray) -> np.ndarray:
        return A.T @ (self.w3 * u)

    def matvec(self, u: np.ndarray) -> np.ndarray:
        """Apply L' (scaled by 1/mu) to a (3N,) vector."""
        out = 0.5 * (1.0 + self.lam) * u - (1.0 - self.lam) * (self.K @ u)
        if self.deflate:
            out += (self.mu - 1.0) * (self.Psi @ self._dot(self.Psi, u))
            out += (self.mu - self.lam) * self.nu * np.dot(self.nu, self.w3 * u)
        return out / self.mu

    def recover(self, u_prime: np.ndarray) -> np.ndarray:
        """Solution of the undeflated equation from that of the deflated one."""
        if not self.deflate:
            return u_prime
        return u_prime + (self.mu - 1.0) * (self.Psi @ self._dot(self.Psi, u_prime))

    def solve(self, b: np.ndarray, rtol: float = 1e-10, maxiter: int = 200) -> tuple[np.ndarray, int]:
        """Solve (1+lam)/2 u - (1-lam) K u = b by GMRES on the deflated operator.

        Returns (u, iterations)."""
        n = b.shape[0]
        op = spla.LinearOperator((n, n), matvec=self.matvec, dtype=float)
        its = [0]

        def cb(_):
            its[0] += 1

        x, info = spla.gmres(op, b / self.mu, rtol=rtol, atol=0.0, restart=maxiter, maxiter=maxiter,
                             callback=cb, callback_type="pr_norm")
        if info != 0:
            raise RuntimeError(f"GMRES did not converge in {maxiter} iterations (lam = {self.lam})")
        return self.recover(x), its[0]
