"""The layers of bisolver import only downward, and stokestrap uses bisolver's public API only.

Each layer is imported, module by module, in a fresh interpreter; none of the modules of a
higher layer may appear in ``sys.modules`` afterwards (docs/architecture.md).
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# lowest first; the root modules (errors, blas_threads, _openblas_env) are the base of them all
LAYERS = ("surface", "bie", "dynamics", "analysis", "commands")


def _modules(layer: str) -> list[str]:
    return sorted("bisolver." + ".".join(p.relative_to(ROOT / "bisolver").with_suffix("").parts)
                  for p in (ROOT / "bisolver" / layer).glob("*.py") if p.name != "__init__.py")


def _loaded_after_import(modules: list[str]) -> list[str]:
    code = ("import json, sys\n" + "".join(f"import {m}\n" for m in modules)
            + "print(json.dumps(sorted(m for m in sys.modules if m.startswith('bisolver'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("layer", LAYERS)
def test_layer_loads_nothing_above_it(layer: str) -> None:
    mods = _modules(layer)
    assert mods, f"no modules found in bisolver/{layer}"
    above = LAYERS[LAYERS.index(layer) + 1:]
    loaded = _loaded_after_import(mods)
    upward = [m for m in loaded if any(m == f"bisolver.{a}" or m.startswith(f"bisolver.{a}.") for a in above)]
    assert not upward, f"importing bisolver.{layer} loaded higher layers: {upward}"


def test_base_modules_load_no_layer() -> None:
    loaded = _loaded_after_import(["bisolver.errors", "bisolver.blas_threads"])
    assert not [m for m in loaded if any(m.startswith(f"bisolver.{a}") for a in LAYERS)], loaded


def test_stokestrap_uses_only_bisolvers_public_api() -> None:
    """No ``from bisolver.<submodule>`` / ``bisolver.<submodule>.`` in stokestrap: only the
    names ``import bisolver`` exposes (../shared/CONTRACT.md and bisolver.__all__)."""
    import bisolver
    private = re.compile(r"\bfrom bisolver\.\w|\bimport bisolver\.\w|\bbisolver\.(\w+)")
    bad = []
    for path in sorted((ROOT / "stokestrap").rglob("*.py")):
        for k, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            for m in private.finditer(code):
                if m.group(1) is None or m.group(1) not in bisolver.__all__ + ["__version__"]:
                    if '"' in code[:m.start()] and code[:m.start()].count('"') % 2:   # inside a string
                        continue
                    bad.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not bad, "stokestrap reaches into bisolver's internals:\n" + "\n".join(bad)
