"""The vesicle: a closed triangle mesh with its global measures, and its construction.

Non-dimensional: lengths by a = sqrt(A/4 pi), so a built vesicle has area 4 pi; the reduced
volume nu = 3V/(4 pi a^3) is the shape parameter. Energies in units of kappa.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from . import geometry as geo
from .extents import surface_lengths
from .mesh import MAX_LEVEL, icosphere
from .shapes import aspect_for_reduced_volume

SHAPES = ("prolate", "oblate", "sphere")


@dataclass
class Vesicle:
    """Closed, outward-oriented triangle mesh: vertices (N, 3) float64, faces (M, 3) int64."""

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"vertices must have shape (N, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces must have shape (M, 3), got {self.faces.shape}")

    @property
    def area(self) -> float:
        """Total area (sum of triangle areas)."""
        return geo.total_area(self.vertices, self.faces)

    @property
    def volume(self) -> float:
        """Enclosed volume (divergence theorem)."""
        return geo.enclosed_volume(self.vertices, self.faces)

    @property
    def reduced_volume(self) -> float:
        """nu = 3 V sqrt(4 pi) / A^1.5."""
        return geo.reduced_volume(self.area, self.volume)

    def lengths(self) -> tuple[float, float, float]:
        """(lx, ly, lz): extents of the surface along x, y, z (``extents.surface_lengths``)."""
        return surface_lengths(self.vertices, self.faces)

    def deformation(self) -> float:
        """D = (lx - ly) / (lx + ly) with the surface extents."""
        lx, ly, _ = self.lengths()
        return (lx - ly) / (lx + ly)

    def bending_energy(self) -> float:
        """W = int (kappa/2)(2H)^2 dA in units of kappa (8 pi for a sphere); discrete Juelicher energy."""
        from .helfrich import bending_energy

        return bending_energy(self.vertices, self.faces)

    def centroid(self) -> np.ndarray:
        """Centroid of the enclosed volume (3,): sum over faces of tetrahedra (origin, face)."""
        v, f = self.vertices, self.faces
        x0, x1, x2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        vol = np.einsum("ij,ij->i", x0, np.cross(x1, x2)) / 6.0
        return (vol[:, None] * (x0 + x1 + x2)).sum(axis=0) / (4.0 * vol.sum())

    def min_angle_deg(self) -> float:
        """Smallest interior triangle angle in degrees (mesh quality)."""
        return geo.min_angle_deg(self.vertices, self.faces)

    def copy(self) -> "Vesicle":
        """Deep copy."""
        return Vesicle(self.vertices.copy(), self.faces.copy())

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)


def _check_args(nu: float, level: int, shape: str) -> None:
    if isinstance(shape, str) is False or shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    try:
        nu_f = float(nu)
    except (TypeError, ValueError):
        raise ValueError(f"nu must be a number in (0, 1], got {nu!r}") from None
    if not (0.0 < nu_f <= 1.0):
        raise ValueError(f"nu must be in (0, 1], got {nu}")
    if shape == "sphere" and nu_f != 1.0:
        raise ValueError(f"nu must be 1 for shape 'sphere', got {nu}")
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= int(level) <= MAX_LEVEL:
        raise ValueError(f"level must be an integer in 0..{MAX_LEVEL}, got {level!r}")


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


def make_vesicle(nu: float, level: int = 3, shape: str = "prolate", relax: bool = True, **relax_options) -> Vesicle:
    """Vesicle mesh with area 4 pi and reduced volume nu; relaxed to equilibrium if ``relax``.

    nu in (0, 1]; level 0..6 (level 3: 642 vertices, 1280 triangles); shape "prolate" (long
    axis x), "oblate" (symmetry axis z, so D = 0) or "sphere" (nu must be 1). With
    ``relax=True`` the spheroid is relaxed to the no-flow equilibrium at fixed area and
    volume (``equilibrium.relax``; options such as tol, max_iter, progress pass through).
    """
    ves = spheroid_vesicle(nu, level, shape)
    if relax and shape != "sphere":
        from .equilibrium import relax as _relax

        ves = _relax(ves, **relax_options)
    return ves
