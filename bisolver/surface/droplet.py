"""A clean drop: a closed interface of constant tension gamma, radius 1 (lengths by its radius a).

A ``Droplet`` is a ``Vesicle`` mesh that ``bisolver.simulate`` moves with the drop's interface
law (bie.droplet: Young-Laplace traction, no inextensibility, volume conserved) in drop units:
time by mu_out a / gamma, and the flow's Ca is the drop capillary number mu_out eps0 a / gamma.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import short_repr
from .mesh import MAX_LEVEL, icosphere
from .vesicle import Vesicle


@dataclass
class Droplet(Vesicle):
    """A drop's interface mesh (outward triangles); ``model`` tells ``simulate`` which law moves it."""

    model = "droplet"


def make_droplet(level: int = 3, radius: float = 1.0) -> Droplet:
    """A spherical drop: the icosphere of ``level`` (level 3: 642 vertices) scaled to ``radius``."""
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 1 <= int(level) <= MAX_LEVEL:
        raise ValueError(f"level must be an integer in 1..{MAX_LEVEL}, got {short_repr(level)}")
    if not (isinstance(radius, (int, float)) and np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a number > 0, got {short_repr(radius)}")
    v, f = icosphere(int(level))
    return Droplet(np.array(v) * float(radius), np.array(f))
