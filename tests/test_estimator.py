"""Kalman filter: analytic limits, and the trap estimator beats the raw centroid."""
from __future__ import annotations

import numpy as np
import pytest

from stokestrap.control.estimator import EstimatorConfig, KalmanFilter
from stokestrap.trap import run_trap


def test_static_estimate_is_the_sample_mean_with_variance_R_over_n():
    rng = np.random.default_rng(1)
    R = 0.04
    z = 3.0 + np.sqrt(R) * rng.standard_normal(50)
    kf = KalmanFilter(np.zeros(1), np.eye(1) * 1e12)
    I = np.eye(1)
    for zi in z:
        kf.predict(I, np.zeros((1, 1)), np.zeros(1), np.zeros((1, 1)))
        kf.update(np.array([zi]), I, R * I)
    assert kf.s[0] == pytest.approx(z.mean(), rel=1e-9)
    assert kf.P[0, 0] == pytest.approx(R / z.size, rel=1e-6)


def test_random_walk_covariance_reaches_the_riccati_solution():
    q, R = 4e-5, 4e-4
    kf = KalmanFilter(np.zeros(1), np.eye(1))
    I = np.eye(1)
    for _ in range(500):
        kf.predict(I, np.zeros((1, 1)), np.zeros(1), q * I)
        kf.update(np.zeros(1), I, R * I)
    # posterior P solves P^2 + q P - q R = 0
    P = (-q + np.sqrt(q * q + 4 * q * R)) / 2
    assert kf.P[0, 0] == pytest.approx(P, rel=1e-9)


def test_trap_estimate_is_better_than_the_raw_centroid():
    res = run_trap(period_s=2.0, eps0_per_s=2.5, cycles=1, controller="pi", centroid_noise_um=0.05, seed=3)
    keep = res.t_s > 0.2
    err_est = np.sqrt(np.mean((res.estimate_um - res.position_um)[keep] ** 2))
    err_raw = np.sqrt(np.mean((res.measured_um - res.position_um)[keep] ** 2))
    assert err_raw == pytest.approx(0.05, rel=0.15)
    assert err_est < 0.6 * err_raw


def test_bad_estimator_config():
    with pytest.raises(ValueError, match="measurement_noise_um"):
        EstimatorConfig(measurement_noise_um=0.0)
    with pytest.raises(ValueError, match="P0"):
        KalmanFilter(np.zeros(2), np.eye(3))
