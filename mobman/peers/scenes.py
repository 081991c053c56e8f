"""The chapter-11 peers on the obstacle scenes of the null-space flow (16).

:func:`compare` runs, from the paper's starts in one :class:`mobman.Scene`
(default :func:`mobman.scene.paper_scene`), with one tolerance:

* the plain flows (15) and (24), which do not see the obstacles, and the
  same flows with the obstacle cost :class:`mobman.costs.Obstacles` of
  weight :data:`mobman.obstacles_report.OBSTACLE_WEIGHT` in their
  null-space move ((16) and its extended analogue), by :func:`mobman.plan`;
* ``scipy.optimize.least_squares`` on K(p) - y_d, which cannot avoid
  anything (:func:`mobman.peers.least_squares.least_squares_run`);
* IPOPT on the least-energy problem with the clearance as constraints at
  the RK4 nodes, in the coefficients p of (2) and by direct multiple
  shooting (:mod:`mobman.peers.casadi`, argument ``scene``; each node
  clears by its chord allowance, so that the segments between the nodes
  clear too);
* OMPL's KPIECE1 and RRT with a state validity checker for the same
  obstacles and footprint (:func:`mobman.peers.ompl.plan_ompl`).

The budgets and rules are chapter 11's (:mod:`mobman.peers.side_by_side`):
every method is warm before it is timed (set-up apart), IPOPT and the
flows start from the paper's p0, OMPL has :data:`mobman.peers.ompl.BUDGET`
seconds and seed :data:`mobman.peers.ompl.SEED`. Every number that says
whether a motion reaches and clears is mobman's: for a result in the
coefficient space, the error ||K(p) - y_d|| by the kernel and the
clearance along the kernel's RK4 nodes; for multiple shooting and OMPL,
their piecewise-constant controls integrated again by the same RK4 and
the clearance over all those substeps. The clearance is the minimum
signed distance along the straight segments between the nodes
(:meth:`mobman.Scene.clearance` with ``segments=True``, what
:attr:`mobman.PlanResult.clearance` reports). A motion succeeds when it
reaches (||e|| < tol) and its clearance is >= 0.
"""

import time

import numpy as np
import pandas as pd

from .. import paper
from ..algorithms import METHODS as STEPPERS
from ..algorithms import plan
from ..costs import Obstacles
from ..errors import check_choice, check_executor, check_names, check_positive
from ..obstacles_report import OBSTACLE_WEIGHT
from ..scene import Scene, check_scene
from . import casadi as _casadi
from . import ompl as _ompl
from ._available import missing
from ._cache import flat_columns, p_cells, unflatten_p
from .grids import _clear, _overlap
from .least_squares import least_squares_run, motion_clearance
from .side_by_side import energy_and_length

__all__ = ["METHODS", "COLUMNS", "compare", "compare_batch", "compare_cached",
           "summary", "grid", "grid_batch", "GRID_COLUMNS", "GRID_METHODS"]

#: The methods of :func:`compare`: name -> what runs.
METHODS = {
    "pinv": "pseudoinverse flow (15), blind to the obstacles",
    "extended": "extended Jacobian flow (24), blind to the obstacles",
    "pinv + obstacles": "(16): (15) with the obstacle cost in Ker J",
    "extended + obstacles": "(24) with the obstacle cost, its own projector",
    "least_squares": "scipy least_squares, analytic J, blind to the obstacles",
    "IPOPT, coefficients": "min ||p||^2 in the coefficients of (2), every RK4 "
                           "node clear by its chord allowance",
    "IPOPT, multiple shooting": "piecewise-constant u, min energy, every RK4 "
                                "node clear by its chord allowance",
    "OMPL KPIECE1": "kinodynamic KPIECE1, states clear of the obstacles",
    "OMPL RRT": "kinodynamic RRT, states clear of the obstacles",
}
_FLOWS = ("pinv", "extended", "pinv + obstacles", "extended + obstacles")
_IPOPT = ("IPOPT, coefficients", "IPOPT, multiple shooting")
_OMPL = {"OMPL KPIECE1": "KPIECE1", "OMPL RRT": "RRT"}
#: Columns of :func:`compare`'s table (``p``: an array or None).
COLUMNS = ["start", "method", "success", "reached", "error", "clearance",
           "closest", "energy", "path_length", "norm_p", "seconds",
           "setup_seconds", "jacobians", "evaluations", "iterations",
           "message", "p"]
