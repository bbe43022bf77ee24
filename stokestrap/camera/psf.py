"""Lateral PSF kernels, pixel-integrated: Gaussian (sigma = 0.21 lambda/NA), scalar Airy, or the
vectorial model of Aguet et al. (Opt. Express 17, 6829, 2009) from the optional psfmodels
package (in-focus plane, sample index 1.33: water).

The renderer splats samples bilinearly (a tent kernel, variance 1/6 px^2) while true pixel
integration is a box (variance 1/12 px^2), so the Gaussian blur applied after splatting has
variance sigma_psf^2 - 1/12 px^2: splat + blur then has the second moment of PSF * pixel box.
"""
from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np
from scipy.special import j1


def gaussian_blur_sigma_px(sigma_um: float, pixel_um: float) -> float:
    """Blur sigma (px) to apply after bilinear splatting: sqrt(sigma^2/p^2 - 1/12), >= 0."""
    return math.sqrt(max((sigma_um / pixel_um) ** 2 - 1.0 / 12.0, 0.0))


@lru_cache(maxsize=16)
def airy_kernel(numerical_aperture: float, wavelength_um: float, pixel_um: float,
                supersample: int = 7) -> np.ndarray:
    """Pixel-integrated Airy intensity (2 J1(v)/v)^2, v = 2 pi NA r / lambda, normalised to sum 1.

    Extends to the fourth dark ring (v = 13.3); integrated over each pixel by supersampling.
    """
    r_max_um = 13.3 * wavelength_um / (2.0 * math.pi * numerical_aperture)
    half = max(2, int(math.ceil(r_max_um / pixel_um)))
    n = 2 * half + 1
    s = (np.arange(n * supersample) + 0.5) / supersample - n / 2.0     # px, centred
    xx, yy = np.meshgrid(s, s)
    v = 2.0 * math.pi * numerical_aperture * np.hypot(xx, yy) * pixel_um / wavelength_um
    with np.errstate(invalid="ignore", divide="ignore"):
        inten = np.where(v > 1e-9, (2.0 * j1(v) / v) ** 2, 1.0)
    k = inten.reshape(n, supersample, n, supersample).mean(axis=(1, 3))
    return (k / k.sum()).astype(np.float32)


def apply_psf(img: np.ndarray, psf: str, sigma_um: float, numerical_aperture: float,
              wavelength_um: float, pixel_um: float, immersion_index: float = 1.515) -> np.ndarray:
    """Blur a splatted float32 image with the lateral PSF (returns a new array)."""
    if psf == "gaussian":
        s = gaussian_blur_sigma_px(sigma_um, pixel_um)
        if s < 1e-3:
            return img.copy()
        return cv2.GaussianBlur(img, (0, 0), s, borderType=cv2.BORDER_CONSTANT)
    if psf == "airy":
        return cv2.filter2D(img, -1, airy_kernel(numerical_aperture, wavelength_um, pixel_um),
                            borderType=cv2.BORDER_CONSTANT)
    if psf == "vectorial":
        return cv2.filter2D(img, -1, vectorial_kernel(numerical_aperture, wavelength_um, pixel_um,
                                                      immersion_index), borderType=cv2.BORDER_CONSTANT)
    raise ValueError(f"psf: must be 'gaussian', 'airy' or 'vectorial', got {psf!r}")


@lru_cache(maxsize=16)
def vectorial_kernel(numerical_aperture: float, wavelength_um: float, pixel_um: float,
                     immersion_index: float, sample_index: float = 1.33) -> np.ndarray:
    """In-focus plane of the vectorial PSF (psfmodels), pixel-integrated (3x oversampled), sum 1."""
    try:
        import psfmodels
    except ImportError:
        raise ImportError("psf: 'vectorial' needs the optional psfmodels package "
                          "(pip install psfmodels, or stokestrap[psf])") from None
    r_max_um = 13.3 * wavelength_um / (2.0 * math.pi * numerical_aperture)
    half = max(2, int(math.ceil(r_max_um / pixel_um)))
    k = psfmodels.vectorial_psf(zv=0.0, nx=2 * half + 1, dxy=pixel_um, pz=0.0, wvl=wavelength_um,
                                params={"NA": numerical_aperture, "ni": immersion_index,
                                        "ni0": immersion_index, "ns": sample_index, "sf": 3},
                                normalize=False)
    k = np.asarray(k, dtype=np.float64).reshape(-1, 2 * half + 1, 2 * half + 1)[0]
    return (k / k.sum()).astype(np.float32)
