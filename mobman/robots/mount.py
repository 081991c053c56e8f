"""An arm on a platform: k, k_q and k_x of equation (6) by the chain rule.

A platform says where the arm's mounting frame is at posture q: its
*base pose* b(q) = (x, y, heading, height) -- the frame at (x, y, height)
turned by `heading` about the vertical -- with the derivative db/dq of
shape (4, n). A :class:`Mount` is the arm base's fixed placement in that
frame. The tip in the world is then

    y = P(b) + Rz(heading) (t + M p_arm(x)),
    R = Rz(heading) M R_arm(x),

with P(b) = (x, y, height), (t, M) the mount and (p_arm, R_arm) the arm's
forward kinematics. Differentiating, with e_z the vertical and
J_arm = (J_v; J_w) the arm's geometric Jacobian in its base frame:

    dy/db = [e_x, e_y, e_z x (y - P), e_z],   dy/dx = Rz M J_v,
    dw/db = [0, 0, e_z, 0],                    dw/dx = Rz M J_w,

and k_q = dy/db @ db/dq (the C of eq. (6)), k_x = dy/dx (the D).
"""

from dataclasses import dataclass, field
from math import cos, sin
from typing import NamedTuple

import numba
import numpy as np

from .arm import Arm
from ..kernel import guarded_cache


def _cached(fn):
    """``numba.njit(cache=True)`` whose unreadable cache files are a miss."""
    return guarded_cache(numba.njit(cache=True)(fn))


__all__ = ["Mount", "TipPose", "tip_pose", "tip_position", "planar_base_pose",
           "PlanarBasePose", "compose_packed"]


@dataclass(frozen=True, eq=False)
class Mount:
    """The arm base's fixed placement on the platform's mounting frame.

    Parameters
    ----------
    translation : array_like, shape (3,)
        Position of the arm base in the mounting frame (default 0).
    rotation : array_like, shape (3, 3)
        Orientation of the arm base in the mounting frame (default I); a
        rotation matrix (orthonormal, det +1, to 1e-9).
    """

    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self):
        t = np.array(self.translation, dtype=float)
        R = np.array(self.rotation, dtype=float)
        if t.shape != (3,) or not np.isfinite(t).all():
            raise ValueError("Mount translation must be 3 finite numbers, got "
                             f"{self.translation!r}")
        if (R.shape != (3, 3) or not np.isfinite(R).all()
                or np.abs(R.T @ R - np.eye(3)).max() > 1e-9
                or np.linalg.det(R) < 0):
            raise ValueError("Mount rotation must be a 3 x 3 rotation matrix "
                             "(orthonormal, det +1), got "
                             f"{np.array2string(R, separator=', ')}")
        t.flags.writeable = False
        R.flags.writeable = False
        object.__setattr__(self, "translation", t)
        object.__setattr__(self, "rotation", R)
        # True when the arm base is the mounting frame itself (a fast path)
        object.__setattr__(self, "identity", bool(
            not t.any() and np.array_equal(R, np.eye(3))))
        packed = np.hstack([t[:, None], R])       # [t | M], compose_packed
        packed.flags.writeable = False
        object.__setattr__(self, "packed", packed)


IDENTITY = Mount()


class TipPose(NamedTuple):
    """The tip in the world at (q, x), with its derivatives.

    position : ndarray (3,)       the tip point y = k(q, x)
    rotation : ndarray (3, 3)     the tip frame's orientation
    jac_q : ndarray (6, n)        (linear; angular) velocity per unit dq
    jac_x : ndarray (6, p)        (linear; angular) velocity per unit dx
    """

    position: np.ndarray
    rotation: np.ndarray
    jac_q: np.ndarray
    jac_x: np.ndarray


def _base(base, base_q):
    """(b, B) as float arrays of shapes (4,), (4, n); finiteness: _compose."""
    b = base if type(base) is np.ndarray and base.dtype == np.float64 else \
        np.asarray(base, dtype=float)
    B = base_q if type(base_q) is np.ndarray and base_q.dtype == np.float64 else \
        np.asarray(base_q, dtype=float)
    if b.shape != (4,):
        raise ValueError("base pose must be 4 finite numbers (x, y, heading, "
                         f"height), got {base!r}")
    if B.ndim != 2 or B.shape[0] != 4:
        raise ValueError("base pose derivative must be a finite (4, n) array, "
                         f"got shape {B.shape}")
    return b, B


