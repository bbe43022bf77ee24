"""A virtual experiment's scene: which vesicle, fluid, flow protocol, device, controller,
imaging and effects to simulate. Loaded from TOML (``Scene.from_toml``) or a dict and fully
validated: unknown keys, missing values and out-of-range values are errors naming the key
and what is allowed. SI units (with the unit in the key name) except the dimensionless
groups Ca, De, nu, lambda.

Only what a scene names is built (see ``experiment``): ``vesicle.model = "tracer"`` never
imports the BI solver, ``imaging.mode = "off"`` never renders, ``device.regulators = "ideal"``
skips the regulator dynamics.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import constants as C
from .config import ConfigError, Overrides, build, construct, show, spec, to_dict, validate
from .control.mpc import MPCConfig
from .control.pi import PIConfig
from .device.crossslot import CrossSlot

VESICLE_MODELS = ("tracer", "rigid", "quasi-spherical", "bi")
MAX_SAVED_FRAMES_BYTES = 2 ** 31    # imaging.save_frames keeps the frames in memory until the run ends
CONTROLLER_SETTINGS = {"mpc": MPCConfig, "pi": PIConfig}     # controller type -> its settings ("none": none)


def read_toml(path: str | Path, what: str) -> tuple[dict[str, Any], str]:
    """(table, name) of a TOML file, every failure a ConfigError naming the file: missing, not a
    file, unreadable, not UTF-8 text, not TOML, nested too deeply. ``name`` is its ``name`` key
    (a string) or else the file's stem."""
    if not isinstance(path, (str, Path)) and not hasattr(path, "__fspath__"):
        raise TypeError(f"path: the {what} file must be a path, got {type(path).__name__}")
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} file not found: {str(path)[:300]}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the {what} file ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: the {what} file is not UTF-8 text (byte 0x{raw[exc.start]:02x} at "
                          f"position {exc.start}); TOML files are UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: the {what} file is not valid TOML: {str(exc)[:300]}") from None
    except RecursionError:
        raise ConfigError(f"{path}: the {what} file has values nested too deeply (arrays or inline tables inside "
                          f"each other)") from None
    name = data.get("name", path.stem)
    return data, (name if isinstance(name, str) else path.stem)


@dataclass
class VesicleConfig:
    """The vesicle: its model and its size and shape."""

    model: str = spec("tracer", choices=VESICLE_MODELS,
                      doc="tracer point | rigid sphere | quasi-spherical l=2 theory | full boundary integral")
    radius_um: float = spec(10.0, lo=1.0, hi=50.0, unit="um", doc="equivalent radius a = sqrt(A / 4 pi)")
    nu: float = spec(0.9, lo=0.55, hi=1.0, lo_open=False, unit="", doc="reduced volume")
    lam: float = spec(1.0, lo=0.01, hi=100.0, doc="viscosity ratio mu_in / mu_out")
    level: int = spec(3, lo=1, hi=5, doc="mesh level of the BI model (and of rendered meshes)")
    shape: str = spec("prolate", choices=("prolate", "oblate", "sphere"), doc="initial shape")
    tol: float = spec(2e-4, lo=1e-6, hi=1e-2, unit="a",
                      doc="BI step tolerance: local error per step in units of a (cost and accuracy: docs/accuracy.md)")
    x0_um: float = spec(0.0, lo=-200.0, hi=200.0, unit="um", doc="initial x offset from the stagnation point")
    y0_um: float = spec(0.0, lo=-200.0, hi=200.0, unit="um", doc="initial y offset")


@dataclass
class FluidConfig:
    """Fluid and membrane constants (paper: DOPC, 22 C, glycerol-sucrose)."""

    viscosity_pa_s: float = spec(C.MU_OUT_PA_S, lo=1e-4, hi=10.0, unit="Pa s")
    temperature_c: float = spec(22.0, lo=0.0, hi=60.0, unit="C")
    kappa_kt: float = spec(22.3, lo=1.0, hi=200.0, unit="k_B T", doc="bending modulus")


