"""Fourier-transform rheology: harmonics of a periodic response at the flow frequency.

For a signal y(t) on the limit cycle, over an integer number m of periods P,
c_k = (1/mP) int y(t) exp(-2 pi i k t / P) dt; the amplitude of harmonic k is 2|c_k|
(a pure y = A sin(2 pi t/P) gives A at k = 1).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .cycles import cycle_samples, limit_cycle


def harmonic_amplitudes(t: np.ndarray, y: np.ndarray, period: float, n: int = 7,
                        n_cycles: int = 1, samples_per_cycle: int = 256) -> np.ndarray:
    """Amplitudes 2|c_k| for k = 1..n from the last ``n_cycles`` whole cycles of y(t)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if samples_per_cycle < 2 * n + 2:
        raise ValueError(f"samples_per_cycle must exceed 2n + 1 = {2 * n + 1}")
    cyc = cycle_samples(t, y, period, n_phase=samples_per_cycle)
    if len(cyc) < n_cycles:
        raise ValueError(f"the run holds {len(cyc)} whole cycle(s); n_cycles = {n_cycles} needed")
    sig = cyc[-n_cycles:].ravel()
    c = np.fft.rfft(sig) / len(sig)
    k = np.arange(1, n + 1) * n_cycles
    return 2.0 * np.abs(c[k])


def fourier_modes(traj: Any, name: str = "N1", n: int = 7, period: float | None = None,
                  n_cycles: int | None = None) -> np.ndarray:
    """|f(k)| of ``traj.<name>`` for k = 1..n harmonics of the flow frequency (limit cycle).

    By default all cycles from the detected limit cycle on are used (at least the last one).
    """
    if not hasattr(traj, name):
        raise ValueError(f"name must be a time series of the trajectory such as 'N1', 'N2' or 'D', got {name!r}")
    rep = limit_cycle(traj, period)
    if n_cycles is None:
        n_cycles = max(1, rep.n_cycles - rep.first_settled) if rep.converged else 1
    return harmonic_amplitudes(np.asarray(traj.t), np.asarray(getattr(traj, name)), rep.period, n, n_cycles)


def even_odd_ratio(amplitudes: np.ndarray) -> float:
    """Largest even harmonic over the first harmonic (0 for a time-symmetric response)."""
    a = np.asarray(amplitudes)
    return float(a[1::2].max() / a[0]) if len(a) > 1 else 0.0
