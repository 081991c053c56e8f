"""Integrators of the theta-flows: a base class and its variants, by name.

A stepper advances (theta, p) along a :class:`mobman.flows.ThetaFlow` one
accepted step at a time, in the manner of scipy's ``OdeSolver``;
:func:`mobman.plan` is a loop over :meth:`Stepper.step`.

``"RK45"``, ``"RK23"``, ``"DOP853"``
    scipy's adaptive Runge-Kutta methods on the flow.
``"euler"``
    Fixed steps; with gamma * step = 1 the pseudoinverse flow is Newton's
    method. Stable for h gamma lambda_max(J G) < 2 only.
``"exponential"``
    Adaptive exponential Euler with the Jacobian frozen over a step, see
    :class:`Exponential`.
"""

import math

import numba
import numpy as np
from scipy.integrate import DOP853, RK23, RK45
from scipy.linalg import expm

from .errors import ModelError, SingularConfigurationError, check_positive
from .flows import FlowStop, norm
from .frozen import frozen
from .kernel import guarded_cache
from .status import Status

__all__ = ["Stepper", "ScipyStepper", "Euler", "Exponential", "METHODS",
           "SINGULAR", "UNSTABLE", "STEP_FLOOR", "FLOW_RTOL", "FLOW_ATOL",
           "search_crossing", "crossing_log", "crossing_trial",
           "crossing_update"]

#: Statuses of a run that met a singular configuration, of a fixed-step
#: run past its stability limit, of one whose step fell below the floor
#: MIN_STEP (aliases of the :class:`~mobman.Status` members).
SINGULAR, UNSTABLE, STEP_FLOOR = (Status.SINGULAR, Status.UNSTABLE,
                                  Status.STEP_FLOOR)
NON_FINITE = Status.NON_FINITE
#: Smallest step, relative to the flow's time scale 1/gamma (or theta_max
#: when that is shorter; solve_ivp
#: stops at 10 eps |theta|; a flow this stiff is better integrated by the
#: exponential stepper than crawled through).
MIN_STEP = 1e-9
#: Adaptive Runge-Kutta tolerances on p (the flow itself, not the task).
FLOW_RTOL, FLOW_ATOL = 1e-6, 1e-9
#: Crossing search: largest number of evaluations, and the relative
#: accuracy in ||e|| at which it stops below tol.
CROSSING_ITERATIONS, CROSSING_RTOL = 30, 1e-6
#: Exponential stepper: first step (times 1/gamma), growth and shrink
#: factors of the doubling controller (the shrink factor also bounds the
#: predictive one after a rejection), and the accepted deviation from the
#: linear prediction (relative to ||e||). A looser EXP_RTOL takes fewer
#: steps but follows the flow less closely: at 2e-2 the null-space run of
#: tests/test_engine.py no longer decays at the rate gamma to 2 %.
EXP_H0, EXP_GROW, EXP_SHRINK, EXP_RTOL = 0.5, 2.0, 0.5, 1e-2
#: Exponential stepper: a trial point whose deviation, predicted from the
#: last trial as growing like h^2, is below this fraction of the allowed
#: one is integrated with its sensitivities at once.
EXP_LIKELY = 0.8
#: Exponential stepper, predictive controller: the deviation from the
#: linear prediction grows like h^2, so the next step is
#: h sqrt(EXP_TARGET / ratio) (ratio = deviation / allowed at the last
#: trial), kept within [EXP_MIN_FACTOR, EXP_MAX_FACTOR] times h (after an
#: accepted step; after a rejected one within [EXP_MIN_FACTOR,
#: EXP_SHRINK]).
EXP_TARGET, EXP_MIN_FACTOR, EXP_MAX_FACTOR = 0.7, 0.2, 4.0
#: Step controllers of the exponential stepper (its option ``controller``;
#: the default is "predictive").
EXP_CONTROLLERS = ("predictive", "doubling")
#: Forward Euler on de/dtheta = -gamma M e is stable for h gamma |lambda| < 2.
EULER_LIMIT = 2.0


