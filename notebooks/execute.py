"""Execute notebooks, in parallel: in place (``make notebooks``) or into the book's cache.

Usage (from the repository root)::

    make notebooks [NB=notebooks/07_simulations.ipynb]      # in place, for nbval
    python notebooks/execute.py [-j 2] NOTEBOOK.ipynb ...   # the same
    python notebooks/execute.py --cache DIR [-j 2] NB ...   # into a jupyter-cache

With ``--cache`` the stored notebooks are left alone: each one is executed
unless the cache already holds an execution of the same code cells made by the
same code (see `fingerprint`), and the executed copy is stored in the
jupyter-cache folder that the book build reads (``execute_notebooks: cache`` in
``book/_config.yml``).  nbval's fresh execution in ``make test`` is stored in the
same cache by ``notebooks/conftest.py``, so CI executes each notebook once.

Cells run with the notebook's folder as working directory, as in the book
build and in nbval.  Standard library, nbformat, nbclient and jupyter-cache.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent
FINGERPRINT_FILE = "mobman-fingerprint.txt"


def fingerprint(root=ROOT):
    """Hash of everything besides a notebook's code cells that its outputs depend on.

    The library's sources, the lock and the committed atlas tables.  jupyter-cache
    keys an execution on the notebook's code cells only; a cache made under
    another fingerprint is discarded by `open_cache`.
    """
    root = Path(root)
    files = sorted(
        [p for p in (root / "mobman").rglob("*.py")]
        + [root / "environment" / "requirements.lock"]
        + [p for p in (root / "notebooks" / "atlas_cache").glob("*") if p.is_file()]
    )
    h = hashlib.sha256()
    for p in files:
        if p.exists():
            h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def open_cache(path, root=ROOT):
    """The jupyter-cache at `path`, emptied first if it was made by other code."""
    from jupyter_cache import get_cache

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    cache = get_cache(str(path))
    stamp = path / FINGERPRINT_FILE
    want = fingerprint(root)
    if not stamp.exists() or stamp.read_text().strip() != want:
        cache.clear_cache()  # removes the folder
        path.mkdir(parents=True, exist_ok=True)
        cache = get_cache(str(path))
        stamp.write_text(want + "\n")
    cache.list_cache_records()  # creates the database now, not in racing workers
    return cache


def is_cached(cache, nb):
    """Whether `cache` holds an execution of `nb`'s code cells."""
    try:
        cache.match_cache_notebook(nb)
    except KeyError:
        return False
    return True


def store(cache, nb, path, seconds):
    """Store the executed notebook `nb` (read from `path`) in `cache`."""
    from jupyter_cache.base import CacheBundleIn

    cache.cache_notebook_bundle(
        CacheBundleIn(nb, str(Path(path).resolve()), data={"execution_seconds": seconds}),
        check_validity=False, overwrite=True)


def stored_seconds(path):
    """Seconds the stored execution of `path` took (nbclient's cell timing metadata; 0 if none).

    Used only to start the longest notebooks first, so two workers finish together.
    """
    from datetime import datetime

    total = 0.0
    for cell in read(path).cells:
        ex = cell.get("metadata", {}).get("execution", {})
        try:
            a, b = (datetime.fromisoformat(ex[k].replace("Z", "+00:00"))
                    for k in ("iopub.execute_input", "shell.execute_reply"))
        except (KeyError, ValueError, AttributeError):
            continue
        total += max(0.0, (b - a).total_seconds())
    return total


def read(path):
    """A notebook: an .ipynb file, or a MyST Markdown text notebook (read as myst-nb does)."""
    path = Path(path)
    if path.suffix == ".md":
        from myst_nb.core.read import read_myst_markdown_notebook

        return read_myst_markdown_notebook(path.read_text(encoding="utf-8"),
                                           add_source_map=True)
    return nbformat.read(path, as_version=4)


def execute(path, cache_dir=None):
    """Execute one notebook; return (path, seconds, status).

    status is "executed", "cached" (nothing to do), "skipped: ..." or "error: ...".
    Into a cache, the outputs are put into the notebook as read, so that its
    cache key (code cells with their metadata) is the one the book build looks up.
    """
    import copy

    from jupyter_cache import get_cache
    from nbclient import NotebookClient

    path = Path(path)
    nb = read(path)
    # main() has checked the cache's fingerprint once, before any notebook ran:
    # not again here, where `make atlas-cache` may have just written new tables
    cache = get_cache(str(cache_dir)) if cache_dir else None
    if cache is None and path.suffix != ".ipynb":
        return str(path), 0.0, "skipped: a text notebook stores no outputs"
    if cache is not None and is_cached(cache, nb):
        return str(path), 0.0, "cached"
    run = copy.deepcopy(nb) if cache is not None else nb
    t0 = time.perf_counter()
    try:
        NotebookClient(run, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": str(path.parent)}}).execute()
    except Exception as exc:  # noqa: BLE001 - reported as a status, the run goes on
        return str(path), time.perf_counter() - t0, f"error: {type(exc).__name__}: {exc}"
    seconds = time.perf_counter() - t0
    if cache is not None:
        for cell, done in zip(nb.cells, run.cells):
            if cell.cell_type == "code":
                cell.outputs, cell.execution_count = done.outputs, done.execution_count
        store(cache, nb, path, seconds)
    else:
        nbformat.write(nb, path)
    return str(path), seconds, "executed"


def main(argv=None):
    """Command line; exit status 1 if any notebook failed."""
    ap = argparse.ArgumentParser(prog="execute.py", description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", type=Path,
                    help="notebooks (none: only prepare the --cache folder)")
    ap.add_argument("--cache", type=Path, help="jupyter-cache folder (default: in place)")
    ap.add_argument("-j", "--jobs", type=int, default=min(2, os.cpu_count() or 1),
                    help="notebooks executed at once (default: min(2, cores))")
    args = ap.parse_args(argv)
    missing = [p for p in args.notebooks if not p.is_file()]
    if missing:
        ap.error(f"no such notebook: {missing[0]}")
    if args.cache:
        open_cache(args.cache)  # clear a stale cache once, before the workers start
    t0 = time.perf_counter()
    failed = 0
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        order = sorted(args.notebooks, key=stored_seconds, reverse=True)  # longest first
        jobs = [pool.submit(execute, p, args.cache) for p in order]
        for job in jobs:
            name, seconds, status = job.result()
            failed += status.startswith("error")
            print(f"{name}: {status} ({seconds:.1f} s)", flush=True)
    print(f"execute.py: {len(args.notebooks)} notebooks, {failed} failed, "
          f"{time.perf_counter() - t0:.1f} s wall with {args.jobs} at once", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