def _not_finite(b, B):
    if not np.isfinite(b).all():
        return ValueError("base pose must be 4 finite numbers (x, y, heading, "
                          f"height), got {b.tolist()}")
    return ValueError("base pose derivative must be a finite (4, n) array, "
                      "got non-finite entries")


@numba.njit(inline="always")
def _chain_into(b, B, p_arm, R_arm, J_arm, TM, rows, rotate, position,
                rotation, jac_q, jac_x):
    """The chain rule of the module docstring, written into the outputs.

    `TM` is the mount as a (3, 4) array [t | M]; `rows` = 3 (position) or
    6; the tip's rotation is written only if `rotate`. Rows 3 and 4 of
    jac_q (zero for rows = 6) are left as they are.
    """
    ch, sh = cos(b[2]), sin(b[2])
    RM = np.empty((3, 3))                  # Rz(heading) @ M
    for j in range(3):
        RM[0, j] = ch * TM[0, j + 1] - sh * TM[1, j + 1]
        RM[1, j] = sh * TM[0, j + 1] + ch * TM[1, j + 1]
        RM[2, j] = TM[2, j + 1]
    off = np.empty(3)                      # y - P = Rz t + RM p_arm
    for i in range(3):
        off[i] = RM[i, 0] * p_arm[0] + RM[i, 1] * p_arm[1] + RM[i, 2] * p_arm[2]
    off[0] += ch * TM[0, 0] - sh * TM[1, 0]
    off[1] += sh * TM[0, 0] + ch * TM[1, 0]
    off[2] += TM[2, 0]
    position[0] = b[0] + off[0]
    position[1] = b[1] + off[1]
    position[2] = b[3] + off[2]
    if rotate:
        for i in range(3):
            for j in range(3):
                rotation[i, j] = (RM[i, 0] * R_arm[0, j] + RM[i, 1] * R_arm[1, j]
                                  + RM[i, 2] * R_arm[2, j])
    p, n = J_arm.shape[1], B.shape[1]
    for j in range(n):                     # d(twist)/db @ db/dq
        jac_q[0, j] = B[0, j] - off[1] * B[2, j]
        jac_q[1, j] = B[1, j] + off[0] * B[2, j]
        jac_q[2, j] = B[3, j]
        if rows == 6:
            jac_q[5, j] = B[2, j]
    for r0 in range(0, rows, 3):
        for i in range(3):
            for j in range(p):
                jac_x[r0 + i, j] = (RM[i, 0] * J_arm[r0, j]
                                    + RM[i, 1] * J_arm[r0 + 1, j]
                                    + RM[i, 2] * J_arm[r0 + 2, j])


@_cached
def _compose(b, B, p_arm, R_arm, J_arm, t, M, rows):
    """The chain rule of the module docstring; `rows` = 3 (position) or 6.

    Returns the tip's position, rotation, jac_q, jac_x and whether b and B
    were finite.
    """
    finite = np.isfinite(b).all() and np.isfinite(B).all()
    TM = np.empty((3, 4))
    TM[:, 0] = t
    TM[:, 1:] = M
    position, rotation = np.empty(3), np.empty((3, 3))
    jac_q, jac_x = np.zeros((rows, B.shape[1])), np.empty((rows, J_arm.shape[1]))
    _chain_into(b, B, p_arm, R_arm, J_arm, TM, rows, True, position, rotation,
                jac_q, jac_x)
    return position, rotation, jac_q, jac_x, finite


@_cached
def compose_packed(b, B, p_arm, R_arm, J_arm, TM, rows):
    """``_compose`` into one array (one allocation, one return).

    `TM` is the mount as a (3, 4) array [t | M]. Returns ``out`` of shape
    (rows, 4 + n + p): ``out[:3, 0]`` the tip position, ``out[:3, 1:4]``
    its rotation (computed when rows = 6), ``out[:, 4:4 + n]`` jac_q,
    ``out[:, 4 + n:]`` jac_x. Non-finite b or B propagate (NaN), as in the
    compiled task maps; :func:`tip_pose` is the checked form.
    """
    n = B.shape[1]
    out = np.zeros((rows, 4 + n + J_arm.shape[1]))
    _chain_into(b, B, p_arm, R_arm, J_arm, TM, rows, rows == 6, out[:3, 0],
                out[:3, 1:4], out[:, 4:4 + n], out[:, 4 + n:])
    return out


