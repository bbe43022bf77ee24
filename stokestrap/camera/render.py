"""render_frame: a triangulated membrane (um) -> one synthetic fluorescence camera frame.

Image <-> lab mapping: stokestrap.image_coordinates (column = lab x, row = lab y, the image
centre at ``center_um``), the same as the imaging pipeline's.

Model: the membrane is a thin fluorescent shell (photons per um^2), the mesh first smoothed by
point-normal subdivision (Camera.mesh_subdivisions). Samples within 4 sigma_z
of the focal plane are splatted with weight exp(-dz^2/2 sigma_z^2) and blurred by the lateral
PSF; in widefield the remaining light of every triangle is added as haze blurred by
sigma(dz) = max(sigma_xy, |dz| tan(asin(NA/n))/2) on a coarse grid. Photobleaching multiplies
the membrane signal by the mean of exp(-t/bleach_time_s) over the exposure.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from ..image_coordinates import lab_to_pixel
from .config import Camera
from .psf import apply_psf
from .sensor import add_noise, auto_frame, digitise, expected_electrons
from .smooth import pn_subdivide
from .splat import face_centroids_areas, splat_in_focus, splat_points

Z_CUT_SIGMAS = 4.0            # in-focus sampling stops at 4 sigma_z
HAZE_BIN = 8                  # haze is rendered on a grid 8x coarser
AUTO_SUBDIVIDE_EDGE_UM = 0.8  # Camera.mesh_subdivisions=None: subdivide once above this mean edge
MAX_SAMPLE_SPACING_PX = 1.0   # membrane samples at most 1 px apart (and 1.6 smoothing sigmas)


def sample_spacing_px(cam: Camera) -> float:
    """Membrane sample spacing (px): min(1, 1.6 s), s^2 = blur + tent (1/6 px^2) variance, so the
    ripple of a sampled line after smoothing, 2 exp(-2 pi^2 s^2 / h^2), stays below 1e-3."""
    s2 = (cam.lateral_sigma_um / cam.pixel_size_um) ** 2 - 1.0 / 12.0 + 1.0 / 6.0
    return float(min(MAX_SAMPLE_SPACING_PX, 1.6 * math.sqrt(max(s2, 1.0 / 6.0))))


def _check_mesh(vertices_um, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.ascontiguousarray(vertices_um, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise ValueError(f"vertices_um: must be an (N, 3) array with N >= 4, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("vertices_um: contains NaN or inf")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise ValueError(f"faces: must be an (M, 3) integer array with M >= 4, got shape {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"faces: indices must be in [0, {len(v) - 1}]")
    return v, f


def _haze(cam: Camera, col, row, dz, area, scale, shape) -> np.ndarray:
    """Out-of-focus widefield light, (1 - exp(-dz^2/2 sz^2)) of each triangle, blurred by
    sigma(dz) on a grid HAZE_BIN times coarser, upsampled bilinearly to full size."""
    H, W = shape
    b = HAZE_BIN
    Hc, Wc = -(-H // b), -(-W // b)
    w = scale * area * (1.0 - np.exp(-0.5 * (dz / cam.sigma_z_um) ** 2))
    sig_um = np.maximum(cam.lateral_sigma_um, cam.haze_slope * np.abs(dz))
    sig_c = np.maximum(sig_um / (cam.pixel_size_um * b), 1.0)      # coarse pixels
    # bin by blur: factor sqrt(2) apart, blur each bin with its geometric centre
    key = np.floor(2.0 * np.log2(sig_c)).astype(int)
    cc = (col - (b - 1) / 2.0) / b
    rc = (row - (b - 1) / 2.0) / b
    out = np.zeros((Hc, Wc), np.float32)
    for k in np.unique(key):
        sel = key == k
        layer = np.zeros((Hc + 2, Wc + 2), np.float32)     # one-pixel margin
        splat_points(cc[sel] + 1.0, rc[sel] + 1.0, w[sel].astype(np.float64), layer)
        s = 2.0 ** ((k + 0.5) / 2.0)
        layer = cv2.GaussianBlur(layer, (0, 0), s, borderType=cv2.BORDER_CONSTANT)
        out += layer[1:-1, 1:-1]
    out /= b * b
    full = cv2.resize(out, (Wc * b, Hc * b), interpolation=cv2.INTER_LINEAR)
    return full[:H, :W]


def render_photons(vertices_um, faces, camera: Camera | None = None, *, focal_z_um: float | None = None,
                   center_um: tuple[float, float] = (0.0, 0.0), elapsed_s: float = 0.0) -> np.ndarray:
    """Expected detected photons per pixel (float32, (H, W)): membrane signal + background."""
    cam = Camera() if camera is None else camera
    v, f = _check_mesh(vertices_um, faces)
    if elapsed_s < 0 or not math.isfinite(elapsed_s):
        raise ValueError(f"elapsed_s: must be a finite number >= 0, got {elapsed_s!r}")
    if focal_z_um is None:
        focal_z_um = 0.5 * (v[:, 2].min() + v[:, 2].max())
    v0, f0 = v, f                                   # the haze needs no refinement
    levels = cam.mesh_subdivisions
    if levels is None:
        e = v[f[:, 1]] - v[f[:, 0]]
        levels = 1 if float(np.sqrt(np.einsum("ij,ij->i", e, e)).mean()) > AUTO_SUBDIVIDE_EDGE_UM else 0
    if levels:
        v, f = pn_subdivide(v, f, levels)
    H, W = cam.shape
    p = cam.pixel_size_um
    col, row = lab_to_pixel(v[:, 0], v[:, 1], (H, W), p, center_um)
    dz = v[:, 2] - focal_z_um
    T, tau = cam.exposure_s, cam.bleach_time_s
    bleach = math.exp(-elapsed_s / tau) * (tau / T) * (1.0 - math.exp(-T / tau))
    scale = cam.membrane_photons_per_um2_s * T * bleach           # photons per um^2 in focus
    img = np.zeros((H, W), np.float32)
    sz = cam.sigma_z_um
    splat_in_focus(col, row, dz, f, p, sz, Z_CUT_SIGMAS * sz, sample_spacing_px(cam), scale, img)
    img = apply_psf(img, cam.psf, cam.lateral_sigma_um, cam.numerical_aperture,
                    cam.emission_wavelength_um, p, cam.immersion_index)
    if cam.sectioning == "widefield":
        cen, area = face_centroids_areas(v0, f0)
        ccol, crow = lab_to_pixel(cen[:, 0], cen[:, 1], (H, W), p, center_um)
        img += _haze(cam, ccol, crow, cen[:, 2] - focal_z_um, area, scale, (H, W))
    img += np.float32(cam.background_photons_per_px_s * T)
    return img


def render_frame(vertices_um, faces, camera: Camera | None = None, *, focal_z_um: float | None = None,
                 center_um: tuple[float, float] = (0.0, 0.0), rng: np.random.Generator | int | None = None,
                 elapsed_s: float = 0.0, return_noiseless: bool = False):
    """Synthetic camera frame (uint16, uint8 for 8-bit) of a membrane mesh in micrometres.

    vertices_um (N, 3), faces (M, 3) outward triangles; focal_z_um: focal plane (default: the
    mid-height of the mesh); center_um: lab (x, y) at the image centre; rng: Generator or seed;
    elapsed_s: illumination time before this exposure (photobleaching). With
    return_noiseless=True returns (frame, expected_adu) where expected_adu (float32) is the
    noise-free mean, offset + gain * (QE photons + dark), clipped at full well and max ADU.
    """
    cam = Camera() if camera is None else camera
    if not isinstance(cam, Camera):
        raise TypeError(f"camera: must be a stokestrap.Camera, got {type(cam).__name__}")
    photons = render_photons(vertices_um, faces, cam, focal_z_um=focal_z_um, center_um=center_um,
                             elapsed_s=elapsed_s)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    dark = cam.dark_e_per_px_s * cam.exposure_s
    if cam.noise == "auto" and not return_noiseless:
        return auto_frame(photons, gen, qe=cam.quantum_efficiency, dark_e=dark, read_noise_e=cam.read_noise_e,
                          gain=cam.gain_adu_per_e, offset=cam.offset_adu, full_well=cam.full_well_e,
                          max_adu=cam.max_adu)
    if cam.noise == "auto":
        frame = auto_frame(photons, gen, qe=cam.quantum_efficiency, dark_e=dark, read_noise_e=cam.read_noise_e,
                           gain=cam.gain_adu_per_e, offset=cam.offset_adu, full_well=cam.full_well_e,
                           max_adu=cam.max_adu)
    lam_e = expected_electrons(photons, cam.quantum_efficiency, dark)
    noiseless = None
    if return_noiseless:
        noiseless = np.clip(lam_e, 0, cam.full_well_e) * np.float32(cam.gain_adu_per_e)
        noiseless += np.float32(cam.offset_adu)
        np.clip(noiseless, 0, cam.max_adu, out=noiseless)
    if cam.noise != "auto":
        e = add_noise(lam_e, gen, cam.read_noise_e, cam.noise)
        frame = digitise(e, gain=cam.gain_adu_per_e, offset=cam.offset_adu, full_well=cam.full_well_e,
                         max_adu=cam.max_adu)
    return (frame, noiseless) if return_noiseless else frame
