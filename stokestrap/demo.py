"""The built-in demonstration scene (``stokestrap demo``).

A quasi-spherical vesicle of radius 5 um and nu = 0.95 trapped by the MPC through lagged
regulators, seen through the synthetic camera (the centroid the controller uses and D are
measured from the frames); 2 s of equilibration, then two LAOE cycles at Ca = 20, De = 5.
"""
from __future__ import annotations

from .scene import Scene

DEMO_SCENE = {
    "name": "demo",
    "vesicle": {"model": "quasi-spherical", "radius_um": 5.0, "nu": 0.95, "lam": 1.0},
    "protocol": {"Ca": 20.0, "De": 5.0, "cycles": 2, "equilibration_s": 2.0},
    "device": {"regulators": "lagged"},
    "controller": {"type": "mpc"},
    "imaging": {"mode": "rendered", "camera": {"shape": [256, 256]}},
    "effects": {"brownian": True, "photobleaching": True},
}


def demo_scene() -> Scene:
    """A fresh copy of the demonstration scene."""
    import copy
    return Scene.from_dict(copy.deepcopy(DEMO_SCENE))
