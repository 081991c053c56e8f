"""The motion planning algorithms of Section 3 as theta-flows, eqs. (15)-(30).

Each algorithm is a *gain* G(p), an (size, r) matrix: its theta-flow is

    dp/dtheta = -gamma G(p) e,    e = K(p) - y_d,                   (17)

(plus, for the pseudoinverse, an optional null-space term (16)), so that
de/dtheta = -gamma J G e. One driver, :func:`plan`, owns the loop: it
integrates the flow with a stepper of :mod:`mobman.steppers`, stops when
||e|| < tol, detects stalls and singular configurations, and records the
history.

==============  ==============================  =============  ==========
name            gain G                          J G            paper
==============  ==============================  =============  ==========
``"pinv"``      J#                              I              (15), (16)
``"extended"``  J^E#                            I              (24)
``"adjoint"``   J* = J^T                        D              (29)
``"damped"``    J^T (J J^T + lambda^2 I)^-1     D (D + l^2)^-1  (beyond)
==============  ==============================  =============  ==========

The damped least-squares gain is not in the paper: its damping lambda
grows from 0 as the smallest singular value of J falls below a threshold,
so it is the pseudoinverse away from singular configurations and stays
bounded near them.
"""

import numpy as np
import pandas as pd
from scipy.optimize import OptimizeResult

from . import jacobian as jac
from .errors import (SingularConfigurationError, check_choice,
                     check_positive, check_vector)
from .kinematics import EndogenousKinematics
from .steppers import METHODS, make_stepper

