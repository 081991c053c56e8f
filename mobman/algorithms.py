"""Motion planning by theta-flows, equations (15)-(30): the driver :func:`~mobman.plan`.

An algorithm is a gain G(p) of :mod:`mobman.gains` (the table
:data:`ALGORITHMS`); its theta-flow

    dp/dtheta = -gamma G(p) e + nu(p),    e = K(p) - y_d,            (17)

(nu: the null-space move of (16), not scaled by gamma) is a
:class:`mobman.flows.ThetaFlow`, integrated by a stepper of
:mod:`mobman.steppers` (the table :data:`METHODS`). :func:`plan` is a
loop over the stepper's steps: it stops when ||e|| < tol, detects stalls,
bounds the work, and builds the :class:`PlanResult`.
"""

from collections import deque

import numpy as np

from scipy.optimize import OptimizeResult

from . import compiled_loop
from .errors import LARGEST, check_choice, check_count, check_positive
from .flows import ThetaFlow
from .gains import (ALGORITHMS, DAMPING, DAMPING_THRESHOLD, PAPER_ALGORITHMS,
                    Gain, damped_gain, damping_factor, dexterity_gradient)
from .guard import check_mode
from .kinematics import EndogenousKinematics, check_real
from .problem import THETA_MAX, Problem, check_scene_and_cost
from .status import MESSAGES, Status
from .steppers import FLOW_ATOL, FLOW_RTOL, METHODS, Stepper

__all__ = ["plan", "PlanResult", "ALGORITHMS", "METHODS", "MESSAGES",
           "PAPER_ALGORITHMS", "dexterity_gradient", "damped_gain",
           "damping_factor", "DAMPING", "DAMPING_THRESHOLD", "FLOW_RTOL",
           "FLOW_ATOL", "THETA_MAX", "MAX_STEPS", "MAX_EVALUATIONS"]

#: A run has stalled when ||e|| fell by less than this fraction ...
STALL_DECREASE = 0.01
#: ... over this many theta units (times 1/gamma).
STALL_WINDOW = 20.0
#: A run that ends unconverged with a dexterity (12) below this is said
#: to be near a singular configuration.
NEAR_SINGULAR = 1e-3
#: Default bounds on the work of one run: accepted steps and Jacobian
#: evaluations (the book's largest runs take a few thousand).
MAX_STEPS, MAX_EVALUATIONS = 20_000, 100_000
#: Statuses that an unstable fixed step explains better than they do.
_UNSTABLE_EXPLAINS = {Status.THETA_MAX, Status.STALLED, Status.NON_FINITE,
                      Status.MAX_STEPS, Status.STEP_FLOOR}


class PlanResult(OptimizeResult):
    """Result of :func:`plan`, a dict with attribute access.

    Attributes
    ----------
    p : ndarray
        Final endogenous configuration.
    success : bool
        Whether ||e|| < tol was reached, along a collision-free motion
        (clearance >= 0) when there is a scene.
    reached : bool
        Whether ||e|| < tol was reached (status CONVERGED or COLLIDES).
    status : mobman.Status
        An :class:`~enum.IntEnum` (so an int too): 0 CONVERGED,
        1 THETA_MAX, 2 SINGULAR, 3 STALLED, 4 NON_FINITE, 5 UNSTABLE (fixed
        step), 6 MAX_STEPS, 7 MAX_EVALUATIONS, 8 STEP_FLOOR, 9 COLLIDES
        (reached, but through an obstacle of the scene); its
        ``message`` says what it means.
    message : str
        What happened, with theta, ||e|| and the dexterity where it matters.
    theta : float
        The value of theta reached.
    error : float
        Final ||e|| (NaN only if the start itself could not be evaluated).
    njev : int
        Jacobian evaluations (integrations with sensitivities) of this run.
    nfev : int
        State-only integrations of this run (trial points, crossings).
    nsteps : int
        Accepted theta-steps.
    history : pandas.DataFrame
        One row per accepted step (and the start): ``theta``, ``error``
        (||e||), ``dexterity`` (12), ``e1..er`` and the coordinates of p.
    algorithm, method, gamma, tol, yd
        The problem that was solved.
    problem : mobman.Problem or None
        The problem, when :func:`plan` was given one.
    gain : mobman.gains.Gain
        The gain object, with its options.
    kin : EndogenousKinematics
        The kinematics used (not modified by the run).
    clearance : float
        The minimum signed distance of the platform's footprint to the
        scene over [0, T] of the final motion (exact along the straight
        segments between the RK4 nodes, :meth:`mobman.Scene.clearance`),
        negative if it passes through an obstacle; NaN without a scene
        (or in an empty one).
    cost : mobman.costs.Cost or None
        The cost of the null-space term (16), if any.
    scene : mobman.Scene or None
        The scene the clearance is measured in.
    """

    @property
    def trajectory(self):
        """Platform posture and end-effector position over [0, T] at the
        final configuration, a DataFrame (``kin.trajectory(p)``, computed
        when asked for): the paths of Figs. 2-4."""
        return self.kin.trajectory(self.p)