class Stepper:
    """Base class of theta-flow integrators: the specification.

    A stepper starts at ``theta = 0``, ``p = p0`` and advances by accepted
    steps. The driver calls :meth:`start` (the first evaluation), then
    :meth:`step` while ``status == "running"``, and reads ``theta``,
    ``p``, ``point`` (the flow's :class:`~mobman.flows.FlowPoint` at p)
    and ``nsteps`` after each. ``step(tol)`` ends the step at the first
    point with ||e|| < tol inside it, found by :meth:`crossing`.

    A subclass provides:

    1. ``options`` (dict): its keyword options and defaults; its
       ``__init__(flow, theta_max, p0, **options)`` calls
       ``Stepper.__init__(self, flow, theta_max, p0)`` and checks them
       (ValueError naming the option). Nothing is evaluated before
       :meth:`start`.
    2. ``_step_impl()``: advance one accepted step, setting
       ``self.theta``, ``self.p`` and ``self.point`` (never beyond
       ``theta_max``), and keep what :meth:`crossing` needs. It asks the
       flow for every value (``flow.at(p)``: e, J, G, the null-space move
       and dp/dtheta; ``flow.error(p)``: e from a state-only integration),
       so that evaluations are counted and checked. It reports failure by
       raising :class:`~mobman.flows.FlowStop` (status and message) or
       letting :class:`~mobman.SingularConfigurationError` through; the
       base class turns either into ``status = "failed"``, ``code`` and
       ``message``, never an exception for the driver.
    3. ``crossing(tol)``: given ||e|| < tol at the end of the last step
       and not at its start (``err_old``), the first (theta, p) inside
       that step where ||e|| < tol, to the accuracy ``CROSSING_RTOL`` in
       ||e|| (see :func:`search_crossing`). The base class returns the
       end point (right for iterations such as Newton's, whose iterates
       are the answer).
    4. Optionally ``instability``: None, or a message saying that the run
       went past its stability limit (fixed steps); the driver then
       reports a run that did not converge as unstable.
    """

    options = {}

    def __init__(self, flow, theta_max, p0):
        self.flow, self.theta_max, self.p = flow, theta_max, p0
        self.theta, self.theta_old, self.nsteps = 0.0, 0.0, 0
        self.point = None
        self.status, self.code, self.message = "running", None, ""
        self.instability = None

    def start(self):
        """Evaluate the flow at p0 (failures set the status)."""
        self._guarded(lambda: setattr(self, "point", self.flow.at(self.p)))

    def step(self, tol=None):
        """One accepted step; sets ``status`` "failed" instead of raising.

        With `tol`, a step that ends with ||e|| < tol is cut back to the
        crossing; if the search fails, the end point (also below tol) is
        kept.
        """
        if self.status != "running" or self.point is None:
            raise RuntimeError("step() needs a started, running stepper")
        self.err_old = self.point.err
        if self._guarded(self._step_impl):
            self.after_step(tol)

    def after_step(self, tol):
        """Count the step just taken; with `tol`, cut it back to the
        crossing when it ended below tol (see :meth:`step`)."""
        self.nsteps += 1
        if tol is not None and self.point.err < tol <= self.err_old:
            end = (self.theta, self.p, self.point)
            if not self._guarded(lambda: self._cut(tol)):
                self.theta, self.p, self.point = end
                self.status, self.code, self.message = "running", None, ""

    def _cut(self, tol):
        theta, p = self.crossing(tol)
        self.point = self.flow.at(p)
        self.theta, self.p = theta, self.point.p

    def _guarded(self, action):
        theta = self.theta
        try:
            action()
            return True
        except FlowStop as stop:
            self._fail(stop.status, f" at theta = {theta:.4g}{stop.message}")
        except SingularConfigurationError as exc:
            self._fail(SINGULAR, f" at theta = {theta:.4g} (dexterity "
                       f"{exc.dexterity:.3e} < {exc.threshold:.0e})")
        except ModelError as exc:    # a division by zero inside the model
            self._fail(NON_FINITE, f" at theta = {theta:.4g}, from {exc}")
        except ArithmeticError as exc:   # one elsewhere (the gain's move)
            self._fail(NON_FINITE, f" at theta = {theta:.4g}, from an "
                       f"arithmetic error ({type(exc).__name__}: {exc})")
        return False

    def _fail(self, code, message):
        self.status, self.code, self.message = "failed", Status(code), message

    #: Why a step falls below the floor, for the message.
    floor_reason = ("the flow is too stiff for this method; try "
                    "method='exponential'")

    def _floor(self, h):
        # the scale of theta: 1/gamma, or theta_max when that is shorter
        scale = min(1.0 / self.flow.gamma, self.theta_max)
        if h < MIN_STEP * scale:
            where = ("gamma" if scale * self.flow.gamma == 1.0
                     else "theta_max")
            raise FlowStop(STEP_FLOOR, f": step {h:.3g} < {MIN_STEP:g} "
                           f"{'/ gamma' if where == 'gamma' else '* theta_max'}"
                           f" ({self.floor_reason})")

    def _step_impl(self):
        raise NotImplementedError

    def crossing(self, tol):
        """First (theta, p) in the last step with ||e|| < tol; see above."""
        return self.theta, self.p


