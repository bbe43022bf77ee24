"""Cross-slot model: calibration to the paper, hydraulics, flow kinematics, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stokestrap import CrossSlot
from stokestrap.constants import PSI_PA


def test_calibrated_to_the_paper_step_and_linear():
    cs = CrossSlot()
    inlet_x = np.array([1.0, 1.0, 0.0, 0.0])
    assert cs.strain_rate_per_s(4.0 * PSI_PA * inlet_x) == pytest.approx(-30.0, rel=1e-12)
    # Stokes flow and a linear network: 0.4 psi gives a tenth (paper: ~3 1/s at the cap)
    assert cs.strain_rate_per_s(0.4 * PSI_PA * inlet_x) == pytest.approx(-3.0, rel=1e-12)
    # feeding the y pair instead reverses the flow (second half-cycle)
    assert cs.strain_rate_per_s(0.4 * PSI_PA * inlet_x[::-1]) == pytest.approx(3.0, rel=1e-12)
    # the geometry factor is of order one, as a stagnation-point flow of arm width w requires
    assert 0.5 < cs.strain_factor < 2.0


def test_hydraulic_resistance_and_flows():
    mu, w, h, L, Lt, r = 0.03, 300e-6, 100e-6, 5e-3, 0.3, 127e-6
    cs = CrossSlot(width_m=w, depth_m=h, arm_length_m=L, tubing_length_m=Lt, tubing_radius_m=r, viscosity_pa_s=mu)
    R = 8 * mu * Lt / (math.pi * r ** 4) + 12 * mu * L / (w * h ** 3 * (1 - 0.63 * h / w))
    assert cs.arm_resistance_pa_s_per_m3 == pytest.approx(R, rel=1e-12)
    p = np.array([2000.0, 1500.0, 300.0, 700.0])
    Q = cs.port_flows_m3_per_s(p)
    assert abs(Q.sum()) < 1e-12 * np.abs(Q).max()
    assert Q[0] == pytest.approx((p[0] - p.mean()) / R)
    # net positive base pressure changes nothing: only differences drive the flow
    assert np.allclose(cs.port_flows_m3_per_s(p + 1234.0), Q, rtol=0, atol=1e-20)
    # twice the viscosity: twice the resistance, half the flow, strain and translation
    cs2 = CrossSlot(viscosity_pa_s=2 * mu)
    assert cs2.arm_resistance_pa_s_per_m3 == pytest.approx(2 * cs.arm_resistance_pa_s_per_m3)
    assert cs2.strain_rate_per_s(p) == pytest.approx(0.5 * cs.strain_rate_per_s(p))
    assert np.allclose(cs2.translation_m_per_s(p), 0.5 * cs.translation_m_per_s(p))
    assert cs2.strain_factor == pytest.approx(cs.strain_factor)


def test_translation_and_stagnation_point():
    cs = CrossSlot()
    base = np.full(4, 1400.0)
    p = base + np.array([5.0, -5.0, 0.0, 0.0]) + np.array([300.0, 300.0, -300.0, -300.0])
    flow = cs.flow(p)
    assert flow.translation_m_per_s[0] > 0 and flow.translation_m_per_s[1] == pytest.approx(0.0, abs=1e-18)
    # U_x = 1.5 (Q_L - Q_R) / (2 w h)
    Q = cs.port_flows_m3_per_s(p)
    assert flow.translation_m_per_s[0] == pytest.approx(1.5 * (Q[0] - Q[1]) / (2 * cs.width_m * cs.depth_m))
    xs = flow.stagnation_point_m
    assert np.allclose(flow.velocity_at(xs), 0.0, atol=1e-18)
    grad = flow.velocity_gradient()
    assert np.trace(grad) == 0.0 and grad[0, 0] == flow.eps_x_per_s < 0


def test_linear_maps_and_inverse():
    cs = CrossSlot()
    p = cs.pressures_for(-2.5, (1e-6, -2e-6), mean_pa=1450.0)
    assert p.mean() == pytest.approx(1450.0)
    assert cs.strain_rate_per_s(p) == pytest.approx(-2.5)
    assert np.allclose(cs.translation_m_per_s(p), [1e-6, -2e-6], rtol=1e-10, atol=1e-18)
    assert np.allclose(cs.strain_gain @ p, cs.strain_rate_per_s(p))
    assert np.allclose(cs.translation_gain @ p, cs.translation_m_per_s(p), atol=1e-18)
    # the 0.02-0.40 psi window gives at most 0.38/4 of 30 1/s
    assert cs.max_strain_rate_per_s(0.02 * PSI_PA, 0.40 * PSI_PA) == pytest.approx(30 * 0.38 / 4)


@pytest.mark.parametrize("kwargs,name", [
    (dict(viscosity_pa_s=-0.03), "viscosity_pa_s"),
    (dict(depth_m=400e-6), "depth_m"),
    (dict(width_m=0.0), "width_m"),
    (dict(tubing_radius_m=float("nan")), "tubing_radius_m"),
    (dict(calibration_strain_per_s=-1.0), "calibration_strain_per_s"),
])
def test_bad_geometry_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        CrossSlot(**kwargs)


def test_impossible_pressure_window():
    with pytest.raises(ValueError, match="p_max_pa"):
        CrossSlot().max_strain_rate_per_s(2000.0, 1000.0)