#: Steps the warm-up run of each flow takes (compiles its kernels).
_WARM_STEPS = 3


def _check_starts(starts, scene):
    """The start names, each footprint clear of the scene; else ValueError."""
    starts = check_names(starts, "starts", paper.START_POINTS, "start",
                         empty=False)
    for s in starts:
        try:
            scene.check_start(paper.start_posture(s))
        except ValueError as exc:
            raise ValueError(f"starts[{s!r}]: {exc}") from None
    return starts


def _check_arguments(tol, budget, seed, methods):
    """The options that compare, compare_cached and grid share, checked:
    (tol, budget, seed, methods)."""
    tol = check_positive(tol, "tol")
    budget = check_positive(budget, "budget")
    seed = check_positive(seed, "seed", strict=False, integer=True)
    methods = check_names(methods, "methods", METHODS, "method", empty=False)
    return tol, budget, seed, methods


def _check_flow_options(stepper, weight):
    """The flows' stepper and obstacle weight of compare and compare_cached,
    checked; returns the weight."""
    check_choice(stepper, "stepper", STEPPERS)
    return check_positive(weight, "weight")


def _row(start, method, **values):
    row = dict.fromkeys(COLUMNS)
    row.update(success=False, reached=False)
    row.update(start=start, method=method, **values)
    return row


def _finish(row):
    """Set ``success`` from ``reached`` and ``clearance``."""
    c = row.get("clearance")
    row["success"] = bool(row["reached"] and c is not None and _clear(c))
    return row


def _coefficients(kin, yd, scene, start, method, p, tol, ok, **values):
    """A row for a result p in the coefficient space, re-checked by the kernel."""
    p = np.asarray(p, float)
    err = float(np.linalg.norm(kin.output(p) - yd))
    clearance, closest = motion_clearance(kin, p, scene)
    energy, length = energy_and_length(kin, p)
    return _finish(_row(start, method, reached=bool(ok and err < tol),
                        error=err, clearance=clearance, closest=closest,
                        energy=energy, path_length=length,
                        norm_p=float(np.linalg.norm(p)), p=p, **values))


def _motion(scene, yd, q, x, start, method, tol, ok, **values):
    """A row for a motion given by its postures q at every RK4 substep."""
    arm = paper.robot().arm
    err = float(np.linalg.norm(arm.value(q[-1], x) - yd))
    if len(scene):
        c = scene.clearance(q, segments=True)
        clearance, closest = float(c.value), c.name
    else:
        clearance, closest = float("nan"), ""
    length = float(np.sum(np.hypot(*np.diff(q[:, :2], axis=0).T)))
    return _finish(_row(start, method, reached=bool(ok and err < tol),
                        error=err, clearance=clearance, closest=closest,
                        path_length=length, **values))


