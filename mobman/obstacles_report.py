"""The null-space term (16) at work from the paper's starts: computed tables.

:func:`scene_table`: the plain flows (15) and (24) from P, Q and R in
:func:`mobman.scene.paper_scene`, and (16) with the obstacle cost
:class:`mobman.costs.Obstacles`: status, final error, clearance (the
minimum signed distance over [0, T]), energy ||p||^2, Jacobians, time.

:func:`energy_table`: (16) with :class:`mobman.costs.Energy` in the empty
scene against IPOPT's least ||p||^2 solution
(:func:`mobman.peers.casadi.coefficient_solver`, objective
``"min_energy"``, started from the same p0), and IPOPT started from the
flow's end point (which tells whether the two are one local minimum).

An atlas with a fixed scene: :func:`scene_atlas`, the plain and the
obstacle-avoiding flows from a polar grid of starts (a cached
:func:`mobman.atlas.sweep` with the builder :func:`scene_problem`), one
long table with a row per start and method; :func:`success_rates` (per
method: reached, collision-free, reached and collision-free) and
:func:`outcomes` read it, and any table of the same columns (a peer's
rows appended with ``pd.concat``).

Every number of the tables is computed here; a test calls the same
functions.
"""

import time

import numpy as np
import pandas as pd

from . import paper
from .algorithms import plan
from .atlas import NOT_RUN, NotRun, polar_grid, sweep
from .costs import Energy, Obstacles
from .errors import check_positive
from .problem import polar_start
from .scene import check_scene
from .status import Status

__all__ = ["scene_runs", "scene_table", "energy_table", "decay_table",
           "projected_moves", "peer_atlas", "PEER_PLANNERS", "scene_problem", "scene_atlas",
           "success_rates", "outcomes", "OBSTACLE_WEIGHT", "ENERGY_WEIGHT",
           "SCENE_COLUMNS", "ENERGY_COLUMNS", "ATLAS_RUNS", "ATLAS_COLUMNS",
           "RATE_COLUMNS", "OUTCOMES"]

#: Weight of the obstacle cost in :func:`scene_table` (margin: the
#: barrier's default, mobman.scene.MARGIN): from each of P, Q, R weight 1
#: leaves R's motion through the square, 10 clears all three.
OBSTACLE_WEIGHT = 10.0
#: Weight of the energy cost in :func:`energy_table`.
ENERGY_WEIGHT = 1.0
#: Columns of :func:`scene_table`, one row per (start, run).
SCENE_COLUMNS = ["start", "run", "reached", "converged", "status", "error", "clearance",
                 "closest", "energy", "theta", "njev", "seconds"]
#: Columns of :func:`energy_table`, one row per start.
ENERGY_COLUMNS = ["start", "plain_norm", "flow_norm", "ipopt_norm", "ratio",
                  "ipopt_from_flow_norm", "flow_njev", "ipopt_iterations",
                  "flow_seconds", "ipopt_seconds"]


def _timed(problem, algorithm, **options):
    t0 = time.perf_counter()
    res = plan(problem, algorithm=algorithm, **options)
    return res, time.perf_counter() - t0


def scene_runs(scene=None, weight=OBSTACLE_WEIGHT, starts=("P", "Q", "R"),
               runs=("pinv", "extended", "pinv + obstacles"), **options):
    """The runs of :func:`scene_table`, as results.

    Returns a dict ``{(start, run): (PlanResult, seconds)}`` in the order
    of `starts` and `runs` (see :func:`scene_table` for the arguments).
    """
    scene = _scene(scene)
    for run in runs:
        algorithm, _, extra = str(run).partition(" + ")
        if extra not in ("", "obstacles"):
            raise ValueError(f"runs must be 'pinv', 'extended' or "
                             f"'<algorithm> + obstacles', got {run!r}")
    out = {}
    for start in starts:
        problem = paper.problem(start).replace(scene=scene)
        for run in runs:
            algorithm, _, extra = run.partition(" + ")
            cost = Obstacles(scene, weight) if extra else None
            out[start, run] = _timed(problem, algorithm, cost=cost, **options)
    return out


