"""Re-execute notebooks in place, storing fresh outputs for nbval.

Usage (from the repository root): ``make notebooks`` or
``env -u MPLBACKEND .venv/bin/python notebooks/execute.py notebooks/07_simulations.ipynb``.
Cells run with the notebook's folder as working directory, as in the book
build and in nbval.
"""

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient


def execute(path):
    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    nbformat.write(nb, path)
    return time.perf_counter() - t0


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: execute.py NOTEBOOK.ipynb [...]")
    for name in sys.argv[1:]:
        print(f"{name}: {execute(name):.1f} s")