def search_crossing(error, lo, hi, err_lo, err_hi, tol):
    """First s in [lo, hi] with error(s) < tol, by regula falsi on ln ||e||.

    ``err_lo = error(lo) >= tol > err_hi = error(hi)``. The Illinois
    variant of regula falsi on ln(||e|| / tol) stops at a point with
    ||e|| in [tol (1 - CROSSING_RTOL), tol), or after
    CROSSING_ITERATIONS evaluations at the best point below tol.

    The logarithm is the C library's (:func:`crossing_log`), as in the
    compiled plan loop (``mobman/loop_template.py``), which runs this
    search too: NumPy's own ``log`` differs from it in the last bit for
    about one argument in ten thousand on a machine with AVX-512.
    """
    f_lo, f_hi = crossing_log(err_lo / tol), crossing_log(err_hi / tol)
    side, width = 0, 1e-12 * (hi - lo)
    for _ in range(CROSSING_ITERATIONS):
        if f_hi > -CROSSING_RTOL or hi - lo <= width:
            break
        s = crossing_trial(lo, hi, f_lo, f_hi)
        f = crossing_log(error(s) / tol)
        lo, hi, f_lo, f_hi, side = crossing_update(lo, hi, f_lo, f_hi, side,
                                                   s, f)
    return hi


# The three steps of the search are compiled so that the compiled plan loop
# (mobman/loop_template.py) calls these very functions: one text of the
# search's arithmetic, the same bits on both paths.

@guarded_cache
@numba.njit(cache=True)
def crossing_log(x):
    """ln x of :func:`search_crossing` for a float64 x: the C library's;
    -inf at 0, and NaN at NaN (as NumPy's), so that a NaN error is never
    taken for one below tol. (Compiled: numba types the argument, so a
    float32 would take the float32 log, and an object that is not a number
    of NumPy's or Python's is refused.)"""
    if x > 0.0:
        return math.log(x)
    return -math.inf if x == 0.0 else math.nan


@guarded_cache
@numba.njit(cache=True)
def crossing_trial(lo, hi, f_lo, f_hi):
    """The next point of :func:`search_crossing`: where the chord through
    (lo, f_lo) and (hi, f_hi) crosses zero, or the midpoint when that is
    not inside (lo, hi) (a NaN end)."""
    s = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
    if not lo < s < hi:
        s = 0.5 * (lo + hi)
    return s