def _lookup(value, name, table, base):
    """A class from `table` by name, or a subclass of `base` itself."""
    if isinstance(value, type) and issubclass(value, base):
        return value
    return table[check_choice(value, name, table)]


def _check_arguments(kin, p0, yd, gamma, tol, theta_max, max_steps,
                     max_evaluations):
    """plan's arguments, checked (the one place): ValueError naming one.

    Strings are not numbers; a goal coordinate beyond
    :data:`mobman.errors.LARGEST` would overflow ||e||^2; the bounds
    accept inf for "no bound".
    """
    if not isinstance(kin, EndogenousKinematics):
        raise ValueError("kin must be an EndogenousKinematics, got "
                         f"{type(kin).__name__}")
    p0 = kin.check(p0, "p0").copy()
    yd = check_real(yd, "yd", kin.robot.arm.r).copy()
    if abs(yd).max(initial=0.0) > LARGEST:
        raise ValueError(f"yd must have coordinates of magnitude <= "
                         f"{LARGEST:g} (||e||^2 must be finite), got {yd!r}")
    return (p0, yd, check_positive(gamma, "gamma"), check_positive(tol, "tol"),
            check_positive(theta_max, "theta_max"),
            check_count(max_steps, "max_steps"),
            check_count(max_evaluations, "max_evaluations"))


def _split_options(options, gain_cls, stepper_cls, algorithm, method):
    """Hand each option to the gain or the stepper that declares it."""
    mine = {"algorithm": (gain_cls.options, {}), "method": (stepper_cls.options, {})}
    for key, value in options.items():
        for declared, got in mine.values():
            if key in declared:
                got[key] = value
                break
        else:
            owners = [f"algorithm {n!r}" for n, g in ALGORITHMS.items()
                      if key in g.options]
            owners += [f"method {n!r}" for n, s in METHODS.items()
                       if key in s.options]
            if owners:
                raise ValueError(f"{key} applies to {' or '.join(owners)} "
                                 f"only, not algorithm {algorithm!r} with "
                                 f"method {method!r}")
            raise TypeError(f"plan() got an unexpected option {key!r}")
    return mine["algorithm"][1], mine["method"][1]


def _closest(kin, p, scene):
    """The name of the obstacle of the final motion's closest approach."""
    q = kin.session().evaluate(p, derivatives=False).q
    return scene.clearance(q, segments=True).name


def _clearance(kin, p, scene):
    """Minimum signed distance of the final motion (NaN without a scene)."""
    if scene is None or not len(scene) or not np.isfinite(p).all():
        return float("nan")
    q = kin.session().evaluate(p, derivatives=False).q
    return float(scene.clearance(q, segments=True).value)


class _Stall:
    """Whether ||e|| fell by less than STALL_DECREASE over the window."""

    def __init__(self, window):
        self.window, self.points = window, deque()
        self.decrease = STALL_DECREASE

    def __call__(self, theta, err):
        pts, start = self.points, theta - self.window
        pts.append((theta, err))
        while len(pts) > 2 and pts[1][0] <= start:
            pts.popleft()
        return pts[0][0] <= start and pts[0][0] < theta \
            and err > (1.0 - STALL_DECREASE) * pts[0][1]


