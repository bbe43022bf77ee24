"""Vesicle construction: spheroid meshes of a given reduced volume, relaxed to equilibrium.

Non-dimensional: a built vesicle has area 4 pi (lengths by a = sqrt(A/4 pi)).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..errors import short_repr
from . import geometry as geo
from .ade import ADE
from .equilibrium import relax as relax_to_equilibrium
from .mesh import MAX_LEVEL, icosphere
from .shapes import aspect_for_reduced_volume
from .vesicle import Vesicle

SHAPES = ("prolate", "oblate", "sphere")


def _check_args(nu: float, level: int, shape: str) -> None:
    if isinstance(shape, str) is False or shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {short_repr(shape)}")
    try:
        nu_f = float(nu)
    except (TypeError, ValueError, OverflowError, RecursionError):
        raise ValueError(f"nu must be a number in (0, 1], got {short_repr(nu)}") from None
    if not (0.0 < nu_f <= 1.0):
        raise ValueError(f"nu must be in (0, 1], got {short_repr(nu)}")
    if shape == "sphere" and nu_f != 1.0:
        raise ValueError(f"nu must be 1 for shape 'sphere', got {short_repr(nu)}")
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= int(level) <= MAX_LEVEL:
        raise ValueError(f"level must be an integer in 0..{MAX_LEVEL}, got {short_repr(level)}")


def spheroid_vesicle(nu: float, level: int = 3, shape: str = "prolate") -> Vesicle:
    """Affinely scaled icosphere: a spheroid mesh of area 4 pi and discrete reduced volume nu.

    "prolate": symmetry (long) axis x; "oblate": symmetry (short) axis z; "sphere": nu = 1.
    The aspect ratio starts from the analytic spheroid and is refined with brentq so that the
    mesh itself has reduced volume nu to rounding; then the mesh is scaled to area 4 pi.
    """
    _check_args(nu, level, shape)
    v0, f = icosphere(int(level))
    nu = float(nu)
    axis = 0 if shape == "prolate" else 2

    def build(s: float) -> np.ndarray:
        scale = np.ones(3)
        scale[axis] = s
        return v0 * scale

    if nu < 1.0:
        s0 = aspect_for_reduced_volume(nu, shape)
        g = lambda s: geo.reduced_volume(geo.total_area(build(s), f), geo.enclosed_volume(build(s), f)) - nu  # noqa: E731
        lo, hi = (1.0, 4.0 * s0 + 1.0) if shape == "prolate" else (0.25 * s0, 1.0)
        if g(lo) * g(hi) > 0:  # the coarsest meshes have nu < 1 already as a sphere
            raise ValueError(f"nu={nu} is not reachable on a level-{level} mesh (its sphere has nu="
                             f"{geo.reduced_volume(geo.total_area(v0, f), geo.enclosed_volume(v0, f)):.4f}); use a finer level")
        s = brentq(g, lo, hi, xtol=1e-15, rtol=1e-15)
        v = build(s)
    else:
        v = v0
    v = v * np.sqrt(4.0 * np.pi / geo.total_area(v, f))
    return Vesicle(v, f)


def make_vesicle(nu: float, level: int = 3, shape: str = "prolate", relax: bool = True,
                 relax_level: int | None = None, ade: ADE | None = None, **relax_options) -> Vesicle:
    """Vesicle mesh with area 4 pi and reduced volume nu; relaxed to equilibrium if ``relax``.

    nu in (0, 1]; level 0..6 (level 3: 642 vertices, 1280 triangles); shape "prolate" (long
    axis x), "oblate" (symmetry axis z, so D = 0) or "sphere" (nu must be 1). With
    ``relax=True`` the spheroid is relaxed to the no-flow equilibrium at fixed area and
    volume (``equilibrium.relax``; options such as tol, max_iter, progress pass through).
    ``relax_level`` > level: relaxed on that finer icosphere and sampled at the vertices of
    ``level`` (they are the first 10 4^level + 2 of every finer level), then restored to area
    4 pi and reduced volume nu: the finer mesh's equilibrium on the coarse mesh, not the
    coarse mesh's own. For remeshed runs from shapes the coarse mesh resolves badly: at level 3
    the nu = 0.64 prolate can relax to dimpled tips (mean curvature -7.3 at the poles; which of
    two minima it reaches depends on the machine's BLAS rounding), level 4 to H in [0.96, 2.09]
    (docs/solver.md, 'Tubular vesicles').
    ``ade``: the membrane's area-difference elasticity (``bisolver.ADE``), relaxed with it and
    carried into ``simulate``.
    """
    if ade is not None and not isinstance(ade, ADE):
        raise TypeError(f"ade must be a bisolver.ADE(alpha=..., delta_a0=...) or None, got {type(ade).__name__}")
    if relax_level is None or int(relax_level) == int(level) or not relax or shape == "sphere":
        ves = spheroid_vesicle(nu, level, shape)
        ves.ade = ade
        if relax and shape != "sphere":
            ves = relax_to_equilibrium(ves, **relax_options)
        return ves
    _check_args(nu, level, shape)
    if not (isinstance(relax_level, (int, np.integer)) and int(level) < int(relax_level) <= MAX_LEVEL):
        raise ValueError(f"relax_level must be an integer in {int(level) + 1}..{MAX_LEVEL} (finer than level), "
                         f"got {short_repr(relax_level)}")
    fine = make_vesicle(nu, int(relax_level), shape, relax=True, ade=ade, **relax_options)
    f = icosphere(int(level))[1]
    v = np.array(fine.vertices[: 10 * 4 ** int(level) + 2])
    area = 4.0 * np.pi
    v = geo.project_area_volume(v, f, area, float(nu) * area ** 1.5 / (6.0 * np.sqrt(np.pi)), iters=20)
    return Vesicle(v, f, ade)
