"""A synthetic flicker stack: a thermally fluctuating vesicle at rest, imaged by the camera.

The vesicle is quasi-spherical, r = R (1 + sum_{l=2..l_max} u_lm Y_lm), its modes the exact
Ornstein-Uhlenbeck processes of bisolver.ThermalModes (equipartition kT / E_l, relaxation
Gamma_l kappa / (mu R^3)). Every frame is the membrane averaged over the exposure: the
modes' time average over exposure_ms, sampled jointly with their end values, then rendered
once (the image of a ring that moves by much less than the PSF during an exposure is, to
first order, the image of its mean position), with the camera's PSF, pixels and noise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Iterable

import numpy as np

from ..constants import K_BOLTZMANN_J_PER_K, MU_OUT_PA_S, TEMPERATURE_K
from .config import Camera
from .render import render_frame

MESH_SPACING_UM = 0.125   # rendered mesh's vertex spacing at the equator (the piecewise-linear
                          # surface damps a mode of wavelength L by about sinc^2(pi h / L) in power)


@dataclass(frozen=True)
class FlickerTruth:
    """What the synthetic stack was made with (SI, and sigma_bar = sigma R^2 / kappa)."""

    kappa_kT: float
    sigma_bar: float
    sigma_N_per_m: float
    radius_um: float
    exposure_ms: float
    frame_interval_s: float
    viscosity_pa_s: float
    temperature_K: float
    l_max: int
    section_sigma_um: float      # the camera's axial and lateral sigmas:
    psf_sigma_um: float          # what stokestrap.flicker is told


def synthetic_flicker_stack(n_frames: int = 200, *, radius_um: float = 8.0, kappa_kT: float = 22.3,
                            sigma_bar: float = 50.0, exposure_ms: float = 10.0, frame_interval_s: float = 2.0,
                            camera: Camera | None = None, viscosity_pa_s: float = MU_OUT_PA_S,
                            temperature_K: float = TEMPERATURE_K, lam: float = 1.0, l_max: int = 64,
                            seed: int | None = 0,
                            progress: Callable[[Iterable], Iterable] | None = None) -> tuple[np.ndarray, FlickerTruth]:
    """(frames (n, H, W), FlickerTruth) of a fluctuating vesicle centred in the field, focused on its equator.

    camera: the stokestrap.Camera (its exposure is set to exposure_ms; default: a confocal camera
    of 160 x 160 px at 0.16 um); frame_interval_s: time between frame starts (>= the exposure).
    """
    for name, value, lo, hi in (("n_frames", n_frames, 1, 100000), ("radius_um", radius_um, 1.0, 50.0),
                                ("kappa_kT", kappa_kT, 1.0, 1000.0), ("exposure_ms", exposure_ms, 0.1, 1000.0),
                                ("frame_interval_s", frame_interval_s, 1e-4, 1e4), ("l_max", l_max, 4, 128)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{name}: must be in [{lo:g}, {hi:g}], got {value!r}")
    if not sigma_bar > -6.0:
        raise ValueError(f"sigma_bar: must be > -6 (the l = 2 modes are unstable below), got {sigma_bar!r}")
    if frame_interval_s < exposure_ms * 1e-3:
        raise ValueError(f"frame_interval_s: must be at least the exposure ({exposure_ms * 1e-3:g} s), "
                         f"got {frame_interval_s!r}")
    import bisolver
    cam = camera if camera is not None else Camera(shape=(160, 160), sectioning="confocal")
    cam = replace(cam, exposure_s=exposure_ms * 1e-3)      # fewer photons in shorter exposures
    kT_J = K_BOLTZMANN_J_PER_K * temperature_K
    R_m = radius_um * 1e-6
    t_unit_s = viscosity_pa_s * R_m ** 3 / (kappa_kT * kT_J)          # mu R^3 / kappa
    # rings every <= MESH_SPACING_UM at the equator, and the harmonics resolved around it
    n_phi = max(2 * l_max + 2, int(2 ** math.ceil(math.log2(2 * math.pi * radius_um / MESH_SPACING_UM))))
    grid = bisolver.SphericalGrid(l_max=l_max, n_theta=max(64, n_phi // 2), n_phi=n_phi)
    modes = bisolver.ThermalModes(grid.l, sigma_bar, 1.0 / kappa_kT, lam, rng=np.random.default_rng(seed))
    rng = np.random.default_rng(None if seed is None else seed + 1)
    tau = exposure_ms * 1e-3 / t_unit_s
    gap = (frame_interval_s - exposure_ms * 1e-3) / t_unit_s
    frames = np.empty((n_frames, *cam.shape), np.uint16 if cam.bit_depth > 8 else np.uint8)
    it = range(n_frames) if progress is None else progress(range(n_frames))
    for k in it:
        u = modes.exposure_mean(tau)
        v, f = grid.mesh(1.0 + grid.ring_radius(u))
        frames[k] = render_frame(v * radius_um, f, cam, focal_z_um=0.0, rng=rng)
        modes.advance(gap)
    truth = FlickerTruth(kappa_kT=kappa_kT, sigma_bar=sigma_bar,
                         sigma_N_per_m=sigma_bar * kappa_kT * kT_J / R_m ** 2, radius_um=radius_um,
                         exposure_ms=exposure_ms, frame_interval_s=frame_interval_s,
                         viscosity_pa_s=viscosity_pa_s, temperature_K=temperature_K, l_max=l_max,
                         section_sigma_um=cam.sigma_z_um, psf_sigma_um=cam.lateral_sigma_um)
    return frames, truth
