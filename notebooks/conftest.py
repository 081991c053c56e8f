"""nbval helpers for ``make test``: name the stale notebook, and keep nbval's fresh run.

1. When a cell of a notebook fails under nbval (its stored output differs from a
   fresh execution, or it raised), the report names the notebook and the command
   that stores fresh outputs: ``make notebooks NB=notebooks/....ipynb``.
2. When every code cell of a notebook passed, and the environment variable
   ``MOBMAN_NB_CACHE`` names a jupyter-cache folder, the fresh outputs nbval
   obtained (not the stored ones) are put into that cache, so that the book build
   (``execute_notebooks: cache``) uses this execution instead of running the
   notebook a second time.  A notebook with a failed or skipped cell is not cached.
"""

from __future__ import annotations

import copy
import importlib.util
import os
import warnings
from pathlib import Path

import pytest

_HERE = Path(__file__).resolve().parent
_runs: dict[Path, dict] = {}


def _execute_module():
    spec = importlib.util.spec_from_file_location("_mobman_execute", _HERE / "execute.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rel(path: Path) -> str:
    try:
        return str(path.relative_to(_HERE.parent))
    except ValueError:
        return str(path)


def stale_message(path: Path) -> str:
    """The hint added to every failing nbval cell of the notebook at `path`."""
    rel = _rel(path)
    return (f"{rel}: a fresh run does not reproduce the stored outputs. If the new "
            f"outputs are right, store them with `make notebooks NB={rel}` and commit "
            f"the notebook; otherwise the change in the code is a regression.")


def _cache_fresh_run(path: Path, nb, outputs: dict) -> None:
    folder = os.environ.get("MOBMAN_NB_CACHE")
    if not folder:
        return
    fresh = copy.deepcopy(nb)
    code = [c for c in fresh.cells if c.cell_type == "code"]
    for num, cell in enumerate(code):
        cell.outputs = list(outputs[num])
        cell.execution_count = num + 1
        for out in cell.outputs:
            if out.get("output_type") == "execute_result":
                out["execution_count"] = num + 1
    try:
        ex = _execute_module()
        ex.store(ex.open_cache(folder), fresh, path, seconds=None)
    except Exception as exc:  # noqa: BLE001 - the check passed; the cache is an extra
        warnings.warn(f"could not cache nbval's run of {_rel(path)}: {exc}", stacklevel=1)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    parent = getattr(item, "parent", None)
    if not hasattr(item, "cell_num") or getattr(parent, "nb", None) is None:
        return  # not an nbval cell
    path = Path(str(parent.fspath)).resolve()
    run = _runs.setdefault(path, {"outputs": {}, "failed": False})
    if rep.failed:
        run["failed"] = True
        rep.longrepr = f"{rep.longrepr}\n\n{stale_message(path)}"
        return
    if rep.when != "call" or not rep.passed or item.test_outputs is None:
        return
    run["outputs"][item.cell_num] = item.test_outputs
    n_code = sum(c.cell_type == "code" for c in parent.nb.cells)
    if not run["failed"] and len(run["outputs"]) == n_code:
        _cache_fresh_run(path, parent.nb, run["outputs"])


_stale: set[str] = set()


def pytest_runtest_logreport(report):
    # runs in the controlling process too under pytest-xdist
    name = report.nodeid.split("::")[0]
    if report.failed and name.endswith(".ipynb"):
        _stale.add(name)


def pytest_terminal_summary(terminalreporter):
    if _stale:
        terminalreporter.section("stale notebooks")
        for name in sorted(_stale):
            terminalreporter.line(f"{name}: make notebooks NB={name}")