def scene_table(scene=None, weight=OBSTACLE_WEIGHT, starts=("P", "Q", "R"),
                runs=("pinv", "extended", "pinv + obstacles"), results=None,
                **options):
    """Plain and obstacle-avoiding flows from the paper's starts in a scene.

    Parameters
    ----------
    scene : mobman.Scene, optional
        Default :func:`mobman.scene.paper_scene`.
    weight : float
        Weight of the obstacle cost.
    starts : sequence of 'P', 'Q', 'R'
    runs : sequence of str
        'pinv', 'extended' (the plain flows) and 'pinv + obstacles',
        'extended + obstacles' ((16) and its extended analogue with
        :class:`mobman.costs.Obstacles`).
    results : dict, optional
        The output of :func:`scene_runs` for the same arguments (then
        nothing is run again).
    **options
        Further keyword options of :func:`mobman.plan` (e.g. ``method``).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SCENE_COLUMNS`: ``reached`` is ||e|| < tol,
        ``converged`` the same along a collision-free motion (status
        :attr:`mobman.Status.COLLIDES` otherwise); ``closest`` names the obstacle of
        the closest approach; ``energy`` is ||p||^2 of the final
        configuration; ``seconds`` the wall time of the run.
    """
    if results is None:
        results = scene_runs(scene, weight, starts, runs, **options)
    rows = []
    for (start, run), (res, sec) in results.items():
        q = res.kin.session().evaluate(res.p, derivatives=False).q
        closest = res.scene.clearance(q, segments=True).name
        rows.append((start, run, bool(res.reached), bool(res.success),
                     int(res.status),
                     res.error, res.clearance, closest,
                     float(res.p @ res.p), res.theta, int(res.njev), sec))
    return pd.DataFrame(rows, columns=SCENE_COLUMNS)


def energy_table(weight=ENERGY_WEIGHT, starts=("P", "Q", "R"), **options):
    """(16) with the energy cost against IPOPT's least ||p||^2 solution.

    Needs CasADi (:mod:`mobman.peers`). Returns a DataFrame with columns
    :data:`ENERGY_COLUMNS`: the plain flow (15)'s ||p||, the flow (16)'s
    with the energy cost, IPOPT's from the problem's p0, their ratio, and IPOPT's ||p|| when started from the flow's end
    point.
    """
    from .peers import casadi as peers_casadi
    solve = peers_casadi.coefficient_solver("min_energy")
    rows = []
    for start in starts:
        problem = paper.problem(start)
        plain = plan(problem, algorithm="pinv", **options)
        res, sec = _timed(problem, "pinv", cost=Energy(weight), **options)
        ipopt = solve(problem.q0, problem.p0)
        again = solve(problem.q0, res.p)
        flow_n = float(np.linalg.norm(res.p))
        ip_n = float(np.linalg.norm(np.asarray(ipopt["p"]).ravel()))
        rows.append((start, float(np.linalg.norm(plain.p)), flow_n, ip_n,
                     flow_n / ip_n,
                     float(np.linalg.norm(np.asarray(again["p"]).ravel())),
                     int(res.njev), int(ipopt["iterations"]), sec,
                     float(ipopt["seconds"])))
    return pd.DataFrame(rows, columns=ENERGY_COLUMNS)


def scene_problem(radius, angle, heading=paper.Q03, weight=None, scene=None):
    """The paper's problem from a polar start in a scene.

    A problem builder for :func:`mobman.atlas.sweep` (its tables then
    have a ``clearance`` column). With `weight`, the problem carries the
    obstacle cost of that weight (for 'pinv' and 'extended' only).

    Parameters
    ----------
    radius, angle, heading : float
        The start (see :func:`mobman.paper.polar_problem`).
    weight : float, optional
        Weight of :class:`mobman.costs.Obstacles`; None: no cost.
    scene : mobman.Scene or dict, optional
        The scene, or its :meth:`~mobman.Scene.as_dict` (the JSON-able
        form a sweep's ``problem_options`` carry); default
        :func:`mobman.scene.paper_scene`.

    Raises
    ------
    mobman.atlas.NotRun
        (a ValueError) when the start's footprint overlaps an obstacle,
        with the scene's message; a sweep records such a start as a row
        with status :data:`mobman.atlas.NOT_RUN`.
    """
    scene = _scene(scene)
    q0 = polar_start(radius, angle, heading, (paper.Q04,))
    try:
        scene.check_start(q0)
    except ValueError as exc:
        raise NotRun(str(exc), q0=q0,
                     clearance=float(scene.obstacle_distances(q0[:2])[0].min())
                     ) from None
    cost = None if weight is None else Obstacles(scene, weight)
    return paper.polar_problem(radius, angle, heading).replace(scene=scene,
                                                               cost=cost)


