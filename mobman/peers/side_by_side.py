"""mobman's flows beside least_squares, CasADi/IPOPT and OMPL, one process.

:func:`compare` runs every method from the paper's starts with the same
tolerance, warm (kernels compiled and CasADi solvers built before any
solve is timed; their set-up time is its own column), and returns one
row per (start, method); :func:`summary` gives the medians over the
starts. Rows of methods that live in the coefficient space carry the
final coefficients ``p``, so the end point can be re-checked with any
integrator.
"""

import time
import warnings

import numpy as np
import pandas as pd

from .. import paper
from ..algorithms import ALGORITHMS, plan
from ..errors import (check_choice, check_executor, check_names,
                      check_positive)
from ..problem import Problem
from . import casadi as _casadi
from . import ompl as _ompl
from ._available import INSTALL, missing
from ._cache import flat_columns, p_cells, unflatten_p
from .least_squares import PEERS, least_squares_run

__all__ = ["CASADI", "CASADI_CALLBACK", "OMPL", "COLUMNS", "compare", "summary",
           "energy_and_length", "PeerUnavailableWarning", "compare_batch",
           "compare_cached", "motions"]

#: CasADi rows: method name -> what is solved.
CASADI = {"casadi min_energy": "coefficients, min ||p||^2",
          "casadi min_change": "coefficients, min ||p - p0||^2",
          "casadi multiple shooting": "piecewise-constant u, min energy"}
#: CasADi rows through a casadi.Callback on mobman's K and J (any robot;
#: what ``casadi min_energy``/``min_change`` become without a symbolic
#: model): method name -> what is solved.
CASADI_CALLBACK = {
    "casadi min_energy, callback": "coefficients, min ||p||^2, Callback "
                                   "K and J, limited-memory Hessian",
    "casadi min_change, callback": "coefficients, min ||p - p0||^2, "
                                   "Callback K and J, limited-memory Hessian"}
#: OMPL rows: method name -> planner.
OMPL = {f"ompl {name}": name for name in _ompl.PLANNERS}
#: Columns of :func:`compare`'s table (``p`` holds an array or None).
COLUMNS = ["start", "method", "converged", "message", "error_final",
           "evaluations", "jacobians", "iterations", "seconds", "setup_seconds",
           "norm_p", "energy", "path_length", "p"]


class PeerUnavailableWarning(UserWarning):
    """An optional peer (casadi, ompl) cannot be imported; rows skipped."""


def energy_and_length(kin, p):
    """(integral of |u|^2, planar path length) of configuration `p`.

    The energy is ||lam||^2 (the basis is orthonormal, eq. (2)); the
    length is that of the platform's planar position (its first two
    posture coordinates) on the RK4 grid.
    """
    lam, _ = kin.split(p)
    traj = kin.trajectory(p)
    qx, qy = kin.robot.platform.states[:2]
    return float(np.sum(lam ** 2)), float(np.sum(np.hypot(
        np.diff(traj[qx]), np.diff(traj[qy]))))


def _row(start, method, **values):
    row = dict.fromkeys(COLUMNS)
    row.update(start=start, method=method, **values)
    return row


def _coefficient_row(kin, yd, start, method, p, seconds, message, tol,
                     ok=True, **more):
    """A row for a method in the coefficient space: ||e|| by mobman's kernel."""
    p = np.asarray(p, float)
    more.setdefault("error_final",
                    float(np.linalg.norm(kin.output(p) - yd)))
    energy, length = energy_and_length(kin, p)
    return _row(start, method, converged=bool(more["error_final"] < tol
                                              and ok),
                message=message, seconds=seconds,
                norm_p=float(np.linalg.norm(p)), energy=energy,
                path_length=length, p=p, **more)


def _available(names, package):
    """(names to run, {skipped name: reason}) for an optional package."""
    reason = missing(package)
    if reason is None or not names:
        return list(names), {}
    warnings.warn(reason, PeerUnavailableWarning, stacklevel=3)
    return [], {n: reason for n in names}


