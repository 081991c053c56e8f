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

Every number of the tables is computed here; a test calls the same
functions.
"""

import time

import numpy as np
import pandas as pd

from . import paper
from .algorithms import plan
from .costs import Energy, Obstacles
from .scene import paper_scene

__all__ = ["scene_runs", "scene_table", "energy_table", "decay_table", "projected_moves", "scene_problem", "OBSTACLE_WEIGHT", "ENERGY_WEIGHT",
           "SCENE_COLUMNS", "ENERGY_COLUMNS"]

#: Weight of the obstacle cost in :func:`scene_table` (margin: the
#: barrier's default, mobman.scene.MARGIN): from each of P, Q, R weight 1
#: leaves R's motion through the square, 10 clears all three.
OBSTACLE_WEIGHT = 10.0
#: Weight of the energy cost in :func:`energy_table`.
ENERGY_WEIGHT = 1.0
SCENE_COLUMNS = ["start", "run", "reached", "converged", "status", "error", "clearance",
                 "closest", "energy", "theta", "njev", "seconds"]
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
    scene = paper_scene() if scene is None else scene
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


def scene_problem(radius, angle, heading=paper.Q03, weight=None):
    """The paper's problem from a polar start in :func:`paper_scene`.

    A problem builder for :func:`mobman.atlas.sweep` (its tables then
    have a ``clearance`` column). With `weight`, the problem carries the
    obstacle cost of that weight (for 'pinv' and 'extended' only). A
    start whose footprint overlaps an obstacle is a ValueError.
    """
    scene = paper_scene()
    cost = None if weight is None else Obstacles(scene, weight)
    return paper.polar_problem(radius, angle, heading).replace(scene=scene,
                                                               cost=cost)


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