def compare(scene=None, starts=("P", "Q", "R"), tol=paper.TOL,
            budget=_ompl.BUDGET, seed=_ompl.SEED, methods=tuple(METHODS),
            stepper="RK45", weight=OBSTACLE_WEIGHT, **plan_options):
    """Every method of :data:`METHODS` from the paper's starts in `scene`.

    Parameters
    ----------
    scene : mobman.Scene, optional
        Default :func:`mobman.scene.paper_scene`. A start whose footprint
        overlaps an obstacle is a ValueError (before any computation).
    starts : sequence of {"P", "Q", "R"}
    tol : float
        One tolerance for every method (flows' stopping test, IPOPT's
        constraint, OMPL's goal region, least_squares' success).
    budget, seed :
        OMPL's time budget per problem (s) and seed.
    methods : sequence of str
        Names in :data:`METHODS`.
    stepper : str
        The flows' integrator (a :data:`mobman.algorithms.METHODS` name):
        ``"RK45"`` as in chapter 11's comparison table, or
        ``"exponential"`` as in the atlases.
    weight : float
        Weight of :class:`mobman.costs.Obstacles` in the ``+ obstacles``
        flows.
    **plan_options :
        Further options of :func:`mobman.plan`.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`, one row per (start, method), in the
        order of `starts` then `methods`: ``success`` (``reached`` and
        ``clearance`` >= 0), ``reached`` (||e|| < tol by mobman's
        kernel, and the method's own success: IPOPT's status, OMPL's
        exact solution, the flow's convergence), ``error``,
        ``clearance`` and ``closest`` (see the module's docstring),
        ``energy`` (integral of |u|^2; OMPL's over its free final time),
        ``path_length`` (the platform's, in the plane), ``norm_p`` (the
        norm (2) of the result, or of the controls and joints),
        ``seconds`` (the solve, warm; OMPL's time to its first
        solution), ``setup_seconds`` (CasADi's symbolic set-up, OMPL's
        problem set-up), ``jacobians`` (the flows' and least_squares'
        Jacobians J, IPOPT's constraint Jacobians), ``evaluations``
        (least_squares' residuals and Jacobians, IPOPT's constraint,
        constraint-Jacobian and Hessian evaluations), ``iterations``
        (IPOPT), ``message`` and ``p`` (coefficients, None outside the
        coefficient space). A method that fails is a row with ``success``
        False and its message; one whose package (casadi, ompl) is
        missing says ``unavailable: ...``.
    """
    scene = check_scene(scene, none="paper")
    starts = _check_starts(starts, scene)
    tol, budget, seed, methods = _check_arguments(tol, budget, seed, methods)
    weight = _check_flow_options(stepper, weight)
    options = {**plan_options, "method": stepper, "tol": tol}
    absent = {m: missing("casadi") for m in methods if m in _IPOPT}
    absent.update({m: missing("ompl") for m in methods if m in _OMPL})
    absent = {m: f"unavailable: {why}" for m, why in absent.items() if why}
    solvers = _solvers(methods, absent, scene, tol)      # set-up, untimed
    problems = {s: paper.problem(s).replace(scene=scene) for s in starts}
    costs = {m: Obstacles(scene, weight) if m.endswith("+ obstacles") else None
             for m in methods if m in _FLOWS}
    for m, cost in costs.items():        # numba and the steppers, compiled
        plan(problems[starts[0]], algorithm=m.split()[0], cost=cost,
             **{**options, "max_steps": _WARM_STEPS})
    rows = []
    for start, problem in problems.items():
        for m in methods:
            if m in absent:
                rows.append(_row(start, m, message=absent[m]))
                continue
            try:
                rows.append(_run(m, start, problem, scene, solvers, costs,
                                 options, tol, budget, seed))
            except Exception as exc:        # a failed method is a row
                rows.append(_row(start, m, message=f"failed: "
                                 f"{type(exc).__name__}: {exc}"))
    table = pd.DataFrame(rows, columns=COLUMNS)
    table.attrs.update(tol=tol, budget=budget, seed=seed, stepper=stepper,
                       weight=weight, scene=scene.as_dict())
    return table


def _solvers(methods, absent, scene, tol):
    """{method: solve(q0, p0)} of IPOPT's methods, built (and timed) once."""
    out = {}
    if "IPOPT, coefficients" in methods and "IPOPT, coefficients" not in absent:
        out["IPOPT, coefficients"] = _casadi.coefficient_solver(
            "min_energy", tol=tol, scene=scene)
    if ("IPOPT, multiple shooting" in methods
            and "IPOPT, multiple shooting" not in absent):
        out["IPOPT, multiple shooting"] = _casadi.multiple_shooting_solver(
            tol=tol, scene=scene)
    return out


def _run(m, start, problem, scene, solvers, costs, options, tol, budget,
         seed):
    """One row: method `m` from `start`."""
    kin, q0, p0, yd = (problem.kinematics(), problem.q0.copy(),
                       problem.p0.copy(), problem.yd)
    if m in _FLOWS:
        t0 = time.perf_counter()
        res = plan(problem, algorithm=m.split()[0], cost=costs[m], **options)
        sec = time.perf_counter() - t0
        return _coefficients(kin, yd, scene, start, m, res.p, tol,
                             res.reached, seconds=sec, message=res.message,
                             jacobians=int(res.njev),
                             evaluations=int(res.njev))
    if m == "least_squares":
        r = least_squares_run(kin, p0, yd, tol=tol)
        return _coefficients(kin, yd, scene, start, m, r["p"], tol, True,
                             seconds=r["seconds"], message="scipy trf",
                             jacobians=r["jacobians"],
                             evaluations=r["evaluations"])
    if m in _IPOPT:
        solve = solvers[m]
        r = solve(q0, p0)
        common = dict(seconds=r["seconds"], setup_seconds=solve.setup_seconds,
                      jacobians=r["jacobians"], evaluations=r["evaluations"],
                      iterations=r["iterations"], message=r["ipopt_status"])
        if "p" in r:
            return _coefficients(kin, yd, scene, start, m, r["p"], tol,
                                 r["ipopt_success"], **common)
        q = _casadi.shooting_path(q0, r["controls"])[1]
        return _motion(scene, yd, q, r["x"], start, m, tol,
                       r["ipopt_success"], energy=r["energy"],
                       norm_p=float(np.sqrt(r["energy"] + r["x"] @ r["x"])),
                       **common)
    r = _ompl.plan_ompl(q0, _OMPL[m], budget=budget, seed=seed, tol=tol,
                        scene=scene)
    common = dict(seconds=r["seconds"], setup_seconds=r.get("setup_seconds"),
                  message=r["message"])
    if "path" not in r:
        return _row(start, m, **common)
    return _motion(scene, yd, r["path"]["q"], r["x"], start, m, tol,
                   r["success"], energy=r["energy"],
                   norm_p=float(np.sqrt(r["energy"] + r["x"] @ r["x"])),
                   **common)


