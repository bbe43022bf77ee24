"""A short spin for OpenBLAS's idle threads, set before OpenBLAS loads (``import bisolver``).

After a threaded call, OpenBLAS's worker threads busy-wait 2^28 CPU cycles (~0.1 s) before
they sleep. The stepper runs its dense LU on two OpenBLAS threads between numba's parallel
regions, on the same two cores, so that spin slowed the next step (measured at level 3, two
strong LAOE cycles: the step after a fresh LU 62-69 ms against 36 ms with the spin cut, mean
step 57.8 against 51.1 ms). OpenBLAS reads OPENBLAS_THREAD_TIMEOUT (log2 of the cycles, clamped
to [4, 30]) once, when it is loaded, so this module sets it only while scipy has not been
imported yet (the LU is scipy's OpenBLAS), and never overrides a value the user set.

``SHORT_SPIN``: whether scipy's OpenBLAS spins at most 2^SHORT_SPIN_MAX cycles (then a
threaded LU inside a step costs nothing afterwards; ``blas_threads.factorisation_threads``).
"""
from __future__ import annotations

import os
import sys

VARIABLE = "OPENBLAS_THREAD_TIMEOUT"
SPIN_LOG2 = 4            # what this module sets: 16 cycles, the shortest OpenBLAS allows
SHORT_SPIN_MAX = 10      # log2 cycles up to which the spin counts as short (~0.4 us)


def _scipy_loaded() -> bool:
    return any(name == "scipy" or name.startswith("scipy.") for name in sys.modules)


def _short(value: str) -> bool:
    try:
        return int(value) <= SHORT_SPIN_MAX
    except ValueError:
        return False


if VARIABLE in os.environ:
    # the user's value; it was read when OpenBLAS loaded if it was set before (the usual case)
    SHORT_SPIN = _short(os.environ[VARIABLE])
elif not _scipy_loaded():
    os.environ[VARIABLE] = str(SPIN_LOG2)
    SHORT_SPIN = True
else:
    SHORT_SPIN = False   # scipy's OpenBLAS is loaded with the default 2^28-cycle spin
