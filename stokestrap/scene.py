"""A virtual experiment's scene: which vesicle, fluid, flow protocol, device, controller,
imaging and effects to simulate. Loaded from TOML (``Scene.from_toml``) or a dict and fully
validated (``config``): every unknown key, wrong type and out-of-range value is reported at
once, each naming the key and what is allowed; ``scene_schema()`` is the JSON Schema. SI
units (with the unit in the key name) except the dimensionless groups Ca, De, nu, lambda.

Only what a scene names is built (see ``experiment``): ``vesicle.model = "tracer"`` never
imports the BI solver, ``imaging.mode = "off"`` never renders, ``device.regulators = "ideal"``
skips the regulator dynamics.
"""
from __future__ import annotations

import tomllib
from dataclasses import field
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import Field, ValidationInfo, field_validator

from bisolver import LEVEL_RANGE, NU_RANGE

from . import constants as C
from .config import ConfigError, Overrides, Problem, construct, json_schema, load, show, spec, table, to_dict
from .control.mpc import MPCConfig
from .control.pi import PIConfig
from .device.crossslot import CrossSlot

VesicleModel = Literal["tracer", "rigid", "quasi-spherical", "bi", "droplet"]
VESICLE_MODELS = get_args(VesicleModel)


def particle_label(model: str) -> str:
    """What a summary line calls the scene's particle: "droplet", or "<model> vesicle"."""
    return "droplet" if model == "droplet" else f"{model} vesicle"


MAX_SAVED_FRAMES_BYTES = 2 ** 31    # imaging.save_frames keeps the frames in memory until the run ends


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


@table
class VesicleConfig:
    """The vesicle: its model and its size and shape."""

    model: VesicleModel = spec("tracer", doc="tracer point | rigid sphere | quasi-spherical l=2 theory | "
                                             "full boundary integral | clean droplet (boundary integral; "
                                             "fluid.interfacial_tension_mN_per_m; nu and shape are not used)")
    radius_um: float = spec(10.0, lo=1.0, hi=50.0, unit="um", doc="equivalent radius a = sqrt(A / 4 pi)")
    nu: float = spec(0.9, lo=NU_RANGE[0], hi=NU_RANGE[1], doc="reduced volume (bisolver.NU_RANGE)")
    lam: float = spec(1.0, lo=0.01, hi=100.0, doc="viscosity ratio mu_in / mu_out")
    level: int = spec(3, lo=LEVEL_RANGE[0], hi=LEVEL_RANGE[1],
                      doc="mesh level of the BI model and of rendered meshes (bisolver.LEVEL_RANGE)")
    shape: Literal["prolate", "oblate", "sphere"] = spec("prolate", doc="initial shape")
    tol: float = spec(2e-4, lo=1e-6, hi=1e-2, unit="a",
                      doc="BI step tolerance: local error per step in units of a (cost and accuracy: docs/accuracy.md)")
    solver: Literal["default", "strong-flow"] = spec(
        "default", doc="BI model: 'strong-flow' is bisolver's strong-flow recipe, the mesh following the shape with "
                       "the safeguards that carry Ca 300-1000 (docs/solver.md, 'Strong-flow recipe'; measured with "
                       "tol = 1e-3)")
    x0_um: float = spec(0.0, lo=-200.0, hi=200.0, unit="um", doc="initial x offset from the stagnation point")
    y0_um: float = spec(0.0, lo=-200.0, hi=200.0, unit="um", doc="initial y offset")

    def __post_init__(self) -> None:
        if self.shape == "sphere" and self.nu != 1.0:
            raise ValueError(f"shape: 'sphere' needs nu = 1, got nu = {self.nu}")
        if self.solver != "default" and self.model != "bi":
            raise ValueError(f"solver: {self.solver!r} is for the boundary-integral model (model = \"bi\"), "
                             f"got model = {self.model!r}")
        if self.model == "quasi-spherical" and self.nu >= 1.0:
            raise ValueError("nu: must be < 1 for the quasi-spherical model (a sphere has no l = 2 modes)")


