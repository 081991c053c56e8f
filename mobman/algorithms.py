"""The motion planning algorithms of Section 3 as theta-flows, eqs. (15)-(30).

Each algorithm is a *direction*: a function of the configuration p and the
task-space error e = K(p) - y_d that returns dp/dtheta / gamma. One driver,
:func:`plan`, owns the loop: it integrates dp/dtheta = gamma * direction,
with an adaptive Runge-Kutta method or fixed Euler steps, stops when
||e|| < tol, and records the history.

==============  =======================================  ==========
name            direction                                paper
==============  =======================================  ==========
``"pinv"``      -J# e  (+ a null-space term, optional)   (15), (16)
``"extended"``  -J^E# e                                  (24)
``"adjoint"``   -J* e                                    (29)
==============  =======================================  ==========
"""

import numpy as np
import pandas as pd
from scipy.integrate import RK23, RK45, DOP853
from scipy.optimize import OptimizeResult

from . import jacobian as jac
from .errors import (SingularConfigurationError, check_choice,
                     check_positive, check_vector)
from .kinematics import EndogenousKinematics

__all__ = ["plan", "PlanResult", "DIRECTIONS", "METHODS",
           "dexterity_gradient"]

#: Largest theta integrated before a run is declared not convergent.
THETA_MAX = 200.0
#: A run has stalled when ||e|| fell by less than this fraction ...
STALL_DECREASE = 0.01
#: ... over this many theta units (times 1/gamma).
STALL_WINDOW = 20.0
#: Adaptive integrators' tolerances on p (the flow itself, not the task).
FLOW_RTOL, FLOW_ATOL = 1e-6, 1e-9
#: A stalled run whose dexterity (12) fell below this is reported as
#: having met a (near-)singular configuration.
NEAR_SINGULAR = 1e-3
#: Bisection steps locating theta where ||e|| crosses tol inside a step.
CROSSING_ITERATIONS = 30
#: Step of the finite differences in the dexterity gradient.
FD_STEP = 1e-6

MESSAGES = {
    0: "converged: ||e|| < tol",
    1: "theta_max reached before ||e|| < tol",
    2: "met a singular configuration",
    3: "stalled: ||e|| stopped decreasing",
}


class PlanResult(OptimizeResult):
    """Result of :func:`plan`, a dict with attribute access.

    Attributes
    ----------
    p : ndarray
        Final endogenous configuration.
    success : bool
        Whether ||e|| < tol was reached.
    status : int
        0 converged, 1 theta_max reached, 2 singular configuration,
        3 stalled (see ``MESSAGES``).
    message : str
        What happened, with theta, ||e|| and the dexterity where it matters.
    theta : float
        The value of theta reached.
    error : float
        Final ||e||.
    njev : int
        Jacobian evaluations spent (the cost unit of all three algorithms).
    nsteps : int
        Accepted theta-steps.
    history : pandas.DataFrame
        One row per accepted step (and the start): ``theta``, ``error``
        (||e||), ``dexterity`` (12), ``e1..er`` and the coordinates of p.
    trajectory : pandas.DataFrame
        Platform posture and end-effector position over [0, T] at the
        final configuration (``kin.trajectory(p)``): the paths of Figs. 2-4.
    algorithm, method, gamma, tol, yd : the problem that was solved.
    kin : EndogenousKinematics
        The kinematics used, e.g. for ``kin.trajectory(res.p)``.
    """


def _pinv(kin, p, e, options):
    Jp = kin.pinv(p)
    d = -Jp @ e
    term = options.get("nullspace")
    if term is not None:
        J = kin.jacobian(p)
        omega = term(kin, p)
        d -= omega - Jp @ (J @ omega)   # -(I - J# J) omega, eq. (16)
    return d


def _extended(kin, p, e, options):
    return -kin.extended_pinv(p) @ e


def _adjoint(kin, p, e, options):
    return -kin.adjoint(p) @ e


#: Directions by name: dp/dtheta = gamma * direction(kin, p, e, options).
DIRECTIONS = {"pinv": _pinv, "extended": _extended, "adjoint": _adjoint}
#: Integrators of the theta-flow by name.
METHODS = {"RK45": RK45, "RK23": RK23, "DOP853": DOP853, "euler": None}


def dexterity_gradient(kin, p, step=FD_STEP):
    """Gradient of the dexterity (12) in p, by central differences.

    Its projection onto Ker J is the dexterity-increasing null-space term
    of eq. (16).
    """
    g = np.empty(kin.size)
    for i in range(kin.size):
        dp = np.zeros(kin.size)
        dp[i] = step
        g[i] = (kin.dexterity(p + dp) - kin.dexterity(p - dp)) / (2 * step)
    return g


def _nullspace_option(nullspace, gain):
    if nullspace is None:
        return None
    if nullspace == "dexterity":
        gain = check_positive(gain, "nullspace_gain", strict=False)
        # increase d: descend the cost -gain * log d (log: the term does not
        # grow with d itself, which would pump the controls up without bound)
        return lambda kin, p: -gain * dexterity_gradient(kin, p) / kin.dexterity(p)
    if callable(nullspace):
        return nullspace
    raise ValueError("nullspace must be None, 'dexterity' or a function "
                     f"omega(kin, p), got {nullspace!r}")


def _crossing(solver, kin, yd, tol):
    """First theta of the last step with ||e|| <= tol, by bisection on the
    step's dense output (so theta_final does not depend on the step size)."""
    sol = solver.dense_output()
    lo, hi = solver.t_old, solver.t
    for _ in range(CROSSING_ITERATIONS):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(kin.output(sol(mid)) - yd) < tol:
            hi = mid
        else:
            lo = mid
    return hi, sol(hi)


