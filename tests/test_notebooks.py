"""Every notebook runs top to bottom (nbclient, fresh kernel, working directory = notebooks/),
and is stored with its outputs: opened cold it shows the figures a fresh run draws
(re-save with ``python notebooks/save_outputs.py`` after changing one)."""
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def _figure_cells(nb) -> list[int]:
    return [i for i, c in enumerate(nb.cells) if c.cell_type == "code"
            and any("image/png" in o.get("data", {}) for o in c.get("outputs", []))]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    stored = _figure_cells(nb)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    drawn = _figure_cells(nb)
    assert drawn, "a fresh run drew no inline figure (is %matplotlib inline missing?)"
    assert stored == drawn, f"stored figures in cells {stored}, a fresh run draws them in {drawn}: re-save the notebook"