def _check_ompl(budget, seed):
    """OMPL's budget (s, > 0) and seed (an integer >= 0), checked."""
    return (check_positive(budget, "budget"),
            check_positive(seed, "seed", strict=False, integer=True))


def compare(starts=tuple(paper.START_POINTS), algorithms=paper.ALGORITHMS,
            peers=tuple(PEERS), casadi=(), ompl=(), tol=paper.TOL,
            budget=_ompl.BUDGET, seed=_ompl.SEED, **plan_options):
    """mobman's algorithms, least_squares, CasADi and OMPL, side by side.

    Parameters
    ----------
    starts : sequence of {"P", "Q", "R"}, a mobman.Problem, or a dict
        The paper's start points; or any problem (labelled ``"problem"``
        in the ``start`` column), or problems by label (any robot: the
        Panda from its URDF on the unicycle, say).
    algorithms : sequence of str
        mobman's flows (:func:`mobman.plan` names).
    peers : sequence of str
        least_squares variants (:data:`mobman.peers.least_squares.PEERS`).
    casadi, ompl : sequence of str
        Names in :data:`CASADI` (or :data:`CASADI_CALLBACK`) and
        :data:`OMPL` (default none, so the table of notebook 09 is
        unchanged; pass ``CASADI``, ``OMPL``). For the paper's car
        (:func:`mobman.peers.casadi.symbolic_model`) the CasADi rows are
        the symbolic NLPs; for a robot without a symbolic model
        ``"casadi min_energy"`` and ``"casadi min_change"`` solve the same
        NLP through a ``casadi.Callback`` on mobman's K and J with a
        limited-memory Hessian (:func:`mobman.peers.casadi.callback_solver`;
        the row's message says so), and :data:`CASADI_CALLBACK` asks for
        that route on any robot. Multiple shooting and OMPL model the car
        (their dynamics are written for it): for another robot they are
        refused (ValueError) before any computation.
    tol : float
        One tolerance for every method: the flows' stopping test, the
        CasADi constraint, the OMPL goal region, least_squares' success.
    budget, seed :
        OMPL's time budget per problem (s) and seed.
    **plan_options :
        Passed to :func:`mobman.plan`.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`, one row per (start, method): ``converged``
        (||e|| < tol, checked by mobman's kernel for coefficient-space
        methods), ``message``, ``error_final``, ``evaluations`` and
        ``jacobians`` (the flows' Jacobian integrations in both;
        least_squares' residuals plus Jacobians, and Jacobians, as in
        notebook 09; IPOPT's constraint, constraint-Jacobian and Hessian
        evaluations, and constraint Jacobians; for a Callback row the
        kernel's integrations, and those with sensitivities, i.e. the
        Jacobians J; none for OMPL),
        ``iterations`` (IPOPT), ``seconds``
        (the solve, warm), ``setup_seconds`` (CasADi's symbolic set-up,
        OMPL's problem set-up), ``norm_p`` (the norm (2) of the result),
        ``energy`` (integral of |u|^2), ``path_length`` (platform, in the
        plane) and ``p`` (final coefficients, None outside the
        coefficient space). ``attrs["skipped"]`` maps each method whose
        package is missing to the one-line reason (also warned, with the
        install command).

    Every argument is checked before any computation (ValueError naming
    it).
    """
    tol = check_positive(tol, "tol")
    problems = _problems(starts)
    starts = list(problems)
    algorithms = check_names(algorithms, "algorithms", ALGORITHMS, "algorithm")
    peers = check_names(peers, "peers", PEERS, "peer")
    casadi = check_names(casadi, "casadi", {**CASADI, **CASADI_CALLBACK},
                         "casadi method")
    ompl = check_names(ompl, "ompl", OMPL, "ompl method")
    budget, seed = _check_ompl(budget, seed)
    models = _symbolic_models(problems, casadi, ompl)
    casadi, skipped = _available(casadi, "casadi")
    ompl, more = _available(ompl, "ompl")
    skipped.update(more)
    plan_options.setdefault("tol", tol)
    solvers = _casadi_solvers(problems, models, casadi, tol)  # before timing
    warm = problems[starts[0]]
    for alg in algorithms:  # numba and the steppers compiled before timing
        plan(warm, algorithm=alg, **plan_options)
    rows = []
    for start, problem in problems.items():
        kin, q0, p0, yd = (problem.kinematics(), problem.q0.copy(),
                           problem.p0.copy(), problem.yd)
        kin.jacobian(p0)   # the kernel is compiled before any timing
        for alg in algorithms:
            t0 = time.perf_counter()
            res = plan(problem, algorithm=alg, **plan_options)
            rows.append(_coefficient_row(
                kin, yd, start, f"mobman {alg}", res.p,
                time.perf_counter() - t0, res.message, tol,
                ok=bool(res.success), evaluations=int(res.njev),
                jacobians=int(res.njev)))
        for peer in peers:
            r = least_squares_run(kin, p0, yd, peer, tol=tol)
            # its own residual decides (solve_ivp for the last variant)
            rows.append(_coefficient_row(
                kin, yd, start, peer, r["p"], r["seconds"], "scipy trf", tol,
                error_final=r["error_final"], evaluations=r["evaluations"],
                jacobians=r["jacobians"]))
        for name in casadi:
            solve = solvers[start, name]
            r = solve(q0, p0)
            common = dict(iterations=r["iterations"],
                          setup_seconds=solve.setup_seconds,
                          evaluations=r["evaluations"],
                          jacobians=r["jacobians"])
            msg = r["ipopt_status"]
            if getattr(solve, "note", None):
                msg = f"{msg}; {solve.note}"
            if "p" in r:
                rows.append(_coefficient_row(
                    kin, yd, start, name, r["p"], r["seconds"], msg, tol,
                    ok=r["ipopt_success"], **common))
            else:
                err = float(np.linalg.norm(r["output"] - yd))
                rows.append(_row(
                    start, name, converged=bool(r["ipopt_success"]
                                                and err < tol),
                    message=msg, error_final=err, seconds=r["seconds"],
                    norm_p=float(np.sqrt(r["energy"] + r["x"] @ r["x"])),
                    energy=r["energy"], path_length=_casadi.path_length(
                        q0, r["controls"]), **common))
        for name in ompl:
            model = models[start]
            r = _ompl.plan_ompl(q0, OMPL[name], budget=budget, seed=seed,
                                tol=tol, l2=model["l2"], l3=model["l3"],
                                yd=model["yd"])
            found = "energy" in r
            rows.append(_row(
                start, name, converged=r["success"], message=r["message"],
                error_final=r.get("error_final"), seconds=r["seconds"],
                setup_seconds=r["setup_seconds"],
                norm_p=(float(np.sqrt(r["energy"] + r["x"] @ r["x"]))
                        if found else None),
                energy=r.get("energy"), path_length=r.get("path_length")))
    table = pd.DataFrame(rows, columns=COLUMNS)
    table.attrs["skipped"] = skipped
    table.attrs["install"] = INSTALL
    table.attrs["tol"] = tol
    table.attrs["budget"] = budget
    return table


