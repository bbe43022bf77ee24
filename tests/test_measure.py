"""measure on rendered frames of known shape: spheroids and relaxed vesicles, rotated,
off-centre, at several signal-to-noise ratios and focal offsets."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import bisolver
import stokestrap
from stokestrap.imaging.axisymmetric import spheroid_area_volume

CAM = stokestrap.Camera()
# realistic noise: a tenth of the default dye brightness (ring peak ~ 150 e- over ~ 60 e- background)
DIM = replace(CAM, membrane_photons_per_um2_s=1.5e5)
VERY_DIM = replace(CAM, membrane_photons_per_um2_s=5e4)


@pytest.fixture(scope="module")
def sphere4():
    v, f = bisolver.icosphere(4)
    return np.asarray(v), np.asarray(f)


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def spheroid_truth(A, B, angle):
    """Prolate spheroid (A, B, B) rotated in-plane: extents, D, nu, a (analytic)."""
    lx = 2 * math.sqrt((A * math.cos(angle)) ** 2 + (B * math.sin(angle)) ** 2)
    ly = 2 * math.sqrt((A * math.sin(angle)) ** 2 + (B * math.cos(angle)) ** 2)
    area, vol = spheroid_area_volume(A, B)
    a = math.sqrt(area / (4 * math.pi))
    return lx, ly, (lx - ly) / (lx + ly), 3 * vol / (4 * math.pi * a ** 3), a


CASES = [  # semi-axes (um), in-plane angle (rad), centre (um), camera
    ((10.0, 10.0), 0.0, (0.0, 0.0), CAM),
    ((12.0, 9.0), 0.0, (3.1, -4.7), CAM),
    ((12.0, 9.0), math.radians(30), (-6.0, 2.2), DIM),
    ((13.0, 7.5), math.radians(90), (1.3, 5.5), DIM),
    ((9.0, 7.0), math.radians(-50), (8.0, 8.0), VERY_DIM),
    ((16.0, 12.0), math.radians(15), (-2.0, -3.0), replace(DIM, sectioning="confocal")),
    ((11.0, 8.0), math.radians(60), (0.5, 0.5), replace(DIM, psf="airy")),
]


@pytest.mark.parametrize("axes,angle,centre,cam", CASES)
@pytest.mark.parametrize("seed", [0, 1])
def test_spheroids_in_focus(sphere4, axes, angle, centre, cam, seed):
    v, f = sphere4
    A, B = axes
    vv = (v * np.array([A, B, B])) @ rot_z(angle).T + np.array([centre[0], centre[1], 0.0])
    img = stokestrap.render_frame(vv, f, cam, rng=seed)
    m = stokestrap.measure(img, pixel_size_um=cam.pixel_size_um)
    lx, ly, D, nu, a = spheroid_truth(A, B, angle)
    assert m.ok, m.flags
    assert abs(m.x_um - centre[0]) <= 0.05 and abs(m.y_um - centre[1]) <= 0.05
    assert abs(m.D - D) <= 0.005
    assert abs(m.nu - nu) <= 0.01
    assert abs(m.a_um / a - 1.0) <= 0.01
    assert abs(m.lx_um - lx) <= 0.1 and abs(m.ly_um - ly) <= 0.1
    if A > B:
        assert math.cos(math.radians(m.axis_angle_deg) - angle) ** 2 == pytest.approx(1.0, abs=1e-3)


def test_vectorial_psf_frames(sphere4):
    pytest.importorskip("psfmodels")
    v, f = sphere4
    cam = replace(DIM, psf="vectorial")
    vv = (v * np.array([11.0, 8.0, 8.0])) @ rot_z(0.4).T + np.array([-2.0, 3.0, 0.0])
    lx, ly, D, nu, a = spheroid_truth(11.0, 8.0, 0.4)
    m = stokestrap.measure(stokestrap.render_frame(vv, f, cam, rng=3), 0.16)
    assert m.ok and abs(m.D - D) <= 0.005 and abs(m.nu - nu) <= 0.01 and abs(m.a_um / a - 1) <= 0.01
    assert abs(m.x_um + 2.0) <= 0.05 and abs(m.y_um - 3.0) <= 0.05


@pytest.mark.parametrize("dz", [-2.0, 1.0, 3.0])
def test_focal_offset_keeps_D_centroid_and_nu(sphere4, dz):
    # the section of an (A, B, B) spheroid at height dz is the equator scaled by s = sqrt(1 - dz^2/B^2):
    # D, the centroid and the nu of the solid of revolution are unchanged, a scales by s
    v, f = sphere4
    A, B, angle = 12.0, 9.0, math.radians(20)
    vv = (v * np.array([A, B, B])) @ rot_z(angle).T + np.array([2.0, -1.0, 0.0])
    img = stokestrap.render_frame(vv, f, DIM, rng=5, focal_z_um=dz)
    m = stokestrap.measure(img, pixel_size_um=DIM.pixel_size_um)
    lx, ly, D, nu, a = spheroid_truth(A, B, angle)
    s = math.sqrt(1 - dz * dz / (B * B))
    assert m.ok, m.flags
    assert abs(m.x_um - 2.0) <= 0.05 and abs(m.y_um + 1.0) <= 0.05
    assert abs(m.D - D) <= 0.005
    assert abs(m.nu - nu) <= 0.01
    assert abs(m.a_um / (a * s) - 1.0) <= 0.01


def test_relaxed_vesicles():          # ~4 s, almost all of it bisolver's relaxation
    try:
        ves = [bisolver.make_vesicle(nu=nu, level=3, shape="prolate", relax=True) for nu in (0.9, 0.8)]
    except (ImportError, NotImplementedError) as exc:   # bisolver's relaxation not merged yet
        pytest.skip(f"bisolver.make_vesicle(relax=True) unavailable: {exc}")
    if not all(np.all(np.isfinite(v.vertices)) for v in ves):
        pytest.skip("bisolver.make_vesicle(relax=True) returned a non-finite mesh (solver work in progress)")
    from stokestrap.camera.smooth import pn_subdivide

    radius = 9.0
    for v in ves:
        for angle in (0.0, math.radians(25)):
            vv = (np.asarray(v.vertices) * radius) @ rot_z(angle).T + np.array([1.5, -2.5, 0.0])
            if angle == 0.0:                         # tips on the x axis: the vertices give the extents
                lx_true, ly_true, _ = (radius * L for L in v.lengths())
            else:                                    # rotated: extents of the smooth surface the mesh samples
                vs, _ = pn_subdivide(vv, np.asarray(v.faces), 3)
                lx_true, ly_true = np.ptp(vs[:, 0]), np.ptp(vs[:, 1])
            img = stokestrap.render_frame(vv, v.faces, DIM, rng=1)
            m = stokestrap.measure(img, pixel_size_um=DIM.pixel_size_um)
            assert m.ok, m.flags
            assert abs(m.D - (lx_true - ly_true) / (lx_true + ly_true)) <= 0.005
            assert abs(m.nu - v.reduced_volume) <= 0.01
            assert abs(m.a_um / radius - 1.0) <= 0.01


def test_unrelaxed_make_vesicle_spheroid():
    v = bisolver.make_vesicle(nu=0.85, level=4, shape="prolate", relax=False)
    radius = 10.0
    vv = np.asarray(v.vertices) * radius
    lx, ly, _ = (np.ptp(vv[:, i]) for i in range(3))
    img = stokestrap.render_frame(vv, v.faces, DIM, rng=2)
    m = stokestrap.measure(img, pixel_size_um=DIM.pixel_size_um)
    assert abs(m.D - (lx - ly) / (lx + ly)) <= 0.005
    assert abs(m.nu - v.reduced_volume) <= 0.01
    assert abs(m.a_um / radius - 1.0) <= 0.01


def test_reported_uncertainty_matches_the_scatter(sphere4):
    v, f = sphere4
    vv = v * np.array([11.0, 8.0, 8.0])
    ms = [stokestrap.measure(stokestrap.render_frame(vv, f, VERY_DIM, rng=s), 0.16) for s in range(12)]
    for q in ("x_um", "y_um", "D", "lx_um", "nu", "a_um"):
        vals = np.array([getattr(m, q) for m in ms])
        sig = np.mean([getattr(m, "sigma_" + q) for m in ms])
        ratio = vals.std(ddof=1) / sig
        assert 0.25 < ratio < 4.0, (q, ratio)


def test_guess_selects_the_nearer_of_two_vesicles(sphere4):
    v, f = sphere4
    left = v * 6.0 + np.array([-15.0, 0.0, 0.0])
    right = v * 8.0 + np.array([16.0, 3.0, 0.0])
    vv = np.vstack([left, right])
    ff = np.vstack([f, f + len(v)])
    img = stokestrap.render_frame(vv, ff, DIM, rng=0)
    col, row = stokestrap.camera.lab_to_pixel(-15.0, 0.0, DIM.shape, 0.16)
    m = stokestrap.measure(img, 0.16, guess_px=(float(col), float(row)))
    assert abs(m.x_um + 15.0) < 0.05 and abs(m.a_um - 6.0) < 0.06
    m2 = stokestrap.measure(img, 0.16)            # no guess: the largest
    assert abs(m2.x_um - 16.0) < 0.05 and abs(m2.a_um - 8.0) < 0.08


def test_empty_frame_filled_blob_and_edge_are_flagged(sphere4):
    rng = np.random.default_rng(0)
    blank = rng.normal(100, 3, (256, 256)).astype(np.float32)
    m = stokestrap.measure(blank, 0.16)
    assert not m.ok and "not_found" in m.flags and math.isnan(m.x_um)
    yy, xx = np.indices((256, 256))
    disk = blank + 500.0 * (np.hypot(xx - 128, yy - 128) < 50)
    m = stokestrap.measure(disk, 0.16)
    assert not m.ok and "filled" in m.flags
    v, f = sphere4
    img = stokestrap.render_frame(v * 10.0 + np.array([36.0, 0, 0]), f, CAM, rng=0)
    m = stokestrap.measure(img, 0.16)
    assert not m.ok and ("touches_edge" in m.flags or "incomplete_ring" in m.flags)


@pytest.mark.parametrize("frame,kw,name", [
    (np.zeros(100), {}, "frame"),
    (np.zeros((64, 64, 3)), {}, "frame"),
    (np.zeros((8, 8)), {}, "frame"),
    (np.full((64, 64), np.nan), {}, "frame"),
    (np.zeros((64, 64)), {"pixel_size_um": 0.0}, "pixel_size_um"),
    (np.zeros((64, 64)), {"n_modes": 2}, "n_modes"),
    (np.zeros((64, 64)), {"n_contour": 3}, "n_contour"),
])
def test_bad_input_names_the_parameter(frame, kw, name):
    with pytest.raises(ValueError, match=name):
        stokestrap.measure(frame, **kw)


def test_tracking_with_the_previous_contour(sphere4):
    # a drifting, deforming spheroid: tracked frames agree with cold starts to well within the
    # targets, and a jump beyond the search window falls back to the cold start
    v, f = sphere4
    prev = None
    for k in range(5):
        A = 10.0 + 0.5 * k
        B = math.sqrt(1000.0 / A)
        x, y = 0.4 * k, -0.3 * k
        img = stokestrap.render_frame(v * np.array([A, B, B]) + np.array([x, y, 0.0]), f, DIM, rng=k)
        cold = stokestrap.measure(img, 0.16)
        warm = stokestrap.measure(img, 0.16, previous=prev)
        assert warm.ok and cold.ok
        assert abs(warm.D - (A - B) / (A + B)) <= 0.005 and abs(warm.x_um - x) <= 0.05
        assert abs(warm.D - cold.D) < 0.002 and abs(warm.nu - cold.nu) < 0.002
        prev = warm
    far = stokestrap.render_frame(v * 9.0 + np.array([-20.0, 15.0, 0.0]), f, DIM, rng=9)
    m = stokestrap.measure(far, 0.16, previous=prev)
    assert m.ok and abs(m.x_um + 20.0) < 0.05 and abs(m.y_um - 15.0) < 0.05


def test_ring_search_returns_one_typed_result(sphere4):
    """_locate and _track answer with a RingFit whether or not they find the ring."""
    from stokestrap.imaging.measure import RingFit, _as_image, _locate, _track
    rng = np.random.default_rng(1)
    blank = _as_image(rng.normal(100, 3, (128, 128)).astype(np.float32))
    miss = _locate(blank, None, None, 5.0)
    assert isinstance(miss, RingFit) and miss.ring is None and miss.failure == "not_found"
    v, f = sphere4
    img = _as_image(stokestrap.render_frame(v * 8.0, f, DIM, rng=2))
    hit = _locate(img, None, None, 5.0)
    assert isinstance(hit, RingFit) and hit.ring is not None and hit.failure == ""
    assert hit.roi.shape[0] > 2 * 8.0 / 0.16 and hit.noise_adu > 0
    prev = stokestrap.measure(img, 0.16)
    far = _as_image(stokestrap.render_frame(v * 8.0 + np.array([-20.0, 15.0, 0.0]), f, DIM, rng=3))
    lost = _track(far, prev, None, 5.0)
    assert isinstance(lost, RingFit) and lost.ring is None and lost.failure == "lost"
    kept = _track(img, prev, None, 5.0)
    assert kept.ring is not None and abs(kept.ring.cx + kept.col0 - prev.x_px) < 0.5


def test_measure_settings_change_the_flags(sphere4):
    from stokestrap.imaging.measure import MeasureSettings
    v, f = sphere4
    img = stokestrap.render_frame(v * 8.0, f, DIM, rng=4)
    good = stokestrap.measure(img, 0.16)
    assert good.ok
    assert np.array_equal(good.contour_um, stokestrap.measure(img, 0.16, settings=MeasureSettings()).contour_um)
    rough = stokestrap.measure(img, 0.16, settings=MeasureSettings(rough_residual_fraction=1e-6))
    assert not rough.ok and rough.flags == ("rough_contour",) and rough.D == good.D
    edge = stokestrap.measure(img, 0.16, settings=MeasureSettings(edge_margin_px=230))   # the ring spans 206..306 px
    assert "touches_edge" in edge.flags
    blind = stokestrap.measure(img, 0.16, settings=MeasureSettings(coarse_detect_sigmas=1e9))
    assert blind.flags == ("not_found",)
