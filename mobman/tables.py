"""Cached tables of independent runs: :func:`~mobman.tables.run_cached`.

A grid of independent runs (the convergence atlas of :mod:`mobman.atlas`,
the peers' grids) is a list of JSON-able tasks, a module-level worker that
turns a batch of tasks into rows, and JSON-able settings. :func:`run_cached`
sends the batches to any :class:`concurrent.futures.Executor` and keeps the
table in a folder: saved as CSV beside a JSON file of the parameters that
made it, and reloaded instead of recomputed when a later call asks for the
same tasks, settings and code. The code fingerprint (:func:`fingerprint`)
hashes every source file of the package except the purely presentational
ones (:data:`PRESENTATIONAL`), so a new module cannot be forgotten; for a
worker defined outside the package, it also hashes the source of the
worker's module and of every user module that module reaches (see
:func:`worker_modules`).

A saved table is trusted only after checks: its parameters, the hash of
its task list, its row count (one row per task), its columns and dtypes,
and the SHA-256 of its CSV bytes must match what its JSON file records.
Any failure (a truncated, edited or unreadable file) is a cache miss with
a one-line :class:`~mobman.errors.CacheWarning`; the table is recomputed
and the files are overwritten atomically. A table that cannot be saved is
returned anyway, with a warning.

The CSV and its JSON are one pair: a writer holds an exclusive lock
(``flock``) on the folder while it replaces both, and a reader a shared one
while it reads both, so two processes writing the same table with
different contents leave one writer's pair, and a reader never sees the
CSV of one beside the JSON of the other. (Where locks are not available,
the SHA-256 of the CSV inside the JSON still rejects a mixed pair: a miss.)

Every cell round-trips: floats are written with 17 significant digits
(-0.0, inf and NaN included; NaN as an empty field), and string columns
are read without NA conversion, so ``""``, ``"NA"``, ``"None"`` or
``"nan"`` come back as those strings. A missing value (None, NaN) in a
string column is the empty string, in the computed table as in the file.

Where tables go: ``cache_dir`` is read; if the environment variable
``MOBMAN_ATLAS_WRITE_DIR`` is set, a table that was missing is written
there (and read from there too), never into ``cache_dir``, so test and
book builds leave tracked folders unchanged. Unset, missing tables are
written into ``cache_dir``. Without ``cache_dir`` (None) nothing is read
or written; the empty string is refused (it would mean the working
directory).
"""

import concurrent.futures as cf
import contextlib
import hashlib
import io
import json
import os
import re
import sys
import sysconfig
import time
import types
import warnings
from pathlib import Path

import pandas as pd

from . import __version__
from .errors import CacheWarning
from .io import write_bytes

__all__ = ["run_cached", "fingerprint", "source_files", "worker_modules", "BATCH",
           "PRESENTATIONAL", "WRITE_DIR_VARIABLE"]

#: Runs per task sent to a worker (amortises the per-task overhead).
BATCH = 50
#: Source files of the package left out of the fingerprint, by one rule:
#: they only present results (plots, the command line, timings, the record
#: of how a build was made) and never change a number of a table. A path
#: ending in "/" names a whole subpackage.
PRESENTATIONAL = ("figures/", "cli.py", "__main__.py", "bench.py",
                  "provenance.py")
#: Environment variable naming the folder where missing tables are written.
WRITE_DIR_VARIABLE = "MOBMAN_ATLAS_WRITE_DIR"
_TYPES = {float: "float", int: "int", bool: "bool", str: "str"}
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


def source_files(root=None):
    """Paths (relative, sorted) of the package's files in the fingerprint.

    Every ``.py`` file under `root` (default: the installed package)
    except those that :data:`mobman.tables.PRESENTATIONAL` names.
    """
    root = Path(root) if root is not None else Path(__file__).parent
    names = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.py"))
    return [n for n in names
            if not any(n == rule or (rule.endswith("/") and n.startswith(rule))
                       for rule in PRESENTATIONAL)]