def _problems(starts):
    """{label: Problem} of compare's `starts`, checked."""
    if isinstance(starts, Problem):
        starts = {"problem": starts}
    if isinstance(starts, dict):
        if not starts:
            raise ValueError("starts must not be empty")
        for label, problem in starts.items():
            if not isinstance(problem, Problem):
                raise ValueError(f"starts[{label!r}] must be a mobman.Problem, "
                                 f"got {type(problem).__name__}")
        return dict(starts)
    names = check_names(starts, "starts", paper.START_POINTS, "start",
                        empty=False)
    return {s: paper.problem(s) for s in names}


def _symbolic_models(problems, casadi, ompl):
    """{label: symbolic model or None}; refuses the car-only methods.

    Multiple shooting and OMPL write the car's dynamics themselves, so a
    problem without a symbolic model (:func:`mobman.peers.casadi.
    symbolic_model`) cannot have them: a one-line ValueError.
    """
    models = {label: _casadi.symbolic_model(problem)
              for label, problem in problems.items()}
    car_only = [n for n in casadi if n == "casadi multiple shooting"]
    car_only += list(ompl)
    for label, model in models.items():
        if model is None and car_only:
            robot = problems[label].robot.name
            raise ValueError(
                f"{car_only[0]!r} needs the paper's car with the RTR arm "
                f"(its dynamics are written for it); starts[{label!r}] is "
                f"{robot}: use 'casadi min_energy' or 'casadi min_change' "
                "(a Callback on mobman's K and J) or none")
    return models


