"""OMPL's kinodynamic planners on the car with the RTR arm (a related problem).

The platform is an ``ompl.control`` problem: state q = (q1, q2, heading,
steering) in a bounded box, controls u = (u1, u2) of the car of eq. (31)
in a box, propagated with RK4 on the step of mobman's kernel (1/200 of
the horizon). The arm's joints are constant during the motion, as in the
paper, and chosen with the final state: the goal region is

    min over x of ||k(q, x) - y_d|| < tol,

which for the RTR arm of (31) has a closed form (the horizontal reach
l2 - l3 <= d <= l2 + l3 of the arm from the platform, the lift x2 being
free), and the joints reported are the minimiser (arm pointing at the
goal, x3 in [0, pi]). The goal is sampleable, so the planners can bias
their growth towards it.

What this solves is not the paper's problem: the controls are piecewise
constant, the final time is free (each control is held for a multiple of
:data:`STEP` up to :data:`MAX_STEPS` of them) and the controls are bounded
by :data:`CONTROL_BOUND`. The planners stop at the first solution found
within the time budget; with a budget, their results depend on the
machine's speed even with a fixed seed.

OMPL seeds its random number generators once per process (``RNG.setSeed``
takes effect only before the first generator is made), so each problem is
solved in a fresh child process (forked where the platform allows, else a
new interpreter) that sets the seed first: the same seed gives the same
path (when found within the budget), whatever was solved before.

Obstacles (``scene``, a :class:`mobman.Scene`) enter through the state
validity checker (:func:`state_validity`): a state is valid when it is
in the box and the footprint is clear of every obstacle, ``scene.
signed_distance(q[:2]).value >= 0``. OMPL checks the states it
propagates to, one every :data:`STEP` time units, not the RK4 substeps in
between nor the motion between states, so a path can graze an obstacle
between two checked states: :func:`plan_ompl` reports the clearance of
the returned path recomputed over every RK4 substep
(:meth:`mobman.Scene.clearance` with ``segments=True``). The scene
reaches the child process pickled through its data.
"""

import math
import multiprocessing
import pickle
import subprocess
import sys
import time

import numpy as np

from .. import paper
from ..errors import check_choice, check_positive, check_vector
from ..kinematics import DEFAULT_STEPS
from ..scene import check_scene
from ._available import require

__all__ = ["PLANNERS", "BUDGET", "SEED", "STEP", "MAX_STEPS",
           "CONTROL_BOUND", "BOX", "plan_ompl", "goal_joints",
           "state_validity"]

#: Planners of ``ompl.control`` asked for, in order.
PLANNERS = ("SST", "KPIECE1", "RRT")
#: Time budget per planning problem (s).
BUDGET = 5.0
#: Seed of OMPL's random number generators (set in each problem's process).
SEED = 2002
#: Propagation step (time units): a control is held k * STEP, k = 1..MAX_STEPS.
STEP = 0.05
#: Largest k of a held control (see STEP).
MAX_STEPS = 10
#: Bound on |u1|, |u2| (the flows' solutions stay well inside it).
CONTROL_BOUND = 10.0
#: Bounds of the posture box: |q1|, |q2| <= 10, |heading| <= 3 pi,
#: |steering| <= pi/2.
BOX = (10.0, 10.0, 3 * math.pi, math.pi / 2)
#: RK4 substep of the propagation: the kernel's step on [0, 1].
SUBSTEP = 1.0 / DEFAULT_STEPS

def _car_rk4(q, u, duration, length=1.0, keep=None):
    """RK4 of the car (31) from `q` with constant `u` for `duration`."""
    n = max(1, int(math.ceil(duration / SUBSTEP - 1e-9)))
    h = duration / n

    def f(s):
        c3 = math.cos(s[3]) * u[0]
        return (math.cos(s[2]) * c3, math.sin(s[2]) * c3,
                math.sin(s[3]) / length * u[0], u[1])
    q = list(q)
    for _ in range(n):
        k1 = f(q)
        k2 = f([a + 0.5 * h * b for a, b in zip(q, k1)])
        k3 = f([a + 0.5 * h * b for a, b in zip(q, k2)])
        k4 = f([a + h * b for a, b in zip(q, k3)])
        q = [a + h / 6 * (b + 2 * c + 2 * d + e)
             for a, b, c, d, e in zip(q, k1, k2, k3, k4)]
        if keep is not None:
            keep.append(q)
    return q


def _reach(q, l2, l3, yd):
    """min over x of ||k(q, x) - yd|| for the RTR arm (31): closed form."""
    d = math.hypot(q[0] - yd[0], q[1] - yd[1])
    return max(0.0, d - (l2 + l3), (l2 - l3) - d)


