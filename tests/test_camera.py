"""Synthetic camera: photon budget, coordinates, sensor statistics, bleaching, validation."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import bisolver
import stokestrap
from stokestrap.camera import lab_to_pixel, pixel_to_lab_um
from stokestrap.camera.psf import airy_kernel, gaussian_blur_sigma_px
from stokestrap.camera.render import render_photons


@pytest.fixture(scope="module")
def sphere4():
    v, f = bisolver.icosphere(4)
    return np.asarray(v), np.asarray(f)


def mesh_area(v, f):
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1).sum()


def test_confocal_photon_budget_matches_the_sectioning_integral(sphere4):
    # sphere of radius R centred on the focal plane: integral of exp(-z^2/2s^2) dA = 2 pi R s sqrt(2 pi) erf(4/sqrt2)
    v, f = sphere4
    R = 8.0
    cam = stokestrap.Camera(sectioning="confocal", background_photons_per_px_s=0.0, bleach_time_s=1e12)
    ph = render_photons(v * R, f, cam)
    s = cam.sigma_z_um
    scale = cam.membrane_photons_per_um2_s * cam.exposure_s
    expected = scale * 2 * math.pi * R * s * math.sqrt(2 * math.pi) * math.erf(4 / math.sqrt(2))
    expected *= mesh_area(v * R, f) / (4 * math.pi * R * R)     # faceted mesh area
    assert ph.sum() == pytest.approx(expected, rel=0.01)


def test_widefield_conserves_all_membrane_light(sphere4):
    v, f = sphere4
    R = 6.0
    cam = stokestrap.Camera(sectioning="widefield", background_photons_per_px_s=0.0, bleach_time_s=1e12,
                            shape=(1024, 1024))
    ph = render_photons(v * R, f, cam)
    expected = cam.membrane_photons_per_um2_s * cam.exposure_s * mesh_area(v * R, f)
    assert ph.sum() == pytest.approx(expected, rel=0.01)


def test_image_centroid_is_the_lab_position(sphere4):
    v, f = sphere4
    cam = stokestrap.Camera(sectioning="confocal", background_photons_per_px_s=0.0, shape=(256, 320))
    shift = np.array([3.37, -2.71, 0.0])
    ph = render_photons(v * 5.0 + shift, f, cam, center_um=(1.0, 0.5))
    rows, cols = np.indices(ph.shape)
    c_img = (ph * cols).sum() / ph.sum(), (ph * rows).sum() / ph.sum()
    c_lab = lab_to_pixel(shift[0], shift[1], cam.shape, cam.pixel_size_um, center_um=(1.0, 0.5))
    assert c_img == pytest.approx(c_lab, abs=0.01)
    x, y = pixel_to_lab_um(*c_img, cam.shape, cam.pixel_size_um, center_um=(1.0, 0.5))
    assert (x, y) == pytest.approx((3.37, -2.71), abs=0.002)


def test_ring_is_along_x_for_a_prolate_along_x(sphere4):
    v, f = sphere4
    cam = stokestrap.Camera(noise="none")
    img = stokestrap.render_frame(v * np.array([10.0, 7.0, 7.0]), f, cam).astype(float)
    H, W = img.shape
    row = img[H // 2]          # along x through the centre: ring at +-10 um
    col = img[:, W // 2]       # along y: ring at +-7 um
    px = cam.pixel_size_um
    assert abs(abs(np.argmax(row[: W // 2]) - (W - 1) / 2) * px - 10.0) < 2 * px
    assert abs(abs(np.argmax(col[: H // 2]) - (H - 1) / 2) * px - 7.0) < 2 * px


@pytest.mark.parametrize("bg_per_s,noise", [(3000.0, "auto"), (300.0, "auto"), (3000.0, "poisson"),
                                            (3000.0, "gaussian")])
def test_sensor_statistics_of_a_flat_background(bg_per_s, noise):
    # no membrane in the field: mean and variance of the ADU follow the camera model
    v, f = bisolver.icosphere(1)
    cam = stokestrap.Camera(background_photons_per_px_s=bg_per_s, noise=noise, shape=(256, 256))
    img = stokestrap.render_frame(np.asarray(v) + 1000.0, f, cam, rng=1).astype(float)
    lam = cam.quantum_efficiency * bg_per_s * cam.exposure_s + cam.dark_e_per_px_s * cam.exposure_s
    g = cam.gain_adu_per_e
    assert img.mean() == pytest.approx(cam.offset_adu + g * lam, abs=0.01 * g * lam)
    var = g * g * (lam + cam.read_noise_e ** 2) + 1.0 / 12.0
    assert img.var() == pytest.approx(var, rel=0.03)


def test_saturation_and_bit_depth(sphere4):
    v, f = sphere4
    cam = stokestrap.Camera(bit_depth=8, membrane_photons_per_um2_s=1e9, offset_adu=10.0, shape=(128, 128))
    img = stokestrap.render_frame(v * 4.0, f, cam, rng=0)
    assert img.dtype == np.uint8
    assert img.max() == 255
    cam16 = replace(cam, bit_depth=16)
    img16 = stokestrap.render_frame(v * 4.0, f, cam16, rng=0)
    assert img16.dtype == np.uint16
    assert img16.max() == round(cam16.offset_adu + cam16.gain_adu_per_e * cam16.full_well_e)


def test_photobleaching_decays_exponentially(sphere4):
    v, f = sphere4
    cam = stokestrap.Camera(background_photons_per_px_s=0.0, exposure_s=0.01, bleach_time_s=20.0)
    p0 = render_photons(v * 6.0, f, cam).sum()
    p1 = render_photons(v * 6.0, f, cam, elapsed_s=20.0).sum()
    assert p1 / p0 == pytest.approx(math.exp(-1.0), rel=1e-6)


def test_seeded_frames_are_reproducible(sphere4):
    v, f = sphere4
    a = stokestrap.render_frame(v * 5, f, rng=3)
    b = stokestrap.render_frame(v * 5, f, rng=3)
    c = stokestrap.render_frame(v * 5, f, rng=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    frame, mean = stokestrap.render_frame(v * 5, f, rng=3, return_noiseless=True)
    assert np.array_equal(frame, a) and mean.dtype == np.float32
    assert abs(float(frame.mean()) - float(mean.mean())) < 0.05


def test_psf_kernels():
    k = airy_kernel(1.3, 0.58, 0.16)
    assert k.sum() == pytest.approx(1.0, abs=1e-6)
    assert k[k.shape[0] // 2, k.shape[1] // 2] == k.max()
    # Gaussian: splat tent (1/6 px^2) + blur = PSF + pixel box (1/12 px^2)
    s = gaussian_blur_sigma_px(0.1, 0.16)
    assert s ** 2 + 1 / 6 == pytest.approx((0.1 / 0.16) ** 2 + 1 / 12)
    cam = stokestrap.Camera()
    assert cam.lateral_sigma_um == pytest.approx(0.21 * 0.58 / 1.3)
    assert stokestrap.Camera(sectioning="confocal").sigma_z_um < cam.sigma_z_um


@pytest.mark.parametrize("kw,name", [({"pixel_size_um": -1.0}, "pixel_size_um"),
                                     ({"numerical_aperture": 1.6}, "numerical_aperture"),
                                     ({"sectioning": "lightsheet"}, "sectioning"),
                                     ({"bit_depth": 9}, "bit_depth"),
                                     ({"quantum_efficiency": 1.5}, "quantum_efficiency"),
                                     ({"shape": (4, 4)}, "shape"),
                                     ({"noise": "pink"}, "noise")])
def test_camera_validation_names_the_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        stokestrap.Camera(**kw)


def test_render_rejects_bad_meshes(sphere4):
    v, f = sphere4
    with pytest.raises(ValueError, match="vertices_um"):
        stokestrap.render_frame(v[:, :2], f)
    with pytest.raises(ValueError, match="faces"):
        stokestrap.render_frame(v, f + len(v))
    with pytest.raises(ValueError, match="elapsed_s"):
        stokestrap.render_frame(v, f, elapsed_s=-1.0)
    with pytest.raises(TypeError, match="camera"):
        stokestrap.render_frame(v, f, camera="100x")


def test_vectorial_psf_kernel():
    pytest.importorskip("psfmodels")
    from stokestrap.camera.psf import vectorial_kernel

    k = vectorial_kernel(1.3, 0.58, 0.16, 1.515)
    assert k.sum() == pytest.approx(1.0, abs=1e-5)
    c = k.shape[0] // 2
    assert k[c, c] == k.max()
    assert np.allclose(k, k.T, atol=1e-4 * k.max()) and np.allclose(k, k[::-1, ::-1], atol=1e-4 * k.max())
    # its second moment is at least the Gaussian approximation's (0.21 lambda/NA)^2 per axis
    yy, xx = np.indices(k.shape) - c
    var_px = float((k * xx ** 2).sum())
    assert var_px * 0.16 ** 2 > (0.21 * 0.58 / 1.3) ** 2


def test_pn_subdivision_removes_the_facet_sag():
    # a coarse sphere (level 2, 162 vertices): flat triangles sit inside the sphere by the chord
    # sag; point-normal midpoints restore it, so the imaged radius approaches R
    from stokestrap.camera.smooth import pn_subdivide

    v, f = bisolver.icosphere(2)
    v, f = np.asarray(v), np.asarray(f)
    v1, f1 = pn_subdivide(v, f, 1)
    assert len(f1) == 4 * len(f) and np.allclose(v1[: len(v)], v)
    r1 = np.linalg.norm(v1, axis=1)
    assert abs(r1 - 1).max() < 0.003                  # new midpoints lie on the sphere to 0.3 %
    R = 10.0
    radii = {}
    for n in (0, 1):
        cam = stokestrap.Camera(sectioning="confocal", mesh_subdivisions=n)
        m = stokestrap.measure(stokestrap.render_frame(v * R, f, cam, rng=0), 0.16)
        radii[n] = m.a_um
    assert abs(radii[1] / R - 1) < 0.006              # sag / 4 after one subdivision, + sectioning
    assert abs(radii[0] / R - 1) > 2 * abs(radii[1] / R - 1)