@table
class FluidConfig:
    """Fluid and membrane constants (paper: DOPC, 22 C, glycerol-sucrose)."""

    viscosity_pa_s: float = spec(C.MU_OUT_PA_S, lo=1e-4, hi=10.0, unit="Pa s", doc="viscosity of the outer fluid")
    temperature_c: float = spec(22.0, lo=0.0, hi=60.0, unit="C")
    kappa_kt: float = spec(22.3, lo=1.0, hi=200.0, unit="k_B T", doc="bending modulus")
    interfacial_tension_mN_per_m: float = spec(0.01, lo=1e-5, hi=100.0, unit="mN/m",
                                               doc="interfacial tension gamma of a droplet (vesicle.model = "
                                                   "\"droplet\"; 0.01 mN/m: an aqueous two-phase system)")


@table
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
            raise ValueError("give either eps0_per_s and period_s, or Ca and De, not both")
        if not (all(si) or all(nd)):
            raise ValueError("missing value: give eps0_per_s and period_s (SI), or Ca and De")


@table(repr=False)
class CrossSlotSettings(Overrides):
    """[device.crossslot]: geometry and calibration of stokestrap.CrossSlot (None: its default;
    the viscosity is fluid.viscosity_pa_s). CrossSlot checks the values."""

    width_m: float | None = None
    depth_m: float | None = None
    arm_length_m: float | None = None
    tubing_length_m: float | None = None
    tubing_radius_m: float | None = None
    calibration_step_pa: float | None = None
    calibration_viscosity_pa_s: float | None = None
    calibration_strain_per_s: float | None = None
    translation_factor: float | None = None


@table
class DeviceConfig:
    """Cross-slot device and its pressure regulators."""

    regulators: Literal["lagged", "ideal"] = spec(
        "lagged", doc="lagged: fitted 20 ms rise / 300 ms settle dynamics; ideal: instant")
    pressure_noise_pa: float = spec(0.0, lo=0.0, hi=100.0, unit="Pa", doc="white noise on realised pressures")
    crossslot: CrossSlotSettings = spec(CrossSlotSettings(), doc="CrossSlot geometry and calibration")

    def __post_init__(self) -> None:
        construct("crossslot", CrossSlot, self.crossslot.given())     # its checks (the viscosity is the fluid's)


@table(repr=False)
class MPCSettings(Overrides):
    """[controller.settings] of the "mpc" controller: fields of stokestrap.control.mpc.MPCConfig
    (None: its default; weights per um^2, (1/s)^2, kPa^2, (um/s)^2). MPCConfig checks the values."""

    horizon: int | None = None
    w_pos: float | None = None
    w_eps: float | None = None
    w_du: float | None = None
    w_mean: float | None = None
    w_dU: float | None = None
    solver: str | None = None
    formulation: str | None = None
    target_um: tuple[float, float] | None = None


@table(repr=False)
class PISettings(Overrides):
    """[controller.settings] of the "pi" controller: fields of stokestrap.control.pi.PIConfig
    (None: its default). PIConfig checks the values."""

    k_p_per_s: float | None = None
    k_i_per_s2: float | None = None
    lead_s: float | None = None


CONTROLLER_SETTINGS = {"mpc": (MPCSettings, MPCConfig), "pi": (PISettings, PIConfig)}   # type -> table, settings


def controller_settings(controller: str, settings: Any) -> MPCConfig | PIConfig | None:
    """The typed settings of ``controller`` from a table (or None: the defaults): an MPCConfig for
    "mpc", a PIConfig for "pi", None for "none" (which takes none). A ConfigError lists every
    problem of the table, keys relative to it."""
    if controller == "none":
        if settings:
            raise ConfigError(f": the 'none' controller (feedforward only) takes no settings, got {show(settings)}")
        return None
    overrides, cls = CONTROLLER_SETTINGS[controller]
    if settings is None:
        return cls()
    if isinstance(settings, cls):
        return settings
    if not isinstance(settings, dict):
        raise ConfigError(f": a {type(settings).__name__} does not configure the {controller!r} controller "
                          f"(expected a table of {cls.__name__} fields)")
    return construct("", cls, load(overrides, settings).given())


