"""Tasks: the error e(y) the algorithms drive to zero, and its Jacobian.

The algorithms see a task through two methods: ``error(position,
rotation)`` and ``jacobian(position, rotation)``, the derivative of the
error with respect to the tip's twist. With the composed tip Jacobian
(:func:`mobman.robots.tip_pose`, rows: linear then angular velocity in the
world frame), the Jacobian of e with respect to (q, x) is

    de/d(q, x) = task.jacobian(y) @ [jac_q, jac_x][:task.twist_rows],

so the position task of the paper, eq. (1) with e = y - y_d, uses only
the linear rows.

Orientation error (:class:`PoseTask`). With R_e = R_d^T R and
phi = Log(R_e) (|phi| = theta <= pi), a world-frame angular velocity w of
the tip gives R' = [w]x R, hence

    R_e' = R_d^T [w]x R = [R_d^T w]x R_d^T R = [R_d^T w]x R_e,

a left perturbation of R_e by R_d^T w. For the exponential map,
Exp(phi + dphi) = Exp(J_l(phi) dphi) Exp(phi) to first order, with J_l the
left Jacobian of SO(3); therefore::

    dphi/dt = J_l(phi)^{-1} R_d^T w,
    J_l^{-1}(phi) = I - [phi]x / 2 + c(theta) [phi]x^2,
    c(theta) = 1/theta^2 - cot(theta/2) / (2 theta)
             = 1/12 + theta^2/720 + O(theta^4).

c is evaluated by its series below theta = 1e-3 (error < 1e-16); it stays
finite up to theta = pi (c(pi) = 1/pi^2), but Log itself is discontinuous
at theta = pi (phi jumps to -phi), so an orientation error within
:data:`PI_MARGIN` of pi warns (:class:`OrientationWarning`).
"""

import warnings

import numpy as np

from .robots.arm import rotation_log

__all__ = ["Task", "PositionTask", "PoseTask", "OrientationWarning",
           "left_jacobian_inverse", "PI_MARGIN"]

#: An orientation error with |phi| > pi - PI_MARGIN warns: the rotation
#: vector is discontinuous at |phi| = pi.
PI_MARGIN = 1e-3
#: Below this angle c(theta) of J_l^{-1} is evaluated by its series.
SERIES_BELOW = 1e-3


class OrientationWarning(RuntimeWarning):
    """The orientation error is near pi, where Log(R_d^T R) jumps."""


def _hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def left_jacobian_inverse(phi):
    """J_l(phi)^{-1} of SO(3): dphi = J_l^{-1} (left increment)."""
    phi = np.asarray(phi, dtype=float)
    theta = float(np.linalg.norm(phi))
    if theta < SERIES_BELOW:
        c = 1.0 / 12.0 + theta * theta / 720.0
    else:
        c = 1.0 / theta**2 - 1.0 / (2.0 * theta * np.tan(theta / 2.0))
    K = _hat(phi)
    return np.eye(3) - 0.5 * K + c * (K @ K)


def _rotation(value, name):
    R = np.asarray(value, dtype=float)
    if (R.shape != (3, 3) or not np.isfinite(R).all()
            or np.abs(R.T @ R - np.eye(3)).max() > 1e-8 or np.linalg.det(R) < 0):
        raise ValueError(f"{name} must be a 3 x 3 rotation matrix (orthonormal "
                         f"to 1e-8, det +1), got {np.array2string(R, separator=', ')}")
    return R


def _point(value, name):
    y = np.asarray(value, dtype=float)
    if y.shape != (3,) or not np.isfinite(y).all():
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return y


class Task:
    """Base class of tasks; this docstring and its members' are the specification.

    A task sets the two class attributes :attr:`r` and :attr:`twist_rows`
    and defines the two methods :meth:`error` and :meth:`jacobian`, with
    the signatures and shapes below.
    """

    #: Size of the error e (an int).
    r = None
    #: How many rows of the tip twist (linear velocity, then angular
    #: velocity, world frame) the error depends on: 3 (position only) or 6.
    twist_rows = None

    def error(self, position, rotation=None):
        """The error e, shape (r,), at the tip pose; zero at the goal."""
        raise NotImplementedError

    def jacobian(self, position, rotation=None):
        """de per unit tip twist, shape (r, twist_rows):
        ``de = jacobian @ twist[:twist_rows]``."""
        raise NotImplementedError


class PositionTask(Task):
    """Reach the point `yd`: e = y - y_d, de/dy = I, eq. (1).

    Parameters
    ----------
    yd : array_like, shape (3,)
        The goal point in the world frame.

    Examples
    --------
    >>> from mobman.tasks import PositionTask
    >>> PositionTask([1.0, 0.0, 0.5]).error([1.0, 0.25, 0.5])
    array([0.  , 0.25, 0.  ])
    """

    r = 3
    twist_rows = 3

    def __init__(self, yd):
        self.yd = _point(yd, "yd")

    def error(self, position, rotation=None):
        return np.asarray(position, dtype=float) - self.yd

    def jacobian(self, position, rotation=None):
        return np.eye(3)

    def __repr__(self):
        return f"PositionTask(yd={self.yd.tolist()})"


class PoseTask(Task):
    """Reach a point and an orientation: e = (y - y_d, Log(R_d^T R)), r = 6.

    The orientation error is the rotation vector of R_d^T R; its Jacobian
    with respect to the world-frame angular velocity is
    J_l(phi)^{-1} R_d^T (derived in the module docstring).

    Parameters
    ----------
    position : array_like, shape (3,)
        The goal point.
    rotation : array_like, shape (3, 3)
        The goal orientation R_d (world frame).
    """

    r = 6
    twist_rows = 6

    def __init__(self, position, rotation):
        self.yd = _point(position, "position")
        self.Rd = _rotation(rotation, "rotation")

    def _phi(self, rotation):
        if rotation is None:
            raise ValueError("PoseTask needs the tip rotation, got None")
        phi = rotation_log(self.Rd.T @ np.asarray(rotation, dtype=float))
        theta = float(np.linalg.norm(phi))
        if theta > np.pi - PI_MARGIN:
            warnings.warn(f"orientation error {theta:.6f} rad is within "
                          f"{PI_MARGIN:g} of pi, where Log(R_d^T R) jumps",
                          OrientationWarning, stacklevel=3)
        return phi

    def error(self, position, rotation=None):
        e = np.empty(6)
        e[:3] = np.asarray(position, dtype=float) - self.yd
        e[3:] = self._phi(rotation)
        return e

    def jacobian(self, position, rotation=None):
        J = np.zeros((6, 6))
        J[:3, :3] = np.eye(3)
        J[3:, 3:] = left_jacobian_inverse(self._phi(rotation)) @ self.Rd.T
        return J

    def __repr__(self):
        return f"PoseTask(position={self.yd.tolist()}, rotation=...)"
