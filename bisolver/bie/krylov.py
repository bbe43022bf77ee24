"""Right-preconditioned GMRES: the one Krylov solver of bisolver (lagged-LU solves of the time
stepper, the lam != 1 membrane solve, the deflated double layer).

Solves A x = b for x = x0 + M y, minimising the true residual ||b - A x||_2 over the Krylov
space of A M (Saad, Iterative Methods for Sparse Linear Systems, 2nd ed., Alg. 9.5):

    stop when ||b - A x_k|| <= rtol ||b||,

with the residual norm read from the Givens-rotated Hessenberg matrix (no extra product).
The preconditioned directions z_k = M v_k are kept, so that x_k = x0 + Z_k y_k needs no
further application of M. Orthogonalisation: classical Gram-Schmidt applied twice (CGS2,
as stable as modified Gram-Schmidt and two matrix-vector products with the basis).

Why not ``scipy.sparse.linalg.gmres``: it preconditions from the left, applies M to b and
checks the true residual once more after converging, i.e. one or two products and M
applications more per solve, each ~1 ms at level 3 (measured in docs/history.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla


@dataclass
class GmresResult:
    """Solution, number of iterations (products with A M), whether rtol was reached, and
    ``weights``: x = sum_j weights[j] a_j over the vectors a_j that ``matvec`` was applied
    to, in call order (x0 first if given, then M v_1, M v_2, ...), so that a caller whose
    matvec computes some other linear map B a_j on the way has B x for free."""

    x: np.ndarray
    iterations: int
    converged: bool
    weights: np.ndarray


def gmres(matvec: Callable[[np.ndarray], np.ndarray], b: np.ndarray,
          precondition: Callable[[np.ndarray], np.ndarray] | None = None, x0: np.ndarray | None = None,
          rtol: float = 1e-6, maxiter: int = 20) -> GmresResult:
    """Solve matvec(x) = b by GMRES preconditioned from the right, without restarts.

    precondition: y -> M y, M ~ A^-1 (None: M = I); x0: first guess (zero if None); stops at
    ||b - A x|| <= rtol ||b|| or after maxiter iterations (``converged`` False)."""
    if not (rtol > 0 and np.isfinite(rtol)):
        raise ValueError(f"rtol must be a positive finite number, got {rtol}")
    if maxiter < 1:
        raise ValueError(f"maxiter must be >= 1, got {maxiter}")
    b = np.asarray(b, dtype=float)
    n = b.shape[0]
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=float)
    r = b - matvec(x) if x0 is not None else b.copy()
    lead = [1.0] if x0 is not None else []   # the weight of x0 among the matvec arguments
    target = rtol * np.linalg.norm(b)
    beta = np.linalg.norm(r)
    if beta <= target:
        return GmresResult(x, 0, True, np.array(lead))
    V = np.empty((maxiter + 1, n))       # orthonormal basis of the Krylov space (rows)
    Z = np.empty((maxiter, n))           # M V: the search directions of x
    R = np.zeros((maxiter + 1, maxiter))  # Hessenberg matrix, rotated to upper triangular
    cs, sn = np.zeros(maxiter), np.zeros(maxiter)
    g = np.zeros(maxiter + 1)            # rotated beta e_1: |g[k+1]| is the residual norm
    g[0] = beta
    V[0] = r / beta
    k = 0
    for k in range(maxiter):
        Z[k] = V[k] if precondition is None else precondition(V[k])
        w = matvec(Z[k])
        h = V[:k + 1] @ w
        w -= h @ V[:k + 1]
        h2 = V[:k + 1] @ w               # second pass: CGS2
        w -= h2 @ V[:k + 1]
        h += h2
        h_next = np.linalg.norm(w)
        R[:k + 1, k] = h
        for i in range(k):               # earlier rotations applied to the new column
            a, c = R[i, k], R[i + 1, k]
            R[i, k], R[i + 1, k] = cs[i] * a + sn[i] * c, -sn[i] * a + cs[i] * c
        a = R[k, k]
        rho = np.hypot(a, h_next)
        if rho == 0.0:                   # A M v_k = 0 (singular A M): no progress possible
            break
        cs[k], sn[k] = a / rho, h_next / rho
        R[k, k] = rho
        g[k + 1] = -sn[k] * g[k]
        g[k] = cs[k] * g[k]
        if abs(g[k + 1]) <= target or h_next == 0.0:   # (h_next = 0: the exact solution is in the space)
            y = sla.solve_triangular(R[:k + 1, :k + 1], g[:k + 1])
            return GmresResult(x + y @ Z[:k + 1], k + 1, True, np.concatenate([lead, y]))
        V[k + 1] = w / h_next
    m = k + 1 if R[k, k] != 0.0 else k   # (the columns with a rotation)
    y = np.zeros(k + 1)
    if m > 0:
        y[:m] = sla.solve_triangular(R[:m, :m], g[:m])
        x = x + y[:m] @ Z[:m]
    return GmresResult(x, k + 1, False, np.concatenate([lead, y]))