@dataclass
class ProtocolConfig:
    """Flow protocol: equilibration at zero flow, then LAOE cycles.

    Give either (eps0_per_s, period_s) or (Ca, De); the other pair follows from the radius,
    the viscosity and kappa: Ca = mu eps0 a^3 / kappa, De = mu a^3 / (kappa T).
    """

    eps0_per_s: float | None = spec(None, lo=0.0, hi=50.0, lo_open=True, unit="1/s", doc="strain-rate amplitude")
    period_s: float | None = spec(None, lo=0.1, hi=600.0, unit="s", doc="LAOE period T")
    Ca: float | None = spec(None, lo=0.0, hi=1e4, lo_open=True, doc="capillary number")
    De: float | None = spec(None, lo=0.0, hi=1e4, lo_open=True, doc="Deborah number")
    cycles: float = spec(2.0, lo=0.25, hi=100.0, doc="LAOE cycles after equilibration")
    equilibration_s: float = spec(10.0, lo=0.0, hi=600.0, unit="s", doc="zero-flow trapping before LAOE")

    def __post_init__(self) -> None:
        si = (self.eps0_per_s is not None, self.period_s is not None)
        nd = (self.Ca is not None, self.De is not None)
        if any(si) and any(nd):
            raise ConfigError("protocol: give either eps0_per_s and period_s, or Ca and De, not both")
        if not (all(si) or all(nd)):
            raise ConfigError("protocol: missing value: give eps0_per_s and period_s (SI), or Ca and De")


@dataclass(repr=False)
class CrossSlotSettings(Overrides):
    """[device.crossslot]: geometry and calibration of stokestrap.CrossSlot (None: its default;
    the viscosity is fluid.viscosity_pa_s). CrossSlot checks the values (Scene does at load)."""

    width_m: float | None = None
    depth_m: float | None = None
    arm_length_m: float | None = None
    tubing_length_m: float | None = None
    tubing_radius_m: float | None = None
    calibration_step_pa: float | None = None
    calibration_viscosity_pa_s: float | None = None
    calibration_strain_per_s: float | None = None
    translation_factor: float | None = None


@dataclass
class DeviceConfig:
    """Cross-slot device and its pressure regulators."""

    regulators: str = spec("lagged", choices=("lagged", "ideal"),
                           doc="lagged: fitted 20 ms rise / 300 ms settle dynamics; ideal: instant")
    pressure_noise_pa: float = spec(0.0, lo=0.0, hi=100.0, unit="Pa", doc="white noise on realised pressures")
    crossslot: CrossSlotSettings = spec(CrossSlotSettings(), doc="CrossSlot geometry and calibration")


def controller_settings(controller: str, settings: Any) -> MPCConfig | PIConfig | None:
    """The typed settings of ``controller`` from a table (or None: the defaults): an MPCConfig for
    "mpc", a PIConfig for "pi", None for "none" (which takes none)."""
    path = "controller.settings"
    if controller == "none":
        if settings:
            raise ConfigError(f"{path}: the 'none' controller (feedforward only) takes no settings, got {settings!r}")
        return None
    cls = CONTROLLER_SETTINGS[controller]
    if settings is None:
        return cls()
    if isinstance(settings, cls):
        return settings
    if isinstance(settings, dict):
        return build(cls, settings, path)
    raise ConfigError(f"{path}: a {type(settings).__name__} does not configure the {controller!r} controller "
                      f"(expected a table of {cls.__name__} fields)")


@dataclass
class ControllerConfig:
    """Trap controller: its type, control period, and its own settings (typed by the type)."""

    type: str = spec("mpc", choices=("mpc", "pi", "none"))
    period_s: float = spec(0.030, lo=0.001, hi=1.0, unit="s", doc="control cycle")
    settings: MPCConfig | PIConfig | None = spec(
        None, typed_by_owner=True,
        doc="mpc: MPCConfig fields (horizon, weights, solver); pi: PIConfig fields (gains, lead); none: nothing")

    def __post_init__(self) -> None:
        if self.type in CONTROLLER_SETTINGS or self.type == "none":   # another type: validate() names it
            self.settings = controller_settings(self.type, self.settings)