@guarded_cache
@numba.njit(cache=True)
def crossing_update(lo, hi, f_lo, f_hi, side, s, f):
    """(lo, hi, f_lo, f_hi, side) after the value f = ln(||e(s)|| / tol) at
    the trial point s: s replaces hi where f < 0 and lo otherwise (a NaN f
    among them, so that a NaN error never ends the search); when the same
    end moves twice in a row (``side`` is the end that moved last, -1 for
    hi, 1 for lo, 0 at first), the other end's value is halved (the
    Illinois rule), so that regula falsi does not creep from one side."""
    if f < 0.0:
        hi, f_hi = s, f
        if side == -1:
            f_lo *= 0.5
        side = -1
    else:
        lo, f_lo = s, f
        if side == 1:
            f_hi *= 0.5
        side = 1
    return lo, hi, f_lo, f_hi, side


class ScipyStepper(Stepper):
    """scipy's RK45 (or ``solver = RK23, DOP853``) on the flow.

    Options: ``rtol``, ``atol``, tolerances on p.
    """

    solver = RK45
    options = {"rtol": FLOW_RTOL, "atol": FLOW_ATOL}

    def __init__(self, flow, theta_max, p0, rtol=FLOW_RTOL, atol=FLOW_ATOL):
        super().__init__(flow, theta_max, p0)
        rtol, atol = check_positive(rtol, "rtol"), check_positive(atol, "atol")
        self._ode = None
        self._args = (rtol, atol)

    def _step_impl(self):
        if self._ode is None:    # its first call evaluates the flow at p0
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                self._ode = self.solver(self.flow.rhs, 0.0, self.p,
                                        self.theta_max, rtol=self._args[0],
                                        atol=self._args[1])
        ode = self._ode
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            msg = ode.step()
        if ode.status == "failed":
            raise FlowStop(STEP_FLOOR, f": the integrator failed: {msg}")
        if ode.t < self.theta_max:
            self._floor(ode.t - ode.t_old)
        self.theta_old, self.theta, self.p = ode.t_old, ode.t, ode.y.copy()
        self.point = self.flow.at(self.p)

    def crossing(self, tol):
        sol = self._ode.dense_output()
        s = search_crossing(
            lambda th: norm(self.flow.error(sol(th))),
            self.theta_old, self.theta, self.err_old, self.point.err, tol)
        return s, sol(s)


class Euler(Stepper):
    """Fixed steps of length ``step`` (option), explicit Euler.

    Forward Euler on the error equation de/dtheta = -gamma J G e is stable
    while h gamma |lambda|_max(J G) < 2; each step checks it and keeps
    ``instability`` (with the largest stable step) when it is not.
    """

    options = {"step": 0.1}

    def __init__(self, flow, theta_max, p0, step=0.1):
        super().__init__(flow, theta_max, p0)
        self.h = check_positive(step, "step")
        self._ratio = 0.0

    def _step_impl(self):
        pt = self.point
        h = min(self.h, self.theta_max - self.theta)
        M = pt.J @ pt.G
        lam = float(np.abs(np.linalg.eigvals(M)).max())
        ratio = h * self.flow.gamma * lam
        if ratio > EULER_LIMIT and ratio > self._ratio:
            self._ratio = ratio
            self.instability = (
                f"h gamma lambda_max(J G) = {ratio:.3g} > {EULER_LIMIT:g} at "
                f"theta = {self.theta:.4g}; steps below "
                f"{EULER_LIMIT / (self.flow.gamma * lam):.3g} are stable there")
        self.theta_old = self.theta
        p = self.p + h * pt.velocity
        self.point = self.flow.at(p)
        self.theta, self.p = self.theta + h, self.point.p


