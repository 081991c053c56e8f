"""Convergence atlas: the algorithms over a grid of platform start positions.

The paper tries three start points. :func:`sweep` runs any of the
algorithms of :mod:`mobman.algorithms` from every point of a polar grid
(radius x angle, for a few initial headings) of a problem builder
(``builder(radius, angle, heading, **options) -> mobman.Problem``; by
default :func:`mobman.paper.polar_problem`, the paper's configuration and
goal), in parallel on any
:class:`concurrent.futures.Executor`: local processes by default, or a Dask
cluster through ``distributed.Client(...).get_executor()``.

Results can be kept in a folder: :func:`sweep` is built on
:func:`mobman.tables.run_cached` (re-exported here), which checks a saved
table before it trusts it, recomputes it on any doubt, and writes missing
tables into ``$MOBMAN_ATLAS_WRITE_DIR`` when that is set.
"""

import functools

import numpy as np

from . import compiled_loop, paper
from .algorithms import ALGORITHMS, plan
from .errors import (check_executor, check_names, check_positive,
                     check_vector)
from .problem import Problem, builder_from_spec, builder_spec
from .tables import (BATCH, PRESENTATIONAL, WRITE_DIR_VARIABLE, _jsonable,
                     fingerprint, run_cached, source_files)

__all__ = ["sweep", "run_cached", "polar_grid", "fingerprint", "source_files",
           "run_batch", "BATCH", "ATLAS_OPTIONS", "COLUMNS", "DTYPES",
           "PRESENTATIONAL", "WRITE_DIR_VARIABLE", "MAX_RUNS", "check_size",
           "problem_builder", "NotRun", "NOT_RUN", "rerun", "table_columns"]

#: The atlas integrates the flows with the exponential stepper (see
#: mobman.steppers): an order of magnitude fewer Jacobians than RK45 for
#: the adjoint flow, the same outcomes on the nine paper runs.
ATLAS_OPTIONS = {"method": "exponential"}
#: Largest number of runs of one sweep without ``force=True`` (the book's
#: largest has 22,500; a run takes about 5 ms and its row ~0.5 kB, so this
#: is some minutes and a few hundred MB). Checked before any work.
MAX_RUNS = 250_000
#: Columns of a sweep's table.
COLUMNS = ["radius", "angle", "heading", "algorithm", "x", "y", "converged",
           "status", "theta", "error", "dexterity_final", "dexterity_min",
           "njev"]
#: Column types of a sweep's table.
DTYPES = {**{c: float for c in ("radius", "angle", "heading", "x", "y",
                                  "theta", "error", "dexterity_final",
                                  "dexterity_min")},
           "algorithm": str, "converged": bool, "status": int, "njev": int}


def table_columns(problem):
    """(columns, dtypes) of the table of runs of `problem`'s kind:
    :data:`COLUMNS` and :data:`DTYPES`, and in a scene one more column,
    ``clearance`` (float), the clearance of each run."""
    if problem.scene is None:
        return COLUMNS, DTYPES
    return COLUMNS + ["clearance"], {**DTYPES, "clearance": float}


#: Status of a row whose start the builder refused (:class:`NotRun`): no
#: run was made (not a :class:`mobman.Status`, which describes runs).
NOT_RUN = -1


class NotRun(ValueError):
    """A problem builder's refusal of one start: a row of the sweep.

    A builder raises it for a start that has no run, e.g. a footprint
    overlapping an obstacle (:func:`mobman.obstacles_report.scene_problem`);
    :func:`sweep` records the start as a row with status :data:`NOT_RUN`,
    ``converged`` False, NaN theta, error and dexterity, ``njev`` 0, and
    `clearance` (the start's signed distance) in a scene's ``clearance``
    column. `q0` is the start posture (its x, y go to the row).
    """

    def __init__(self, message, q0=None, clearance=None):
        super().__init__(message)
        self.q0, self.clearance = q0, clearance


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


def check_size(runs, force, what="sweep"):
    """Refuse more than :data:`MAX_RUNS` runs unless `force`; ValueError."""
    if not isinstance(force, (bool, np.bool_)):
        raise ValueError(f"force must be True or False, got {force!r}")
    if runs > MAX_RUNS and not force:
        raise ValueError(f"this {what} has {runs:,} runs, more than MAX_RUNS "
                         f"= {MAX_RUNS:,}; pass force=True to run it anyway")
    return runs


def problem_builder(settings):
    """The problem builder of a sweep's settings: (radius, angle, heading) -> Problem."""
    spec = settings.get("problem")
    if spec is None:    # the paper's problem, with its readings
        return functools.partial(paper.polar_problem, q04=settings["q04"],
                                 x02=settings["x02"], x03=settings["x03"],
                                 harmonics=settings["harmonics"])
    return builder_from_spec(spec)