@dataclass(repr=False)
class CameraSettings(Overrides):
    """[imaging.camera]: fields of stokestrap.Camera (None: its default). Camera checks the values
    (Scene does at load when imaging is rendered, so that scenes without imaging never import it)."""

    shape: tuple[int, int] | None = None
    pixel_size_um: float | None = None
    numerical_aperture: float | None = None
    immersion_index: float | None = None
    emission_wavelength_um: float | None = None
    sectioning: str | None = None
    psf: str | None = None
    axial_sigma_um: float | None = None
    exposure_s: float | None = None
    membrane_photons_per_um2_s: float | None = None
    background_photons_per_px_s: float | None = None
    bleach_time_s: float | None = None
    quantum_efficiency: float | None = None
    dark_e_per_px_s: float | None = None
    read_noise_e: float | None = None
    gain_adu_per_e: float | None = None
    offset_adu: float | None = None
    bit_depth: int | None = None
    full_well_e: float | None = None
    noise: str | None = None
    mesh_subdivisions: int | None = None


@dataclass
class ImagingConfig:
    """What the camera sees, and whether the loop measures from frames."""

    mode: str = spec("off", choices=("off", "rendered"),
                     doc="off: the controller sees the true position + noise; rendered: frames -> measure")
    frame_every: int = spec(1, lo=1, hi=1000, doc="render every n-th control period")
    save_frames: bool = spec(False, doc="keep rendered frames in the output file")
    camera: CameraSettings = spec(CameraSettings(), doc="Camera fields (pixel size, NA, noise, ...)")


@dataclass
class EffectsConfig:
    """Optional physical effects."""

    brownian: bool = spec(True, doc="Stokes-Einstein translational diffusion of the centre")
    centroid_noise_um: float = spec(0.02, lo=0.0, hi=5.0, unit="um",
                                    doc="measurement noise when imaging is off")
    photobleaching: bool = spec(False, doc="fluorescence decays with exposure (rendered imaging only)")
    out_of_plane_drift_um_per_s: float = spec(0.0, lo=-10.0, hi=10.0, unit="um/s",
                                              doc="slow z drift of the vesicle relative to the focal plane")


@dataclass
class OutputConfig:
    seed: int = spec(0, lo=0, hi=2 ** 32 - 1, doc="random seed")
    shapes_every_s: float = spec(0.0, lo=0.0, hi=100.0, unit="s", doc="keep BI shapes this often (0: never)")


