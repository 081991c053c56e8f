"""Analysis behind the notebooks and the reproduction report.

Everything the book states about a result is computed here once, from
the public API (:func:`mobman.plan`, :mod:`mobman.paper`), so that the
notebooks and the report only call and print:

==========================  ===============================================
function                    what
==========================  ===============================================
:func:`log_slope`           fitted slope of ln||e|| against theta (Sec. 3)
:func:`polar_posture`       platform posture from polar start coordinates
:func:`run_table`           the nine-run table, with both dexterities
:func:`lambda_max`          largest eigenvalue of the dexterity matrix (11)
:func:`euler_table`         outcome of each run under explicit Euler steps
:func:`euler_sweep`         the finer Euler sweep: outcome, theta and the
                            critical step h* along each run
:func:`reading_effects`     outcome over the readings of the unreadable
                            values of the scan
:func:`failing`             which runs of a table did not converge
:func:`outcome`             a run's outcome with reproducible digits only
:func:`robust_table`        a run table printed the same way
==========================  ===============================================
"""

import numpy as np
import pandas as pd

from . import jacobian as jac
from . import paper
from .algorithms import plan
from .errors import check_choice
from .problem import Problem, builder_from_spec, builder_spec, polar_start

__all__ = ["log_slope", "polar_posture", "run_table", "lambda_max", "outcome",
           "robust_table", "NEAR_SINGULAR",
           "euler_table", "euler_sweep", "EULER_STEPS", "reading_effects",
           "failing", "READINGS", "STABILITY_LIMIT", "reading_name", "READING_NAMES", "styled"]

#: Explicit Euler on de/dtheta = -gamma D e is stable while
#: h * gamma * lambda_max(D) stays below this bound.
STABILITY_LIMIT = 2.0

#: Fixed steps of :func:`euler_sweep`: 0.01 to 0.15.
EULER_STEPS = (0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.12, 0.15)

#: Plausible readings of each unreadable value of the scan: name ->
#: (keyword of :func:`paper.run` or of the start angles, readings). The
#: first reading is ours.
READINGS = {
    "angle of Q": ("Q", (np.pi / 2, np.pi / 4, 3 * np.pi / 4)),
    "angle of R": ("R", (np.pi, 2 * np.pi / 3, 4 * np.pi / 3)),
    "q04": ("q04", (0.0, np.pi / 8, np.pi / 6, np.pi / 4, np.pi / 3)),
    "x02": ("x02", (np.pi / 2, 2.0, 0.5)),
    "x03": ("x03", (np.pi / 4, np.pi / 6, np.pi / 3, np.pi / 2)),
    "tolerance": ("tol", (1e-2, 1e-3)),
}


def log_slope(history):
    """Slope of a straight line fitted to ln||e|| against theta.

    Along (15) and (24) the error is e(0) exp(-gamma theta), so the slope
    is -gamma.

    Parameters
    ----------
    history : pandas.DataFrame
        A run's history, with columns ``theta`` and ``error``.
    """
    if len(history) < 2:
        raise ValueError("a log-slope needs at least two points of history")
    return float(np.polyfit(history.theta, np.log(history.error), 1)[0])


def polar_posture(radius, angle, heading=0.0, q04=0.0):
    """The car's posture q0 = (r cos a, r sin a, heading, q04) of a start:
    :func:`mobman.problem.polar_start`."""
    return polar_start(radius, angle, heading, (q04,))


def lambda_max(result):
    """Largest eigenvalue of the dexterity matrix (11) along a run."""
    kin, cols = result.kin, list(result.kin.names)
    return max(float(np.linalg.eigvalsh(kin.dexterity_matrix(p))[-1])
               for p in result.history[cols].to_numpy())


def _extended_dexterity(result):
    kin, cols = result.kin, list(result.kin.names)
    return min(jac.dexterity(kin.extended_jacobian(p))
               for p in result.history[cols].to_numpy())


def run_table(results):
    """The runs of :func:`paper.run_all` as a table.

    ``min_dexterity_J`` is the smallest dexterity (12) of J along the run;
    for the extended runs ``min_dexterity_extended`` is the smallest
    dexterity of the extended Jacobian (19), which the extended flow
    inverts (NaN for the other algorithms: not applicable).
    """
    rows = []
    for (start, alg), r in results.items():
        rows.append({"start": start, "algorithm": alg,
                     "converged": bool(r.success), "theta_final": r.theta,
                     "error_final": r.error, "evaluations": r.njev,
                     "min_dexterity_J": float(r.history.dexterity.min()),
                     "min_dexterity_extended": (_extended_dexterity(r)
                                                if alg == "extended"
                                                else np.nan)})
    return pd.DataFrame(rows)