class Exponential(Stepper):
    """Adaptive exponential Euler with the Jacobian frozen over a step.

    With J, G and the move nu frozen at p, the task error of the
    linearised flow obeys de/dtheta = -gamma M e + J nu, M = J G, exactly
    solved over a step h by

        e(h) = E e + h phi1 J nu,
        p(h) = p + h (-gamma G phi1 e + nu),    E = expm(-gamma h M),

    phi1 = integral_0^1 expm(-gamma h M s) ds (from the eigenvalues of M
    when the gain says J G is symmetric, else from one matrix exponential).
    A step is accepted when the true error at p(h) is within ``EXP_RTOL``
    ||e|| of e(h). The deviation grows like h^2, so with
    ``controller="predictive"`` (the default) the next step, accepted or
    not, is h sqrt(EXP_TARGET / ratio), ratio the deviation over the
    allowed one at this trial (between EXP_MIN_FACTOR and EXP_MAX_FACTOR
    times h, and at most EXP_SHRINK h after a rejection). With
    ``controller="doubling"`` (the earlier default) an accepted
    full step doubles (``EXP_GROW``) and a rejected one halves
    (``EXP_SHRINK``): about a quarter more J_rk4 per plan, most of it
    state-only trials that are rejected (``python -m mobman bench`` prints
    both). The two take other steps, so a few outcomes on the edge of a
    failure band differ (``bench.controller_changes``; notebook 08 lists
    them). The exponential step removes the stiffness of the adjoint
    flow (M = D has a wide spread of eigenvalues), which an explicit
    Runge-Kutta method pays for with tiny steps.

    A trial point that the previous steps predict to be accepted is
    integrated with its sensitivities at once, so an accepted point costs
    one integration; a doubtful one is first integrated state-only.

    For the built-in gains on a robot with compiled arm maps,
    :func:`mobman.plan` runs these steps and its own driver loop as one
    compiled function once :func:`mobman.compiled_loop.prepare` has made it
    ready (atlas sweeps and ``bench`` do): the same numbers, bit for bit,
    at about two thirds of the cost.
    """

    floor_reason = ("the flow is too far from its linearisation at this "
                    "scale")

    options = {"controller": "predictive"}

    def __init__(self, flow, theta_max, p0, controller="predictive"):
        super().__init__(flow, theta_max, p0)
        if controller not in EXP_CONTROLLERS:
            raise ValueError(f"controller must be one of {EXP_CONTROLLERS}, "
                             f"got {controller!r}")
        self.controller = controller
        self.h = EXP_H0 / flow.gamma
        self._ratio, self._h_last = 0.0, 1.0   # deviation / allowed, and h,
        # at the last accepted step

    def _prepare(self):
        pt = self.point
        fast = frozen(pt)     # built-in gains: one compiled call
        if fast is not None:
            M, lam, V, ve = fast
            self._frozen = (pt, M, None, None)
            self._eig = (lam, V, ve)
            return
        M = pt.J @ pt.G
        nu = pt.move
        self._frozen = (pt, M, nu, None if nu is None else pt.J @ nu)
        if self.flow.gain.symmetric:
            lam, V = np.linalg.eigh(0.5 * (M + M.T))
            self._eig = (lam, V, V.T @ pt.e)
        else:
            self._eig = None

    def _move(self, s):
        """(p(s), predicted e(s)) of the frozen linear flow."""
        pt, M, nu, Jnu = self._frozen
        g = self.flow.gamma
        if self._eig is not None:
            lam, V, ve = self._eig
            p, e, phi = _eig_move(pt.p, pt.G, V, lam, ve, g * s)
            if nu is not None:
                p = p + s * nu
                e = e + s * (V @ (phi * (V.T @ Jnu)))
            return p, e
        r = M.shape[0]
        # expm of [[-g s M, I], [0, 0]] holds E and s-free phi1 (times 1)
        big = np.zeros((2 * r, 2 * r))
        big[:r, :r], big[:r, r:] = -g * s * M, np.eye(r)
        F = expm(big)
        E, phi = F[:r, :r], F[:r, r:]
        p = pt.p - g * s * (pt.G @ (phi @ pt.e))
        e = E @ pt.e
        if nu is not None:
            p, e = p + s * nu, e + s * (phi @ Jnu)
        return p, e

    def _step_impl(self):
        flow = self.flow
        self._prepare()
        tol = EXP_RTOL * self.point.err
        while True:
            h = min(self.h, self.theta_max - self.theta)
            if h == self.h:   # a step cut short by theta_max is no floor
                self._floor(h)
            p_new, e_pred = self._move(h)
            # the deviation grows like h^2: integrate the sensitivities at
            # once when the last trial predicts that this one is accepted
            if 0 < self._ratio * (h / self._h_last) ** 2 < EXP_LIKELY:
                trial = flow.at(p_new)
                d = trial.e - e_pred
            else:
                trial = None
                d = flow.error(p_new) - e_pred
            dev = norm(d)
            self._ratio, self._h_last = dev / tol if tol > 0 else 0.0, h
            if dev <= tol:
                break
            self.h = h * (EXP_SHRINK if self.controller == "doubling" else
                          _factor(self._ratio, EXP_SHRINK,
                                  EXP_TARGET, EXP_MIN_FACTOR))
        if h == self.h:   # a full step (not cut short by theta_max)
            self.h = h * (EXP_GROW if self.controller == "doubling" else
                          _factor(self._ratio, EXP_MAX_FACTOR,
                                  EXP_TARGET, EXP_MIN_FACTOR))
        self.theta_old, self.step_h = self.theta, h
        self.point = trial if trial is not None else flow.at(p_new)
        self.theta, self.p = self.theta + h, self.point.p

    def crossing(self, tol):
        s = search_crossing(lambda s: norm(self.flow.error(self._move(s)[0])),
                            0.0, self.step_h, self.err_old, self.point.err,
                            tol)
        return self.theta_old + s, self._move(s)[0]