__all__ = ["plan", "PlanResult", "GAINS", "DIRECTIONS", "METHODS",
           "dexterity_gradient", "damped_gain", "damping_factor"]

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
#: Step of the finite differences in the dexterity gradient.
FD_STEP = 1e-6
#: Damped least squares: largest damping, and the smallest singular value
#: of J below which damping starts.
DAMPING, DAMPING_THRESHOLD = 0.1, 0.1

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
        final configuration (``kin.trajectory(p)``, computed when asked
        for): the paths of Figs. 2-4.
    algorithm, method, gamma, tol, yd : the problem that was solved.
    kin : EndogenousKinematics
        The kinematics used.
    """

    @property
    def trajectory(self):
        return self.kin.trajectory(self.p)


def damping_factor(sigma_min, damping=DAMPING, threshold=DAMPING_THRESHOLD):
    """Adaptive damping lambda^2 of :func:`damped_gain`.

    damping^2 (1 - (sigma_min / threshold)^2) while the smallest singular
    value `sigma_min` of J is below `threshold`, else 0. Works on arrays.
    """
    s = np.asarray(sigma_min, dtype=float)
    return np.where(s < threshold, damping ** 2 * (1.0 - (s / threshold) ** 2),
                    0.0)


def damped_gain(J, damping=DAMPING, threshold=DAMPING_THRESHOLD):
    """Damped least-squares gain J^T (J J^T + lambda^2 I)^-1.

    With the damping lambda^2 of :func:`damping_factor`, this is the
    pseudoinverse (10) away from singular configurations.
    """
    J = np.asarray(J, dtype=float)
    sigma = np.linalg.svd(J, compute_uv=False)[-1]
    lam2 = float(damping_factor(sigma, damping, threshold))
    return np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), J).T


#: Gains by name: the flow is dp/dtheta = -gamma G(kin, p, options) e.
GAINS = {
    "pinv": lambda kin, p, o: kin.pinv(p),
    "extended": lambda kin, p, o: kin.extended_pinv(p),
    "adjoint": lambda kin, p, o: kin.adjoint(p),
    "damped": lambda kin, p, o: damped_gain(kin.jacobian(p), o["damping"],
                                            o["damping_threshold"]),
}
#: The algorithms' names (the keys of GAINS).
DIRECTIONS = tuple(GAINS)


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


def plan(kin, p0, yd, algorithm="pinv", gamma=1.0, tol=1e-2,
         theta_max=THETA_MAX, method="RK45", step=0.1, nullspace=None,
         nullspace_gain=1.0, rtol=FLOW_RTOL, atol=FLOW_ATOL,
         damping=DAMPING, damping_threshold=DAMPING_THRESHOLD):
    """Solve the motion planning problem (4) by a Jacobian theta-flow.

    Parameters
    ----------
    kin : EndogenousKinematics
        The kinematics (3) of the robot from its initial posture.
    p0 : array_like, shape (kin.size,)
        Initial endogenous configuration.
    yd : array_like, shape (r,)
        Desired end-effector position.
    algorithm : {'pinv', 'extended', 'adjoint', 'damped'}
        Jacobian pseudoinverse (15)/(16), extended Jacobian pseudoinverse
        (24), adjoint Jacobian (29), or damped least squares.
    gamma : float
        Gain gamma > 0 of the flow.
    tol : float
        Stop when ||K(p) - yd|| < tol.
    theta_max : float
        Give up at this theta.
    method : {'RK45', 'RK23', 'DOP853', 'euler', 'exponential'}
        Adaptive scipy integrator, fixed Euler steps of length `step`
        (with gamma * step = 1, 'pinv' is Newton's method), or adaptive
        exponential Euler steps (see :mod:`mobman.steppers`).
    step : float
        Euler step in theta.
    nullspace : None, 'dexterity' or callable, optional
        'pinv' only: the null-space term of (16). A callable
        ``omega(kin, p)`` returns the gradient omega of a cost to decrease
        inside Ker J; 'dexterity' increases the dexterity (12).
    nullspace_gain : float
        Weight of the dexterity term.
    rtol, atol : float
        Tolerances of the adaptive integrator on p (not on the task).
    damping, damping_threshold : float
        'damped' only: see :func:`damped_gain`.

    Returns
    -------
    PlanResult
    """
    if not isinstance(kin, EndogenousKinematics):
        raise ValueError("kin must be an EndogenousKinematics, got "
                         f"{type(kin).__name__}")
    p0 = kin.check(p0, "p0")
    yd = check_vector(yd, "yd", kin.robot.arm.r)
    gain = GAINS[check_choice(algorithm, "algorithm", DIRECTIONS)]
    check_choice(method, "method", METHODS)
    gamma = check_positive(gamma, "gamma")
    tol = check_positive(tol, "tol")
    theta_max = check_positive(theta_max, "theta_max")
    step = check_positive(step, "step")
    rtol, atol = check_positive(rtol, "rtol"), check_positive(atol, "atol")
    if nullspace is not None and algorithm != "pinv":
        raise ValueError("nullspace applies to algorithm='pinv' only")
    if nullspace is not None and method == "exponential":
        raise ValueError("nullspace needs method 'RK45', 'RK23', 'DOP853' "
                         "or 'euler', not 'exponential'")
    options = {"damping": check_positive(damping, "damping", strict=False),
               "damping_threshold": check_positive(damping_threshold,
                                                   "damping_threshold")}
    term = _nullspace_option(nullspace, nullspace_gain)

    kin.forget()   # so that njev counts this run's integrations only
    njev0 = kin.njev
    rows = []
    last = {}

    def evaluate(p):
        """e at p, remembered with p for the history."""
        J = kin.jacobian(p)
        e = kin.output(p) - yd          # from the same integration as J
        last.update(p=p.copy(), e=e, J=J)
        return e

    def rhs(theta, p):
        e = evaluate(p)
        G = gain(kin, p, options)
        d = -gamma * (G @ e)
        if term is not None:
            omega = term(kin, p)
            d -= omega - G @ (last["J"] @ omega)   # -(I - J# J) omega, (16)
        return d

    def record(theta, p):
        # the last right-hand side of an accepted RK step is at its end point
        if not ("p" in last and np.array_equal(last["p"], p)):
            evaluate(p)
        rows.append((theta, float(np.linalg.norm(last["e"])),
                     jac.dexterity(last["J"]), *last["e"], *p))
        return rows[-1][1]

    status, note = 1, ""
    theta, p = 0.0, p0.copy()

    def error(z):
        return np.linalg.norm(kin.output(z) - yd)

    try:
        err = record(theta, p)
        stepper = make_stepper(method, rhs, kin, yd,
                               lambda k, z: gain(k, z, options), gamma, p0,
                               theta_max, step, rtol, atol)
        window = STALL_WINDOW / gamma
        first = 0   # first history row inside the stall window
        while err >= tol:
            if theta >= theta_max:
                status = 1
                break
            theta, p = stepper.step()
            if error(p) < tol:
                theta, p = stepper.crossing(lambda z: error(z) < tol)
            err = record(theta, p)
            while rows[first + 1][0] <= theta - window:
                first += 1
            if rows[first][0] <= theta - window and \
                    err > (1.0 - STALL_DECREASE) * rows[first][1]:
                status = 3
                break
        else:
            status = 0
    except SingularConfigurationError as exc:
        status = 2
        note = (f" at theta = {theta:.4g} (dexterity {exc.dexterity:.3e} "
                f"< {exc.threshold:.0e})")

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
    return PlanResult(
        p=hist[kin.names].to_numpy()[-1], success=status == 0, status=status,
        message=MESSAGES[status] + note, theta=float(final.theta),
        error=float(final.error), njev=kin.njev - njev0,
        nsteps=len(hist) - 1, history=hist, algorithm=algorithm,
        method=method, gamma=gamma, tol=tol, yd=yd, kin=kin)
