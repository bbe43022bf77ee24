"""OpenBLAS on one thread for a block of code (numba's and OpenBLAS's threads share the cores)."""
from __future__ import annotations

import contextlib
import ctypes
from typing import Any, Iterator

_BLAS_HANDLES: list[tuple[Any, Any]] = []


def _openblas_handles() -> list[tuple[Any, Any]]:
    """(set, get) thread-count functions of every OpenBLAS loaded in this process (found
    once in /proc/self/maps, then cached: reading the map cost ~2 ms per step)."""
    if not _BLAS_HANDLES:
        _BLAS_HANDLES.extend(_find_openblas_handles())
    return _BLAS_HANDLES


def _find_openblas_handles() -> list[tuple[Any, Any]]:
    out = []
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower() and "/" in line}
    except OSError:
        return out
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in ("64_", "", "_64_"):
            setter = getattr(lib, f"scipy_openblas_set_num_threads{suffix}", None)
            getter = getattr(lib, f"scipy_openblas_get_num_threads{suffix}", None)
            if setter is None:
                setter, getter = getattr(lib, "openblas_set_num_threads", None), getattr(lib, "openblas_get_num_threads", None)
            if setter is not None and getter is not None:
                out.append((setter, getter))
                break
    return out


@contextlib.contextmanager
def blas_threads(n: int) -> Iterator[None]:
    """Run the block with OpenBLAS on n threads (restored afterwards)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    handles = _openblas_handles()
    old = []
    for setter, getter in handles:
        old.append(getter())
        setter(int(n))
    try:
        yield
    finally:
        for (setter, _), k in zip(handles, old):
            setter(k)


def single_threaded_blas() -> contextlib.AbstractContextManager:
    """Run the block with OpenBLAS on one thread (restored afterwards): the stepper's setting.

    Measured (benchmarks/bench_dynamics.py): with numba's OpenMP threads active, threaded
    OpenBLAS on 2 shared cores made a level-2 step 3-8x slower (threads spinning against
    each other) and the GMRES's matrix-vector products gain nothing from a second thread.
    A dense LU between numba's parallel regions does gain (``factorisation_threads``).
    """
    return blas_threads(1)


def factorisation_threads() -> int:
    """Threads for a dense LU inside a step: all of numba's if OpenBLAS's idle threads spin
    briefly (``_openblas_env``: ``import bisolver`` before scipy), else one. Measured at level
    3, the 1285 x 1285 reduced matrix: 105 ms on one thread, 70-78 ms on two; but with the
    default 0.1 s spin the idle OpenBLAS thread then slows the next step by ~30 ms (two strong
    LAOE cycles, mean step: one thread 54.0 ms, two threads 57.8, two with the short spin 51.1)."""
    import numba

    from ._openblas_env import SHORT_SPIN

    return int(numba.get_num_threads()) if SHORT_SPIN else 1