@table
class ControllerConfig:
    """Trap controller: its type, control period, and its own settings (typed by the type)."""

    type: Literal["mpc", "pi", "none"] = spec("mpc", doc="model-predictive, proportional-integral or feedforward only")
    period_s: float = spec(0.030, lo=0.001, hi=1.0, unit="s", doc="control cycle")
    settings: MPCConfig | PIConfig | None = Field(
        None, validate_default=True,       # (None: the type's defaults)
        description="mpc: MPCConfig fields (horizon, weights, solver); pi: PIConfig fields (gains, lead); "
                    "none: nothing")

    @field_validator("settings", mode="wrap")
    @classmethod
    def _typed_by_type(cls, value: Any, handler: Any, info: ValidationInfo) -> MPCConfig | PIConfig | None:
        if "type" not in info.data:          # a bad type is reported as such; its settings cannot be typed
            return None
        return controller_settings(info.data["type"], value)


@table(repr=False)
class CameraSettings(Overrides):
    """[imaging.camera]: fields of stokestrap.Camera (None: its default). Camera checks the values
    when imaging is rendered (a scene without imaging never imports it)."""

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


@table
class ImagingConfig:
    """What the camera sees, and whether the loop measures from frames."""

    mode: Literal["off", "rendered"] = spec(
        "off", doc="off: the controller sees the true position + noise; rendered: frames -> measure")
    frame_every: int = spec(1, lo=1, hi=1000, doc="render every n-th control period")
    save_frames: bool = spec(False, doc="keep rendered frames in the output file")
    camera: CameraSettings = spec(CameraSettings(), doc="Camera fields (pixel size, NA, noise, ...)")

    def __post_init__(self) -> None:
        if self.mode == "rendered":
            from .camera import Camera
            construct("camera", Camera, self.camera.given())


@table
class EffectsConfig:
    """Optional physical effects."""

    brownian: bool = spec(True, doc="Stokes-Einstein translational diffusion of the centre")
    centroid_noise_um: float = spec(0.02, lo=0.0, hi=5.0, unit="um",
                                    doc="measurement noise when imaging is off")
    photobleaching: bool = spec(False, doc="fluorescence decays with exposure (rendered imaging only)")
    out_of_plane_drift_um_per_s: float = spec(0.0, lo=-10.0, hi=10.0, unit="um/s",
                                              doc="slow z drift of the vesicle relative to the focal plane")
    thermal: bool = spec(False, doc="thermal shape fluctuations (quasi-spherical model; tension from the excess "
                                    "area of nu and kappa; docs/flicker.md)")


@table
class OutputConfig:
    """What the record keeps, and its random seed."""

    seed: int = spec(0, lo=0, hi=2 ** 32 - 1, doc="random seed")
    shapes_every_s: float = spec(0.0, lo=0.0, hi=100.0, unit="s", doc="keep BI shapes this often (0: never)")