@_cached
def compose_position_into(b, B, p_arm, R_arm, J_arm, TM, y, C, D):
    """:func:`compose_packed` for the position task (rows = 3), written into
    y (3,), C (3, n) and D (3, p): what the kinematics asks of a mounted
    arm at t = T, in one call (the rotation is not computed)."""
    _chain_into(b, B, p_arm, R_arm, J_arm, TM, 3, False, y, R_arm, C, D)


class PlanarBasePose:
    """:func:`planar_base_pose` with its indices fixed: a platform's `base_pose`.

    The derivative is constant; it is built once and returned read-only.

    Parameters
    ----------
    n : int
        Posture size.
    x, y, heading : int
        Indices in q (default 0, 1, 2).
    height : float
        Height of the mounting plane.
    """

    def __init__(self, n, x=0, y=1, heading=2, height=0.0):
        self.n, self.index = int(n), (int(x), int(y), int(heading))
        self.height = float(height)
        B = planar_base_pose(np.zeros(self.n), self.n, x, y, heading, height)[1]
        B.flags.writeable = False
        self._B = B

    def __call__(self, q):
        i, j, k = self.index
        return np.array([q[i], q[j], q[k], self.height]), self._B

    def __repr__(self):
        return (f"PlanarBasePose(n={self.n}, x, y, heading = q{self.index[0] + 1}, "
                f"q{self.index[1] + 1}, q{self.index[2] + 1}, height={self.height:g})")


def tip_pose(base, base_q, arm, x, mount=IDENTITY):
    """The tip pose in the world and its (6, n), (6, p) derivatives.

    Parameters
    ----------
    base : array_like, shape (4,)
        Base pose b(q) = (x, y, heading, height) of the mounting frame.
    base_q : array_like, shape (4, n)
        Its derivative db/dq.
    arm : Arm
        Evaluated once, in plain Python (:meth:`Arm.pose_and_jacobian`); the
        chain rule itself is compiled (numba).
    x : array_like, shape (p,)
        Joint positions.
    mount : Mount, optional

    Returns
    -------
    TipPose
        position and rotation of the tip; jac_q = d(tip twist)/dq (rows
        0-2: the C of eq. (6)), jac_x = d(tip twist)/dx (rows 0-2: the D).
    """
    if not isinstance(arm, Arm):
        raise ValueError(f"arm must be an Arm, got {type(arm).__name__}")
    b, B = _base(base, base_q)
    p_arm, R_arm, J_arm = arm.pose_and_jacobian(x)
    *pose, finite = _compose(b, B, p_arm, R_arm, J_arm, mount.translation,
                             mount.rotation, 6)
    if not finite:
        raise _not_finite(b, B)
    return TipPose(*pose)


def tip_position(base, base_q, arm, x, mount=IDENTITY):
    """The position task map: (k (3,), k_q (3, n), k_x (3, p)), eqs. (1), (6).

    The first three rows of :func:`tip_pose` (computed alone); see it for
    the parameters.
    """
    if not isinstance(arm, Arm):
        raise ValueError(f"arm must be an Arm, got {type(arm).__name__}")
    b, B = _base(base, base_q)
    p_arm, R_arm, J_arm = arm.pose_and_jacobian(x)
    k, _, k_q, k_x, finite = _compose(b, B, p_arm, R_arm, J_arm,
                                      mount.translation, mount.rotation, 3)
    if not finite:
        raise _not_finite(b, B)
    return k, k_q, k_x


def planar_base_pose(q, n=None, x=0, y=1, heading=2, height=0.0):
    """Base pose of a platform whose posture holds x, y and heading.

    Parameters
    ----------
    q : array_like, shape (n,)
        Posture.
    n : int, optional
        Posture size (default ``len(q)``).
    x, y, heading : int
        Indices of the planar position and heading in q: (0, 1, 2) for the
        kinematic car (q4 is the steering angle) and the unicycle of
        :mod:`mobman.model`.
    height : float
        Constant height of the mounting plane.

    Returns
    -------
    base : ndarray (4,)
        (x, y, heading, height).
    base_q : ndarray (4, n)
        Its derivative with respect to q.
    """
    q = np.asarray(q, dtype=float)
    n = q.size if n is None else n
    base = np.array([q[x], q[y], q[heading], height])
    base_q = np.zeros((4, n))
    base_q[0, x] = base_q[1, y] = base_q[2, heading] = 1.0
    return base, base_q
