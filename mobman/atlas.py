"""Convergence atlas: the algorithms over a grid of platform start positions.

The paper tries three start points. :func:`sweep` runs any of the
algorithms of :mod:`mobman.algorithms` from every point of a polar grid
(radius x angle, for a few initial headings) with the paper's initial
configuration and goal, in parallel on any
:class:`concurrent.futures.Executor`: local processes by default, or a Dask
cluster through ``distributed.Client(...).get_executor()``.

Results can be kept in a folder (:func:`run_cached`, on which
:func:`sweep` is built, serves any grid of independent runs): a table is
saved as CSV beside a JSON file of the parameters that made it, and
reloaded instead of recomputed when a later call asks for the same
parameters with the same code. The code fingerprint (:func:`fingerprint`)
hashes every source file of the package except the purely presentational
ones (:data:`PRESENTATIONAL`), so a new module cannot be forgotten.

A saved table is trusted only after checks: its parameters, the hash of
its task list, its row count (one row per task), its columns and dtypes,
and the SHA-256 of its CSV bytes must match what its JSON file records.
Any failure (a truncated, edited or unreadable file) is a cache miss with
a one-line :class:`~mobman.errors.CacheWarning`; the table is recomputed
and the files are overwritten atomically. A table that cannot be saved is
returned anyway, with a warning.

Where tables go: ``cache_dir`` is read; if the environment variable
``MOBMAN_ATLAS_WRITE_DIR`` is set, a table that was missing is written
there (and read from there too), never into ``cache_dir``, so test and
book builds leave tracked folders unchanged. Unset, missing tables are
written into ``cache_dir``. Without ``cache_dir`` nothing is read or
written.
"""

import concurrent.futures as cf
import hashlib
import inspect
import io
import json
import os
import re
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__, paper
from .algorithms import DIRECTIONS, plan
from .errors import CacheWarning, check_choice, check_positive, check_vector
from .io import write_bytes
from .kinematics import EndogenousKinematics

__all__ = ["sweep", "run_cached", "polar_grid", "fingerprint", "source_files",
           "run_batch",
           "ATLAS_OPTIONS", "COLUMNS", "DTYPES", "PRESENTATIONAL",
           "WRITE_DIR_VARIABLE"]

#: The atlas integrates the flows with the exponential stepper (see
#: mobman.steppers): an order of magnitude fewer Jacobians than RK45 for
#: the adjoint flow, the same outcomes on the nine paper runs.
ATLAS_OPTIONS = {"method": "exponential"}
#: Runs per task sent to a worker (amortises the per-task overhead).
BATCH = 50
#: Columns of a sweep's table.
COLUMNS = ["radius", "angle", "heading", "algorithm", "x", "y", "converged",
           "status", "theta", "error", "dexterity_final", "dexterity_min",
           "njev"]
DTYPES = {**{c: float for c in ("radius", "angle", "heading", "x", "y",
                                  "theta", "error", "dexterity_final",
                                  "dexterity_min")},
           "algorithm": str, "converged": bool, "status": int, "njev": int}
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


def polar_grid(radii=50, angles=50, r_min=1.0, r_max=8.0):
    """Radii and angles of a start grid; `radii`, `angles` are counts.

    Angles are equally spaced on [0, 2 pi) and radii on [r_min, r_max].
    """
    nr = int(check_positive(radii, "radii", integer=True))
    na = int(check_positive(angles, "angles", integer=True))
    r_min = check_positive(r_min, "r_min")
    r_max = check_positive(r_max, "r_max")
    if r_max < r_min:
        raise ValueError(f"r_max must be >= r_min, got {r_max} < {r_min}")
    return (np.linspace(r_min, r_max, nr),
            np.linspace(0.0, 2 * np.pi, na, endpoint=False))


def source_files(root=None):
    """Paths (relative, sorted) of the package's files in the fingerprint.

    Every ``.py`` file under `root` (default: the installed package)
    except those that :data:`PRESENTATIONAL` names.
    """
    root = Path(root) if root is not None else Path(__file__).parent
    names = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.py"))
    return [n for n in names
            if not any(n == rule or (rule.endswith("/") and n.startswith(rule))
                       for rule in PRESENTATIONAL)]


