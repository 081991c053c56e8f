"""CasADi/IPOPT and OMPL over a polar grid of starts, through the atlas cache.

Module-level workers for ``run_cached`` (contracts.md item 3: batches on
any executor, a validated table in a folder), and the functions that call
them: :func:`casadi_atlas` (the coefficient-space NLP of
:mod:`mobman.peers.casadi` from every start of a polar grid, beside
:func:`mobman.atlas.sweep`'s maps) and :func:`ompl_atlas`. A start is the
paper's: heading q03 and steering q04 = 0, the initial configuration p0.

With a ``scene`` (:class:`mobman.Scene`), IPOPT has the clearance
constraints of :func:`mobman.peers.casadi.coefficient_solver` and OMPL
the validity checker of :func:`mobman.peers.ompl.plan_ompl`; the tables
(names ``peers-casadi-scene``, ``peers-ompl-scene``, the scene in their
settings) gain ``success`` (reached and clearance >= 0), ``clearance``
(recomputed by mobman: IPOPT's p through the kernel, OMPL's path over
its RK4 substeps, both along the segments between the nodes) and
``closest`` (the obstacle's name). A start whose footprint overlaps an
obstacle is a row that says so (not reached, NaN numbers). Without a
scene, the tables are today's.
"""

import numpy as np

from .. import paper
from ..atlas import check_size
from ..errors import check_executor, check_names, check_positive, check_vector
from ..scene import Scene, check_scene
from . import casadi as _casadi
from . import ompl as _ompl
from ._cache import run_cached
from .least_squares import motion_clearance

__all__ = ["CASADI_COLUMNS", "OMPL_COLUMNS", "CASADI_SCENE_COLUMNS",
           "OMPL_SCENE_COLUMNS", "casadi_batch", "ompl_batch",
           "casadi_atlas", "ompl_atlas", "coefficients", "beside_flows"]

#: The final coefficients' columns p0, p1, ...: as many as the paper's
#: problem has coordinates (13).
_P = [f"p{i}" for i in range(paper.initial_configuration().size)]
#: Columns of :func:`casadi_atlas`'s table (p0..p12: the final coefficients).
CASADI_COLUMNS = ["radius", "angle", "heading", "algorithm", "x", "y",
                  "converged", "status", "error", "iterations", "seconds",
                  "norm_p", *_P]
_CASADI_DTYPES = {**{c: float for c in CASADI_COLUMNS}, "algorithm": str,
                  "converged": bool, "status": str, "iterations": int}
#: Columns of :func:`ompl_atlas`'s table.
OMPL_COLUMNS = ["radius", "angle", "planner", "x", "y", "converged",
                "message", "seconds", "error", "energy", "path_length",
                "duration"]
_OMPL_DTYPES = {**{c: float for c in OMPL_COLUMNS}, "planner": str,
                "converged": bool, "message": str}
#: What a scene adds to a row: reached and clear, the clearance, the
#: closest obstacle's name.
_SCENE = ["success", "clearance", "closest"]
_SCENE_DTYPES = {"success": bool, "clearance": float, "closest": str}
#: Columns of :func:`casadi_atlas`'s table with a scene.
CASADI_SCENE_COLUMNS = [*CASADI_COLUMNS[:-len(_P)], *_SCENE, *_P]
#: Columns of :func:`ompl_atlas`'s table with a scene.
OMPL_SCENE_COLUMNS = [*OMPL_COLUMNS, *_SCENE]


def _clear(clearance):
    """Whether a clearance counts as collision-free (NaN: no obstacles)."""
    return bool(np.isnan(clearance) or clearance >= 0.0)


def _overlap(scene, q0):
    """check_start's message if the start footprint overlaps, else None."""
    try:
        scene.check_start(q0)
    except ValueError as exc:
        return str(exc)
    return None


def casadi_batch(tasks, settings):
    """Rows of (radius, angle, objective) tasks: IPOPT from each start.

    ``converged`` is IPOPT's success with ||K(p) - y_d|| < tol checked by
    mobman's kernel (:meth:`mobman.EndogenousKinematics.output`). With
    ``settings["scene"]`` (a scene's :meth:`~mobman.Scene.as_dict`), the
    rows of :data:`CASADI_SCENE_COLUMNS`.
    """
    if settings.get("scene") is not None:
        return _casadi_scene_batch(tasks, settings)
    solvers = {}
    rows = []
    for radius, angle, objective in tasks:
        if objective not in solvers:
            solvers[objective] = _casadi.coefficient_solver(
                objective, tol=settings["tol"])
        problem = paper.polar_problem(radius, angle)
        q0, p0 = problem.q0.copy(), problem.p0.copy()
        r = solvers[objective](q0, p0)
        kin = problem.kinematics()
        err = float(np.linalg.norm(kin.output(r["p"]) - problem.yd))
        rows.append((radius, angle, paper.Q03, objective, q0[0], q0[1],
                     bool(r["ipopt_success"] and err < settings["tol"]),
                     r["ipopt_status"], err, r["iterations"], r["seconds"],
                     float(np.linalg.norm(r["p"])), *map(float, r["p"])))
    return rows


