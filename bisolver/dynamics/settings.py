"""Numerical settings of a run (``SolverSettings``), non-dimensional; every field is stored as
an HDF5 attribute of the run (``solver_<name>``). Measurements behind the defaults:
docs/solver.md.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..bie.layer_potentials import QuadratureConfig
from ..surface.remesh import RemeshSettings

SCHEMES = ("semi-implicit", "explicit", "sbdf2")
FIRST_DT_SCALE = 1e-4   # default first step: FIRST_DT_SCALE / (1 + Ca), before the error control takes over

# The strong-flow recipe (SolverSettings.strong_flow, bisolver run --strong-flow): each entry is one of the
# safeguards of docs/solver.md ("Conservation bound", "Step ceiling", "Angle guard", "Order drop"); together
# they carry Ca 300 and 1000 at lambda 1 and Ca 300 at lambda 0.1 and 10 over three cycles ("Strong-flow recipe").
STRONG_FLOW: dict[str, Any] = dict(remesh=True, tol=1e-3, conservation_tol=1e-4, step_ceiling=0.9, order_drop_after=2)
# the remesher's part: the size field checked every step, the angle guard, and a coarser smallest edge and a
# vertex cap (lambda 10's creases otherwise drive dt to 1e-6 at edges of 0.02)
STRONG_FLOW_REMESH: dict[str, Any] = dict(resolution_every=1, step_angle_guard_deg=15.0, min_edge=0.04,
                                          max_vertices=1500)


@dataclass
class SolverSettings:
    """All numerical settings of a run (lengths in a, time in mu_out a^3 / kappa).

    scheme: "sbdf2" (second-order semi-implicit BDF, variable step), "semi-implicit" (Euler, bending implicit) or "explicit" (Euler).
    implicit_factor: alpha >= 1 in f_b(X + dt u) ~ f_b(X) + alpha dt B u; None: 2 for sbdf2, 1 for the Euler schemes.
    bending_force: "fit" (pointwise-convergent curvature fits) or "variational" (exact gradient of the discrete energy).
    fit_ridge: ridge on the degree-4 coefficients of the fit of H that gives Delta_s H (0: plain fits).
    tol: local error per step, largest normal displacement error (units of a); adaptive runs only.
    conservation_tol: an adaptive step whose relative area or volume change before the projection exceeds
        this is retried shorter (the linearised constraints leave a change of second order in dt, largest
        and of lower order right after a remesh); None (default): no bound (docs/solver.md, "Conservation bound").
    step_ceiling: after a step rejected by its error estimate, later steps are held below this fraction of
        the rejected dt, a bound that rises by STEP_CEILING_RISE per accepted step (``step_loop``) and that a
        remesh lifts; None (default): no bound. At a stability limit the error estimate sees the unstable
        mode only once it has grown, so the step controller overshoots and rejects in cycles
        (docs/solver.md, "Step ceiling").
    order_drop_after: sbdf2: after this many error rejections of one step, the step is retried as
        semi-implicit Euler, and the error estimate starts again after it (as after a remesh); None
        (default): never. A stiff mode that a long step damps and a short one does not makes sbdf2's
        estimate, whose constant grows as 1/(6w) for w = dt/dt_prev -> 0, reject in cascades (lambda 10
        under compression; docs/solver.md, "Order drop").
    dt_initial: first step (None: FIRST_DT_SCALE / (1 + Ca)); with adaptive=False, every step.
    dt_min, dt_max: bounds of the step.
    min_angle_stop_deg: stop with SimulationError when a triangle angle falls below this (0: never).
    adaptive: error-controlled dt (False: every step is dt_initial).
    mesh_motion: vertices move with the membrane velocity u ("material") or with (u . n) n only ("normal").
    relax_rate: tangential mesh relaxation, a fraction relax_rate dt (1 + |E|) per step (at most 1/2).
    deflate: Wielandt deflation of the double layer (lam != 1).
    gmres_rtol: GMRES tolerance of the lam != 1 solve (1e-7: D within 2e-8 of 1e-9's, 14 % less per step;
        docs/solver.md, "lam != 1").
    n_duffy, near_levels, near_factor, mid_factor: quadrature zones (``bie.layer_potentials.QuadratureConfig``).
    checkpoint_every: steps between HDF5 checkpoints (resume points).
    refactor_every: most steps between LU factorisations (``bie.factorization``); must divide checkpoint_every.
    single_layer_dtype: storage of the dense single layer S, "float32" or "float64" (products sum in double).
    double_layer_dtype: storage of the dense double layer K (lam != 1), "float32" or "float64" (the same).
    remesh: the mesh follows the shape (``dynamics.remeshing``); False keeps the starting connectivity.
    remesh_options: when and how to remesh (``surface.remesh.RemeshSettings``).
    """

    scheme: str = "sbdf2"
    implicit_factor: float | None = None
    bending_force: str = "fit"
    fit_ridge: float = 0.0
    tol: float = 2e-4
    conservation_tol: float | None = None
    step_ceiling: float | None = None
    order_drop_after: int | None = None
    dt_initial: float | None = None
    dt_min: float = 1e-9
    dt_max: float = 0.05
    min_angle_stop_deg: float = 2.0
    adaptive: bool = True
    mesh_motion: str = "material"
    relax_rate: float = 2.0
    deflate: bool = True
    gmres_rtol: float = 1e-7
    n_duffy: int = 6
    near_levels: int = 0
    near_factor: float = 1.5
    mid_factor: float = 3.0
    checkpoint_every: int = 25
    refactor_every: int = 25
    single_layer_dtype: str = "float32"
    double_layer_dtype: str = "float32"
    remesh: bool = False
    remesh_options: RemeshSettings = field(default_factory=RemeshSettings)

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        if self.mesh_motion not in ("normal", "material"):
            raise ValueError(f"mesh_motion must be 'normal' or 'material', got {self.mesh_motion!r}")
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be a positive number, got {self.tol}")
        if self.conservation_tol is not None and not (np.isfinite(self.conservation_tol) and self.conservation_tol > 0):
            raise ValueError(f"conservation_tol must be a positive number or None, got {self.conservation_tol}")
        if self.step_ceiling is not None and not (np.isfinite(self.step_ceiling) and 0 < self.step_ceiling <= 1):
            raise ValueError(f"step_ceiling must be in (0, 1] or None, got {self.step_ceiling}")
        if self.order_drop_after is not None and not (isinstance(self.order_drop_after, (int, np.integer))
                                                      and self.order_drop_after >= 1):
            raise ValueError(f"order_drop_after must be an integer >= 1 or None, got {self.order_drop_after!r}")
        if self.dt_initial is not None and not (np.isfinite(self.dt_initial) and self.dt_initial > 0):
            raise ValueError(f"dt must be a positive number, got {self.dt_initial}")
        if not 0 < self.dt_min <= self.dt_max:
            raise ValueError(f"need 0 < dt_min <= dt_max, got {self.dt_min}, {self.dt_max}")
        if self.dt_initial is not None and self.dt_initial < self.dt_min:
            raise ValueError(f"dt must be >= dt_min = {self.dt_min:g} (the smallest step the solver takes), "
                             f"got {self.dt_initial:g}")
        if self.bending_force not in ("fit", "variational"):
            raise ValueError(f"bending_force must be 'fit' or 'variational', got {self.bending_force!r}")
        if not (np.isfinite(self.fit_ridge) and 0.0 <= self.fit_ridge <= 1.0):
            raise ValueError(f"fit_ridge must be in [0, 1], got {self.fit_ridge}")
        if self.implicit_factor is not None and not (np.isfinite(self.implicit_factor) and self.implicit_factor >= 1.0):
            raise ValueError(f"implicit_factor must be >= 1, got {self.implicit_factor}")
        if not (np.isfinite(self.min_angle_stop_deg) and 0 <= self.min_angle_stop_deg < 60):
            raise ValueError(f"min_angle_stop_deg must be in [0, 60), got {self.min_angle_stop_deg}")
        if self.relax_rate < 0:
            raise ValueError(f"relax_rate must be >= 0, got {self.relax_rate}")
        if int(self.checkpoint_every) < 1:
            raise ValueError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if int(self.refactor_every) < 1 or int(self.checkpoint_every) % int(self.refactor_every):
            raise ValueError(f"refactor_every must be >= 1 and divide checkpoint_every ({self.checkpoint_every}), "
                             f"got {self.refactor_every}")
        for name in ("single_layer_dtype", "double_layer_dtype"):
            if getattr(self, name) not in ("float32", "float64"):
                raise ValueError(f"{name} must be 'float32' or 'float64', got {getattr(self, name)!r}")
        self.quadrature()  # validates the quadrature fields

    @classmethod
    def strong_flow(cls, **changes: Any) -> SolverSettings:
        """The strong-flow recipe: the settings that carry a vesicle through LAOE at Ca 300-1000 and
        lambda 0.1-10 (STRONG_FLOW and STRONG_FLOW_REMESH; measured in docs/solver.md, "Strong-flow
        recipe"). ``changes`` replace fields (``remesh_options`` whole)."""
        fields = {**STRONG_FLOW, "remesh_options": RemeshSettings(**STRONG_FLOW_REMESH), **changes}
        return cls(**fields)

    def alpha(self) -> float:
        """The implicit factor in use (``implicit_factor`` or the scheme's default)."""
        if self.implicit_factor is not None:
            return float(self.implicit_factor)
        return 2.0 if self.scheme == "sbdf2" else 1.0

    def quadrature(self) -> QuadratureConfig:
        """The quadrature zones of the layer potentials."""
        return QuadratureConfig(self.n_duffy, self.near_levels, self.near_factor, self.mid_factor)

    def first_dt(self, Ca: float = 0.0) -> float:
        """The first step: dt_initial, or FIRST_DT_SCALE / (1 + Ca) (Ca: the flow's strength, 0 if unknown)."""
        return self.dt_initial if self.dt_initial is not None else FIRST_DT_SCALE / (1.0 + Ca)

    def as_attrs(self) -> dict[str, Any]:
        """The settings as HDF5 attributes, ``solver_<field>`` (None as "None")."""
        return {f"solver_{k}": ("None" if v is None else json.dumps(v, sort_keys=True) if isinstance(v, dict) else v)
                for k, v in asdict(self).items()}