@table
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
        """The checks across sections (each section's own keys are valid by now)."""
        problems = []
        if self.controller.period_s > self.period_s / 10:
            problems.append(Problem(("controller", "period_s"), f" = {self.controller.period_s} s is too long for the "
                                    f"LAOE period {self.period_s:.3g} s: allowed at most period/10 = "
                                    f"{self.period_s / 10:.3g} s (ten control updates per cycle)"))
        if self.effects.thermal and self.vesicle.model != "quasi-spherical":
            problems.append(Problem(("effects", "thermal"), f" = true needs vesicle.model = \"quasi-spherical\" (the "
                                    f"fluctuating quasi-spherical theory), got model = \"{self.vesicle.model}\""))
        problems += self._check_sizes()
        if problems:
            raise ConfigError(problems)

    def _check_sizes(self) -> list[Problem]:
        """The problems of a run whose records cannot fit in memory (README: sizes), refused up front."""
        from .trap import DT_SIM_S, MAX_FINE_STEPS
        problems = []
        fine = self.duration_s / DT_SIM_S
        if fine > MAX_FINE_STEPS:
            problems.append(Problem(("protocol",), f": {self.duration_s:.4g} s of experiment (equilibration_s + "
                                    f"cycles x period) is {fine:.3g} plant steps of {DT_SIM_S * 1e3:g} ms, more than "
                                    f"the {MAX_FINE_STEPS:.0e} whose records fit in memory: allowed at most "
                                    f"{MAX_FINE_STEPS * DT_SIM_S:.4g} s"))
        if self.imaging.mode == "rendered" and self.imaging.save_frames:
            from .camera import Camera
            cam = Camera(**self.imaging.camera.given())
            n = self.duration_s / (self.controller.period_s * self.imaging.frame_every)
            nbytes = n * cam.shape[0] * cam.shape[1] * (1 if cam.bit_depth <= 8 else 2)
            if nbytes > MAX_SAVED_FRAMES_BYTES:
                problems.append(Problem(("imaging", "save_frames"), f": {n:.0f} frames of {cam.shape[0]} x "
                                        f"{cam.shape[1]} px are {nbytes / 2 ** 30:.3g} GiB, more than the "
                                        f"{MAX_SAVED_FRAMES_BYTES / 2 ** 30:g} GiB kept in memory: raise "
                                        f"imaging.frame_every, shrink imaging.camera.shape or shorten the protocol"))
        return problems

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict[str, Any], name: str = "scene") -> "Scene":
        """Scene from a nested dict with the sections of the TOML file (a ConfigError lists every
        problem)."""
        if not isinstance(data, dict):
            raise ConfigError("a scene must be a table of sections")
        data = dict(data)
        data["name"] = str(data.pop("name", name))
        return load(cls, data)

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
        """mu a^3 / kappa: one vesicle solver time unit in seconds."""
        return C.bending_time_s(self.radius_m, self.fluid.viscosity_pa_s, self.kappa_j)

    @property
    def time_unit_s(self) -> float:
        """One solver time unit in seconds: mu a / gamma for a droplet, mu a^3 / kappa otherwise;
        Ca and De of the scene are in this unit (a droplet's Ca is mu eps0 a / gamma)."""
        if self.vesicle.model == "droplet":
            return self.fluid.viscosity_pa_s * self.radius_m / (self.fluid.interfacial_tension_mN_per_m * 1e-3)
        return self.bending_time_s

    @property
    def eps0_per_s(self) -> float:
        p = self.protocol
        return p.eps0_per_s if p.eps0_per_s is not None else p.Ca / self.time_unit_s

    @property
    def period_s(self) -> float:
        p = self.protocol
        return p.period_s if p.period_s is not None else self.time_unit_s / p.De

    @property
    def Ca(self) -> float:
        return self.eps0_per_s * self.time_unit_s

    @property
    def De(self) -> float:
        return self.time_unit_s / self.period_s

    @property
    def duration_s(self) -> float:
        """Equilibration plus the LAOE cycles."""
        return self.protocol.equilibration_s + self.protocol.cycles * self.period_s

    def needs(self) -> dict[str, bool]:
        """The components this scene calls for (nothing else is built)."""
        return {
            "shape_solver": self.vesicle.model in ("bi", "droplet"),
            "shape_model": self.vesicle.model in ("bi", "quasi-spherical", "droplet"),
            "rendering": self.imaging.mode == "rendered",
            "regulator_dynamics": self.device.regulators == "lagged",
            "controller": self.controller.type != "none",
            "brownian": self.effects.brownian,
            "photobleaching": self.effects.photobleaching and self.imaging.mode == "rendered",
            "out_of_plane_drift": self.effects.out_of_plane_drift_um_per_s != 0.0,
            "thermal_fluctuations": self.effects.thermal,
        }


def scene_schema() -> dict[str, Any]:
    """The JSON Schema of a scene file: its sections and keys, with their types, ranges, units,
    choices and defaults (``stokestrap scene --schema``)."""
    return json_schema(Scene)
