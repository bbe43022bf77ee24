"""Trap performance metrics from a run's records (see trap.TrapResult).

Position errors use the true centre on the fine plant step. Strain-rate tracking error is
RMS(eps - eps_ref) / RMS(eps_ref): "strain_rate_rel_rms_error" on control-period means (the
quantity a vesicle integrates: its response times, mu a^3/kappa ~ 300 s and 1/eps ~ 0.3 s, are
far longer than the 30 ms period) and "strain_rate_rel_rms_error_instant" on the fine step,
which also counts the zero-order-hold ripple. Controller times: wall clock per call
(controller_ms_*, mpc_solve_ms_*) and, for the MPC, this thread's CPU time per solve
(mpc_solve_cpu_ms_*), which excludes preemption by other processes. Amplitude ratio and phase lag (rad, > 0 = lag)
come from a least-squares fit of eps to sin/cos at the LAOE frequency.
"""
from __future__ import annotations

import numpy as np


def fundamental(t: np.ndarray, y: np.ndarray, omega: float) -> tuple[float, float]:
    """(amplitude A, lag phi) with y ~ -A sin(omega t - phi) + c, least squares."""
    M = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    cs, cc, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return float(np.hypot(cs, cc)), float(np.arctan2(cc, -cs))


def compute_metrics(res, controller) -> dict:
    cfg = res.config
    keep = res.t_fine_s >= -1e-12
    pos = res.position_fine_um[keep]
    nan = float("nan")
    m: dict = {}
    if pos.size:
        r2 = np.sum(pos ** 2, axis=1)
        m["rms_position_error_um"] = float(np.sqrt(np.mean(r2)))
        m["max_position_error_um"] = float(np.sqrt(np.max(r2)))
        for i, ax in enumerate("xy"):
            m[f"rms_{ax}_error_um"] = float(np.sqrt(np.mean(pos[:, i] ** 2)))
            m[f"max_{ax}_error_um"] = float(np.max(np.abs(pos[:, i])))
    eps, ref, t = res.eps_x_per_s[keep], res.eps_ref_per_s[keep], res.t_fine_s[keep]
    sub = int(round(cfg.control_period_s / cfg.dt_sim_s))
    nfull = eps.size // sub
    if nfull and cfg.eps0_per_s > 0:
        em = eps[: nfull * sub].reshape(nfull, sub).mean(axis=1)
        rm = ref[: nfull * sub].reshape(nfull, sub).mean(axis=1)
        m["strain_rate_rel_rms_error"] = float(np.sqrt(np.mean((em - rm) ** 2)) / np.sqrt(np.mean(rm ** 2)))
        m["strain_rate_rel_rms_error_instant"] = float(np.sqrt(np.mean((eps - ref) ** 2)) / np.sqrt(np.mean(ref ** 2)))
        omega = 2 * np.pi / cfg.period_s
        A, phi = fundamental(t, eps, omega)
        m["strain_amplitude_ratio"] = A / cfg.eps0_per_s
        m["strain_phase_lag_rad"] = phi
    else:
        for k in ("strain_rate_rel_rms_error", "strain_rate_rel_rms_error_instant",
                  "strain_amplitude_ratio", "strain_phase_lag_rad"):
            m[k] = nan
    m["escape_events"] = int(res.escaped_at_s is not None)
    m["escaped_at_s"] = nan if res.escaped_at_s is None else float(res.escaped_at_s)
    m["trapped"] = res.escaped_at_s is None
    ms = res.solve_ms
    is_mpc = cfg.controller == "mpc"
    for key, fn in (("median", np.median), ("p95", lambda a: np.percentile(a, 95)), ("max", np.max)):
        m[f"controller_ms_{key}"] = float(fn(ms)) if ms.size else nan
        m[f"mpc_solve_ms_{key}"] = m[f"controller_ms_{key}"] if is_mpc else nan
    cpu = np.asarray(getattr(controller, "solve_cpu_ms", []), dtype=float)
    for key, fn in (("median", np.median), ("p95", lambda a: np.percentile(a, 95)), ("max", np.max)):
        m[f"mpc_solve_cpu_ms_{key}"] = float(fn(cpu)) if cpu.size else nan
    u = res.command_pa[res.t_s >= -1e-12]
    duration = max(u.shape[0] * cfg.control_period_s, 1e-12)
    m["input_total_variation_pa_per_s"] = float(np.sum(np.abs(np.diff(u, axis=0))) / duration) if len(u) > 1 else 0.0
    m["solver_failures"] = int(getattr(controller, "failures", 0))
    # the run's dimensionless groups (seed paper): Ca = mu eps0 a^3 / kappa, De = mu a^3 / (kappa T)
    from ..constants import M_PER_UM, capillary_number, deborah_number
    a_m = cfg.radius_um * M_PER_UM
    m["Ca"] = float(capillary_number(cfg.eps0_per_s, a_m, cfg.viscosity_pa_s))
    m["De"] = float(deborah_number(cfg.period_s, a_m, cfg.viscosity_pa_s))
    m["duration_s"] = float(duration)
    return m
