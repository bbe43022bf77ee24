"""Thermal fluctuations of a quasi-spherical vesicle: the spherical-harmonic grid, the mode
theory (equipartition, Milner-Safran relaxation, exposure averaging, the equatorial spectrum)
checked against sampling and closed forms, and the fluctuating vesicle in flow."""
import numpy as np
import pytest
from scipy.special import sph_harm_y

import bisolver
from bisolver.analysis.quasispherical import max_extension
from bisolver.analysis.thermal import thermal_excess_area
from bisolver.surface.mesh import euler_characteristic

KT = 1.0 / 22.3


def test_grid_evaluates_the_real_harmonics_and_is_a_closed_outward_mesh():
    g = bisolver.SphericalGrid(l_max=8, n_theta=24, n_phi=48)
    c = np.random.default_rng(0).normal(size=g.n_modes)
    th, ph = np.meshgrid(g.theta, g.phi, indexing="ij")
    direct = np.zeros_like(th)
    for k, (l, m, kind) in enumerate(zip(g.l, g.m, g.kind)):
        y = sph_harm_y(l, m, th, ph)
        direct += c[k] * (y.real if m == 0 else np.sqrt(2) * (y.imag if kind else y.real))
    assert np.abs(g.ring_radius(c) - direct).max() < 1e-12
    v, f = g.mesh(np.ones((g.n_theta + 1, g.n_phi)))
    assert euler_characteristic(len(v), f) == 2
    ves = bisolver.Vesicle(v, f)
    assert ves.volume > 0 and abs(ves.area / (4 * np.pi) - 1) < 0.005     # outward, a sphere
    with pytest.raises(ValueError, match="n_phi"):
        bisolver.SphericalGrid(l_max=30, n_phi=60)


def test_relaxation_rates_are_milner_safran_at_lambda_1_and_the_papers_l2_factor():
    l = np.arange(2, 30)
    s = 17.0
    ms = (l - 1) * (l + 2) * (l * (l + 1) + s) * l * (l + 1) / ((2 * l + 1) * (2 * l ** 2 + 2 * l - 1))
    assert np.allclose(bisolver.relaxation_rate(l, s, 1.0), ms, rtol=1e-14)
    for lam in (0.1, 1.0, 10.0):        # dQ/dt = ... - 24 (6 + sigma) Q / (32 + 23 lambda)
        assert np.isclose(bisolver.relaxation_rate(2, s, lam), 24 * (6 + s) / (32 + 23 * lam), rtol=1e-14)


def test_exposure_factor_limits():
    f = bisolver.exposure_factor
    assert f(0.0) == 1.0 and np.isclose(f(1e-4 * (1 - 1e-9)), f(1e-4 * (1 + 1e-9)), rtol=1e-9)
    assert np.isclose(f(2000.0), 2 / 2000 * (1 - 1 / 2000), rtol=1e-6)
    x = np.linspace(0.01, 50, 200)
    assert np.all(np.diff(f(x)) < 0)


def test_modes_are_stationary_decay_at_their_rate_and_average_over_an_exposure():
    """Many copies of l = 2, 6, 15: variance kT/E_l kept by advance; correlation exp(-Gamma t);
    the exposure mean has variance v f(Gamma tau) (Pecreaux et al. 2004)."""
    n = 40000
    l = np.repeat([2, 6, 15], n)
    m = bisolver.ThermalModes(l, sigma_bar=20.0, kT=KT, rng=np.random.default_rng(1))
    v, g = m.variance, m.rate
    u0 = m.u.copy()
    t = 0.7 / g[0]
    m.advance(t)
    tol = 4 * np.sqrt(2.0 / n)               # 4 standard errors of a sample variance
    for i in range(3):
        s = slice(i * n, (i + 1) * n)
        assert abs(np.mean(m.u[s] ** 2) / v[s][0] - 1) < tol
        corr = np.mean(u0[s] * m.u[s]) / v[s][0]
        assert abs(corr - np.exp(-g[s][0] * t)) < 4 / np.sqrt(n)
    tau = 2.0 / g[n]                         # x = 2 for l = 6; 0.07 and ~ 30 for the others
    ubar = m.exposure_mean(tau)
    for i in range(3):
        s = slice(i * n, (i + 1) * n)
        expect = bisolver.exposure_factor(g[s][0] * tau)
        assert abs(np.mean(ubar[s] ** 2) / (v[s][0] * expect) - 1) < tol
        assert abs(np.mean(m.u[s] ** 2) / v[s][0] - 1) < tol            # still stationary after it