def _library_roots():
    """Folders of the standard library and of installed distributions."""
    paths = sysconfig.get_paths()
    roots = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")
             if k in paths}
    roots |= {p for p in sys.path if p.endswith(("site-packages", "dist-packages"))}
    return tuple(sorted(os.path.realpath(r) for r in roots))


def _user_module(mod, roots):
    """Whether module object `mod` is user code: a source file outside the
    standard library, the installed distributions and this package."""
    name = getattr(mod, "__name__", "")
    path = getattr(mod, "__file__", None)
    if (not isinstance(mod, types.ModuleType) or path is None
            or name.split(".")[0] in (__name__.split(".")[0], "__main__")
            or name.split(".")[0] in sys.stdlib_module_names):
        return False
    path = os.path.realpath(path)
    return not any(path.startswith(r + os.sep) for r in roots)


def worker_modules(worker):
    """Names of the user modules a worker's results may depend on, sorted.

    Starts at the worker's module and follows, recursively, what each
    module's globals hold: modules (``import helpers``), and the modules
    that define the functions and classes they hold (``from helpers
    import scale``). User modules are those with a source file outside
    the standard library, the installed distributions (site-packages) and
    mobman itself, whose versions or own fingerprint key them; the walk
    does not enter those. Code reached only at run time (an ``import``
    inside a function, a module chosen by a string) is not followed:
    import it at module level to have it keyed.
    """
    module = sys.modules.get(getattr(worker, "__module__", None) or "")
    roots = _library_roots()
    seen, todo = {}, [module]
    while todo:
        mod = todo.pop()
        if not _user_module(mod, roots) or mod.__name__ in seen:
            continue
        seen[mod.__name__] = mod
        for value in list(vars(mod).values()):
            value = getattr(value, "py_func", value)   # numba dispatchers
            if isinstance(value, types.ModuleType):
                todo.append(value)
            elif isinstance(value, (types.FunctionType, type)):
                todo.append(sys.modules.get(getattr(value, "__module__", "")))
    return sorted(seen)


def fingerprint(worker=None, root=None):
    """Hash of the code that determines the tables: 16 hex digits.

    Parameters
    ----------
    worker : callable, optional
        For a worker defined outside the package, the source of its
        module and of the user modules it reaches
        (:func:`mobman.tables.worker_modules`)
        is hashed too.
    root : Path, optional
        Package folder (default: the installed package); see
        :func:`source_files`.
    """
    root = Path(root) if root is not None else Path(__file__).parent
    h = hashlib.sha256(__version__.encode())
    for rel in source_files(root):
        h.update(rel.encode() + b"\0" + (root / rel).read_bytes())
    module = getattr(worker, "__module__", None)
    if module is not None and module.split(".")[0] != __name__.split(".")[0]:
        h.update(f"worker {module}.{worker.__qualname__}\0".encode())
        for name in worker_modules(worker):
            h.update(f"module {name}\0".encode())
            h.update(Path(sys.modules[name].__file__).read_bytes())
    return h.hexdigest()[:16]


# --- checked, JSON-able arguments --------------------------------------------