def fingerprint(worker=None, root=None):
    """Hash of the code that determines the tables: 16 hex digits.

    Parameters
    ----------
    worker : callable, optional
        For a worker defined outside the package, the source of its
        module is hashed too.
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
        h.update(inspect.getsource(sys.modules[module]).encode())
    return h.hexdigest()[:16]


def run_batch(tasks, settings):
    """Run a list of (radius, angle, heading, algorithm); rows of the table.

    A module-level function, so that process pools and Dask can ship it.
    """
    robot = paper.robot()
    p0 = paper.initial_configuration(settings["x02"], settings["x03"],
                                     settings["harmonics"])
    rows = []
    for radius, angle, heading, algorithm in tasks:
        q0 = [radius * np.cos(angle), radius * np.sin(angle), heading,
              settings["q04"]]
        kin = EndogenousKinematics(robot, q0, harmonics=settings["harmonics"])
        res = plan(kin, p0, paper.YD, algorithm=algorithm,
                   **settings["options"])
        h = res.history
        rows.append((radius, angle, heading, algorithm, q0[0], q0[1],
                     bool(res.success), int(res.status), res.theta, res.error,
                     float(h.dexterity.iloc[-1]), float(h.dexterity.min()),
                     int(res.njev)))
    return rows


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
    return table.astype({c: _READ[t] for c, t in dtypes.items()})


def _csv_bytes(table):
    return table.to_csv(index=False, float_format="%.17g",
                        lineterminator="\n").encode()


def _load(folder, stem, meta_expected):
    """The checked table of ``folder/stem.csv``, or None (a miss)."""
    csv, meta = folder / f"{stem}.csv", folder / f"{stem}.json"
    if not (csv.exists() or meta.exists()):
        return None
    try:
        meta_found = json.loads(meta.read_text())
        data = csv.read_bytes()
        for field, value in meta_expected.items():
            if meta_found.get(field) != value:
                raise ValueError(f"{field} differs")
        if meta_found.get("sha256") != hashlib.sha256(data).hexdigest():
            raise ValueError("content hash differs")
        dtypes = meta_expected["dtypes"]
        table = _typed(pd.read_csv(io.BytesIO(data), dtype={
            c: _READ[t] for c, t in dtypes.items()}), dtypes)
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
    """Write the table and its JSON (last, with the CSV hash); warn on failure."""
    data = _csv_bytes(table)
    record = {**meta, "sha256": hashlib.sha256(data).hexdigest()}
    try:
        write_bytes(folder / f"{stem}.csv", data)
        write_bytes(folder / f"{stem}.json", json.dumps(record, indent=1) + "\n")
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


# --- the convergence atlas ---------------------------------------------------

def _finite(value, name):
    if isinstance(value, (bool, np.bool_, str)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(check_vector([value], name)[0])


def _nonempty(values, name):
    arr = check_vector(values, name)
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    return arr


def _check_options(options, algorithms, q0, p0, harmonics):
    """Check every plan option here, before any work goes to a worker."""
    params = inspect.signature(plan).parameters
    for key, value in options.items():
        if key not in params or key in ("kin", "p0", "yd", "algorithm"):
            raise ValueError(f"unknown option {key!r} of mobman.plan")
        _jsonable(value, f"option {key!r}")
    check_positive(options.get("tol", params["tol"].default), "tol")
    kin = EndogenousKinematics(paper.robot(), q0, harmonics=harmonics)
    for algorithm in algorithms:
        # same argument checks as the workers' runs; a huge tol stops at once
        plan(kin, p0, paper.YD, algorithm=algorithm, **{**options, "tol": 1e300})


def sweep(radii, angles, headings=(0.0,), algorithms=paper.ALGORITHMS,
          executor=None, progress=True, cache_dir=None, q04=paper.Q04,
          x02=paper.X02, x03=paper.X03, harmonics=2, **options):
    """Run `algorithms` from every start (radius, angle, heading).

    Parameters
    ----------
    radii, angles : array_like
        Polar coordinates of the platform's start positions (the goal is
        at the origin); every combination is run. See :func:`polar_grid`.
    headings : array_like
        Initial headings q03.
    algorithms : sequence of str
        Names in :data:`mobman.algorithms.DIRECTIONS`.
    executor : concurrent.futures.Executor, optional
        Where to run: default, a process pool on the local cores. A Dask
        cluster: ``distributed.Client(...).get_executor()``.
    progress : bool
        Show a tqdm progress bar.
    cache_dir : str or Path, optional
        Folder of saved sweeps: reload a sweep made with the same
        parameters and code, or save this one (see :func:`run_cached`).
    q04, x02, x03, harmonics :
        The paper's reconstructed values (see :mod:`mobman.paper`).
    **options :
        Passed to :func:`mobman.plan`; defaults :data:`ATLAS_OPTIONS`.
        Every option is checked here, in the caller's process (one
        evaluation per algorithm at the first start), before any run is
        sent to a worker: a bad value raises a ValueError naming it.

    Returns
    -------
    pandas.DataFrame
        One row per run, columns :data:`COLUMNS`; ``attrs`` holds the
        ``parameters``, whether the table was ``loaded`` from the cache
        and the wall-clock ``seconds`` the computation took.
    """
    radii = _nonempty(radii, "radii")
    angles = _nonempty(angles, "angles")
    headings = _nonempty(headings, "headings")
    if np.any(radii <= 0):
        raise ValueError("radii must be > 0")
    if isinstance(algorithms, str) or not len(algorithms):
        raise ValueError(f"algorithms must be a non-empty sequence of names, "
                         f"got {algorithms!r}")
    algorithms = tuple(check_choice(a, "algorithm", DIRECTIONS)
                       for a in algorithms)
    harmonics = int(check_positive(harmonics, "harmonics", strict=False,
                                   integer=True))
    q04, x02, x03 = (_finite(v, n) for v, n in ((q04, "q04"), (x02, "x02"),
                                                  (x03, "x03")))
    opts = {**ATLAS_OPTIONS, **options}
    p0 = paper.initial_configuration(x02, x03, harmonics)
    q0 = [radii[0] * np.cos(angles[0]), radii[0] * np.sin(angles[0]),
          headings[0], q04]
    _check_options(opts, algorithms, q0, p0, harmonics)
    settings = {"radii": radii.tolist(), "angles": angles.tolist(),
                "headings": headings.tolist(), "algorithms": list(algorithms),
                "q04": q04, "x02": x02, "x03": x03, "harmonics": harmonics,
                "options": opts}
    tasks = [(float(r), float(a), float(h), alg) for h in headings
             for alg in algorithms for a in angles for r in radii]
    return run_cached(run_batch, tasks, settings, COLUMNS, DTYPES,
                      name="atlas", executor=executor, progress=progress,
                      cache_dir=cache_dir)