def _casadi_solvers(problems, models, casadi, tol):
    """{(label, name): solve(q0, p0)}, every solver built (and timed) once.

    Symbolic solvers are shared by the problems of one model; a Callback
    solver belongs to one problem (its kinematics, start included).
    """
    shared, solvers = {}, {}
    for label, problem in problems.items():
        model = models[label]
        for name in casadi:
            objective = name.split()[1].rstrip(",")
            if model is None or name in CASADI_CALLBACK:
                solve = _casadi.callback_solver(problem, objective, tol=tol)
                solvers[label, name] = _any_start(solve)
                continue
            key = (name, model["harmonics"], model["steps"], model["l2"],
                   model["l3"], tuple(model["yd"]))
            if key not in shared:
                if name == "casadi multiple shooting":
                    shared[key] = _casadi.multiple_shooting_solver(
                        tol=tol, steps=model["steps"], l2=model["l2"],
                        l3=model["l3"], yd=model["yd"])
                else:
                    shared[key] = _casadi.coefficient_solver(
                        objective, tol=tol, **model)
            solvers[label, name] = shared[key]
    return solvers


def _any_start(solve):
    """A Callback solver (its start is its problem's) as solve(q0, p0)."""
    def run(q0, p0):
        return solve(p0)
    run.setup_seconds, run.note = solve.setup_seconds, solve.note
    run.callback = solve
    return run


def summary(table):
    """Medians over the starts, per method, and the success count.

    Medians of ``seconds``, ``energy``, ``path_length`` and ``norm_p`` are
    taken over the starts where the method succeeded (NaN when it never
    did); ``solved`` counts them out of ``starts``.
    """
    out = []
    for method, part in table.groupby("method", sort=False):
        ok = part[part.converged]
        med = {c: (float(ok[c].astype(float).median()) if len(ok) else
                   float("nan"))
               for c in ("seconds", "energy", "path_length", "norm_p")}
        out.append({"method": method, "solved": int(len(ok)),
                    "starts": int(len(part)), **med})
    return pd.DataFrame(out)


def _flat_columns(size):
    """(p columns, flat columns, their dtypes) for coefficients of `size`."""
    return flat_columns(COLUMNS, size, {"start": str, "method": str,
                                        "converged": bool, "message": str})


def compare_batch(tasks, settings):
    """Worker for ``run_cached``: (start, method) tasks, rows in order.

    The batch's methods are run by one :func:`compare` call (one process,
    warm); ``p`` is flattened into columns p0..p12 (NaN outside the
    coefficient space); a skipped method gets a row saying why.
    """
    methods = [m for _, m in tasks]
    starts = list(dict.fromkeys(s for s, _ in tasks))
    table = compare(
        starts=starts,
        algorithms=[m.split()[1] for m in dict.fromkeys(methods)
                    if m.startswith("mobman ")],
        peers=[m for m in dict.fromkeys(methods) if m in PEERS],
        casadi=[m for m in dict.fromkeys(methods) if m in CASADI],
        ompl=[m for m in dict.fromkeys(methods) if m in OMPL],
        tol=settings["tol"], budget=settings["budget"], seed=settings["seed"])
    by_key = {(r.start, r.method): r for r in table.itertuples(index=False)}
    size = paper.problem(starts[0]).size
    ps, flat, _ = _flat_columns(size)
    rows = []
    for start, method in tasks:
        r = by_key.get((start, method))
        if r is None:
            reason = table.attrs["skipped"][method]
            rows.append((start, method, False, reason)
                        + (np.nan,) * (len(flat) - 4))
            continue
        rows.append(tuple(np.nan if v is None else v
                          for v in (getattr(r, c) for c in flat[:-size]))
                    + p_cells(r.p, size))
    return rows