def failing(table):
    """The runs of a table that did not converge, as ``"Q adjoint"``."""
    bad = table[~table.converged.astype(bool)]
    return ", ".join(f"{s} {a}" for s, a in zip(bad.start, bad.algorithm)) \
        or "none"


def euler_table(steps=(0.1, 0.05), q04_values=(0.0, np.pi / 4),
                cache_dir=None):
    """Each paper run under RK45 and under explicit Euler at each step.

    The paper does not say how it integrated theta. Explicit Euler on the
    adjoint's error dynamics de/dtheta = -gamma D e (30) is stable only
    while h gamma lambda_max(D) < 2 (:data:`STABILITY_LIMIT`).

    Returns
    -------
    pandas.DataFrame
        One row per (q04, integrator, start, algorithm): ``q04``,
        ``integration`` ("RK45" or "Euler h=<step>"), ``start``,
        ``algorithm``, ``converged``, ``theta_final``, ``h_gamma_lmax``
        (h gamma lambda_max(D) along the RK45 run, for each step; NaN for
        RK45 itself).

    With `cache_dir`, the table is loaded from (or computed into) the
    checked table cache of :func:`mobman.tables.run_cached`.
    """
    tasks = [(float(q04), start, alg, None if h is None else float(h))
             for q04 in q04_values for start in paper.START_POINTS
             for alg in paper.ALGORITHMS for h in (None, *steps)]
    if cache_dir is None:
        return pd.DataFrame(euler_batch(tasks, {}), columns=_EULER_COLUMNS)
    from .peers._cache import SerialExecutor
    from .tables import run_cached
    return run_cached(euler_batch, tasks, {}, _EULER_COLUMNS, _EULER_DTYPES,
                      name="report-euler", executor=SerialExecutor(),
                      progress=False, cache_dir=cache_dir)


_EULER_COLUMNS = ["q04", "integration", "start", "algorithm", "converged",
                  "theta_final", "h_gamma_lmax"]
_EULER_DTYPES = {"q04": float, "integration": str, "start": str,
                 "algorithm": str, "converged": bool, "theta_final": float,
                 "h_gamma_lmax": float}


def euler_batch(tasks, settings):
    """Rows of :func:`euler_table` for tasks ``(q04, start, alg, step)``.

    A step of None is the RK45 run; each Euler row needs lambda_max along
    the RK45 run, computed once per (q04, start, alg) in the batch.
    """
    lams, rows = {}, []
    for q04, start, alg, h in tasks:
        key = (q04, start, alg)
        if h is None or key not in lams:
            ref = paper.run(start, alg, q04=q04)
            lams[key] = lambda_max(ref)
        if h is None:
            rows.append((q04, "RK45", start, alg, bool(ref.success),
                         float(ref.theta), np.nan))
        else:
            r = paper.run(start, alg, q04=q04, method="euler", step=h)
            rows.append((q04, f"Euler h={h:g}", start, alg, bool(r.success),
                         float(r.theta), h * paper.GAMMA * lams[key]))
    return rows


def euler_sweep(steps=EULER_STEPS, starts=tuple(paper.START_POINTS),
                algorithms=tuple(paper.ALGORITHMS), cache_dir=None,
                problem=None, problem_options=None):
    """The paper's runs under explicit Euler at each step, and RK45.

    The paper does not say how it integrated theta. Explicit Euler on
    the adjoint's error dynamics de/dtheta = -gamma D e (30) is stable
    only while h < h* = 2 / (gamma lambda_max(D))
    (:data:`STABILITY_LIMIT`); this measures h* along every run. For the
    pseudoinverse flows (15) and (24) the linearised error dynamics is
    de/dtheta = -gamma e (J J# = I, (13), (23)), so their linear bound is
    2 / gamma; h* of D is given for them too, for comparison.

    Parameters
    ----------
    steps : sequence of float
        Positive Euler steps h.
    starts, algorithms : sequence of str
        Start points of ``mobman.paper.START_POINTS`` (or the labels that
        `problem` takes) and algorithms of :data:`paper.ALGORITHMS`.
    cache_dir : str or Path, optional
        Load the table from (or compute it into) the checked table cache
        of :func:`mobman.tables.run_cached`; None: compute it here.
    problem : callable, optional
        A problem builder ``problem(start, **problem_options) ->
        mobman.Problem``, a module-level function (default
        :func:`mobman.paper.problem`): the same sweep for another robot.
    problem_options : dict, optional
        JSON-able keyword options of `problem`.

    Returns
    -------
    pandas.DataFrame
        One row per (start, algorithm, integration), the RK45 run first
        and then each step: ``start``, ``algorithm``, ``method`` ("RK45"
        or "Euler"), ``step`` (h; NaN for RK45), ``converged``,
        ``status`` (of :class:`mobman.PlanResult`), ``theta_final``,
        ``lambda_max`` (largest eigenvalue of D over the run's recorded
        points) and ``h_star`` (2 / (gamma lambda_max), the smallest
        critical step along the run).
    """
    steps = [float(h) for h in steps]
    if not steps or not all(np.isfinite(h) and h > 0 for h in steps):
        raise ValueError(f"steps must be positive numbers, got {steps!r}")
    settings = {}
    if problem is None:
        if problem_options:
            raise ValueError("problem_options need a problem builder "
                             "(problem=...)")
        for s in starts:
            check_choice(s, "start", paper.START_POINTS)
    else:
        settings["problem"] = builder_spec(problem, problem_options)
        starts = [str(s) for s in starts]
        for s in starts[:1]:
            if not isinstance(builder_from_spec(settings["problem"])(s),
                              Problem):
                raise ValueError("problem must return a mobman.Problem")
    for a in algorithms:
        check_choice(a, "algorithm", paper.ALGORITHMS)
    tasks = [(s, a, h) for s in starts for a in algorithms
             for h in (None, *steps)]
    if cache_dir is None:
        return pd.DataFrame(sweep_batch(tasks, settings),
                            columns=_SWEEP_COLUMNS)
    from .peers._cache import SerialExecutor
    from .tables import run_cached
    return run_cached(sweep_batch, tasks, settings, _SWEEP_COLUMNS,
                      _SWEEP_DTYPES,
                      name="report-euler-sweep", executor=SerialExecutor(),
                      progress=False, cache_dir=cache_dir)