def _scene(scene):
    return check_scene(scene, none="paper", dicts=True)


# --- the atlas in a fixed scene ----------------------------------------------

#: The runs of :func:`scene_atlas`: the plain flows (15) and (24), and (16)
#: and its extended analogue with the obstacle cost.
ATLAS_RUNS = ("pinv", "extended", "pinv + obstacles", "extended + obstacles")
#: Columns of :func:`scene_atlas`'s table; the first eight are those a
#: peer's rows need to be appended (``pd.concat``) and read by
#: :func:`success_rates` and :func:`mobman.figures.scene.atlas_maps`.
ATLAS_COLUMNS = ["radius", "angle", "x", "y", "method", "reached", "clearance",
                 "success", "heading", "status", "theta", "error", "njev",
                 "dexterity_min", "reason"]
#: The columns :func:`success_rates` and :func:`outcomes` read.
RATE_COLUMNS = ("method", "reached", "clearance", "success")
#: Outcome classes of a start, in the order of the maps' legend.
OUTCOMES = ("success", "reached, collides", "not reached",
            "start inside an obstacle")


def _runs(runs):
    """{run: (algorithm, with the obstacle cost)} of the run names."""
    if isinstance(runs, str) or not hasattr(runs, "__iter__"):
        raise ValueError(f"runs must be a sequence of run names, got {runs!r}")
    runs = tuple(runs)
    if not runs:
        raise ValueError("runs must name at least one run among "
                         + ", ".join(map(repr, ATLAS_RUNS)))
    for run in runs:
        if run not in ATLAS_RUNS:
            raise ValueError(f"runs: unknown run {run!r}; expected names "
                             f"among {', '.join(map(repr, ATLAS_RUNS))}")
    if len(set(runs)) != len(runs):
        raise ValueError(f"runs must not repeat a name, got {runs!r}")
    return {run: (run.partition(" + ")[0], bool(run.partition(" + ")[2]))
            for run in runs}


