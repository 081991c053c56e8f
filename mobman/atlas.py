"""Convergence atlas: the algorithms over a grid of platform start positions.

The paper tries three start points. :func:`sweep` runs any of the
algorithms of :mod:`mobman.algorithms` from every point of a polar grid
(radius x angle, for a few initial headings) with the paper's initial
configuration and goal, in parallel on any
:class:`concurrent.futures.Executor`: local processes by default, or a Dask
cluster through ``distributed.Client(...).get_executor()``.

Results can be kept in a folder: a sweep is saved as CSV beside a JSON file
of the parameters that made it, and reloaded instead of recomputed when a
later call asks for the same parameters with the same code (a fingerprint
of the modules that determine the results is part of the parameters).
"""

import concurrent.futures as cf
import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from . import __version__, paper
from .algorithms import ALGORITHMS, plan
from .errors import check_choice, check_positive, check_vector
from .figures import atomic_write
from .kinematics import EndogenousKinematics

__all__ = ["sweep", "polar_grid", "ATLAS_OPTIONS", "COLUMNS"]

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
_DTYPES = {**{c: float for c in ("radius", "angle", "heading", "x", "y",
                                  "theta", "error", "dexterity_final",
                                  "dexterity_min")},
           "algorithm": str, "converged": bool, "status": int, "njev": int}
#: Modules whose source determines the results (the cache fingerprint).
_SOURCES = ["model.py", "controls.py", "kernel_template.py", "kinematics.py",
            "steppers.py",
            "jacobian.py", "algorithms.py", "paper.py", "atlas.py"]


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


def _fingerprint():
    root = Path(__file__).parent
    h = hashlib.sha256(__version__.encode())
    for name in _SOURCES:
        h.update((root / name).read_bytes())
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


def _load(folder, key, parameters):
    csv, meta = folder / f"atlas-{key}.csv", folder / f"atlas-{key}.json"
    if not (csv.exists() and meta.exists()):
        return None
    if json.loads(meta.read_text()) != parameters:
        return None
    return pd.read_csv(csv, dtype=_DTYPES)[COLUMNS]


def _save(folder, key, parameters, table):
    atomic_write(folder / f"atlas-{key}.csv",
                 lambda tmp: table.to_csv(tmp, index=False, float_format="%.17g"))
    atomic_write(folder / f"atlas-{key}.json",
                 lambda tmp: Path(tmp).write_text(json.dumps(parameters, indent=1)))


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
        Names in :data:`mobman.algorithms.ALGORITHMS`.
    executor : concurrent.futures.Executor, optional
        Where to run: default, a process pool on the local cores. A Dask
        cluster: ``distributed.Client(...).get_executor()``.
    progress : bool
        Show a tqdm progress bar.
    cache_dir : str or Path, optional
        Folder of saved sweeps: reload a sweep made with the same
        parameters and code, or save this one there.
    q04, x02, x03, harmonics :
        The paper's reconstructed values (see :mod:`mobman.paper`).
    **options :
        Passed to :func:`mobman.plan`; defaults :data:`ATLAS_OPTIONS`.

    Returns
    -------
    pandas.DataFrame
        One row per run, columns :data:`COLUMNS`; ``attrs`` holds the
        ``parameters``, whether the table was ``loaded`` from the cache
        and the wall-clock ``seconds`` the computation took.
    """
    radii = check_vector(radii, "radii")
    angles = check_vector(angles, "angles")
    headings = check_vector(headings, "headings")
    if np.any(radii <= 0):
        raise ValueError("radii must be > 0")
    algorithms = tuple(check_choice(a, "algorithm", ALGORITHMS)
                       for a in algorithms)
    opts = {**ATLAS_OPTIONS, **options}
    settings = {"q04": float(q04), "x02": float(x02), "x03": float(x03),
                "harmonics": int(harmonics), "options": opts}
    parameters = {"radii": radii.tolist(), "angles": angles.tolist(),
                  "headings": headings.tolist(), "algorithms": list(algorithms),
                  **settings, "code": _fingerprint()}
    key = hashlib.sha256(json.dumps(parameters, sort_keys=True).encode()
                         ).hexdigest()[:16]
    folder = Path(cache_dir) if cache_dir is not None else None
    if folder is not None:
        table = _load(folder, key, parameters)
        if table is not None:
            table.attrs.update(parameters=parameters, loaded=True, seconds=0.0)
            return table

    tasks = [(float(r), float(a), float(h), alg) for h in headings
             for alg in algorithms for a in angles for r in radii]
    batches = [tasks[i:i + BATCH] for i in range(0, len(tasks), BATCH)]
    t0 = time.perf_counter()
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=os.cpu_count())
    try:
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=len(tasks), unit="run")
        else:
            bar = None
        futures = {executor.submit(run_batch, b, settings): i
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
    rows = [row for batch in done for row in batch]
    table = pd.DataFrame(rows, columns=COLUMNS)
    seconds = time.perf_counter() - t0
    if folder is not None:
        _save(folder, key, parameters, table)
    table.attrs.update(parameters=parameters, loaded=False, seconds=seconds)
    return table