_SWEEP_COLUMNS = ["start", "algorithm", "method", "step", "converged",
                  "status", "theta_final", "lambda_max", "h_star"]
_SWEEP_DTYPES = {"start": str, "algorithm": str, "method": str,
                 "step": float, "converged": bool, "status": int,
                 "theta_final": float, "lambda_max": float, "h_star": float}


def sweep_batch(tasks, settings):
    """Rows of :func:`euler_sweep` for tasks ``(start, alg, step)``.

    A step of None is the RK45 run; ``settings["problem"]`` (optional) is
    a :func:`mobman.problem.builder_spec` (default :func:`paper.problem`).
    """
    spec = settings.get("problem")
    build = paper.problem if spec is None else builder_from_spec(spec)
    rows, problems = [], {}
    for start, alg, h in tasks:
        if start not in problems:
            problems[start] = build(start)
        prob = problems[start]
        if h is None:
            r = plan(prob, algorithm=alg)
        else:
            r = plan(prob, algorithm=alg, method="euler", step=h)
        lam = lambda_max(r)
        rows.append((start, alg, "RK45" if h is None else "Euler",
                     np.nan if h is None else float(h), bool(r.success),
                     int(r.status), float(r.theta), lam,
                     STABILITY_LIMIT / (prob.gamma * lam)))
    return rows


def _runs_with(name, value):
    """The nine runs with one unreadable value set to `value`."""
    key, _ = READINGS[name]
    rows = []
    for start in paper.START_POINTS:
        for alg in paper.ALGORITHMS:
            if key in paper.START_POINTS:
                radius, angle = paper.START_POINTS[start]
                if start == key:
                    angle = value
                r = plan(paper.polar_problem(radius, angle), algorithm=alg)
            else:
                r = paper.run(start, alg, **{key: value})
            rows.append({"start": start, "algorithm": alg,
                         "converged": bool(r.success), "theta_final": r.theta})
    return pd.DataFrame(rows)


def reading_effects(names=tuple(READINGS), cache_dir=None):
    """The nine runs for each plausible reading of each unreadable value.

    Parameters
    ----------
    names : sequence of str
        Keys of :data:`READINGS`.
    cache_dir : str or Path, optional
        Load the table from (or compute it into) the checked table cache
        of :func:`mobman.tables.run_cached`; None: compute it here.

    Returns
    -------
    pandas.DataFrame
        One row per (value, reading): ``value``, ``reading``, ``ours``
        (the reading the book uses), ``failing`` (the runs that do not
        converge, see :func:`failing`), ``converged`` (how many of nine)
        and ``theta_shift`` (largest |theta_final - ours| over the runs
        that converge under both readings).
    """
    tasks = [(name, float(value), i == 0) for name in names
             for i, value in enumerate(READINGS[name][1])]
    if cache_dir is None:
        return pd.DataFrame(reading_batch(tasks, {}), columns=_READING_COLUMNS)
    from .peers._cache import SerialExecutor
    from .tables import run_cached
    return run_cached(reading_batch, tasks, {}, _READING_COLUMNS,
                      _READING_DTYPES, name="report-readings",
                      executor=SerialExecutor(), progress=False,
                      cache_dir=cache_dir)