def scene_atlas(radii=20, angles=20, heading=paper.Q03, scene=None,
                weight=OBSTACLE_WEIGHT, runs=ATLAS_RUNS, cache_dir=None,
                executor=None, progress=True, **options):
    """The flows from a polar grid of starts in a fixed scene.

    The convergence atlas (:func:`mobman.atlas.sweep`) with
    :func:`scene_problem` as the builder: the plain flows (15) and (24),
    and (16) with :class:`mobman.costs.Obstacles` of `weight` and its
    extended analogue, from every start of
    :func:`mobman.atlas.polar_grid` (radius 1 to 8 about the goal), all
    at one heading. Two sweeps (without and with the cost), each cached
    and checked by :func:`mobman.tables.run_cached` like the other atlas
    tables.

    A start whose footprint overlaps an obstacle is not run, and not an
    error: each run has a row for it with status
    :data:`mobman.atlas.NOT_RUN`, ``reached`` and ``success`` False, NaN
    theta and error, the start's (negative) signed distance as its
    clearance and ``reason`` naming the obstacle. :func:`success_rates`
    counts such starts apart (``not_run``) and leaves them out of the
    shares.

    Parameters
    ----------
    radii, angles : int
        Numbers of radii and angles of the grid.
    heading : float
        Initial heading q03 of every start.
    scene : mobman.Scene, optional
        With at least one obstacle; default
        :func:`mobman.scene.paper_scene`.
    weight : float
        Weight of the obstacle cost, > 0.
    runs : sequence of str
        Among :data:`ATLAS_RUNS`.
    cache_dir, executor, progress, **options
        As for :func:`mobman.atlas.sweep`.

    Returns
    -------
    pandas.DataFrame
        One row per start and run, columns :data:`ATLAS_COLUMNS`:
        ``method`` the run's name, ``reached`` whether ||e|| < tol
        (the run converged to y_d), ``clearance`` the minimum signed
        distance of the final motion, ``success`` reached and
        clearance >= 0, ``reason`` "" for a start that was run.
        ``attrs``: ``loaded`` (every sweep read from the cache),
        ``seconds`` (their computation), ``scene``, ``weight``.
    """
    r, a = polar_grid(radii, angles)
    heading = _finite_number(heading, "heading")
    scene = _scene(scene)
    if not len(scene):
        raise ValueError("scene must hold at least one obstacle (without "
                         "obstacles, use mobman.atlas.sweep)")
    weight = check_positive(weight, "weight")
    plan_runs = _runs(runs)
    parts = []
    for with_cost in (False, True):
        algs = [alg for alg, c in plan_runs.values() if c == with_cost]
        if not algs:
            continue
        t = sweep(r, a, headings=(heading,), algorithms=algs,
                  executor=executor, progress=progress, cache_dir=cache_dir,
                  problem=scene_problem,
                  problem_options={"scene": scene.as_dict(),
                                   "weight": weight if with_cost else None},
                  **options)
        parts.append(t.assign(method=t.algorithm + (" + obstacles" if with_cost
                                                     else "")))
    table = pd.concat(parts, ignore_index=True)
    table["method"] = pd.Categorical(table.method, categories=list(plan_runs))
    table = table.sort_values("method", kind="stable").reset_index(drop=True)
    table["method"] = table.method.astype(str)
    # converged is a success (collision-free); reached includes COLLIDES
    table["reached"] = table.status.isin([Status.CONVERGED, Status.COLLIDES])
    table["success"] = table.reached & (table.clearance >= 0)
    refused = table.status == NOT_RUN
    names = np.array(scene.names)[scene.signed_distance(
        table.loc[refused, ["x", "y"]].to_numpy()).obstacle]
    table["reason"] = ""
    table.loc[refused, "reason"] = [f"start overlaps {n}" for n in names]
    table = table[ATLAS_COLUMNS]
    table.attrs = {"loaded": all(p.attrs.get("loaded", False) for p in parts),
                   "seconds": float(sum(p.attrs.get("seconds", 0.0)
                                        for p in parts)),
                   "scene": scene.as_dict(), "weight": weight}
    return table


def _finite_number(value, name):
    if (isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating))
            or not np.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _rate_table(table):
    if not isinstance(table, pd.DataFrame):
        raise ValueError("table must be a pandas.DataFrame, got "
                         f"{type(table).__name__}")
    missing = [c for c in RATE_COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"table must have the columns {', '.join(RATE_COLUMNS)};"
                         f" missing {', '.join(missing)}")
    if table.empty:
        raise ValueError("table must have at least one row")
    return table


def _not_run(table):
    """Rows of starts that were not run: a non-empty ``reason`` (a row
    without the column, or with NaN there, e.g. a peer's, was run)."""
    if "reason" not in table.columns:
        return pd.Series(False, index=table.index)
    return table.reason.fillna("").astype(str) != ""


def outcomes(table):
    """The outcome of each row, one of :data:`OUTCOMES`.

    "start inside an obstacle" (not run, see :func:`scene_atlas`),
    "success" (reached and clearance >= 0), "reached, collides" (reached
    with clearance < 0 or unknown), "not reached". Works on any table
    with the columns :data:`RATE_COLUMNS` (and ``reason``, optional).
    """
    t = _rate_table(table)
    reached = t.reached.astype(bool)
    out = np.where(_not_run(t), OUTCOMES[3],
                   np.where(~reached, OUTCOMES[2],
                            np.where(t.success.astype(bool), OUTCOMES[0],
                                     OUTCOMES[1])))
    return pd.Series(out, index=t.index, name="outcome")


