"""bisolver: 3D boundary-integral solver for a lipid vesicle in Stokes flow.

Non-dimensional throughout: lengths by a = sqrt(A / 4 pi), time by mu_out a^3 / kappa,
tension by kappa / a^2, traction by kappa / a^3. Public names are imported lazily so that
``import bisolver`` is cheap; see ``../shared/CONTRACT.md`` for the contract.
"""
from __future__ import annotations

from . import _openblas_env  # noqa: F401  (first: it must run before scipy loads OpenBLAS)
from ._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    # surface (issue 2)
    "Vesicle": "vesicle:Vesicle",
    "make_vesicle": "vesicle:make_vesicle",
    "icosphere": "mesh:icosphere",
    "refine_vesicle": "refine:refine_vesicle",
    # dynamics (issue 3)
    "LAOE": "flows:LAOE",
    "PlanarExtension": "flows:PlanarExtension",
    "LinearFlow": "flows:LinearFlow",
    "simulate": "dynamics:simulate",
    "SolverSettings": "dynamics:SolverSettings",
    "Stepper": "dynamics:Stepper",
    "Trajectory": "trajectory:Trajectory",
    "SimulationError": "mesh_quality:SimulationError",
    # analysis (issue 4)
    "classify_regime": "analysis.regimes:classify_regime",
    "fourier_modes": "analysis.fourier:fourier_modes",
    "QuasiSphericalVesicle": "analysis.quasispherical:QuasiSphericalVesicle",
    "paper_D": "analysis.quasispherical:paper_D",
    "phase_boundaries": "analysis.quasispherical:phase_boundaries",
    "settle_limit_cycle": "analysis.settle:settle_limit_cycle",
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
