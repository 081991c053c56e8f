"""The paper's RTR arm, equation (31), as an :class:`~mobman.robots.arm.Arm`."""

from math import cos, sin

import numpy as np

from ..errors import check_positive
from .arm import Arm

__all__ = ["RTRArm", "rtr"]


class RTRArm(Arm):
    """The RTR arm of eq. (31) in its own base frame (z up).

    x1 turns the arm about the base's vertical axis, x2 lifts it along
    that axis, x3 tilts the last link (length `l3`) up from the horizontal;
    `l2` is the horizontal offset of the tilt joint. The tip is

        p(x) = (rho cos x1, rho sin x1, x2 + l3 sin x3),
        rho = l2 + l3 cos x3,

    which mounted at (q1, q2) with heading q3 gives the k(q, x) of
    :func:`mobman.model.rtr_arm`. The tip frame is R = Rz(x1) Ry(-x3): its
    x axis points along the last link, its y axis is the tilt joint's axis
    reversed (so the joint turns about -y, and ZYZ-like angles of the paper's
    extension are phi = heading + x1, theta = x3).

    Parameters
    ----------
    l2, l3 : float
        Link lengths (>= 0), the paper's 0.6 and 0.4 by default.
    """

    check_finite = False    # finite for finite x (see Arm)

    def __init__(self, l2=0.6, l3=0.4):
        self.l2 = check_positive(l2, "l2", strict=False)
        self.l3 = check_positive(l3, "l3", strict=False)
        super().__init__("RTR arm", ("x1", "x2", "x3"))

    def _forward(self, x):
        c1, s1, c3, s3 = cos(x[0]), sin(x[0]), cos(x[2]), sin(x[2])
        rho = self.l2 + self.l3 * c3
        pos = np.array([rho * c1, rho * s1, x[1] + self.l3 * s3])
        # Rz(x1) @ Ry(-x3)
        rot = np.array([[c1 * c3, -s1, -c1 * s3],
                        [s1 * c3, c1, -s1 * s3],
                        [s3, 0.0, c3]])
        return pos, rot

    def _jacobian(self, x):
        c1, s1, c3, s3 = cos(x[0]), sin(x[0]), cos(x[2]), sin(x[2])
        rho = self.l2 + self.l3 * c3
        l3 = self.l3
        return np.array([
            [-rho * s1, 0.0, -l3 * s3 * c1],
            [rho * c1, 0.0, -l3 * s3 * s1],
            [0.0, 1.0, l3 * c3],
            [0.0, 0.0, s1],        # the tilt turns about -Rz(x1) e_y
            [0.0, 0.0, -c1],
            [1.0, 0.0, 0.0],
        ])

    def _pose_and_jacobian(self, x):
        c1, s1, c3, s3 = cos(x[0]), sin(x[0]), cos(x[2]), sin(x[2])
        l3 = self.l3
        rho = self.l2 + l3 * c3
        pos = np.array([rho * c1, rho * s1, x[1] + l3 * s3])
        rot = np.array([[c1 * c3, -s1, -c1 * s3],
                        [s1 * c3, c1, -s1 * s3],
                        [s3, 0.0, c3]])
        jac = np.array([[-rho * s1, 0.0, -l3 * s3 * c1],
                        [rho * c1, 0.0, -l3 * s3 * s1],
                        [0.0, 1.0, l3 * c3],
                        [0.0, 0.0, s1],
                        [0.0, 0.0, -c1],
                        [1.0, 0.0, 0.0]])
        return pos, rot, jac

    def _joint_positions(self, x):
        c1, s1 = cos(x[0]), sin(x[0])
        pos = self._forward(x)[0]
        return np.array([[0.0, 0.0, 0.0],
                         [0.0, 0.0, x[1]],
                         [self.l2 * c1, self.l2 * s1, x[1]],
                         pos])


def rtr(l2=0.6, l3=0.4):
    """The paper's RTR arm, eq. (31), with link lengths `l2`, `l3`.

    Examples
    --------
    >>> from mobman.robots import rtr
    >>> position, rotation = rtr().forward([0.0, 0.5, 0.0])
    >>> position
    array([1. , 0. , 0.5])
    """
    return RTRArm(l2, l3)