def success_rates(table):
    """Per method: starts, reached, collision-free and success shares.

    Parameters
    ----------
    table : pandas.DataFrame
        A long table with the columns :data:`RATE_COLUMNS` (a
        :func:`scene_atlas` table, with peers' rows appended).

    Returns
    -------
    pandas.DataFrame
        Indexed by method, in the order of first appearance: ``starts``
        (rows), ``not_run`` (starts inside an obstacle, see
        :func:`scene_atlas`), and, as shares of the starts that were run,
        ``reached`` (converged to y_d), ``collision_free`` (clearance
        >= 0; NaN counts as not free), ``success`` (reached and
        collision-free).
    """
    t = _rate_table(table)
    refused = _not_run(t)
    ran = t[~refused]
    free = ran.clearance.astype(float) >= 0
    success = ran.reached.astype(bool) & ran.success.astype(bool) & free
    order = list(dict.fromkeys(t.method))
    run_counts = ran.groupby("method").size().reindex(order, fill_value=0)

    def share(values):
        sums = values.groupby(ran.method).sum().reindex(order, fill_value=0)
        return (sums / run_counts.replace(0, np.nan)).astype(float)

    out = pd.DataFrame({
        "starts": t.groupby("method").size().reindex(order).astype(int),
        "not_run": refused.groupby(t.method).sum().reindex(order).astype(int),
        "reached": share(ran.reached.astype(bool)),
        "collision_free": share(free),
        "success": share(success)})
    out.index.name = "method"
    return out


def decay_table(costs, start="R", algorithm="pinv", theta_max=3.0,
                **options):
    """The error decay along (16) with each cost, against the plain flow.

    For each named cost, the flow (16) ('pinv'; 'extended': its analogue
    with the extended projector) from the paper's `start` up to
    `theta_max` (no convergence test is reached before it: the rate is
    read over the whole of [0, theta_max]), with the fitted slope of
    ln||e|| against theta (:func:`mobman.report.log_slope`; -gamma when
    the decay is e(0) exp(-gamma theta)) and how far the cost moved the
    configuration from the plain flow's.

    Parameters
    ----------
    costs : dict
        Name -> :class:`mobman.costs.Cost` (in the start's scene if it
        needs one: the problem gets the cost's scene).
    start : 'P', 'Q' or 'R'
    algorithm : 'pinv' or 'extended'
    theta_max : float
    **options
        Further options of :func:`mobman.plan`.

    Returns
    -------
    pandas.DataFrame
        Columns ``cost``, ``slope`` and ``moved`` (max |p - p_plain| at
        theta_max), one row per cost.
    """
    from .report import log_slope
    if not isinstance(costs, dict) or not costs:
        raise ValueError("costs must be a non-empty dict name -> "
                         f"mobman.costs.Cost, got {costs!r}")
    problem = paper.problem(start)
    plain = plan(problem, algorithm=algorithm, theta_max=theta_max,
                 **options)
    rows = []
    for name, c in costs.items():
        pr = problem if c.scene is None else problem.replace(scene=c.scene)
        res = plan(pr, algorithm=algorithm, cost=c, theta_max=theta_max,
                   **options)
        rows.append((str(name), log_slope(res.history),
                     float(np.abs(res.p - plain.p).max())))
    return pd.DataFrame(rows, columns=["cost", "slope", "moved"])


def projected_moves(cost, starts=("P", "Q", "R"), theta=2.0, **options):
    """The null-space moves of (16) and of its extended analogue, compared.

    At the configuration that the plain flow (15) reaches at `theta`
    from each start (in the cost's scene, if it has one), the gradient
    g of `cost`, the orthogonal move (J# J - I) g of (16) and the oblique
    move (J^E# J - I) g with the extended pseudoinverse (22)-(23): their
    lengths and the rate dc/dtheta = <g, move> that each gives the cost
    (negative: the cost decreases).

    Returns
    -------
    pandas.DataFrame
        Columns ``start``, ``gradient``, ``orthogonal``, ``oblique`` (the
        lengths), ``rate_orthogonal``, ``rate_oblique``.
    """
    rows = []
    for start in starts:
        problem = paper.problem(start)
        if cost.scene is not None:
            problem = problem.replace(scene=cost.scene)
        kin = problem.kinematics()
        p = plan(problem, algorithm="pinv", theta_max=theta, **options).p
        g = cost.gradient(kin.evaluate(p), kin)
        J, eye = kin.jacobian(p), np.eye(kin.size)
        orth = (np.linalg.pinv(J) @ J - eye) @ g
        obl = (kin.extended_pinv(p) @ J - eye) @ g
        rows.append((start, float(np.linalg.norm(g)),
                     float(np.linalg.norm(orth)), float(np.linalg.norm(obl)),
                     float(g @ orth), float(g @ obl)))
    return pd.DataFrame(rows, columns=["start", "gradient", "orthogonal",
                                       "oblique", "rate_orthogonal",
                                       "rate_oblique"])