def run_batch(tasks, settings):
    """Run a list of (radius, angle, heading, algorithm); rows of the table.

    A module-level function, so that process pools and Dask can ship it.
    A batch of :data:`mobman.compiled_loop.PREPARE_FROM` or more
    exponential-stepper runs first prepares the compiled plan loop for its
    robot (the same rows, bit for bit, faster).
    """
    build = problem_builder(settings)
    rows = []
    prepared = len(tasks) < compiled_loop.PREPARE_FROM or \
        settings["options"].get("method") != "exponential"
    for radius, angle, heading, algorithm in tasks:
        try:
            problem = build(radius, angle, heading)
        except NotRun as exc:       # a start without a run: its own row
            nan = float("nan")
            rows.append((radius, angle, heading, algorithm,
                         float(exc.q0[0]), float(exc.q0[1]), False, NOT_RUN,
                         nan, nan, nan, nan, 0)
                        + (() if exc.clearance is None
                           else (float(exc.clearance),)))
            continue
        if not prepared:    # many exponential runs: the compiled loop
            compiled_loop.prepare(problem)
            prepared = True
        res = plan(problem, algorithm=algorithm, **settings["options"])
        h, q0 = res.history, problem.q0
        rows.append((radius, angle, heading, algorithm, float(q0[0]),
                     float(q0[1]), bool(res.success), int(res.status),
                     res.theta, res.error, float(h.dexterity.iloc[-1]),
                     float(h.dexterity.min()), int(res.njev))
                    + ((res.clearance,) if problem.scene is not None else ()))
    return rows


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


def _check_options(options, algorithms, problem):
    """Check every plan option here, before any work goes to a worker."""
    for key, value in options.items():
        if key in ("kin", "p0", "yd", "algorithm", "problem"):
            raise ValueError(f"unknown option {key!r} of mobman.plan")
        _jsonable(value, f"option {key!r}")
    if "tol" in options:
        check_positive(options["tol"], "tol")
    for algorithm in algorithms:
        # plan's own checks (each option belongs to its gain or stepper), as
        # in the workers' runs; a huge tol stops at once
        try:
            plan(problem, algorithm=algorithm, **{**options, "tol": 1e300})
        except TypeError as exc:  # an option that nothing declares
            raise ValueError(f"unknown option of mobman.plan: {exc}") from None


def _first_problem(build, radii, angles, headings):
    """The problem of the first start the builder does not refuse."""
    refusal = None
    for h in headings:
        for a in angles:
            for r in radii:
                try:
                    return build(float(r), float(a), float(h))
                except NotRun as exc:
                    refusal = refusal or exc
    raise ValueError(f"problem refuses every start of the grid: {refusal}")