def plan(kin, p0=None, yd=None, algorithm="pinv", gamma=None, tol=None,
         theta_max=None, method="RK45", max_steps=MAX_STEPS,
         max_evaluations=MAX_EVALUATIONS, check=None, cost=None, scene=None,
         **options):
    """Solve the motion planning problem (4) by a Jacobian theta-flow.

    Two forms, one computation: ``plan(problem, algorithm=...)`` with a
    :class:`mobman.Problem`, and ``plan(kin, p0, yd, ...)``, its thin form
    (the problem's kinematics, p0 and goal given directly).

    Parameters
    ----------
    kin : mobman.Problem or EndogenousKinematics
        The problem; or the kinematics (3) of the robot from its initial
        posture. The run reads it and leaves its memo and counters alone.
    p0 : array_like, shape (kin.size,)
        Initial endogenous configuration (real numbers); the problem's
        with a Problem (then not given).
    yd : array_like, shape (r,)
        Desired end-effector position (real numbers); the problem's with
        a Problem (then not given).
    algorithm : str or mobman.gains.Gain subclass
        A name in :data:`ALGORITHMS`: 'pinv' (15)/(16), 'extended' (24),
        'adjoint' (29) or 'damped' (damped least squares); or a new gain.
    gamma : float
        Gain gamma > 0 of the task term of the flow (17) (default 1, or
        the problem's; given with a Problem, it replaces the problem's).
    tol : float
        Stop when ||K(p) - yd|| < tol (default 1e-2, or the problem's).
    theta_max : float
        Give up at this theta (default :data:`THETA_MAX`, or the problem's).
    method : str or mobman.steppers.Stepper subclass
        A new stepper, or a name in :data:`METHODS`: 'RK45', 'RK23', 'DOP853' (adaptive,
        options ``rtol``, ``atol`` on p), 'euler' (fixed steps, option
        ``step``; with gamma * step = 1 'pinv' is Newton's method) or
        'exponential' (adaptive exponential Euler; compiled, with the same
        results, for a robot that :func:`mobman.compiled_loop.prepare` has
        made ready).
    max_steps, max_evaluations : int or inf
        Bounds on the accepted steps and the Jacobian evaluations
        (``float("inf")``: no bound).
    check : bool, optional
        Debug mode: run the user's model functions as plain Python with
        NumPy's bounds checks and a check that every output entry is
        written, at every call of the run (much slower); a bad write is
        a ValueError naming the function. Default: on when the
        environment variable ``MOBMAN_CHECK_MODELS`` is ``all`` (see
        :func:`mobman.guard.check_mode`). mobman's own models are not
        affected.
    cost : mobman.costs.Cost, str, dict or None
        The cost c of the null-space term (16): the flow moves by
        (J# J - I) grad c ('pinv'; 'extended': (J^E# J - I) grad c), which
        leaves e(theta) = e(0) exp(-gamma theta) untouched since J (J# J -
        I) = 0. A name of :data:`mobman.costs.COSTS` or a dict {name:
        weight} is built by :func:`mobman.costs.resolve`. Default: the
        problem's. Another algorithm is a ValueError; a start that
        already violates the cost's barrier is a ValueError before any
        run.
    scene : mobman.Scene or None
        Obstacles for the clearance (and the cost ``"obstacles"``);
        default: the problem's, else the cost's.
    **options
        Options of the algorithm's gain (:mod:`mobman.gains`: 'pinv':
        ``nullspace``, ``nullspace_gain``; 'damped': ``damping``,
        ``damping_threshold``) and of the stepper
        (:mod:`mobman.steppers`). An option of another algorithm or
        method is a ValueError.

    Returns
    -------
    PlanResult
        Failures (non-finite values, singular configurations, limits) are
        statuses with ``success=False``, never exceptions.
    """
    problem = None
    if isinstance(kin, Problem):
        if p0 is not None or yd is not None:
            raise ValueError("p0 and yd are the problem's: call "
                             "plan(problem, algorithm=...) with keywords")
        changes = {k: v for k, v in (("gamma", gamma), ("tol", tol),
                                     ("theta_max", theta_max),
                                     ("scene", scene), ("cost", cost))
                   if v is not None}
        problem = kin.replace(**changes) if changes else kin
        kin, p0, yd = problem.kinematics(), problem.p0, problem.yd
        gamma, tol, theta_max = problem.gamma, problem.tol, problem.theta_max
        cost, scene = problem.cost, problem.scene
    else:
        if p0 is None or yd is None:
            raise ValueError("plan needs a Problem, or kin, p0 and yd")
        gamma = 1.0 if gamma is None else gamma
        tol = 1e-2 if tol is None else tol
        theta_max = THETA_MAX if theta_max is None else theta_max
    p0, yd, gamma, tol, theta_max, max_steps, max_evaluations = \
        _check_arguments(kin, p0, yd, gamma, tol, theta_max, max_steps,
                         max_evaluations)
    if problem is None:
        scene, cost = check_scene_and_cost(scene, cost, kin.q0, p0,
                                           lambda: kin)
    if cost is not None:
        options = {**options, "cost": cost}
        if scene is None:
            scene = cost.scene
    gain_cls = _lookup(algorithm, "algorithm", ALGORITHMS, Gain)
    stepper_cls = _lookup(method, "method", METHODS, Stepper)
    gain_opts, step_opts = _split_options(options, gain_cls, stepper_cls,
                                          algorithm, method)
    gain = gain_cls(**gain_opts)
    run_kin = kin.checked() if check_mode(check) else kin
    flow = ThetaFlow(run_kin, yd, gain, gamma, max_evaluations)
    stepper = stepper_cls(flow, theta_max, p0, **step_opts)
    stalled = _Stall(STALL_WINDOW / gamma)
    status, resume = None, False
    stepper.start()
    if stepper.status == "running":    # the compiled loop, where prepared
        status, resume = compiled_loop.advance(flow, stepper, tol, stalled,
                                               max_steps)
    while status is None and stepper.status == "running":
        if not resume:     # (after the compiled loop: this point's checks
            # are done, its step is next)
            flow.record(stepper.theta, stepper.point)
            if stepper.point.err < tol:
                status = Status.CONVERGED
            elif stalled(stepper.theta, stepper.point.err):
                status = Status.STALLED
            elif stepper.theta >= theta_max:
                status = Status.THETA_MAX
            elif stepper.nsteps >= max_steps:
                status = Status.MAX_STEPS
            if status is not None:
                break
        resume = False
        stepper.step(tol)
    if status is None:
        status = Status(stepper.code)
    note = stepper.message
    if status in (Status.THETA_MAX, Status.STALLED, Status.MAX_STEPS):
        theta, err, d = flow.last_row
        near = " near a singular configuration" if d < NEAR_SINGULAR else ""
        note = f"{near} at theta = {theta:.4g}: ||e|| = {err:.3e}, dexterity {d:.3e}"
    elif status == Status.CONVERGED:
        note = f" at theta = {stepper.theta:.4g}"
    if status in _UNSTABLE_EXPLAINS and stepper.instability is not None:
        status, note = Status.UNSTABLE, f": {stepper.instability}"
    hist = flow.history(p0)
    theta, err, p = flow.final(p0)
    clearance = _clearance(kin, p, scene)
    if status == Status.CONVERGED and clearance < 0:
        status = Status.COLLIDES
        note += (f"; the footprint overlaps {_closest(kin, p, scene)} "
                 f"(clearance {clearance:.3g})")
    return PlanResult(
        clearance=clearance, cost=cost, scene=scene,
        reached=status in (Status.CONVERGED, Status.COLLIDES),
        p=p, success=status == Status.CONVERGED, status=status,
        message=status.message + note, theta=theta,
        error=err, njev=flow.njev, nfev=flow.nfev,
        nsteps=stepper.nsteps, history=hist, algorithm=algorithm,
        method=method, gamma=gamma, tol=tol, yd=yd, gain=gain, kin=kin,
        problem=problem)