def compare_cached(starts=tuple(paper.START_POINTS), tol=paper.TOL,
                   budget=_ompl.BUDGET, seed=_ompl.SEED, executor=None,
                   progress=False, cache_dir=None):
    """Every method of :func:`compare` on `starts`, through the atlas cache.

    Runs in this process by default (a serial executor: one warm process,
    so the times are comparable). Returns :func:`compare`'s columns, with
    ``p`` rebuilt from the table (None outside the coefficient space).
    """
    from ._cache import SerialExecutor, run_cached

    starts = check_names(starts, "starts", paper.START_POINTS, "start",
                         empty=False)
    tol = check_positive(tol, "tol")
    budget, seed = _check_ompl(budget, seed)
    check_executor(executor)
    methods = ([f"mobman {a}" for a in paper.ALGORITHMS] + list(PEERS)
               + list(CASADI) + list(OMPL))
    tasks = [(s, m) for s in starts for m in methods]
    p_columns, columns, dtypes = _flat_columns(paper.problem(starts[0]).size)
    flat = run_cached(compare_batch, tasks,
                      {"tol": float(tol), "budget": float(budget),
                       "seed": int(seed)}, columns, dtypes,
                      name="peers-compare",
                      executor=executor or SerialExecutor(),
                      progress=progress, cache_dir=cache_dir)
    return unflatten_p(flat, p_columns)


def motions(start="P", table=None, budget=_ompl.BUDGET, seed=_ompl.SEED,
            planner="KPIECE1"):
    """Motions of mobman pinv, CasADi min-energy, multiple shooting, OMPL.

    Returns a dict label -> (t, q, u) for
    :func:`mobman.figures.peer_motions_figure`. The CasADi coefficients
    are taken from `table` (a :func:`compare` table) when given, else
    solved; multiple shooting and OMPL are solved here (OMPL's path
    depends on the machine's speed only through the budget).
    """
    check_choice(start, "start", paper.START_POINTS)
    check_choice(planner, "planner", _ompl.PLANNERS)
    budget, seed = _check_ompl(budget, seed)
    problem = paper.problem(start)
    kin, q0, p0 = problem.kinematics(), problem.q0.copy(), problem.p0.copy()
    t = np.linspace(0.0, kin.T, kin.steps + 1)

    def coefficient_motion(p):
        lam, _ = kin.split(p)
        traj = kin.trajectory(p)
        return t, traj[list(kin.robot.platform.states)].to_numpy(), \
            kin.basis.control(lam, t)

    out = {"mobman pinv": coefficient_motion(
        plan(problem, algorithm="pinv").p)}
    row = None if table is None else table[
        (table.start == start) & (table.method == "casadi min_energy")]
    if row is not None and len(row) and row.p.iloc[0] is not None:
        p = row.p.iloc[0]
    else:
        p = _casadi.coefficient_solver("min_energy")(q0, p0)["p"]
    out["CasADi min ||p||^2"] = coefficient_motion(p)
    ms = _casadi.multiple_shooting_solver()(q0, p0)
    ts, qs = _casadi.shooting_path(q0, ms["controls"])
    k = np.minimum((ts * ms["controls"].shape[1]).astype(int),
                   ms["controls"].shape[1] - 1)
    out["multiple shooting"] = (ts, qs, ms["controls"][:, k].T)
    r = _ompl.plan_ompl(q0, planner, budget=budget, seed=seed)
    if "path" in r:
        out[f"OMPL {planner}"] = (r["path"]["t"], r["path"]["q"],
                                  r["path"]["u"])
    return out