def summary(table):
    """Per method: successes, reached, the least clearance, and medians.

    ``solved`` and ``reached`` count the starts (out of ``starts``);
    ``clearance`` is the smallest over the starts where the method
    reached; medians of ``energy``, ``path_length`` and ``seconds`` are
    over the starts where it succeeded (NaN when it never did).
    """
    out = []
    for method, part in table.groupby("method", sort=False):
        ok, reached = part[part.success], part[part.reached]
        med = {c: (float(ok[c].astype(float).median()) if len(ok)
                   else float("nan"))
               for c in ("energy", "path_length", "seconds")}
        out.append({"method": method, "solved": int(len(ok)),
                    "reached": int(len(reached)), "starts": int(len(part)),
                    "clearance": (float(reached.clearance.astype(float).min())
                                  if len(reached) else float("nan")),
                    **med})
    return pd.DataFrame(out)


# --- through the atlas cache ---------------------------------------------

def _flat_columns(size):
    """(p columns, flat columns, their dtypes) for coefficients of `size`."""
    return flat_columns(COLUMNS, size, {
        "start": str, "method": str, "success": bool, "reached": bool,
        "closest": str, "message": str})


def compare_batch(tasks, settings):
    """Worker for ``run_cached``: (start, method) tasks, rows in order.

    The batch is one :func:`compare` call (one process, warm) in the
    scene of ``settings["scene"]``; ``p`` is flattened into columns
    p0..p12 (NaN outside the coefficient space), None into NaN or "".
    """
    starts = list(dict.fromkeys(s for s, _ in tasks))
    methods = list(dict.fromkeys(m for _, m in tasks))
    table = compare(Scene(**settings["scene"]), starts=starts,
                    tol=settings["tol"], budget=settings["budget"],
                    seed=settings["seed"], methods=methods,
                    stepper=settings["stepper"], weight=settings["weight"])
    by_key = {(r.start, r.method): r for r in table.itertuples(index=False)}
    size = paper.problem(starts[0]).size
    ps, flat, dtypes = _flat_columns(size)
    rows = []
    for start, method in tasks:
        r = by_key[start, method]
        cells = []
        for c in flat[:-size]:
            v = getattr(r, c)
            cells.append(("" if dtypes[c] is str else np.nan) if v is None
                         else v)
        rows.append(tuple(cells) + p_cells(r.p, size))
    return rows


def compare_cached(scene=None, starts=("P", "Q", "R"), tol=paper.TOL,
                   budget=_ompl.BUDGET, seed=_ompl.SEED,
                   methods=tuple(METHODS), stepper="RK45",
                   weight=OBSTACLE_WEIGHT, executor=None, progress=False,
                   cache_dir=None):
    """:func:`compare` through the atlas cache (tables ``peers-scene-*``).

    The scene (its data), the methods, the stepper, the weight, the
    tolerance and OMPL's budget and seed key the table, so a table of
    one scene never reads as another's. Runs in this process by default
    (a serial executor: one warm process, so the times are comparable).
    Returns :func:`compare`'s columns, with ``p`` rebuilt from the table
    (None outside the coefficient space).
    """
    from ._cache import SerialExecutor, run_cached

    scene = check_scene(scene, none="paper")
    starts = _check_starts(starts, scene)
    tol, budget, seed, methods = _check_arguments(tol, budget, seed, methods)
    weight = _check_flow_options(stepper, weight)
    check_executor(executor)
    tasks = [(s, m) for s in starts for m in methods]
    p_columns, columns, dtypes = _flat_columns(paper.problem(starts[0]).size)
    flat = run_cached(compare_batch, tasks,
                      {"scene": scene.as_dict(), "tol": float(tol),
                       "budget": float(budget), "seed": int(seed),
                       "stepper": stepper, "weight": float(weight)},
                      columns, dtypes, name="peers-scene",
                      executor=executor or SerialExecutor(),
                      progress=progress, cache_dir=cache_dir)
    return unflatten_p(flat, p_columns)


