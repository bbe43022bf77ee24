"""Execute every notebook here top to bottom and store it with its outputs, so that it shows
its figures when opened cold (GitHub, JupyterLab without a kernel).

    python notebooks/save_outputs.py [name.ipynb ...]

Each runs in a fresh kernel with notebooks/ as working directory (as tests/test_notebooks.py
runs them); figures are inline PNGs (each notebook says %matplotlib inline).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import nbclient
import nbformat

HERE = Path(__file__).resolve().parent


def save(path: Path) -> float:
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
    for cell in nb.cells:               # execution timestamps would change every run
        cell.get("metadata", {}).pop("execution", None)
    nbformat.write(nb, path)
    return time.perf_counter() - t0


def main(names: list[str]) -> None:
    paths = [HERE / n for n in names] if names else sorted(HERE.glob("*.ipynb"))
    for p in paths:
        print(f"{p.name}: executed and saved in {save(p):.0f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