def test_equatorial_spectrum_matches_sampled_contours():
    """<|c_q|^2> from the spherical-harmonic sum against contours of sampled shapes (equator ring)."""
    g = bisolver.SphericalGrid(l_max=60, n_theta=64, n_phi=128)
    m = bisolver.ThermalModes(g.l, sigma_bar=30.0, kT=KT, rng=np.random.default_rng(2))
    q = np.arange(2, 16)
    acc, N = np.zeros(q.size), 2000
    for _ in range(N):
        m.u = np.sqrt(m.variance) * m.rng.standard_normal(m.l.size)
        c = np.fft.rfft(1 + g.ring_radius(m.u)[g.n_theta // 2]) / g.n_phi
        acc += np.abs(c[q] / c[0].real) ** 2
    ratio = acc / N / bisolver.equatorial_spectrum(q, 30.0, KT, l_max=60)
    assert np.all(np.abs(ratio - 1) < 4 / np.sqrt(N))
    assert abs(ratio.mean() - 1) < 4 / np.sqrt(N * q.size)


def test_equatorial_spectrum_section_and_exposure_only_lower_it():
    q = np.arange(2, 30)
    base = bisolver.equatorial_spectrum(q, 50.0, KT)
    sec = bisolver.equatorial_spectrum(q, 50.0, KT, section=0.04)
    assert np.allclose(sec[:3], base[:3], rtol=0.05) and sec[-1] < 0.8 * base[-1]
    exp = bisolver.equatorial_spectrum(q, 50.0, KT, exposure=1e-2)
    assert np.all(exp < base) and np.all(np.diff(exp / base) < 0)    # faster modes lose more
    assert np.allclose(bisolver.equatorial_spectrum(q, 50.0, KT, section=1e-9), base, rtol=1e-6)


def test_tension_from_excess_area_inverts_the_area_sum_and_refuses_bad_input():
    for d in (0.05, 0.3, 2.0):
        s = bisolver.tension_from_excess_area(d, KT)
        assert s > -6 and np.isclose(thermal_excess_area(s, KT), d, rtol=1e-10)
    with pytest.raises(ValueError, match="delta"):
        bisolver.tension_from_excess_area(0.0, KT)
    with pytest.raises(ValueError, match="sigma_bar"):
        bisolver.equatorial_spectrum(3, -7.0, KT)
    with pytest.raises(ValueError, match="q"):
        bisolver.equatorial_spectrum(1, 10.0, KT)


def test_fluctuating_vesicle_at_rest_keeps_its_tension_and_in_flow_tends_to_the_deterministic_theory():
    rest = bisolver.FluctuatingVesicle(nu=0.98, kT=KT, seed=0)
    s0 = rest.sigma_bar
    assert np.isclose(s0, bisolver.tension_from_excess_area(rest.delta, KT), rtol=1e-3)
    rest.advance(lambda t: np.zeros((3, 3)), 0.0, 1.0)
    assert np.allclose(rest.Q, 0.0) and np.isclose(rest.sigma_bar, s0, rtol=1e-3)
    # linear response in weak steady extension: Q = 60 E / (24 (6 + sigma_bar)) (|Q| << max)
    weak = bisolver.FluctuatingVesicle(nu=0.98, kT=KT, seed=0)
    Ca = 0.5
    weak.advance(lambda t: Ca * np.diag([1.0, -1.0, 0.0]), 0.0, 2.0)
    assert np.isclose(weak.Q[0, 0], 60 * Ca / (24 * (6 + weak.sigma_bar)), rtol=1e-3)
    # as kT -> 0 strong extension takes all the area: |Q| = sqrt(2) (L_inf - 1), along E
    cold = bisolver.FluctuatingVesicle(nu=0.95, kT=1e-6, seed=0)
    cold.advance(lambda t: 10.0 * np.diag([1.0, -1.0, 0.0]), 0.0, 3.0)
    qn = np.sqrt(2) * max_extension(0.95)
    assert abs(np.linalg.norm(cold.Q) / qn - 1) < 1e-3
    assert np.isclose(cold.Q[0, 0], -cold.Q[1, 1], rtol=1e-6) and abs(cold.Q[2, 2]) < 1e-6
    # the tension is the deterministic model's multiplier: 60 E:Q^ = 24 (6 + sigma_bar) |Q|
    E = 10.0 * np.diag([1.0, -1.0, 0.0])
    qh = cold.Q / np.linalg.norm(cold.Q)
    assert np.isclose(6 + cold.sigma_bar, 60 * np.sum(E * qh) / (24 * np.linalg.norm(cold.Q)), rtol=1e-3)
    v, f = cold.surface()
    assert bisolver.Vesicle(v, f).deformation() > 0.9 * max_extension(0.95)
