"""stokestrap's layers (docs/architecture.md) import only downward, lazy imports included.

Every ``import`` of every module, at module level or inside a function, is read from the
source (ast) and resolved to the stokestrap module it names; that module's layer must not come
after the importing module's layer in LAYERS. camera and imaging are siblings: neither
imports the other (they share stokestrap.image_coordinates).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "stokestrap"
# lowest first: (layer, module prefixes under stokestrap)
LAYERS = (
    ("base", ("constants", "image_coordinates", "config")),
    ("device", ("device",)),
    ("control", ("control",)),
    ("trap", ("vesicle_point", "trap")),
    ("camera", ("camera",)),
    ("imaging", ("imaging",)),
    ("virtual experiment", ("scene", "vesicle_models", "experiment", "plots", "tuning", "demo")),
    ("cli", ("cli", "commands")),
    ("viewers", ("napari_plugin",)),
)
SIBLINGS = {"camera": "imaging", "imaging": "camera"}


def _layer(module: str) -> int | None:
    """Index in LAYERS of a dotted module under stokestrap ("trap", "camera.render"); None: the package."""
    for i, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return i
    return None


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, stokestrap module) of every import in a source file, relative ones resolved."""
    package = list(path.relative_to(PKG).parts[:-1])      # the package the file's relative imports start from
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] if node.module else [".".join(base + [a.name]) for a in node.names]
            elif node.module and node.module.startswith("stokestrap"):
                names = [node.module[len("stokestrap."):]] if node.module != "stokestrap" else [a.name for a in node.names]
            else:
                continue
            out += [(node.lineno, n) for n in names if n]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name[len("stokestrap."):]) for a in node.names if a.name.startswith("stokestrap.")]
    return out


def _modules() -> list[Path]:
    """Every source file but the top-level __init__ (which attaches names lazily, importing nothing)."""
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts and p != PKG / "__init__.py")


def test_every_module_has_a_layer():
    missing = [str(p.relative_to(PKG)) for p in _modules() if _layer(_dotted(p)) is None]
    assert not missing, f"modules in no layer of docs/architecture.md: {missing}"


def _dotted(path: Path) -> str:
    return ".".join(path.relative_to(PKG).with_suffix("").parts).removesuffix(".__init__")


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_go_downward(path: Path):
    mine = _layer(_dotted(path))
    bad = []
    for line, target in _imports(path):
        theirs = _layer(target)
        if theirs is None:
            continue
        if theirs > mine or SIBLINGS.get(LAYERS[mine][0]) == LAYERS[theirs][0]:
            bad.append(f"{path.relative_to(ROOT)}:{line} ({LAYERS[mine][0]}) imports {target} ({LAYERS[theirs][0]})")
    assert not bad, "\n".join(bad)


def test_the_check_sees_relative_and_lazy_imports():
    """The resolver itself: relative imports two levels up, at module level and inside methods."""
    found = {name for _, name in _imports(PKG / "experiment" / "sensing.py")}
    assert {"camera", "imaging.measure", "trap"} <= found        # lazy, inside methods
    assert {"scene", "constants", "experiment.metrics"} <= found  # module level
    assert _layer("camera.render") == 4 and _layer("experiment.run") == 6 and _layer("commands.demo") == 7