def plan(kin, p0, yd, algorithm="pinv", gamma=1.0, tol=1e-2,
         theta_max=THETA_MAX, method="RK45", step=0.1, nullspace=None,
         nullspace_gain=1.0):
    """Solve the motion planning problem (4) by a Jacobian theta-flow.

    Parameters
    ----------
    kin : EndogenousKinematics
        The kinematics (3) of the robot from its initial posture.
    p0 : array_like, shape (kin.size,)
        Initial endogenous configuration.
    yd : array_like, shape (r,)
        Desired end-effector position.
    algorithm : {'pinv', 'extended', 'adjoint'}
        Jacobian pseudoinverse (15)/(16), extended Jacobian pseudoinverse
        (24) or adjoint Jacobian (29).
    gamma : float
        Gain gamma > 0 of the flow.
    tol : float
        Stop when ||K(p) - yd|| < tol.
    theta_max : float
        Give up at this theta.
    method : {'RK45', 'RK23', 'DOP853', 'euler'}
        Adaptive scipy integrator, or fixed Euler steps of length `step`
        (with gamma * step = 1, 'pinv' is Newton's method).
    step : float
        Euler step in theta.
    nullspace : None, 'dexterity' or callable, optional
        'pinv' only: the null-space term of (16). A callable
        ``omega(kin, p)`` returns the gradient omega of a cost to decrease
        inside Ker J; 'dexterity' increases the dexterity (12).
    nullspace_gain : float
        Weight of the dexterity term.

    Returns
    -------
    PlanResult
    """
    if not isinstance(kin, EndogenousKinematics):
        raise ValueError("kin must be an EndogenousKinematics, got "
                         f"{type(kin).__name__}")
    p0 = kin.check(p0, "p0")
    yd = check_vector(yd, "yd", kin.robot.arm.r)
    direction = DIRECTIONS[check_choice(algorithm, "algorithm", DIRECTIONS)]
    check_choice(method, "method", METHODS)
    gamma = check_positive(gamma, "gamma")
    tol = check_positive(tol, "tol")
    theta_max = check_positive(theta_max, "theta_max")
    step = check_positive(step, "step")
    if nullspace is not None and algorithm != "pinv":
        raise ValueError("nullspace applies to algorithm='pinv' only")
    options = {"nullspace": _nullspace_option(nullspace, nullspace_gain)}

    njev0 = kin.njev
    rows = []
    last = {}

    def evaluate(p):
        """(e, d) at p, remembered for the history."""
        e = kin.output(p) - yd
        J = kin.jacobian(p)
        last.update(p=p.copy(), e=e, d=jac.dexterity(J))
        return e

    def rhs(theta, p):
        e = evaluate(p)
        return gamma * direction(kin, p, e, options)

    def record(theta, p):
        if not ("p" in last and np.array_equal(last["p"], p)):
            evaluate(p)
        rows.append((theta, float(np.linalg.norm(last["e"])), last["d"],
                     *last["e"], *p))
        return rows[-1][1]

    status, note = 1, ""
    theta, p = 0.0, p0.copy()
    try:
        err = record(theta, p)
        solver = None
        if method != "euler":
            solver = METHODS[method](rhs, 0.0, p0, theta_max, rtol=FLOW_RTOL,
                                     atol=FLOW_ATOL)
        window = STALL_WINDOW / gamma
        while err >= tol:
            if theta >= theta_max:
                status = 1
                break
            if solver is None:
                h = min(step, theta_max - theta)
                p = p + h * rhs(theta, p)
                theta += h
            else:
                msg = solver.step()
                if solver.status == "failed":
                    raise RuntimeError(f"theta integrator failed: {msg}")
                theta, p = solver.t, solver.y.copy()
                if np.linalg.norm(kin.output(p) - yd) < tol:
                    theta, p = _crossing(solver, kin, yd, tol)
            err = record(theta, p)
            past = [r for r in rows if r[0] <= theta - window]
            if past and err > (1.0 - STALL_DECREASE) * past[-1][1]:
                status = 3
                break
        else:
            status = 0
    except SingularConfigurationError as exc:
        status = 2
        note = (f" at theta = {theta:.4g} (dexterity {exc.dexterity:.3e} "
                f"< {exc.threshold:.0e})")
        p = exc.p if exc.p.size == p.size else p

    hist = pd.DataFrame(rows, columns=["theta", "error", "dexterity"]
                        + [f"e{i + 1}" for i in range(kin.robot.arm.r)]
                        + kin.names)
    final = hist.iloc[-1]
    if status == 0:
        note = f" at theta = {final.theta:.4g}"
    elif status in (1, 3):
        where = (" near a singular configuration"
                 if final.dexterity < NEAR_SINGULAR else "")
        note = (f"{where} at theta = {final.theta:.4g}: ||e|| = "
                f"{final.error:.3e}, dexterity {final.dexterity:.3e}")
    p = hist[kin.names].to_numpy()[-1]
    return PlanResult(
        p=p, trajectory=kin.trajectory(p), success=status == 0, status=status,
        message=MESSAGES[status] + note, theta=float(final.theta),
        error=float(final.error), njev=kin.njev - njev0,
        nsteps=len(hist) - 1, history=hist, algorithm=algorithm,
        method=method, gamma=gamma, tol=tol, yd=yd, kin=kin)