#: Peers of :func:`peer_atlas`: IPOPT over the scene atlas's grid, OMPL's
#: planners over a coarser one (chapter 11's rule: a budget per problem).
PEER_PLANNERS = ("KPIECE1", "RRT")


def peer_atlas(radii=20, angles=20, ompl_grid=(5, 5), scene=None,
               planners=PEER_PLANNERS, cache_dir=None, executor=None,
               progress=False):
    """The peers over a grid of starts in a fixed scene, as atlas rows.

    IPOPT in the coefficients of (2) with the clearance constraints
    (:func:`mobman.peers.grids.casadi_atlas` with the scene, min ||p||^2),
    IPOPT by multiple shooting with the same constraints and
    least_squares, blind to the obstacles (:func:`mobman.peers.scenes.grid`),
    from the same `radii` x `angles` polar starts as :func:`scene_atlas`,
    and OMPL's `planners` with the state validity checker
    (:func:`mobman.peers.grids.ompl_atlas`) from the coarser `ompl_grid`
    (chapter 11's rule: OMPL spends a time budget per problem). All are
    cached like the atlas. Every result is re-checked by mobman's kernel
    (the grids' reached and clearance columns).

    Returns
    -------
    pandas.DataFrame
        Columns radius, angle, x, y, method ("IPOPT, coefficients",
        "IPOPT, multiple shooting", "least_squares", "OMPL KPIECE1", ...),
        reached, clearance, success, message (IPOPT's return status,
        OMPL's message) and reason ("start overlaps ..." for a start
        inside an obstacle, which is not run):
        rows that :func:`success_rates`, :func:`outcomes` and
        :func:`mobman.figures.scene.atlas_maps` read, and that
        ``pd.concat`` appends to a :func:`scene_atlas` table.
    """
    from .peers import grids, scenes
    scene = _scene(scene)
    if (isinstance(ompl_grid, str) or not hasattr(ompl_grid, "__len__")
            or len(ompl_grid) != 2):
        raise ValueError("ompl_grid must be (radii, angles), two counts, "
                         f"got {ompl_grid!r}")
    nr, na = (int(check_positive(n, "ompl_grid", integer=True))
              for n in ompl_grid)
    parts = []
    r, a = polar_grid(radii, angles)
    ip = grids.casadi_atlas(r, a, scene=scene, cache_dir=cache_dir,
                            executor=executor, progress=progress)
    parts.append(ip.assign(method="IPOPT, coefficients", message=ip.status))
    others = scenes.grid(r, a, scene=scene, cache_dir=cache_dir,
                         executor=executor, progress=progress)
    parts.append(others.assign(converged=others.reached))
    r5, a5 = polar_grid(nr, na)
    og = grids.ompl_atlas(r5, a5, planners=planners, scene=scene,
                          cache_dir=cache_dir, executor=executor,
                          progress=progress)
    parts.append(og.assign(method="OMPL " + og.planner))
    rows = []
    for t in parts:
        refused = scene.signed_distance(t[["x", "y"]].to_numpy())
        names = np.array(scene.names)[refused.obstacle]
        out = pd.DataFrame({
            "radius": t.radius, "angle": t.angle, "x": t.x, "y": t.y,
            "method": t.method, "reached": t.converged.astype(bool),
            "clearance": t.clearance.astype(float),
            "success": t.success.astype(bool),
            "message": t.message.astype(str),
            "reason": np.where(refused.value < 0,
                               [f"start overlaps {n}" for n in names], "")})
        out.loc[refused.value < 0, ["reached", "success"]] = False
        rows.append(out)
    table = pd.concat(rows, ignore_index=True)
    table.attrs = {"loaded": all(t.attrs.get("loaded", False) for t in parts)}
    return table