@dataclass
class Scene:
    """A complete virtual experiment. Build from TOML or a dict; every value is validated."""

    vesicle: VesicleConfig = field(default_factory=VesicleConfig)
    fluid: FluidConfig = field(default_factory=FluidConfig)
    protocol: ProtocolConfig = field(default_factory=lambda: ProtocolConfig(eps0_per_s=1.0, period_s=2.0))
    device: DeviceConfig = field(default_factory=DeviceConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    imaging: ImagingConfig = field(default_factory=ImagingConfig)
    effects: EffectsConfig = field(default_factory=EffectsConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    name: str = "scene"

    def __post_init__(self) -> None:
        validate(self, "")
        construct("device.crossslot", CrossSlot, {**self.device.crossslot.given(),
                                                  "viscosity_pa_s": self.fluid.viscosity_pa_s})
        if self.imaging.mode == "rendered":
            from .camera import Camera
            construct("imaging.camera", Camera, self.imaging.camera.given())
        if self.vesicle.shape == "sphere" and self.vesicle.nu != 1.0:
            raise ConfigError(f"vesicle.shape = 'sphere' needs vesicle.nu = 1, got {self.vesicle.nu}")
        if self.vesicle.model == "quasi-spherical" and self.vesicle.nu >= 1.0:
            raise ConfigError("vesicle.nu must be < 1 for the quasi-spherical model (a sphere has no l = 2 modes)")
        if self.controller.period_s > self.period_s / 10:
            raise ConfigError(f"controller.period_s = {self.controller.period_s} s is too long for the LAOE period "
                              f"{self.period_s:.3g} s: allowed at most period/10 = {self.period_s / 10:.3g} s "
                              f"(ten control updates per cycle)")
        self._check_sizes()

    def _check_sizes(self) -> None:
        """Refuse up front a run whose records cannot fit in memory (README: sizes)."""
        from .trap import DT_SIM_S, MAX_FINE_STEPS
        fine = self.duration_s / DT_SIM_S
        if fine > MAX_FINE_STEPS:
            raise ConfigError(f"protocol: {self.duration_s:.4g} s of experiment (equilibration_s + cycles x period) "
                              f"is {fine:.3g} plant steps of {DT_SIM_S * 1e3:g} ms, more than the {MAX_FINE_STEPS:.0e} "
                              f"whose records fit in memory: allowed at most {MAX_FINE_STEPS * DT_SIM_S:.4g} s")
        if self.imaging.mode == "rendered" and self.imaging.save_frames:
            from .camera import Camera
            cam = Camera(**self.imaging.camera.given())
            n = self.duration_s / (self.controller.period_s * self.imaging.frame_every)
            nbytes = n * cam.shape[0] * cam.shape[1] * (1 if cam.bit_depth <= 8 else 2)
            if nbytes > MAX_SAVED_FRAMES_BYTES:
                raise ConfigError(f"imaging.save_frames: {n:.0f} frames of {cam.shape[0]} x {cam.shape[1]} px are "
                                  f"{nbytes / 2 ** 30:.3g} GiB, more than the {MAX_SAVED_FRAMES_BYTES / 2 ** 30:g} GiB "
                                  f"kept in memory: raise imaging.frame_every, shrink imaging.camera.shape or "
                                  f"shorten the protocol")

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict[str, Any], name: str = "scene") -> "Scene":
        """Scene from a nested dict with the sections of the TOML file."""
        if not isinstance(data, dict):
            raise ConfigError("a scene must be a table of sections")
        data = dict(data)
        name = str(data.pop("name", name))
        sections = {"vesicle": VesicleConfig, "fluid": FluidConfig, "protocol": ProtocolConfig,
                    "device": DeviceConfig, "controller": ControllerConfig, "imaging": ImagingConfig,
                    "effects": EffectsConfig, "output": OutputConfig}
        unknown = sorted(set(data) - set(sections), key=str)
        if unknown:
            raise ConfigError(f"unknown section [{show(unknown[0]).strip(chr(39))}]: allowed sections are "
                              f"{', '.join(sections)}, name")
        kw = {k: build(cls_, data[k], k) for k, cls_ in sections.items() if k in data}
        return cls(name=name, **kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scene":
        """Scene from a TOML file (sections [vesicle], [fluid], [protocol], ...)."""
        return cls.from_dict(*read_toml(path, "scene"))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **{k: v for k, v in to_dict(self).items() if k != "name"}}

    # -- derived quantities (SI) ----------------------------------------------------------------
    @property
    def radius_m(self) -> float:
        return self.vesicle.radius_um * C.M_PER_UM

    @property
    def kappa_j(self) -> float:
        return self.fluid.kappa_kt * C.K_BOLTZMANN_J_PER_K * C.celsius_to_kelvin(self.fluid.temperature_c)

    @property
    def kt_j(self) -> float:
        return C.K_BOLTZMANN_J_PER_K * C.celsius_to_kelvin(self.fluid.temperature_c)

    @property
    def bending_time_s(self) -> float:
        """mu a^3 / kappa: one solver time unit in seconds."""
        return C.bending_time_s(self.radius_m, self.fluid.viscosity_pa_s, self.kappa_j)

    @property
    def eps0_per_s(self) -> float:
        p = self.protocol
        return p.eps0_per_s if p.eps0_per_s is not None else p.Ca / self.bending_time_s

    @property
    def period_s(self) -> float:
        p = self.protocol
        return p.period_s if p.period_s is not None else self.bending_time_s / p.De

    @property
    def Ca(self) -> float:
        return self.eps0_per_s * self.bending_time_s

    @property
    def De(self) -> float:
        return self.bending_time_s / self.period_s

    @property
    def duration_s(self) -> float:
        """Equilibration plus the LAOE cycles."""
        return self.protocol.equilibration_s + self.protocol.cycles * self.period_s

    def needs(self) -> dict[str, bool]:
        """The components this scene calls for (nothing else is built)."""
        return {
            "shape_solver": self.vesicle.model == "bi",
            "shape_model": self.vesicle.model in ("bi", "quasi-spherical"),
            "rendering": self.imaging.mode == "rendered",
            "regulator_dynamics": self.device.regulators == "lagged",
            "controller": self.controller.type != "none",
            "brownian": self.effects.brownian,
            "photobleaching": self.effects.photobleaching and self.imaging.mode == "rendered",
            "out_of_plane_drift": self.effects.out_of_plane_drift_um_per_s != 0.0,
        }