def _casadi_scene_batch(tasks, settings):
    """:func:`casadi_batch` in ``settings["scene"]``: the scene's columns."""
    scene = Scene(**settings["scene"])
    solvers, rows = {}, []
    for radius, angle, objective in tasks:
        problem = paper.polar_problem(radius, angle)
        q0, p0 = problem.q0.copy(), problem.p0.copy()
        head = (radius, angle, paper.Q03, objective, q0[0], q0[1])
        overlap = _overlap(scene, q0)
        if overlap is not None:
            rows.append((*head, False, overlap, np.nan, 0, 0.0, np.nan,
                         False, np.nan, "", *[np.nan] * len(_P)))
            continue
        if objective not in solvers:
            solvers[objective] = _casadi.coefficient_solver(
                objective, tol=settings["tol"], scene=scene)
        r = solvers[objective](q0, p0)
        kin = problem.kinematics()
        err = float(np.linalg.norm(kin.output(r["p"]) - problem.yd))
        reached = bool(r["ipopt_success"] and err < settings["tol"])
        clearance, closest = motion_clearance(kin, r["p"], scene)
        rows.append((*head, reached, r["ipopt_status"], err, r["iterations"],
                     r["seconds"], float(np.linalg.norm(r["p"])),
                     reached and _clear(clearance), clearance, closest,
                     *map(float, r["p"])))
    return rows


def ompl_batch(tasks, settings):
    """Rows of (radius, angle, planner) tasks: one OMPL problem each.

    With ``settings["scene"]``, the rows of :data:`OMPL_SCENE_COLUMNS`.
    """
    if settings.get("scene") is not None:
        return _ompl_scene_batch(tasks, settings)
    rows = []
    for radius, angle, planner in tasks:
        q0 = paper.polar_problem(radius, angle).q0.copy()
        r = _ompl.plan_ompl(q0, planner, budget=settings["budget"],
                            seed=settings["seed"], tol=settings["tol"])
        rows.append((radius, angle, planner, q0[0], q0[1], r["success"],
                     r["message"], r["seconds"],
                     *(float(r.get(k, np.nan)) for k in
                       ("error_final", "energy", "path_length", "duration"))))
    return rows


def _ompl_scene_batch(tasks, settings):
    """:func:`ompl_batch` in ``settings["scene"]``: the scene's columns."""
    scene = Scene(**settings["scene"])
    rows = []
    for radius, angle, planner in tasks:
        q0 = paper.polar_problem(radius, angle).q0.copy()
        overlap = _overlap(scene, q0)
        if overlap is not None:
            rows.append((radius, angle, planner, q0[0], q0[1], False, overlap,
                         0.0, *[np.nan] * 4, False, np.nan, ""))
            continue
        r = _ompl.plan_ompl(q0, planner, budget=settings["budget"],
                            seed=settings["seed"], tol=settings["tol"],
                            scene=scene)
        clearance = float(r.get("clearance", np.nan))
        rows.append((radius, angle, planner, q0[0], q0[1], r["success"],
                     r["message"], r["seconds"],
                     *(float(r.get(k, np.nan)) for k in
                       ("error_final", "energy", "path_length", "duration")),
                     bool(r["success"] and "clearance" in r
                          and _clear(clearance)),
                     clearance, r.get("closest", "")))
    return rows


def _scene_settings(scene, settings):
    """(settings with the scene's data, file-name suffix) for `scene`."""
    check_scene(scene, none="no scene")
    if scene is None:
        return settings, ""
    return {**settings, "scene": scene.as_dict()}, "-scene"


