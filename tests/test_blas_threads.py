"""OpenBLAS thread control: the idle-thread spin set by ``import bisolver`` and the LU's
thread count that depends on it (each case in a fresh interpreter: the setting only acts
before scipy loads OpenBLAS)."""
import json
import os
import subprocess
import sys

import pytest

PROBE = ("import json, os; {first}import bisolver, numba; from bisolver.blas_threads import factorisation_threads; "
         "from bisolver import _openblas_env as e; print(json.dumps([os.environ.get(e.VARIABLE), e.SHORT_SPIN, "
         "factorisation_threads(), numba.get_num_threads()]))")


def _probe(first: str = "", preset: str | None = None):
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_THREAD_TIMEOUT"}
    if preset is not None:
        env["OPENBLAS_THREAD_TIMEOUT"] = preset
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_bisolver_before_scipy_shortens_the_spin_and_threads_the_lu():
    value, short, lu_threads, numba_threads = _probe()
    assert value == "4" and short is True and lu_threads == numba_threads
    # numpy first is fine: the LU is scipy's OpenBLAS, which has not loaded yet
    assert _probe("import numpy; ")[:3] == ["4", True, numba_threads]


def test_scipy_first_keeps_the_default_spin_and_a_one_thread_lu():
    value, short, lu_threads, _ = _probe("import scipy.linalg; ")
    assert value is None and short is False and lu_threads == 1


@pytest.mark.parametrize("preset, short", [("28", False), ("4", True), ("not a number", False)])
def test_a_value_the_user_set_is_kept(preset, short):
    value, is_short, lu_threads, numba_threads = _probe("import scipy.linalg; ", preset)
    assert value == preset and is_short is short
    assert lu_threads == (numba_threads if short else 1)
