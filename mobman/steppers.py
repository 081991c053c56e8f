"""Integrators of the theta-flows dp/dtheta = -gamma G(p) e (+ null space).

Each stepper advances (theta, p) by one accepted step and can locate, inside
its last step, the theta where ||e|| first drops below the tolerance.

``"RK45"``, ``"RK23"``, ``"DOP853"``
    scipy's adaptive Runge-Kutta methods on the flow.
``"euler"``
    Fixed steps; with gamma * step = 1 the pseudoinverse flow is Newton's
    method.
``"exponential"``
    Adaptive exponential Euler with the Jacobian frozen over a step. With
    J G = M fixed, the task error of the linearised flow obeys
    de/dtheta = -gamma M e exactly, so over a step h

        e(h) = expm(-gamma h M) e,    p(h) = p - gamma h G phi1(-gamma h M) e,

    phi1(A) = integral_0^1 expm(A s) ds, both computed from the eigenvalues
    of the symmetric r x r matrix M. A step is accepted when the true
    error at p(h) is within ``EXP_RTOL`` ||e|| of e(h). This removes the
    stiffness of the adjoint flow (M = D has a wide spread of eigenvalues),
    which an explicit Runge-Kutta method pays for with tiny steps.
"""

import numpy as np
from scipy.integrate import DOP853, RK23, RK45

__all__ = ["METHODS", "make_stepper"]

#: Bisection steps locating theta where ||e|| crosses tol inside a step.
CROSSING_ITERATIONS = 30
#: Exponential stepper: first step (times 1/gamma), growth and shrink
#: factors, and the accepted deviation from the linear prediction.
EXP_H0, EXP_GROW, EXP_SHRINK, EXP_RTOL = 0.5, 2.0, 0.5, 1e-2
#: Exponential stepper: smallest step before giving up (times 1/gamma).
EXP_HMIN = 1e-10


class _Scipy:
    def __init__(self, cls, rhs, p0, theta_max, rtol, atol):
        self.solver = cls(rhs, 0.0, p0, theta_max, rtol=rtol, atol=atol)

    def step(self):
        msg = self.solver.step()
        if self.solver.status == "failed":
            raise RuntimeError(f"theta integrator failed: {msg}")
        return self.solver.t, self.solver.y.copy()

    def crossing(self, error):
        sol = self.solver.dense_output()
        s = _bisect(lambda th: error(sol(th)), self.solver.t_old, self.solver.t)
        return s, sol(s)


class _Euler:
    def __init__(self, rhs, p0, theta_max, h):
        self.rhs, self.p, self.theta, self.theta_max, self.h = rhs, p0, 0.0, theta_max, h

    def step(self):
        h = min(self.h, self.theta_max - self.theta)
        self.p = self.p + h * self.rhs(self.theta, self.p)
        self.theta += h
        return self.theta, self.p

    def crossing(self, error):
        return self.theta, self.p   # Euler/Newton iterates are the answer


class _Exponential:
    def __init__(self, kin, yd, gain, gamma, p0, theta_max):
        self.kin, self.yd, self.gain, self.gamma = kin, yd, gain, gamma
        self.p, self.theta, self.theta_max = p0, 0.0, theta_max
        self.h = EXP_H0 / gamma
        self.last = None

    def _move(self, s):
        p, e, G, lam, V = self.last
        x = self.gamma * s * lam
        ex = np.exp(-x)
        # phi1(-x) = (1 - e^-x) / x, and its limit 1 - x/2 near x = 0
        phi = np.where(x > 1e-8, (1.0 - ex) / np.where(x > 1e-8, x, 1.0),
                       1.0 - 0.5 * x)
        ve = V.T @ e
        return (p - G @ (self.gamma * s * (V @ (phi * ve))), V @ (ex * ve))

    def step(self):
        kin, p = self.kin, self.p
        J = kin.jacobian(p)
        e = kin.output(p) - self.yd
        G = self.gain(kin, p)
        M = J @ G
        # every gain of mobman gives a symmetric J G (I, D, D (D + l^2)^-1)
        if not np.allclose(M, M.T, rtol=1e-8, atol=1e-10):
            raise ValueError("the exponential stepper needs a symmetric J G")
        lam, V = np.linalg.eigh(0.5 * (M + M.T))
        self.last = (p, e, G, lam, V)
        tol = EXP_RTOL * np.linalg.norm(e)
        while True:
            h = min(self.h, self.theta_max - self.theta)
            p_new, e_pred = self._move(h)
            if np.linalg.norm(kin.output(p_new) - self.yd - e_pred) <= tol:
                break
            self.h = h * EXP_SHRINK
            if self.h < EXP_HMIN / self.gamma:
                raise RuntimeError("exponential stepper: step size underflow")
        self.h = h * EXP_GROW if h == self.h else self.h
        self.theta0, self.step_h = self.theta, h
        self.theta, self.p = self.theta + h, p_new
        return self.theta, self.p

    def crossing(self, error):
        s = _bisect(lambda s: error(self._move(s)[0]), 0.0, self.step_h)
        return self.theta0 + s, self._move(s)[0]


def _bisect(below, lo, hi):
    """Smallest point of [lo, hi] with below(point) True, to bisection
    accuracy; below(hi) is True."""
    for _ in range(CROSSING_ITERATIONS):
        mid = 0.5 * (lo + hi)
        if below(mid):
            hi = mid
        else:
            lo = mid
    return hi


_SCIPY = {"RK45": RK45, "RK23": RK23, "DOP853": DOP853}
#: Integrators of the theta-flow by name.
METHODS = (*_SCIPY, "euler", "exponential")


def make_stepper(method, rhs, kin, yd, gain, gamma, p0, theta_max, step,
                 rtol, atol):
    """The stepper called `method` for the flow ``rhs(theta, p)``.

    `gain(kin, p)` is G(p); only the exponential stepper uses it (and
    needs the flow to be exactly -gamma G e, without a null-space term).
    """
    if method in _SCIPY:
        return _Scipy(_SCIPY[method], rhs, p0, theta_max, rtol, atol)
    if method == "euler":
        return _Euler(rhs, p0, theta_max, step)
    return _Exponential(kin, yd, gain, gamma, p0, theta_max)