def goal_joints(q, l2=paper.L2, l3=paper.L3, yd=paper.YD):
    """The joints x minimising ||k(q, x) - yd|| at posture `q` (see above)."""
    q = check_vector(q, "q", 4)
    dx, dy = yd[0] - q[0], yd[1] - q[1]
    d = math.hypot(dx, dy)
    x1 = math.remainder(math.atan2(dy, dx) - q[2], 2 * math.pi)
    x3 = math.acos(min(1.0, max(-1.0, (d - l2) / l3)))
    return np.array([x1, yd[2] - l3 * math.sin(x3), x3])


def state_validity(scene):
    """The obstacle part of OMPL's validity test: q -> bool.

    True when the footprint at the planar position q[:2] is clear of
    every obstacle of `scene` (signed distance >= 0, touching allowed);
    every state is valid without a scene (None) or in an empty one.
    """
    if check_scene(scene, none="no scene") is None or not len(scene):
        return lambda q: True

    def clear(q):
        return bool(scene.signed_distance((q[0], q[1])).value >= 0.0)
    return clear


def _seed(seed):
    """Seed OMPL in this (fresh) process; quiet its log."""
    ou = require("ompl.util")
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed))
    return int(seed)


def _child(conn, args):
    """Entry of the child process: solve, send the result (or the error)."""
    try:
        conn.send(("ok", _solve(*args)))
    except BaseException as exc:   # noqa: BLE001 - reported to the parent
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


_SPAWNED = ("import pickle, sys\n"
            "from mobman.peers.ompl import _solve\n"
            "args = pickle.load(sys.stdin.buffer)\n"
            "sys.stdout.buffer.write(pickle.dumps(_solve(*args)))\n")


def _in_fresh_process(args):
    """:func:`_solve` (`args`) in a child process of its own; its dict."""
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    try:
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(child, args))
        proc.start()
    except AssertionError:     # a daemonic worker (Dask) may not fork
        res = subprocess.run([sys.executable, "-c", _SPAWNED],
                             input=pickle.dumps(args), capture_output=True)
        if res.returncode:
            raise RuntimeError("the OMPL process failed: "
                               + res.stderr.decode(errors="replace")
                               .strip().splitlines()[-1]) from None
        return pickle.loads(res.stdout)
    child.close()
    try:
        kind, value = parent.recv()
    except EOFError:
        kind, value = "error", "it died"
    proc.join()
    if kind != "ok":
        raise RuntimeError(f"the OMPL process failed ({value}; exit code "
                           f"{proc.exitcode})")
    return value


def _problem(ob, oc, q0, tol, l2, l3, yd, rng, scene=None):
    space = ob.RealVectorStateSpace(4)
    bounds = ob.RealVectorBounds(4)
    for i, b in enumerate(BOX):
        bounds.setLow(i, -b)
        bounds.setHigh(i, b)
    space.setBounds(bounds)
    controls = oc.RealVectorControlSpace(space, 2)
    cb = ob.RealVectorBounds(2)
    cb.setLow(-CONTROL_BOUND)
    cb.setHigh(CONTROL_BOUND)
    controls.setBounds(cb)

    class Plane(ob.ProjectionEvaluator):
        def getDimension(self):
            return 2

        def defaultCellSizes(self):
            pass

        def project(self, state, out):
            out[0], out[1] = state[0], state[1]

    projection = Plane(space)
    for i in range(2):
        projection.setCellSizes(i, 0.25)
    space.registerDefaultProjection(projection)
    ss = oc.SimpleSetup(controls)

    def propagate(start, control, duration, result):
        q = _car_rk4([start[i] for i in range(4)], (control[0], control[1]),
                     duration)
        for i in range(4):
            result[i] = q[i]
    ss.setStatePropagator(propagate)
    if scene is None:
        ss.setStateValidityChecker(lambda s: space.satisfiesBounds(s))
    else:
        clear = state_validity(scene)
        ss.setStateValidityChecker(
            lambda s: space.satisfiesBounds(s) and clear((s[0], s[1])))
    si = ss.getSpaceInformation()
    si.setPropagationStepSize(STEP)
    si.setMinMaxControlDuration(1, MAX_STEPS)

    class Reach(ob.GoalSampleableRegion):
        def distanceGoal(self, state):
            return _reach([state[i] for i in range(4)], l2, l3, yd)

        def maxSampleCount(self):
            return 2 ** 31 - 1

        def sampleGoal(self, state):
            a, d = rng.uniform(0, 2 * math.pi), rng.uniform(l2 - l3, l2 + l3)
            state[0] = yd[0] + d * math.cos(a)
            state[1] = yd[1] + d * math.sin(a)
            state[2] = rng.uniform(-math.pi, math.pi)
            state[3] = 0.0

    goal = Reach(si)
    goal.setThreshold(tol)
    start = space.allocState()
    for i in range(4):
        start[i] = q0[i]
    ss.setStartState(start)
    ss.setGoal(goal)
    # keep the Python objects alive as long as the set-up
    ss._keep = (space, controls, projection, goal, start, propagate)
    return ss, si