def casadi_atlas(radii, angles, objectives=("min_energy",), tol=paper.TOL,
                 executor=None, progress=True, cache_dir=None, force=False,
                 scene=None):
    """IPOPT (coefficient space) from every start of a polar grid.

    Returns the table of :data:`CASADI_COLUMNS`, one row per (objective,
    angle, radius), with ``attrs`` as :func:`mobman.atlas.sweep`. More
    than :data:`mobman.atlas.MAX_RUNS` runs need `force`. With a `scene`
    (:class:`mobman.Scene`), IPOPT has its clearance constraints and the
    table is :data:`CASADI_SCENE_COLUMNS` (see the module's docstring).
    """
    check_scene(scene, none="no scene")
    radii, angles = check_vector(radii, "radii"), check_vector(angles, "angles")
    objectives = check_names(objectives, "objectives", _casadi.OBJECTIVES,
                             "objective", empty=False)
    tol = check_positive(tol, "tol")
    check_executor(executor)
    check_size(radii.size * angles.size * len(objectives), force,
               "CasADi atlas")
    tasks = [(float(r), float(a), o) for o in objectives for a in angles
             for r in radii]
    settings, suffix = _scene_settings(scene, {"tol": float(tol)})
    columns, dtypes = ((CASADI_COLUMNS, _CASADI_DTYPES) if scene is None else
                       (CASADI_SCENE_COLUMNS, {**_CASADI_DTYPES,
                                               **_SCENE_DTYPES}))
    return run_cached(casadi_batch, tasks, settings, columns, dtypes,
                      name="peers-casadi" + suffix,
                      executor=executor, progress=progress,
                      cache_dir=cache_dir)


def ompl_atlas(radii, angles, planners=("KPIECE1", "RRT"), tol=paper.TOL,
               budget=_ompl.BUDGET, seed=_ompl.SEED, executor=None,
               progress=True, cache_dir=None, force=False, scene=None):
    """OMPL's planners from every start of a polar grid, fixed budget.

    More than :data:`mobman.atlas.MAX_RUNS` runs need `force`. With a
    `scene` (:class:`mobman.Scene`), OMPL's states must clear its
    obstacles and the table is :data:`OMPL_SCENE_COLUMNS` (see the
    module's docstring).
    """
    check_scene(scene, none="no scene")
    radii, angles = check_vector(radii, "radii"), check_vector(angles, "angles")
    planners = check_names(planners, "planners", _ompl.PLANNERS, "planner",
                           empty=False)
    tol = check_positive(tol, "tol")
    budget = check_positive(budget, "budget")
    seed = check_positive(seed, "seed", strict=False, integer=True)
    check_executor(executor)
    check_size(radii.size * angles.size * len(planners), force, "OMPL atlas")
    tasks = [(float(r), float(a), p) for p in planners for a in angles
             for r in radii]
    settings, suffix = _scene_settings(scene, {"tol": float(tol),
                                               "budget": float(budget),
                                               "seed": int(seed)})
    columns, dtypes = ((OMPL_COLUMNS, _OMPL_DTYPES) if scene is None else
                       (OMPL_SCENE_COLUMNS, {**_OMPL_DTYPES, **_SCENE_DTYPES}))
    return run_cached(ompl_batch, tasks, settings, columns, dtypes,
                      name="peers-ompl" + suffix,
                      executor=executor, progress=progress,
                      cache_dir=cache_dir)


def coefficients(table):
    """The final coefficients p of a CasADi table, shape (rows, size)."""
    return table[_P].to_numpy(dtype=float)


def beside_flows(sweep, table, objective="min_energy"):
    """One row per start: each flow's and IPOPT's outcome and cost.

    Parameters
    ----------
    sweep : pandas.DataFrame
        A :func:`mobman.atlas.sweep` table (heading 0) on the same grid.
    table : pandas.DataFrame
        A :func:`casadi_atlas` table.

    Returns
    -------
    pandas.DataFrame
        Indexed by (radius, angle): ``<algorithm>`` (converged),
        ``<algorithm> njev`` for each flow, then ``ipopt``,
        ``ipopt iterations`` and ``ipopt seconds``.
    """
    flows = sweep[np.isclose(sweep.heading, 0.0)]
    ok = flows.pivot_table(index=["radius", "angle"], columns="algorithm",
                           values="converged", aggfunc="first").astype(bool)
    njev = flows.pivot_table(index=["radius", "angle"], columns="algorithm",
                             values="njev", aggfunc="first")
    njev.columns = [f"{c} njev" for c in njev.columns]
    ip = table[table.algorithm == objective].set_index(["radius", "angle"])
    out = ok.join(njev)
    out["ipopt"] = ip.converged.reindex(out.index)
    out["ipopt iterations"] = ip.iterations.reindex(out.index)
    out["ipopt seconds"] = ip.seconds.reindex(out.index)
    if out["ipopt"].isna().any():
        raise ValueError("the sweep and the CasADi table are not on the "
                         "same grid of starts")
    out["ipopt"] = out["ipopt"].astype(bool)
    return out
