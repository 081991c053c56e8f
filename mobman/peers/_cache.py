"""``run_cached`` for the peers' grids, and a serial executor.

``run_cached`` is :func:`mobman.atlas.run_cached` (contracts.md item 3)
when the atlas module has it, else the private stand-in below with the
same signature and behaviour: tasks in batches on any executor, a table
validated on load (row count, columns, dtypes, content hash), every bad
file a miss, a warning and the table when it cannot be written, ``attrs``
as :func:`mobman.atlas.sweep`.
"""

import concurrent.futures as cf
import hashlib
import json
import os
import time
import warnings
from pathlib import Path

import pandas as pd

from .. import __version__
from ..figures import atomic_write

BATCH = 25  # tasks per worker call
_SOURCES = ["peers/casadi.py", "peers/ompl.py", "peers/grids.py",
            "peers/side_by_side.py", "model.py", "controls.py",
            "kernel_template.py", "kinematics.py", "steppers.py",
            "jacobian.py", "algorithms.py", "paper.py"]


class SerialExecutor(cf.Executor):
    """Runs each task at submission, in this process (one warm process)."""

    def submit(self, fn, *args, **kwargs):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller by result()
            fut.set_exception(exc)
        return fut


def _fingerprint():
    root = Path(__file__).parent.parent
    h = hashlib.sha256(__version__.encode())
    for name in _SOURCES:
        h.update((root / name).read_bytes())
    return h.hexdigest()[:16]


def _digest(table):
    return hashlib.sha256(table.to_csv(index=False, float_format="%.17g")
                          .encode()).hexdigest()


def _load(csv, meta, parameters, n, columns, dtypes):
    try:
        saved = json.loads(meta.read_text())
        if saved.get("parameters") != parameters:
            return None
        table = pd.read_csv(csv, dtype=dtypes, keep_default_na=False,
                            na_values=[""])
        if list(table.columns) != list(columns) or len(table) != n \
                or _digest(table) != saved.get("sha256"):
            return None
        return table
    except (OSError, ValueError, TypeError, KeyError):
        return None


def standin_run_cached(worker, tasks, settings, columns, dtypes, *,
                       name="atlas", executor=None, progress=True,
                       cache_dir=None):
    """Rows ``worker(batch, settings)`` for every task, cached in a folder."""
    tasks = [list(t) for t in tasks]
    parameters = {"name": name, "worker": f"{worker.__module__}.{worker.__name__}",
                  "tasks": tasks, "settings": settings, "code": _fingerprint()}
    key = hashlib.sha256(json.dumps(parameters, sort_keys=True).encode()
                         ).hexdigest()[:16]
    folders = [Path(d) for d in (os.environ.get("MOBMAN_ATLAS_WRITE_DIR"),
                                 cache_dir) if d]
    for folder in folders:
        table = _load(folder / f"{name}-{key}.csv", folder / f"{name}-{key}.json",
                      parameters, len(tasks), columns, dtypes)
        if table is not None:
            table.attrs.update(parameters=parameters, loaded=True, seconds=0.0)
            return table
    batches = [tasks[i:i + BATCH] for i in range(0, len(tasks), BATCH)]
    t0 = time.perf_counter()
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=os.cpu_count())
    try:
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=len(tasks), unit="run")
        futures = {executor.submit(worker, b, settings): i
                   for i, b in enumerate(batches)}
        done = [None] * len(batches)
        for fut in cf.as_completed(futures):
            done[futures[fut]] = fut.result()
            if bar is not None:
                bar.update(len(batches[futures[fut]]))
        if bar is not None:
            bar.close()
    finally:
        if own:
            executor.shutdown()
    table = pd.DataFrame([r for b in done for r in b], columns=columns)
    table = table.astype(dtypes)
    if len(table) != len(tasks):
        raise RuntimeError(f"{worker.__name__} returned {len(table)} rows "
                           f"for {len(tasks)} tasks")
    seconds = time.perf_counter() - t0
    if folders:
        folder = folders[0]
        try:
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write(folder / f"{name}-{key}.csv", lambda tmp: table.to_csv(
                tmp, index=False, float_format="%.17g"))
            atomic_write(folder / f"{name}-{key}.json", lambda tmp: Path(tmp)
                         .write_text(json.dumps({"parameters": parameters,
                                                 "sha256": _digest(table)},
                                                indent=1)))
        except OSError as exc:
            warnings.warn(f"could not write the {name} table to {folder}: {exc}",
                          stacklevel=2)
    table.attrs.update(parameters=parameters, loaded=False, seconds=seconds)
    return table


try:
    from ..atlas import run_cached
except ImportError:       # an atlas module without it: the stand-in
    run_cached = standin_run_cached