_READING_COLUMNS = ["value", "reading", "ours", "failing", "converged",
                    "theta_shift"]
_READING_DTYPES = {"value": str, "reading": float, "ours": bool,
                   "failing": str, "converged": int, "theta_shift": float}


def reading_batch(tasks, settings):
    """Rows of :func:`reading_effects` for tasks ``(name, value, ours)``.

    The runs under our readings are computed once per batch.
    """
    base = _runs_with("q04", paper.Q04)
    rows = []
    for name, value, ours in tasks:
        t = base if ours else _runs_with(name, value)
        ok = t.converged & base.converged
        shift = np.abs(t.theta_final[ok] - base.theta_final[ok])
        rows.append((name, value, ours, failing(t), int(t.converged.sum()),
                     float(shift.max()) if ok.any() else np.nan))
    return rows

#: The readings :func:`reading_name` calls by name (multiples of π).
READING_NAMES = {np.pi / 2: "π/2", np.pi / 4: "π/4", 3 * np.pi / 4: "3π/4",
                 np.pi: "π", 2 * np.pi / 3: "2π/3", 4 * np.pi / 3: "4π/3",
                 np.pi / 8: "π/8", np.pi / 6: "π/6", np.pi / 3: "π/3",
                 0.0: "0"}


def reading_name(value):
    """A reading of :data:`READINGS` as the book prints it: a multiple of
    π by name (:data:`READING_NAMES`), any other value with ``%g``.

    >>> reading_name(3 * np.pi / 4), reading_name(0.01)
    ('3π/4', '0.01')
    """
    value = float(value)
    return next((name for x, name in READING_NAMES.items()
                 if np.isclose(value, x)), f"{value:g}")


def styled(table, left=False):
    """`table` (a DataFrame) as the book's pages show a table: a pandas
    Styler without the index, with the class ``dataframe`` (which a Styler
    does not set, and by which the book's theme styles a table), its
    column names free to break after "_" (``<wbr>``); `left` aligns the
    cells and the column names to the left (tables of text)."""
    out = (table.style.hide(axis="index")
           .set_table_attributes('class="dataframe"')
           .format_index(lambda c: str(c).replace("_", "_<wbr>"), axis=1))
    if left:
        out = (out.set_properties(**{"text-align": "left"})
               .set_table_styles([{"selector": "th", "props": "text-align: left"}]))
    return out


#: Below this dexterity (12) a stalled run is near a singular configuration
#: (the threshold of :func:`mobman.plan`'s messages).
NEAR_SINGULAR = 1e-3
#: The bound :func:`outcome` prints for the final dexterity of a stall: a
#: decade above NEAR_SINGULAR, so that a dexterity near 1e-3 does not print
#: differently on different machines.
STALL_BOUND = 1e-2


def outcome(result, digits=3):
    """A run's outcome in words, with only the digits any machine repeats.

    A converged run ends at a well-conditioned theta, printed with
    `digits` decimals. A run that stalls near a singular configuration
    stops where a stall test fires on a nearly frozen flow: its theta,
    dexterity and Jacobian count move with the last bits of the
    arithmetic, so only coarse values and a bound are given.
    """
    if result.success:
        return f"converged at theta = {result.theta:.{digits}f}"
    dex = float(result.history.dexterity.iloc[-1])
    near = (f"dexterity < {STALL_BOUND:g}" if dex < STALL_BOUND
            else f"dexterity {dex:.1f}")
    return (f"did not converge (status {result.status}): ||e|| = "
            f"{result.error:.1f} at theta ~ {result.theta:.0f}, {near}")


def robust_table(table):
    """A run table (:func:`run_table` or :func:`paper.run_all`) as text
    columns that carry only reproducible digits (see :func:`outcome`)."""
    out = table.copy()
    ok = table.converged.astype(bool)
    dcol = "min_dexterity_J" if "min_dexterity_J" in table else "min_dexterity"
    out["theta_final"] = [f"{t:.4f}" if c else f"~{t:.0f} (stalled)"
                          for t, c in zip(table.theta_final, ok)]
    out["error_final"] = [f"{e:.2e}" if c else f"{e:.1f}"
                          for e, c in zip(table.error_final, ok)]
    out["evaluations"] = [str(n) if c else "(varies)"
                          for n, c in zip(table.evaluations, ok)]
    out[dcol] = [f"{d:.3f}" if d >= NEAR_SINGULAR else f"< {NEAR_SINGULAR:g}"
                 for d in table[dcol]]
    if "min_dexterity_extended" in table:
        out["min_dexterity_extended"] = [
            "" if np.isnan(d) else f"{d:.1e}" for d in
            table.min_dexterity_extended]
    return out