# --- over a grid of starts ---------------------------------------------------

#: Columns of :func:`grid`'s table.
GRID_COLUMNS = ["radius", "angle", "x", "y", "method", "reached", "clearance",
                "success", "message"]
#: Methods :func:`grid` runs by default: those of :data:`METHODS` that
#: :mod:`mobman.peers.grids` does not (least_squares, multiple shooting).
GRID_METHODS = ("least_squares", "IPOPT, multiple shooting")


def grid_batch(tasks, settings):
    """Worker for ``run_cached``: (radius, angle, method) tasks in a scene.

    One row of :data:`GRID_COLUMNS` per task, from the polar start of
    :func:`mobman.paper.polar_problem`, computed and re-checked as
    :func:`compare` does (one IPOPT solver per method and batch). A start
    whose footprint overlaps an obstacle is a row with its message.
    """
    scene = Scene(**settings["scene"])
    tol = settings["tol"]
    solvers, rows = {}, []
    for radius, angle, method in tasks:
        problem = paper.polar_problem(radius, angle)
        q0 = problem.q0
        head = (radius, angle, float(q0[0]), float(q0[1]), method)
        overlap = _overlap(scene, q0)
        if overlap is not None:
            rows.append((*head, False, float("nan"), False, overlap))
            continue
        if method in _IPOPT and method not in solvers:
            solvers.update(_solvers((method,), (), scene, tol))
        r = _run(method, "", problem, scene, solvers, {}, {}, tol,
                 settings["budget"], settings["seed"])
        rows.append((*head, bool(r["reached"]),
                     float(np.nan if r["clearance"] is None
                           else r["clearance"]),
                     bool(r["success"]), str(r["message"] or "")))
    return rows


def grid(radii, angles, methods=GRID_METHODS, scene=None, tol=paper.TOL,
         budget=_ompl.BUDGET, seed=_ompl.SEED, executor=None, progress=False,
         cache_dir=None):
    """Methods of :data:`METHODS` from every start of a polar grid in a scene.

    The flows have their atlas (:func:`mobman.obstacles_report.scene_atlas`)
    and IPOPT in the coefficients and OMPL theirs
    (:mod:`mobman.peers.grids`); this runs any of the others, by default
    least_squares and IPOPT by multiple shooting, with :func:`compare`'s
    rules, cached like the atlas (tables ``peers-scene-grid-*``).

    Parameters
    ----------
    radii, angles : array_like
        The polar grid (:func:`mobman.atlas.polar_grid`).
    methods : sequence of str
        Names in :data:`METHODS` other than the flows.
    scene : mobman.Scene, optional
        Default :func:`mobman.scene.paper_scene`.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`GRID_COLUMNS`, one row per (method, radius, angle).
    """
    from ..atlas import check_size
    from ..errors import check_vector
    from ._cache import run_cached
    scene = check_scene(scene, none="paper")
    radii, angles = check_vector(radii, "radii"), check_vector(angles, "angles")
    for name, v in (("radii", radii), ("angles", angles)):
        if not v.size:
            raise ValueError(f"{name} must not be empty")
    tol, budget, seed, methods = _check_arguments(tol, budget, seed, methods)
    flows = [m for m in methods if m in _FLOWS]
    if flows:
        raise ValueError(f"methods must not name the flows ({flows}): "
                         "mobman.obstacles_report.scene_atlas maps them")
    check_executor(executor)
    tasks = [(float(r), float(a), m) for m in methods for a in angles
             for r in radii]
    check_size(len(tasks), False, "grid")
    dtypes = {**{c: float for c in GRID_COLUMNS}, "method": str,
              "reached": bool, "success": bool, "message": str}
    return run_cached(grid_batch, tasks,
                      {"scene": scene.as_dict(), "tol": float(tol),
                       "budget": float(budget), "seed": int(seed)},
                      GRID_COLUMNS, dtypes, name="peers-scene-grid",
                      executor=executor, progress=progress,
                      cache_dir=cache_dir)
