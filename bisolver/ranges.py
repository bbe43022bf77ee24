"""The parameter ranges every entry point accepts: ``bisolver run``, ``shape``, ``sweep``,
``accuracy``, ``simulate``'s callers and stokestrap's scenes read them here (one source).

NU_RANGE: reduced volume nu, closed interval, from 0.55 (the scenes' lower bound; a level-3
vesicle relaxes there in 30 s and runs in LAOE) to the sphere. LEVEL_RANGE: icosphere
subdivision level of the BI mesh, closed: 1 (42 vertices) to 5 (10242 vertices), the levels
``bisolver run`` and the scenes accepted before there was one source.
"""
from __future__ import annotations

import math

NU_RANGE: tuple[float, float] = (0.55, 1.0)
LEVEL_RANGE: tuple[int, int] = (1, 5)


def check_nu(value: float, name: str = "nu") -> float:
    """value if it is a reduced volume in NU_RANGE, else ValueError naming ``name`` and the range."""
    lo, hi = NU_RANGE
    try:
        ok = math.isfinite(value) and lo <= value <= hi
    except TypeError:
        ok = False
    if not ok:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value}")
    return value


def check_level(value: int, name: str = "level") -> int:
    """value if it is an integer mesh level in LEVEL_RANGE, else ValueError naming ``name`` and the range."""
    lo, hi = LEVEL_RANGE
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{name} must be an integer in {lo}..{hi}, got {value!r}")
    return value