def plan_ompl(q0, planner="KPIECE1", budget=BUDGET, seed=SEED, tol=paper.TOL,
              l2=paper.L2, l3=paper.L3, yd=paper.YD, scene=None):
    """One kinodynamic planning problem from posture `q0`; a dict.

    Returns ``planner``, ``success`` (an exact solution within `budget`),
    ``message``, ``seconds`` (time to the first solution, or the budget
    spent), ``setup_seconds``, ``error_final`` (||k(q, x) - y_d|| at the
    path's end with the goal joints), ``energy`` (sum of duration * |u|^2),
    ``path_length`` (of the platform in the plane), ``duration`` (the free
    final time), ``x`` (the joints), ``path`` (arrays ``t``, ``q``, ``u``:
    time, posture and control at every RK4 substep) and ``seed`` (OMPL's
    seed). Solved in a fresh process (see the module's docstring).

    With a `scene` (:class:`mobman.Scene`), states must also keep the
    footprint clear of its obstacles (:func:`state_validity`), and a
    path found comes with ``clearance`` and ``closest`` (the minimum
    signed distance over all its RK4 substeps, along the segments
    between them, and the obstacle's name); a start whose footprint
    overlaps an obstacle is a ValueError
    (:meth:`mobman.Scene.check_start`). Without a scene, the problem and
    the result are today's.
    """
    require("ompl.control")
    check_choice(planner, "planner", PLANNERS)
    budget = check_positive(budget, "budget")
    tol = check_positive(tol, "tol")
    q0 = check_vector(q0, "q0", 4)
    seed = check_positive(seed, "seed", strict=False, integer=True)
    state_validity(scene)
    args = (q0, planner, budget, seed, tol, float(l2), float(l3),
            np.asarray(yd, float))
    if scene is None:
        return _in_fresh_process(args)
    scene.check_start(q0)
    out = _in_fresh_process(args + (scene,))
    if "path" in out:
        c = scene.clearance(out["path"]["q"], segments=True)
        out.update(clearance=c.value, closest=c.name)
    return out


def _solve(q0, planner, budget, seed, tol, l2, l3, yd, scene=None):
    """The body of :func:`plan_ompl`, in the process that seeds OMPL."""
    used_seed = _seed(seed)
    ob, oc = require("ompl.base"), require("ompl.control")
    out = {"planner": planner, "seed": used_seed, "budget": budget}
    t0 = time.perf_counter()
    ss, si = _problem(ob, oc, q0, tol, l2, l3, np.asarray(yd, float),
                      np.random.default_rng(used_seed), scene)
    try:
        alg = getattr(oc, planner)(si)
    except TypeError as exc:
        return {**out, "success": False, "seconds": 0.0,
                "setup_seconds": time.perf_counter() - t0,
                "message": f"unavailable: ompl's Python bindings cannot "
                           f"construct {planner} ({exc})"}
    ss.setPlanner(alg)
    ss.setup()
    out["setup_seconds"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ss.solve(budget)
    out["seconds"] = time.perf_counter() - t0
    exact = bool(ss.haveExactSolutionPath())
    if not ss.haveSolutionPath():
        return {**out, "success": False,
                "message": f"no solution within {budget:g} s"}
    path = ss.getSolutionPath()
    q, t, us, energy = [list(q0)], [0.0], [], 0.0
    for i in range(path.getControlCount()):
        c, d = path.getControl(i), path.getControlDuration(i)
        u = (c[0], c[1])
        energy += d * (u[0] ** 2 + u[1] ** 2)
        n0 = len(q)
        _car_rk4(q[-1], u, d, keep=q)
        t += list(t[-1] + d * np.arange(1, len(q) - n0 + 1) / (len(q) - n0))
        us += [u] * (len(q) - n0)
    q = np.array(q)
    us = np.array(us + us[-1:]) if us else np.zeros((1, 2))
    x = goal_joints(q[-1], l2, l3, yd)
    err = float(np.linalg.norm(paper.robot().arm.value(q[-1], x) - yd))
    msg = (f"solved in {out['seconds']:.2f} s" if exact else
           f"no solution within {budget:g} s (closest ||e|| {err:.3f})")
    return {**out, "success": exact, "message": msg, "error_final": err,
            "energy": float(energy),
            "path_length": float(np.sum(np.hypot(*np.diff(q[:, :2], axis=0).T))),
            "duration": float(t[-1]), "x": x,
            "path": {"t": np.array(t), "q": q, "u": us}}
