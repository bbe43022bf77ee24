"""Linear time-varying MPC of the trap as one casadi QP per control step (real-time iteration).

Prediction model: control.model.TrapModel (positions um, pressures kPa), its position dynamics
linearised about the known reference strain rate eps_ref(t_k + j Ts) along the horizon, so the
QP data vary with time while the structure is fixed: the QP is built once with parameters

    p = [s_0, a_x(N), b_x(N), a_y(N), b_y(N), epsbar_ref(N)]

and solved warm-started every step. Objective (sum over j = 0..N-1):

    w_pos |pos_{j+1} - target|^2 + w_eps (epsbar_j - epsbar_ref_j)^2
      + w_du |u_j - u_{j-1}|^2 + w_dU |G (u_j - u_{j-1})|^2 + w_mean (mean(u_j) - p_base)^2

(G: pressures -> translation velocity; w_dU sets how hard the loop reacts to estimate noise)

with box bounds p_min <= u <= p_max (net positive pressure) and |u_j - u_{j-1}| <= r Ts.
Formulations: "sparse" (multiple shooting; states are decision variables) or "condensed"
(single shooting; the states are eliminated, the QP has 4N variables). Solvers: any casadi
conic plugin (osqp, qpoases, qrqp, proxqp, highs), or "ipopt" through nlpsol (the interior-point
NLP route do-mpc takes, kept for comparison).
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..constants import MS_PER_S
from .base import LAOEReference, Observation, PressureLimits
from .model import KPA, TrapModel

SOLVERS = ("qpoases", "osqp", "qrqp", "proxqp", "highs", "ipopt")
FORMULATIONS = ("condensed", "sparse")


@dataclass
class MPCConfig:
    """horizon (steps, 2-200); weights: w_pos per um^2, w_eps per (1/s)^2, w_du and w_mean per
    kPa^2, w_dU per (um/s)^2 of change in commanded translation G (u_j - u_{j-1}); solver one of SOLVERS; formulation "condensed" | "sparse"."""

    horizon: int = 10
    w_pos: float = 1.0
    w_eps: float = 10.0
    w_du: float = 0.01
    w_mean: float = 0.1
    w_dU: float = 0.0
    solver: str = "qpoases"
    formulation: str = "condensed"
    target_um: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, (int, np.integer)) and 2 <= self.horizon <= 200):
            raise ValueError(f"horizon: must be an integer in [2, 200], got {self.horizon!r}")
        for name in ("w_pos", "w_eps", "w_du", "w_mean", "w_dU"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be >= 0, got {v}")
        if self.w_pos <= 0:
            raise ValueError(f"w_pos: must be > 0, got {self.w_pos}")
        if self.w_du + self.w_mean <= 0:
            raise ValueError("w_du: w_du + w_mean must be > 0 for a strictly convex QP")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver: must be one of {SOLVERS}, got {self.solver!r}")
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation: must be one of {FORMULATIONS}, got {self.formulation!r}")


@contextmanager
def _quiet_stdout():
    """Silence C-level stdout (qpOASES prints a banner on its first solve)."""
    sys.stdout.flush()
    fd = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)
        os.close(null)


def _solver_options(name: str) -> dict:
    common = {"error_on_fail": False}
    if name == "qpoases":
        return {**common, "printLevel": "none", "sparse": False}
    if name == "osqp":
        return {**common, "warm_start_primal": True, "warm_start_dual": True,
                "osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": False,
                         "max_iter": 20000}}
    if name == "qrqp":
        return {**common, "print_iter": False, "print_header": False, "print_info": False}
    if name == "proxqp":
        return {**common, "proxqp": {"eps_abs": 1e-7}}
    return {**common, "highs": {"output_flag": False}}


class MPCController:
    """Trap MPC: command(t_s, obs) -> four pressures (Pa). Solve times (ms) in solve_ms."""

    name = "mpc"

    def __init__(self, model: TrapModel, reference: LAOEReference, limits: PressureLimits,
                 cfg: MPCConfig = MPCConfig()) -> None:
        self.model, self.ref, self.lim, self.cfg = model, reference, limits, cfg
        self.N = cfg.horizon
        self.failures = 0
        self.solve_ms: list[float] = []        # wall clock per solve
        self.solve_cpu_ms: list[float] = []    # CPU time of this thread per solve (no preemption)
        self.last_solve_ms = float("nan")
        self._build()
        base = limits.base_pa / KPA
        self._w_warm = np.full(self._nw, 0.0)
        self._w_warm[: 4 * self.N] = base
        self._lam_x = np.zeros(self._nw)
        self._lam_g = np.zeros(self._ng)
        self._u_last = np.full(4, base)
        self._warm_up()

    def _warm_up(self) -> None:
        """Two untimed solves at rest so the first timed step is not a cold start."""
        s0 = self.model.rest_state(np.full(4, self.lim.base_pa))
        obs = Observation(0.0, None, s0, s0[:2])
        with _quiet_stdout():
            for _ in range(2):
                self.command(0.0, obs)
        self.solve_ms.clear()
        self.solve_cpu_ms.clear()
        self.failures = 0
        base = self.lim.base_pa / KPA
        self._w_warm[:] = 0.0
        self._w_warm[: 4 * self.N] = base
        self._lam_x[:] = 0.0
        self._lam_g[:] = 0.0
        self._u_last = np.full(4, base)

    # ------------------------------------------------------------------ build once
    def _build(self) -> None:
        import casadi as ca
        m, N, c = self.model, self.N, self.cfg
        ns = m.n_states
        Ad, Bd, Cavg, Davg = (ca.DM(x) for x in (m.reg.Ad, m.reg.Bd, m.reg.Cavg, m.reg.Davg))
        Gx, Gy = ca.DM(m.G_t[0]).T, ca.DM(m.G_t[1]).T
        gs = ca.DM(m.g_s).T
        S0 = ca.SX.sym("s0", ns)
        ax, bx, ay, by, er = (ca.SX.sym(n, N) for n in ("ax", "bx", "ay", "by", "er"))
        P = ca.vertcat(S0, ax, bx, ay, by, er)
        U = ca.SX.sym("u", 4, N)
        target = np.asarray(c.target_um, dtype=float)
        base = self.lim.base_pa / KPA
        u_prev = S0[m.last_command_index.tolist()]
        sparse = c.formulation == "sparse"
        Xs = ca.SX.sym("x", ns, N) if sparse else None
        J = 0
        g_dyn, g_rate = [], []
        s = S0
        for j in range(N):
            uj = U[:, j]
            xi = s[4:]
            pbar = ca.mtimes(Cavg, xi) + ca.mtimes(Davg, uj)
            px = ax[j] * s[0] + bx[j] * (ca.mtimes(Gx, pbar) + s[2])
            py = ay[j] * s[1] + by[j] * (ca.mtimes(Gy, pbar) + s[3])
            s_next = ca.vertcat(px, py, s[2], s[3], ca.mtimes(Ad, xi) + ca.mtimes(Bd, uj))
            eps = ca.mtimes(gs, pbar)
            du = uj - (u_prev if j == 0 else U[:, j - 1])
            J += c.w_pos * ((s_next[0] - target[0]) ** 2 + (s_next[1] - target[1]) ** 2)
            J += c.w_eps * (eps - er[j]) ** 2 + c.w_du * ca.sumsqr(du) + c.w_mean * (ca.sum1(uj) / 4 - base) ** 2
            J += c.w_dU * (ca.mtimes(Gx, du) ** 2 + ca.mtimes(Gy, du) ** 2)
            g_rate.append(du)
            if sparse:
                g_dyn.append(Xs[:, j] - s_next)
                s = Xs[:, j]
            else:
                s = s_next
        w = ca.vec(U) if not sparse else ca.vertcat(ca.vec(U), ca.vec(Xs))
        g = ca.vertcat(*g_rate, *g_dyn)
        self._nw, self._ng = int(w.numel()), int(g.numel())
        r = self.lim.rate_limit_pa_per_s * m.Ts_s / KPA
        big = 1e20
        self._lbx = np.full(self._nw, -big)
        self._ubx = np.full(self._nw, big)
        self._lbx[: 4 * N] = self.lim.p_min_pa / KPA
        self._ubx[: 4 * N] = self.lim.p_max_pa / KPA
        self._lbg = np.concatenate([np.full(4 * N, -r), np.zeros(self._ng - 4 * N)])
        self._ubg = np.concatenate([np.full(4 * N, r), np.zeros(self._ng - 4 * N)])
        qp = {"x": w, "p": P, "f": J, "g": g}
        with _quiet_stdout():
            if c.solver == "ipopt":    # the general NLP route (what do-mpc uses), for comparison
                opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                        "ipopt.warm_start_init_point": "yes", "ipopt.tol": 1e-9}
                self.solver = ca.nlpsol("trap_mpc", "ipopt", qp, opts)
            else:
                self.solver = ca.qpsol("trap_mpc", c.solver, qp, _solver_options(c.solver))

    # ------------------------------------------------------------------ every step
    def parameters(self, t_s: float, state: np.ndarray) -> np.ndarray:
        """QP parameters at t_s: state, then per-step a_x, b_x, a_y, b_y and the reference."""
        Ts, N = self.model.Ts_s, self.N
        tj = t_s + Ts * np.arange(N)
        er = self.ref.mean_eps_x(tj, Ts)
        ax, bx, ay, by = self.model.coefficients(er)
        return np.concatenate([state, ax, bx, ay, by, er])

    def command(self, t_s: float, obs: Observation) -> np.ndarray:
        N = self.N
        t0 = time.perf_counter()
        c0 = time.thread_time()
        ok, w, sol = False, None, None
        if np.all(np.isfinite(obs.state)):
            p = self.parameters(t_s, obs.state)
            try:
                sol = self.solver(x0=self._w_warm, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg,
                                  ubg=self._ubg, lam_x0=self._lam_x, lam_g0=self._lam_g)
                w = np.asarray(sol["x"]).ravel()
                ok = bool(self.solver.stats().get("success", True)) and bool(np.all(np.isfinite(w)))
            except RuntimeError:        # casadi rejects an ill-posed QP (e.g. corrupted data)
                ok = False
        self.last_solve_ms = (time.perf_counter() - t0) * MS_PER_S
        self.solve_cpu_ms.append((time.thread_time() - c0) * MS_PER_S)
        self.solve_ms.append(self.last_solve_ms)
        if not ok:
            self.failures += 1
            # fall back to the previous plan, already shifted to this step (it respected the
            # bounds); shift it again so consecutive failures keep following it
            plan = self._w_warm[: 4 * N].reshape(N, 4).copy()
            r = self._ubg[0]
            u0 = np.clip(plan[0], self._u_last - r, self._u_last + r)
            self._w_warm[: 4 * N] = np.vstack([plan[1:], plan[-1:]]).ravel()
            self._u_last = np.clip(u0, self._lbx[0], self._ubx[0])
            return self._u_last * KPA
        U = w[: 4 * N].reshape(N, 4)
        self._w_warm = w.copy()
        self._w_warm[: 4 * N] = np.vstack([U[1:], U[-1:]]).ravel()
        if self._nw > 4 * N:
            X = w[4 * N:].reshape(N, -1)
            self._w_warm[4 * N:] = np.vstack([X[1:], X[-1:]]).ravel()
        self._lam_x = np.asarray(sol["lam_x"]).ravel()
        self._lam_g = np.asarray(sol["lam_g"]).ravel()
        self._u_last = U[0].copy()
        return U[0] * KPA