@guarded_cache
@numba.njit(cache=True)
def _factor(ratio, most, target, least):
    """h_new / h for a deviation growing like h^2: sqrt(target / ratio),
    within [least, most] (the stepper's EXP_TARGET and EXP_MIN_FACTOR;
    compiled, so that the compiled plan loop calls this very function)."""
    if ratio <= 0.0:
        return most
    return min(most, max(least, math.sqrt(target / ratio)))


@guarded_cache
@numba.njit(cache=True)
def _eig_move(p, G, V, lam, ve, gs):
    """The frozen linear flow over gamma h = gs, in the eigenbasis of M.

    Returns (p(h), e(h), phi) with phi = phi1(-gs lam) = (1 - e^-x) / x,
    x = gs lam (and its limit 1 - x/2 near x = 0); see :class:`Exponential`.
    """
    r, size = lam.size, p.size
    w, z, phi = np.empty(r), np.empty(r), np.empty(r)
    for i in range(r):
        x = gs * lam[i]
        ex = np.exp(-x)
        phi[i] = (1.0 - ex) / x if x > 1e-8 else 1.0 - 0.5 * x
        w[i], z[i] = phi[i] * ve[i], ex * ve[i]
    u, e = np.zeros(r), np.zeros(r)
    for i in range(r):
        for j in range(r):
            u[i] += V[i, j] * w[j]
            e[i] += V[i, j] * z[j]
    p_new = p.copy()
    for k in range(size):
        acc = 0.0
        for i in range(r):
            acc += G[k, i] * (gs * u[i])
        p_new[k] -= acc
    return p_new, e, phi


class _RK23(ScipyStepper):
    solver = RK23


class _DOP853(ScipyStepper):
    solver = DOP853


#: Integrators of the theta-flow by name.
METHODS = {"RK45": ScipyStepper, "RK23": _RK23, "DOP853": _DOP853,
           "euler": Euler, "exponential": Exponential}