def _jsonable(value, what):
    """`value` after a JSON round trip (tuples become lists), or ValueError."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be JSON-able (it is saved and sent to "
                         f"the workers), got {value!r}: {exc}") from None


def _checked_worker(worker):
    module, qualname = getattr(worker, "__module__", None), \
        getattr(worker, "__qualname__", "")
    mod = sys.modules.get(module)
    if (not callable(worker) or mod is None or module == "__main__"
            or getattr(mod, qualname, None) is not worker):
        raise ValueError("worker must be a module-level function of an "
                         f"importable module, got {worker!r}")
    return f"{module}.{qualname}"


def _checked_dtypes(columns, dtypes):
    columns = [str(c) for c in columns]
    if not columns or len(set(columns)) != len(columns):
        raise ValueError(f"columns must be distinct names, got {columns!r}")
    if set(dtypes) != set(columns):
        raise ValueError(f"dtypes must give a type for each of the columns "
                         f"{columns}, got {sorted(dtypes)}")
    bad = {c: t for c, t in dtypes.items() if t not in _TYPES}
    if bad:
        raise ValueError(f"dtypes must be float, int, bool or str, got {bad!r}")
    return columns, {c: _TYPES[dtypes[c]] for c in columns}


# --- the table files ---------------------------------------------------------

_KIND = {"float": pd.api.types.is_float_dtype,
         "int": pd.api.types.is_integer_dtype,
         "bool": pd.api.types.is_bool_dtype,
         "str": lambda d: pd.api.types.is_string_dtype(d)
         or pd.api.types.is_object_dtype(d)}


_READ = {"float": float, "int": "int64", "bool": bool, "str": str}


def _typed(table, dtypes):
    """`table` with the declared dtypes; a missing string is ``""`` (as
    it is stored, so that computed and reloaded tables agree)."""
    table = table.astype({c: _READ[t] for c, t in dtypes.items()})
    for c in [c for c, t in dtypes.items() if t == "str"]:
        if table[c].isna().any():
            table[c] = table[c].fillna("")
    return table


def _csv_bytes(table):
    return table.to_csv(index=False, float_format="%.17g",
                        lineterminator="\n").encode()


def _read_csv(data, dtypes):
    """The table of CSV bytes `data`: no NA conversion but NaN floats."""
    return _typed(pd.read_csv(
        io.BytesIO(data), dtype={c: _READ[t] for c, t in dtypes.items()},
        keep_default_na=False, skip_blank_lines=False, lineterminator="\n",
        na_values={c: [""] for c, t in dtypes.items() if t == "float"}),
        dtypes)


@contextlib.contextmanager
def _locked(folder, exclusive):
    """Hold a lock on `folder` (flock on the folder itself, no lock file).

    Writers of a table pair take it exclusively, readers shared. Where it
    cannot be taken (no ``fcntl``, a folder that cannot be opened) the
    block runs without it: the CSV hash in the JSON still rejects a mixed
    pair.
    """
    try:
        import fcntl
        fd = os.open(folder, os.O_RDONLY)
    except (ImportError, OSError):
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        except OSError:
            pass
        yield
    finally:
        os.close(fd)    # releases the lock


def _load(folder, stem, meta_expected):
    """The checked table of ``folder/stem.csv``, or None (a miss)."""
    csv, meta = folder / f"{stem}.csv", folder / f"{stem}.json"
    if not (csv.exists() or meta.exists()):
        return None
    try:
        with _locked(folder, exclusive=False):
            meta_found = json.loads(meta.read_text())
            data = csv.read_bytes()
        for field, value in meta_expected.items():
            if meta_found.get(field) != value:
                raise ValueError(f"{field} differs")
        if meta_found.get("sha256") != hashlib.sha256(data).hexdigest():
            raise ValueError("content hash differs")
        dtypes = meta_expected["dtypes"]
        table = _read_csv(data, dtypes)
        if list(table.columns) != meta_expected["columns"]:
            raise ValueError("columns differ")
        if len(table) != meta_expected["rows"]:
            raise ValueError(f"{len(table)} rows, expected {meta_expected['rows']}")
        bad = [c for c, t in dtypes.items() if not _KIND[t](table[c].dtype)]
        if bad:
            raise ValueError(f"dtype of {', '.join(bad)} differs")
        return table
    except Exception as exc:    # any unreadable file is a miss
        text = str(exc).strip().splitlines()
        warnings.warn(f"mobman: cached table {csv} unusable ({type(exc).__name__}: "
                      f"{text[0] if text else ''}); recomputing", CacheWarning,
                      stacklevel=4)
        return None


def _save(folder, stem, meta, table):
    """Write the table and its JSON as one pair (under the folder's
    exclusive lock; the JSON last, with the CSV hash); warn on failure."""
    data = _csv_bytes(table)
    record = {**meta, "sha256": hashlib.sha256(data).hexdigest()}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with _locked(folder, exclusive=True):
            write_bytes(folder / f"{stem}.csv", data)
            write_bytes(folder / f"{stem}.json",
                        json.dumps(record, indent=1) + "\n")
    except OSError as exc:
        warnings.warn(f"mobman: cannot save the table in {folder} ({exc}); "
                      "returning it unsaved", CacheWarning, stacklevel=4)
        return False
    return True


def _compute(worker, tasks, settings, executor, progress):
    batches = [tasks[i:i + BATCH] for i in range(0, len(tasks), BATCH)]
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=os.cpu_count())
    bar = None
    try:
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
    finally:
        if bar is not None:
            bar.close()
        if own:
            executor.shutdown(cancel_futures=True)
    for batch, rows in zip(batches, done):
        if len(rows) != len(batch):
            raise RuntimeError(f"worker returned {len(rows)} rows for "
                               f"{len(batch)} tasks")
    return [row for rows in done for row in rows]


def run_cached(worker, tasks, settings, columns, dtypes, *, name="atlas",
               executor=None, progress=True, cache_dir=None):
    """Run ``worker`` over `tasks` in batches, with a checked table cache.

    Parameters
    ----------
    worker : callable
        A module-level function ``worker(batch_of_tasks, settings)``
        returning one row tuple (in `columns` order) per task.
    tasks : list of tuple
        JSON-able tasks; the table has one row per task, in this order.
    settings : dict
        JSON-able settings passed to every batch; part of the cache key.
    columns : sequence of str
    dtypes : dict
        Column name -> ``float``, ``int``, ``bool`` or ``str``.
    name : str
        File prefix of the saved table (letters, digits, ``_.-``).
    executor : concurrent.futures.Executor, optional
        Default: a process pool on the local cores.
    progress : bool
        Show a tqdm progress bar.
    cache_dir : str or Path, optional
        Folder of saved tables (see the module notes on
        ``MOBMAN_ATLAS_WRITE_DIR``); None: nothing is read or written.
        The empty string is refused.

    Returns
    -------
    pandas.DataFrame
        ``attrs`` holds ``parameters`` (`settings` and the code
        ``fingerprint``), ``loaded`` (from a file) and ``seconds`` (of
        computation).
    """
    label = _checked_worker(worker)
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name must be letters, digits, '_', '.' or '-', "
                         f"got {name!r}")
    if not isinstance(settings, dict):
        raise ValueError(f"settings must be a dict, got {type(settings).__name__}")
    for key, value in settings.items():
        _jsonable(value, f"setting {key!r}")
    settings = _jsonable(settings, "settings")
    tasks = [tuple(t) for t in _jsonable([list(t) for t in tasks], "tasks")]
    if not tasks:
        raise ValueError("tasks must not be empty")
    columns, types = _checked_dtypes(columns, dtypes)
    if cache_dir is not None and (not isinstance(cache_dir, (str, os.PathLike))
                                  or str(cache_dir) == ""):
        raise ValueError("cache_dir must be a folder path or None (nothing "
                         f"saved), got {cache_dir!r}")
    parameters = {**settings, "code": fingerprint(worker)}
    task_hash = hashlib.sha256(json.dumps(tasks).encode()).hexdigest()
    meta = {"worker": label, "parameters": parameters, "tasks": task_hash,
            "rows": len(tasks), "columns": columns, "dtypes": types}
    stem = f"{name}-" + hashlib.sha256(json.dumps(
        meta, sort_keys=True).encode()).hexdigest()[:16]
    folders = []
    if cache_dir is not None:
        write_dir = os.environ.get(WRITE_DIR_VARIABLE)
        folders = [Path(write_dir)] if write_dir else []
        folders.append(Path(cache_dir))
    for folder in folders:
        table = _load(folder, stem, meta)
        if table is not None:
            table.attrs.update(parameters=parameters, loaded=True, seconds=0.0)
            return table
    t0 = time.perf_counter()
    rows = _compute(worker, tasks, settings, executor, progress)
    table = _typed(pd.DataFrame(rows, columns=columns), types)
    seconds = time.perf_counter() - t0
    if folders:
        _save(folders[0], stem, meta, table)
    table.attrs.update(parameters=parameters, loaded=False, seconds=seconds)
    return table
