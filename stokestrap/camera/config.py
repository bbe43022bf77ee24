"""Camera configuration: optics (PSF, optical sectioning), sensor and illumination, one dataclass.

Defaults describe a 100x / NA 1.3 oil objective on a 16 um-pixel EMCCD/sCMOS-class camera
(0.16 um object-space pixels) imaging DOPE-rhodamine (emission ~ 580 nm) at a 30 ms exposure,
the control period of the Stokes trap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

SECTIONING = ("widefield", "confocal")
PSF_MODELS = ("gaussian", "airy", "vectorial")
NOISE_MODELS = ("auto", "poisson", "gaussian", "none")


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Camera:
    """Optics + sensor of the fluorescence microscope.

    Lateral PSF: Gaussian with sigma = 0.21 lambda / NA (widefield; / sqrt 2 confocal), or the
    scalar Airy pattern (2 J1(v)/v)^2, v = 2 pi NA r / lambda, or the vectorial in-focus PSF of
    the optional psfmodels package (psf="vectorial"). Optical sectioning: membrane at
    defocus dz is weighted by exp(-dz^2 / 2 sigma_z^2), sigma_z = FWHM_z / 2.355 with
    FWHM_z = 2 lambda n / NA^2 (widefield) or 1.4 lambda n / NA^2 (confocal). In widefield the
    remaining fraction 1 - exp(...) of the light is not lost but spread as out-of-focus haze,
    a disc blur of radius |dz| tan(asin(NA/n)) approximated by a Gaussian of half that sigma.

    Signal: ``membrane_photons_per_um2_s`` detected photons per um^2 of in-focus membrane per
    second of illumination, times ``exp(-t_illum / bleach_time_s)`` (photobleaching); uniform
    background ``background_photons_per_px_s``. Sensor: electrons = Poisson(QE * photons)
    (+ dark), + Gaussian read noise, clipped at ``full_well_e``; ADU = offset + gain * e,
    rounded and clipped to [0, 2^bit_depth - 1]. The mesh is first refined by
    ``mesh_subdivisions`` point-normal midpoint subdivisions (camera.smooth), so that a coarse
    solver mesh is imaged as the smooth membrane it samples rather than as flat facets (by
    default once when the mean edge is longer than 0.8 um, whose chord sag at a 4 um tip radius
    is 0.02 um).
    """

    shape: tuple[int, int] = (512, 512)            # (rows H, columns W)
    pixel_size_um: float = 0.16                    # object-space pixel: 16 um / 100x
    numerical_aperture: float = 1.3
    immersion_index: float = 1.515                 # oil
    emission_wavelength_um: float = 0.58           # rhodamine
    sectioning: str = "widefield"                  # "widefield" | "confocal"
    psf: str = "gaussian"                          # "gaussian" | "airy" | "vectorial" (psfmodels)
    axial_sigma_um: float | None = None            # override sigma_z (um); None: from NA, n, lambda
    exposure_s: float = 0.030
    membrane_photons_per_um2_s: float = 1.5e6
    background_photons_per_px_s: float = 3.0e3
    bleach_time_s: float = 60.0                    # 1/e time of the dye under illumination
    quantum_efficiency: float = 0.7
    dark_e_per_px_s: float = 0.5
    read_noise_e: float = 1.6
    gain_adu_per_e: float = 0.5
    offset_adu: float = 100.0
    bit_depth: int = 16
    full_well_e: float = 30000.0
    noise: str = "auto"                            # "auto" | "poisson" | "gaussian" | "none"
    mesh_subdivisions: int | None = None           # PN midpoint subdivisions before rendering (0: facets;
                                                   # None: 1 when the mean edge exceeds 0.8 um)

    def __post_init__(self) -> None:
        try:
            ok = len(self.shape) == 2 and all(not isinstance(s, bool) and int(s) == s and 8 <= s <= 16384
                                              for s in self.shape)
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            from ..config import show
            raise ValueError(f"shape: must be (rows, cols) integers in [8, 16384], got {show(self.shape)}")
        for name in ("pixel_size_um", "numerical_aperture", "immersion_index",
                     "emission_wavelength_um", "exposure_s", "bleach_time_s",
                     "gain_adu_per_e", "full_well_e"):
            _check_positive(name, getattr(self, name))
        if self.numerical_aperture >= self.immersion_index:
            raise ValueError(f"numerical_aperture: must be < immersion_index ({self.immersion_index}), "
                             f"got {self.numerical_aperture}")
        for name in ("membrane_photons_per_um2_s", "background_photons_per_px_s",
                     "dark_e_per_px_s", "read_noise_e", "offset_adu"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if not 0 < self.quantum_efficiency <= 1:
            raise ValueError(f"quantum_efficiency: must be in (0, 1], got {self.quantum_efficiency}")
        if self.bit_depth not in (8, 10, 12, 14, 16):
            raise ValueError(f"bit_depth: must be one of 8, 10, 12, 14, 16, got {self.bit_depth}")
        if self.sectioning not in SECTIONING:
            raise ValueError(f"sectioning: must be one of {SECTIONING}, got {self.sectioning!r}")
        if self.psf not in PSF_MODELS:
            raise ValueError(f"psf: must be one of {PSF_MODELS}, got {self.psf!r}")
        if self.noise not in NOISE_MODELS:
            raise ValueError(f"noise: must be one of {NOISE_MODELS}, got {self.noise!r}")
        if self.mesh_subdivisions not in (None, 0, 1, 2):
            raise ValueError(f"mesh_subdivisions: must be None, 0, 1 or 2, got {self.mesh_subdivisions!r}")
        if self.axial_sigma_um is not None:
            _check_positive("axial_sigma_um", self.axial_sigma_um)

    @property
    def lateral_sigma_um(self) -> float:
        """Gaussian sigma of the lateral PSF, 0.21 lambda / NA (confocal: / sqrt 2), um."""
        s = 0.21 * self.emission_wavelength_um / self.numerical_aperture
        return s / math.sqrt(2.0) if self.sectioning == "confocal" else s

    @property
    def sigma_z_um(self) -> float:
        """Gaussian sigma of the optical-sectioning response, um."""
        if self.mesh_subdivisions not in (None, 0, 1, 2):
            raise ValueError(f"mesh_subdivisions: must be None, 0, 1 or 2, got {self.mesh_subdivisions!r}")
        if self.axial_sigma_um is not None:
            return float(self.axial_sigma_um)
        c = 2.0 if self.sectioning == "widefield" else 1.4
        fwhm = c * self.emission_wavelength_um * self.immersion_index / self.numerical_aperture ** 2
        return fwhm / (2.0 * math.sqrt(2.0 * math.log(2.0)))

    @property
    def haze_slope(self) -> float:
        """Out-of-focus blur sigma per um of defocus: tan(asin(NA/n)) / 2 (dimensionless)."""
        s = self.numerical_aperture / self.immersion_index
        return 0.5 * s / math.sqrt(1.0 - s * s)

    @property
    def max_adu(self) -> int:
        return 2 ** self.bit_depth - 1