def sweep(radii, angles, headings=(0.0,), algorithms=paper.ALGORITHMS,
          executor=None, progress=True, cache_dir=None, q04=paper.Q04,
          x02=paper.X02, x03=paper.X03, harmonics=2, force=False,
          problem=None, problem_options=None, **options):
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
        parameters and code, or save this one (see :func:`run_cached`).
    q04, x02, x03, harmonics :
        The paper's reconstructed values (see :mod:`mobman.paper`), for the
        default problem.
    problem : callable, optional
        A problem builder, ``problem(radius, angle, heading,
        **problem_options) -> mobman.Problem``, a module-level function of
        an importable module (the workers import it); default
        :func:`mobman.paper.polar_problem`. Another robot's sweep is the
        same call with another builder.
    problem_options : dict, optional
        JSON-able keyword options of `problem`.
    force : bool
        Run a sweep of more than :data:`MAX_RUNS` runs (refused otherwise,
        before any work).
    **options :
        Passed to :func:`mobman.plan`; defaults :data:`ATLAS_OPTIONS`.
        Every option is checked here, in the caller's process (one
        evaluation per algorithm at the first start), before any run is
        sent to a worker: a bad value raises a ValueError naming it.

    Returns
    -------
    pandas.DataFrame
        One row per run, columns :data:`COLUMNS` (and ``clearance``,
        :attr:`mobman.PlanResult.clearance`, when the builder's problems
        have a scene); a start the builder refuses (:class:`NotRun`) is a
        row with status :data:`NOT_RUN`; ``attrs`` holds the
        ``parameters``, whether the table was ``loaded`` from the cache
        and the wall-clock ``seconds`` the computation took.
    """
    radii = _nonempty(radii, "radii")
    angles = _nonempty(angles, "angles")
    headings = _nonempty(headings, "headings")
    if np.any(radii <= 0):
        raise ValueError("radii must be > 0")
    algorithms = check_names(algorithms, "algorithms", ALGORITHMS,
                             "algorithm", empty=False)
    check_executor(executor)
    check_size(radii.size * angles.size * headings.size * len(algorithms),
               force)
    harmonics = int(check_positive(harmonics, "harmonics", strict=False,
                                   integer=True))
    q04, x02, x03 = (_finite(v, n) for v, n in ((q04, "q04"), (x02, "x02"),
                                                  (x03, "x03")))
    opts = {**ATLAS_OPTIONS, **options}
    settings = {"radii": radii.tolist(), "angles": angles.tolist(),
                "headings": headings.tolist(), "algorithms": list(algorithms),
                "q04": q04, "x02": x02, "x03": x03, "harmonics": harmonics,
                "options": opts}
    if problem is not None:
        if (q04, x02, x03, harmonics) != (paper.Q04, paper.X02, paper.X03, 2):
            raise ValueError("q04, x02, x03 and harmonics are options of the "
                             "paper's problem; with problem=..., give "
                             "problem_options")
        settings["problem"] = builder_spec(problem, problem_options)
    elif problem_options:
        raise ValueError("problem_options need a problem builder (problem=...)")
    first = _first_problem(problem_builder(settings), radii, angles, headings)
    if not isinstance(first, Problem):
        raise ValueError("problem must return a mobman.Problem, got "
                         f"{type(first).__name__}")
    _check_options(opts, algorithms, first)
    tasks = [(float(r), float(a), float(h), alg) for h in headings
             for alg in algorithms for a in angles for r in radii]
    columns, dtypes = table_columns(first)
    return run_cached(run_batch, tasks, settings, columns, dtypes,
                      name="atlas", executor=executor, progress=progress,
                      cache_dir=cache_dir)


def rerun(table, executor=None, progress=False, cache_dir=None, **options):
    """The runs of some rows of an atlas table again, with other plan options.

    ``atlas.rerun(failing, method="RK45")`` runs each row's start and
    algorithm again on the sweep's problem (its parameters, kept in
    ``table.attrs``, as every row selection of a sweep keeps them), with
    :func:`mobman.plan`'s `options` in place of the sweep's: a check of
    the sweep's outcomes by another integrator, say.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of a table of :func:`sweep` (a selection of them: the
        failures of one algorithm at one heading, say), in any order; a
        row without a run (status :data:`NOT_RUN`) is refused.
    executor, progress, cache_dir :
        As for :func:`sweep`: the table of reruns is cached like a sweep's
        (its key holds the sweep's parameters, these rows and `options`).
    **options :
        Options of :func:`mobman.plan` for the reruns; none gives plan's
        defaults (``method="RK45"``). Checked at the first row before any
        run is sent to a worker.

    Returns
    -------
    pandas.DataFrame
        One row per row of `table`, in its order, columns :data:`COLUMNS`
        (and ``clearance`` in a scene), ``attrs`` as for :func:`sweep`.
    """
    import pandas as pd
    if not isinstance(table, pd.DataFrame):
        raise ValueError("table must be rows of an atlas table (a DataFrame), "
                         f"got {type(table).__name__}")
    params = table.attrs.get("parameters")
    sweep_keys = ("radii", "angles", "headings", "algorithms", "options")
    if not isinstance(params, dict):
        raise ValueError("table must be rows of a table of atlas.sweep (its "
                         "attrs['parameters'] say which problem it ran); "
                         "these rows have none")
    if not (all(k in params for k in sweep_keys) and (
            "problem" in params or
            all(k in params for k in ("q04", "x02", "x03", "harmonics")))):
        raise ValueError("table must be rows of a table of atlas.sweep; its "
                         "attrs['parameters'] are another table's (keys "
                         f"{', '.join(map(str, params))})")
    missing = [c for c in ("radius", "angle", "heading", "algorithm", "status")
               if c not in table.columns]
    if missing:
        raise ValueError("table must have the atlas's columns; it has no "
                         f"{', '.join(missing)}")
    if not len(table):
        raise ValueError("table must have at least one row to run again")
    if "algorithm" in options:
        raise ValueError("algorithm is each row's: select the rows of the "
                         "algorithm to run again, not an option")
    check_executor(executor)
    if (table.status == NOT_RUN).any():
        raise ValueError("table has rows without a run (status NOT_RUN); "
                         "leave them out")
    settings = {k: v for k, v in params.items() if k != "code"}
    settings["options"] = dict(options)
    tasks = [(float(r.radius), float(r.angle), float(r.heading), str(r.algorithm))
             for r in table.itertuples()]
    algorithms = list(dict.fromkeys(t[3] for t in tasks))
    first = problem_builder(settings)(*tasks[0][:3])
    _check_options(settings["options"], algorithms, first)
    columns, dtypes = table_columns(first)
    return run_cached(run_batch, tasks, settings, columns, dtypes,
                      name="atlas-rerun", executor=executor,
                      progress=progress, cache_dir=cache_dir)
