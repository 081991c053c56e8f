"""Mobile manipulators as data: platform vector fields and task maps, equation (1).

A mobile manipulator is a driftless control system with outputs,

    q' = G(q) u,    y = k(q, x),                                   (1)

where q in R^n is the platform posture, u in R^m its controls and x in R^p
the (constant) joint positions of the arm. This module only *describes*
such systems; integration, Jacobians and algorithms live elsewhere and see
a model through the small interface below.

Every model function writes its result into a preallocated ``out`` array
(so the integration kernel allocates nothing per step) and takes a
parameter vector ``c``:

=========================  =====================================  =======
function                   writes                                 shape
=========================  =====================================  =======
``fields(q, u, c, B, A)``  B = G(q) and A = d(G(q)u)/dq, eq. (6)  (n, m),
                                                                  (n, n)
``k(q, x, c, out)``        the task map k(q, x)                   (r,)
``k_q(q, x, c, out)``      C = dk/dq, eq. (6)                     (r, n)
``k_x(q, x, c, out)``      D = dk/dx, eq. (6)                     (r, p)
=========================  =====================================  =======

The platform gives B and A in one function because they share most of
their work (the car's four sines and cosines); the integration kernel
calls it once per Runge-Kutta stage. Every entry of the outputs must be
written (they are not zeroed beforehand).

The platform's ``fields`` runs inside the compiled integration kernel:
a plain Python function is compiled with ``numba.njit`` on construction.
The task maps ``k``, ``k_q``, ``k_x`` are called from Python, once per
evaluation at t = T: they may be plain Python (any library) and stay as
given; a numba-compiled one stays compiled (the paper's RTR arm, for
speed). ``k_q`` and ``k_x`` may be left out (None): mobman derives them
from ``k`` (:class:`DerivedDerivative`, complex step or central
differences).

An arm written once, :class:`mobman.robots.Arm` (forward kinematics and
geometric Jacobian in its own base frame), is mounted on any platform
that says where its base frame is (``Platform.base_pose``):
``MobileManipulator(platform, arm, mount=...)`` composes k, k_q and k_x by
the chain rule (:func:`mobman.robots.tip_position`), and
:meth:`MobileManipulator.with_task` gives the robot whose output is a
task's error (a pose task, r = 6). :meth:`MobileManipulator.drawing` gives
what a figure draws: the platform's outline and the arm's joints.

User models are checked on construction (:mod:`mobman.guard`): each
function is called as plain Python on NumPy arrays (which raise on any
index outside them) with read-only inputs and its outputs filled first
with NaN and then with a sentinel, and compiled, at the seeded points of
:func:`mobman.guard.check_points` (both signs of every control, a spread
of postures and joints). A function that raises, writes outside its
outputs or into its inputs, leaves an entry unwritten, or (when it is
compiled) whose compiled result differs from the Python one, gives a
ValueError naming it; so do non-finite outputs at the start posture, which
:meth:`MobileManipulator.check_start` checks. The derivatives A, k_q and
k_x (and a user's ``base_pose`` and Arm Jacobian) are compared with
central differences at those points and a few more
(:func:`mobman.guard.check_fields_derivative`,
:func:`mobman.guard.check_map_derivatives`; tolerance
``1e-6 (1 + |given| + |value|)`` per entry). ``plan(..., check=True)``
checks every call during a run. mobman's own models (functions defined
in mobman's modules) skip the checks.
"""

from dataclasses import dataclass, field
from math import cos, sin

import numba
import numpy as np

from .errors import check_positive, check_vector
from .guard import (central_differences, check_fields_derivative,
                    check_map_derivatives, check_points, compare_derivative,
                    derivative_points, guard, guard_points,
                    trusted as _trusted)
from .robots.arm import Arm, check_jacobian
from .robots.compose import COMPLEX_STEP, DerivedDerivative, MountedMap, to_world
from .robots.mount import IDENTITY, Mount, PlanarBasePose, planar_base_pose
from .robots.mount import _base, _not_finite
from .robots.rtr import RTRArm
from .tasks import PositionTask, Task
from .kernel import guarded_cache


def _cached(fn):
    """``numba.njit(cache=True)`` whose unreadable cache files are a miss."""
    return guarded_cache(numba.njit(cache=True)(fn))


__all__ = ["Platform", "TaskMap", "MobileManipulator", "DerivedDerivative",
           "kinematic_car", "unicycle", "rtr_arm", "euler_angles_extension",
           "car_with_rtr_arm", "unicycle_with_rtr_arm", "COMPLEX_STEP"]


def _compiled(fn, name):
    if isinstance(fn, numba.core.registry.CPUDispatcher):
        return fn
    if not callable(fn):
        raise ValueError(f"{name} must be a function, got {type(fn).__name__}")
    return numba.njit(fn)


def _callable(fn, name, optional=False):
    """A task-map function as given (compiled or Python); None if optional."""
    if fn is None and optional:
        return None
    if not callable(fn):
        raise ValueError(f"{name} must be a function"
                         f"{' or None' if optional else ''}, got "
                         f"{type(fn).__name__}")
    return fn


def _params(c, name):
    return check_vector(c if c is not None else np.zeros(0), name)


@dataclass(frozen=True, eq=False)
class Platform:
    """A driftless control system q' = G(q)u, the platform of eq. (1).

    Parameters
    ----------
    name : str
        A short human-readable name.
    states : tuple of str
        Names of the n posture coordinates q.
    controls : tuple of str
        Names of the m controls u.
    fields : callable
        ``fields(q, u, c, B, A)`` writes the (n, m) control matrix G(q)
        into `B` and the (n, n) matrix d(G(q)u)/dq, the A(t) of eq. (6),
        into `A`. A top-level function of an importable module gets an
        integration kernel cached on disk; any other is compiled anew in
        each process.
    params : array_like, optional
        Parameter vector `c` passed to `fields`.
    base_pose : callable, optional
        ``base_pose(q) -> (base, base_q)``: where the arm's mounting frame
        is at posture q, ``base = (x, y, heading, height)`` (planar
        position, heading about the vertical, height of the mounting
        plane), shape (4,), and its derivative d base/dq, shape (4, n).
        Plain Python; needed to mount a :class:`mobman.robots.Arm`. A
        user's function is checked against central differences on
        construction. mobman's car and unicycle give
        :class:`mobman.robots.mount.PlanarBasePose` (x, y, heading = q1..q3,
        height 0; :func:`mobman.robots.planar_base_pose` with fixed indices).
    outline : callable, optional
        ``outline(q) -> (k, 2)``: a closed polygon in the plane (first
        vertex repeated last), the platform as drawn at posture q. Default:
        a triangle of size 0.3 at the base pose (when there is one).
    """

    name: str
    states: tuple
    controls: tuple
    fields: object
    params: np.ndarray = field(default=None)
    base_pose: object = None
    outline: object = None

    def __post_init__(self):
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "controls", tuple(self.controls))
        object.__setattr__(self, "fields", _compiled(self.fields, "fields"))
        object.__setattr__(self, "params", _params(self.params, "params"))
        _callable(self.base_pose, "base_pose", optional=True)
        _callable(self.outline, "outline", optional=True)
        if not _trusted(self.fields):
            guard_points(self.fields, "fields",
                         check_points((self.n, self.m), signed=(1,)),
                         self.params, ((self.n, self.m), (self.n, self.n)),
                         ("q", "u"))
            check_fields_derivative(self.fields, self.params, self.states,
                                    self.m)
        if self.base_pose is not None and not _trusted(self.base_pose):
            self._check_base_pose()

    def _check_base_pose(self):
        """Shapes, finiteness and d base/dq of a user's `base_pose`."""
        names = ("x", "y", "heading", "height")
        for (q,) in derivative_points((self.n,)):
            try:
                b, B = _base(*self.base_pose(q.copy()))
            except ValueError as exc:
                raise ValueError(f"base_pose: {exc}") from None
            if B.shape[1] != self.n:
                raise ValueError(f"base_pose derivative must have shape "
                                 f"(4, {self.n}), got {B.shape}")
            if not (np.isfinite(b).all() and np.isfinite(B).all()):
                raise ValueError(f"base_pose: {_not_finite(b, B)}")
            fd, scale = central_differences(
                lambda z: self.base_pose(z)[0], [q], 0)
            compare_derivative("base_pose derivative", B, fd, scale, names,
                               self.states, f"q = {np.round(q, 4).tolist()}")

    def base(self, q):
        """(base (4,), base_q (4, n)) at `q`; ValueError without `base_pose`."""
        if self.base_pose is None:
            raise ValueError(f"platform {self.name!r} has no base_pose: give "
                             "Platform(..., base_pose=f), f(q) -> (base (4,), "
                             "base_q (4, n)), to mount an arm or draw it")
        return self.base_pose(q)

    def drawn_outline(self, q):
        """The outline (k, 2), closed, at `q` (see `outline`)."""
        q = np.asarray(q, dtype=float)
        if self.outline is not None:
            pts = np.asarray(self.outline(q), dtype=float)
        else:
            b = self.base(q)[0]
            pts = _triangle(b[:2], b[2], 0.3)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
            raise ValueError(f"platform {self.name!r}: outline must give a "
                             f"(k, 2) polygon with k >= 3, got {pts.shape}")
        if not np.array_equal(pts[0], pts[-1]):
            pts = np.vstack([pts, pts[:1]])
        return pts

    def check_at(self, q, u, finite=False):
        """Call `fields` once in checked mode at (q, u); see :func:`mobman.guard.guard`."""
        guard(self.fields, "fields", (np.asarray(q, float), np.asarray(u, float),
                                      self.params),
              ((self.n, self.m), (self.n, self.n)), finite)

    @property
    def n(self):
        """Dimension of the posture q."""
        return len(self.states)

    @property
    def m(self):
        """Number of controls u."""
        return len(self.controls)

    def matrices(self, q, u):
        """(A, B) of eq. (6) at posture `q` and control value `u`."""
        A, B = np.zeros((self.n, self.n)), np.zeros((self.n, self.m))
        self.fields(np.asarray(q, dtype=float), np.asarray(u, dtype=float),
                    self.params, B, A)
        return A, B

    def velocity(self, q, u):
        """q' = G(q) u, eq. (1)."""
        return self.matrices(q, u)[1] @ np.asarray(u, dtype=float)


@dataclass(frozen=True, eq=False)
class TaskMap:
    """An output map y = k(q, x) with its derivatives, eqs. (1) and (6).

    Also used for the output extension h(q, x) of eq. (18).

    Parameters
    ----------
    name : str
        A short human-readable name.
    joints : tuple of str
        Names of the p joint positions x.
    outputs : tuple of str
        Names of the r outputs y.
    k, k_q, k_x : callable
        ``k(q, x, c, out)`` writes k(q, x) (shape (r,)); ``k_q`` writes
        dk/dq (r, n), the C of eq. (6); ``k_x`` writes dk/dx (r, p), the D.
        Plain Python (any library) or numba-compiled; they are called from
        Python at t = T only, and kept as given. `k_q` and `k_x` may be
        None: mobman derives them from `k` (:class:`DerivedDerivative`).
        Given ones are checked against central differences when the map is
        mounted (:class:`MobileManipulator`).
    params : array_like, optional
        Parameter vector `c` passed to the three functions.
    joint_positions : callable, optional
        ``joint_positions(q, x, c) -> (k, 3)``: the arm's points from its
        base to its tip in the world, to draw (:meth:`MobileManipulator.drawing`).
    end_point : callable, optional
        ``end_point(q, x, c, y, C, D)`` writes k, dk/dq and dk/dx in one
        call, exactly what ``k``, ``k_q`` and ``k_x`` write one by one;
        the kinematics uses it at t = T when it exists (a mounted
        :class:`mobman.robots.Arm` gives it: its chain is evaluated once).
        The guard and the debug mode call the three functions.
    """

    name: str
    joints: tuple
    outputs: tuple
    k: object
    k_q: object = None
    k_x: object = None
    params: np.ndarray = field(default=None)
    joint_positions: object = None
    end_point: object = None

    def __post_init__(self):
        _callable(self.end_point, "end_point", optional=True)
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        object.__setattr__(self, "k", _callable(self.k, "k"))
        for wrt, name in enumerate(("k_q", "k_x")):
            fn = _callable(getattr(self, name), name, optional=True)
            if fn is None:
                fn = DerivedDerivative(self.k, wrt, len(self.outputs))
            object.__setattr__(self, name, fn)
        _callable(self.joint_positions, "joint_positions", optional=True)
        object.__setattr__(self, "params", _params(self.params, "params"))

    def check_at(self, q, x, finite=False):
        """Call k, k_q and k_x once in checked mode; see :func:`mobman.guard.guard`."""
        q, x = np.asarray(q, float), np.asarray(x, float)
        for name, shape in (("k", (self.r,)), ("k_q", (self.r, q.size)),
                            ("k_x", (self.r, self.p))):
            fn = getattr(self, name)
            if not _trusted(fn):
                guard(fn, name, (q, x, self.params), (shape,), finite)

    def check_points(self, n, states=None):
        """Check k, k_q and k_x at the seeded points; see :mod:`mobman.guard`.

        Then the given derivatives against central differences of k
        (:func:`mobman.guard.check_map_derivatives`) and, for derived ones,
        the choice between complex step and central differences.
        """
        for name, shape in (("k", (self.r,)), ("k_q", (self.r, n)),
                            ("k_x", (self.r, self.p))):
            fn = getattr(self, name)
            if not _trusted(fn):
                guard_points(fn, name, check_points((n, self.p)), self.params,
                             (shape,), ("q", "x"))
        states = states or tuple(f"q{i + 1}" for i in range(n))
        given = [name for name in ("k_q", "k_x")
                 if not _trusted(getattr(self, name))]
        if given:
            check_map_derivatives(self, states, which=tuple(given))
        for name in ("k_q", "k_x"):
            fn = getattr(self, name)
            if isinstance(fn, DerivedDerivative):
                fn.choose(self, n)

    @property
    def p(self):
        """Number of joint positions x."""
        return len(self.joints)

    @property
    def r(self):
        """Number of outputs."""
        return len(self.outputs)

    def value(self, q, x):
        """k(q, x)."""
        out = np.zeros(self.r)
        self.k(np.asarray(q, float), np.asarray(x, float), self.params, out)
        return out

    def derivatives(self, q, x):
        """(dk/dq, dk/dx): the C(t, x) and D(t, x) of eq. (6)."""
        q, x = np.asarray(q, float), np.asarray(x, float)
        C, D = np.zeros((self.r, q.size)), np.zeros((self.r, self.p))
        self.k_q(q, x, self.params, C)
        self.k_x(q, x, self.params, D)
        return C, D


@dataclass(frozen=True, eq=False)
class MobileManipulator:
    """A platform carrying an arm: the system (1), optionally extended (18).

    Parameters
    ----------
    platform : Platform
    arm : TaskMap or mobman.robots.Arm
        The end-effector map y = k(q, x) as a TaskMap; or an Arm (forward
        kinematics and geometric Jacobian in its own base frame), mounted
        on the platform's base frame (``platform.base_pose``) by `mount`:
        then k, k_q, k_x are composed by the chain rule
        (:func:`mobman.robots.tip_position`) into a TaskMap of Python
        functions (joints: the arm's joint names, outputs y1..y3, the tip
        point in the world), which is ``robot.arm``; the Arm is
        ``robot.chain``.
    extension : TaskMap, optional
        Additional outputs y_bar = h(q, x) for the extended Jacobian (18);
        must use the same joints as `arm`.
    mount : mobman.robots.Mount, optional
        The arm base's placement in the mounting frame (default: the
        identity); only with an Arm.
    task : mobman.tasks.Task, optional
        The output is the task's error e (see :meth:`with_task`); None:
        the tip position y (the paper's k). Only with an Arm.

    Notes
    -----
    The composed maps evaluate the arm once per (q, x): k computes the
    tip and its Jacobians, and k_q, k_x at the same (q, x) reuse them. An
    Arm's own parameters are not part of the kinematics' memo key: build
    a new robot rather than editing an arm in place.
    """

    platform: Platform
    arm: TaskMap
    extension: TaskMap = None
    mount: Mount = None
    task: Task = None
    chain: Arm = field(default=None, init=False)

    def __post_init__(self):
        if not isinstance(self.platform, Platform):
            raise ValueError("platform must be a Platform, got "
                             f"{type(self.platform).__name__}")
        if isinstance(self.arm, Arm):
            mount = IDENTITY if self.mount is None else self.mount
            if not isinstance(mount, Mount):
                raise ValueError("mount must be a mobman.robots.Mount, got "
                                 f"{type(mount).__name__}")
            if self.task is not None and not isinstance(self.task, Task):
                raise ValueError("task must be a mobman.tasks.Task, got "
                                 f"{type(self.task).__name__}")
            self.platform.base(np.zeros(self.platform.n))  # has a base_pose
            if not _trusted(type(self.arm)):
                _check_arm(self.arm)
            object.__setattr__(self, "chain", self.arm)
            object.__setattr__(self, "mount", mount)
            object.__setattr__(self, "arm", _mounted_map(
                self.platform, self.arm, mount, self.task))
        elif self.mount is not None or self.task is not None:
            raise ValueError("mount and task need an arm that is a "
                             "mobman.robots.Arm, got a "
                             f"{type(self.arm).__name__}")
        if not isinstance(self.arm, TaskMap):
            raise ValueError("arm must be a TaskMap or a mobman.robots.Arm, "
                             f"got {type(self.arm).__name__}")
        if self.extension is not None and (
                not isinstance(self.extension, TaskMap)
                or self.extension.p != self.arm.p):
            raise ValueError("extension must be a TaskMap on the arm's "
                             f"{self.arm.p} joints")
        for part in (self.arm, self.extension):
            if part is not None:
                part.check_points(self.platform.n, self.platform.states)

    def check_start(self, q0):
        """Check the user's functions at the start posture `q0` (finite outputs).

        At u = 1 and x = 0; mobman's own functions are skipped.
        """
        q0 = np.asarray(q0, float)
        if not _trusted(self.platform.fields):
            self.platform.check_at(q0, np.ones(self.platform.m), finite=True)
        for part in (self.arm, self.extension):
            if part is not None:
                part.check_at(q0, np.zeros(part.p), finite=True)

    @property
    def name(self):
        return f"{self.platform.name} with {self.arm.name}"

    def with_task(self, task):
        """The robot whose output is the error e of `task`, driven to 0.

        Parameters
        ----------
        task : mobman.tasks.Task
            A :class:`~mobman.tasks.PositionTask` returns this robot itself:
            its output is today's k (the tip point y), and the caller
            applies y_d = ``task.yd`` (``plan(kin, p0, task.yd)``). Any other
            task (a :class:`~mobman.tasks.PoseTask`: r = 6) needs a robot
            built from a :class:`mobman.robots.Arm`; the new robot's output
            is e(q, x) (outputs e1..er) with

                de/dq = task.jacobian(pose) @ jac_q[:rows],
                de/dx = task.jacobian(pose) @ jac_x[:rows],

            jac_q (6, n) and jac_x (6, p) the tip's twist Jacobians of
            :func:`mobman.robots.tip_pose` and rows = ``task.twist_rows``;
            plan it with y_d = 0 (``plan(kin, p0, np.zeros(task.r))``).
            The extension, if any, is kept.
        """
        if isinstance(task, PositionTask):
            return self
        if not isinstance(task, Task):
            raise ValueError("task must be a mobman.tasks.Task, got "
                             f"{type(task).__name__}")
        if self.chain is None:
            raise ValueError(f"a {type(task).__name__} needs the tip's "
                             "orientation: build the robot from a "
                             "mobman.robots.Arm, MobileManipulator(platform, "
                             "arm, mount=...)")
        return MobileManipulator(self.platform, self.chain, self.extension,
                                 mount=self.mount, task=task)

    def drawing(self, q, x):
        """What a figure draws of the robot at posture `q`, joints `x`.

        Returns
        -------
        dict
            ``outline``: (k, 2) closed polygon of the platform in the plane
            (``Platform.outline``); ``joints``: (j, 3) points of the arm from
            its base to its tip in the world (from ``Arm.joint_positions``
            mounted, or the TaskMap's ``joint_positions``; else the base
            point and the tip k(q, x)); ``tip``: (3,) the last of them;
            ``base``: (4,) the base pose (x, y, heading, height), or None
            when the platform has none.
        """
        q = check_vector(q, "q", self.platform.n)
        x = check_vector(x, "x", self.arm.p)
        base = (None if self.platform.base_pose is None
                else np.asarray(self.platform.base(q)[0], dtype=float))
        if self.chain is not None:
            joints = to_world(base, self.mount,
                               self.chain.joint_positions(x))
        elif self.arm.joint_positions is not None:
            joints = np.asarray(self.arm.joint_positions(q, x, self.arm.params),
                                dtype=float)
        elif base is not None and self.arm.r == 3:
            joints = np.array([[base[0], base[1], base[3]],
                               self.arm.value(q, x)])
        else:
            raise ValueError(f"arm {self.arm.name!r} cannot be drawn: give "
                             "TaskMap(..., joint_positions=f) or mount a "
                             "mobman.robots.Arm")
        if joints.ndim != 2 or joints.shape[1] != 3 or joints.shape[0] < 2:
            raise ValueError(f"arm {self.arm.name!r}: joint_positions must "
                             f"give (k, 3) points, k >= 2, got {joints.shape}")
        return {"outline": self.platform.drawn_outline(q), "joints": joints,
                "tip": joints[-1].copy(), "base": base}


def _triangle(centre, heading, size):
    head = np.array([cos(heading), sin(heading)])
    side = np.array([-head[1], head[0]])
    return np.array([centre + size * head, centre - 0.5 * size * head
                     + 0.5 * size * side, centre - 0.5 * size * head
                     - 0.5 * size * side, centre + size * head])


def _check_arm(arm):
    """A user's Arm: its Jacobian against central differences at seeded x."""
    for (x,) in derivative_points((arm.p,)):
        jac = arm.jacobian(x)
        check_jacobian(arm, x, tol=1e-6 * (1.0 + np.abs(jac).max()))


def _mounted_map(platform, arm, mount, task):
    maps = MountedMap(platform, arm, mount, task)
    if task is None:
        name, outputs = arm.name, ("y1", "y2", "y3")
    else:
        name = f"{arm.name}, {type(task).__name__} error"
        outputs = tuple(f"e{i + 1}" for i in range(int(task.r)))
    return TaskMap(name, arm.joint_names, outputs, maps.k, maps.k_q, maps.k_x,
                   end_point=maps.end_point)


# --- the kinematic car, eq. (31) --------------------------------------------

@_cached
def _car_fields(q, u, c, B, A):
    s2, c2, s3, c3 = sin(q[2]), cos(q[2]), sin(q[3]), cos(q[3])
    B[:, :] = 0.0
    B[0, 0] = c2 * c3
    B[1, 0] = s2 * c3
    B[2, 0] = s3 / c[0]
    B[3, 1] = 1.0
    A[:, :] = 0.0
    A[0, 2] = -u[0] * s2 * c3
    A[0, 3] = -u[0] * c2 * s3
    A[1, 2] = u[0] * c2 * c3
    A[1, 3] = -u[0] * s2 * s3
    A[2, 3] = u[0] * c3 / c[0]


def kinematic_car(length=1.0):
    """The kinematic car of eq. (31): q = (x, y, heading, steering angle).

    u1 drives the front wheel, u2 turns it; `length` is the wheel base
    (the paper's unit of length, 1).
    """
    length = check_positive(length, "length")
    return Platform("kinematic car", ("q1", "q2", "q3", "q4"), ("u1", "u2"),
                    _car_fields, [length], base_pose=PlanarBasePose(4),
                    outline=_CarOutline(length))


#: Half width of the drawn car body, relative to its wheel base.
CAR_HALF_WIDTH = 0.25


class _CarOutline:
    """The car's body: from the rear axle (q1, q2) to the front one, along q3."""

    def __init__(self, length):
        self.length = float(length)

    def __call__(self, q):
        head = np.array([cos(q[2]), sin(q[2])])
        side = np.array([-head[1], head[0]])
        base, w = np.array([q[0], q[1]]), CAR_HALF_WIDTH * self.length
        front = base + self.length * head
        return np.array([base - w * side, front - w * side, front + w * side,
                         base + w * side, base - w * side])


@_cached
def _unicycle_fields(q, u, c, B, A):
    B[:, :] = 0.0
    B[0, 0] = cos(q[2])
    B[1, 0] = sin(q[2])
    B[2, 1] = 1.0
    A[:, :] = 0.0
    A[0, 2] = -u[0] * sin(q[2])
    A[1, 2] = u[0] * cos(q[2])


def unicycle():
    """A unicycle (differential drive): q = (x, y, heading), u = (v, omega).

    Drawn as a triangle of size 0.3 pointing along the heading.
    """
    return Platform("unicycle", ("q1", "q2", "q3"), ("u1", "u2"),
                    _unicycle_fields, base_pose=PlanarBasePose(3))


# --- the RTR arm, eq. (31); it sits at (q1, q2) and turns with heading q3 ----

@_cached
def _rtr_k(q, x, c, out):
    rho = c[0] + c[1] * cos(x[2])
    out[0] = q[0] + rho * cos(q[2] + x[0])
    out[1] = q[1] + rho * sin(q[2] + x[0])
    out[2] = x[1] + c[1] * sin(x[2])


@_cached
def _rtr_k_q(q, x, c, out):
    out[:, :] = 0.0
    rho = c[0] + c[1] * cos(x[2])
    out[0, 0] = 1.0
    out[1, 1] = 1.0
    out[0, 2] = -rho * sin(q[2] + x[0])
    out[1, 2] = rho * cos(q[2] + x[0])


@_cached
def _rtr_k_x(q, x, c, out):
    rho = c[0] + c[1] * cos(x[2])
    psi = q[2] + x[0]
    out[0, 0] = -rho * sin(psi)
    out[1, 0] = rho * cos(psi)
    out[2, 0] = 0.0
    out[0, 1] = 0.0
    out[1, 1] = 0.0
    out[2, 1] = 1.0
    out[0, 2] = -c[1] * sin(x[2]) * cos(psi)
    out[1, 2] = -c[1] * sin(x[2]) * sin(psi)
    out[2, 2] = c[1] * cos(x[2])


def rtr_arm(l2=0.6, l3=0.4):
    """The RTR arm of eq. (31) on a platform whose q[2] is the heading.

    x1 turns the arm about the vertical, x2 lifts it, x3 tilts the last
    link of length `l3`; `l2` is the horizontal offset of the tilt joint.
    """
    l2 = check_positive(l2, "l2", strict=False)
    l3 = check_positive(l3, "l3", strict=False)
    return TaskMap("RTR arm", ("x1", "x2", "x3"), ("y1", "y2", "y3"),
                   _rtr_k, _rtr_k_q, _rtr_k_x, [l2, l3],
                   joint_positions=_rtr_joint_positions)


def _rtr_joint_positions(q, x, c):
    """The RTR arm's joints in the world, from its parameters c = (l2, l3)."""
    base = planar_base_pose(q)[0]
    return to_world(base, IDENTITY, RTRArm(c[0], c[1]).joint_positions(x))


@_cached
def _euler_k(q, x, c, out):
    out[0] = x[2]
    out[1] = q[2] + x[0]


@_cached
def _euler_k_q(q, x, c, out):
    out[:, :] = 0.0
    out[1, 2] = 1.0


@_cached
def _euler_k_x(q, x, c, out):
    out[:, :] = 0.0
    out[0, 2] = 1.0
    out[1, 0] = 1.0


def euler_angles_extension():
    """The paper's output extension: ZYZ angles theta_E = x3, phi_E = q3 + x1."""
    return TaskMap("ZYZ Euler angles", ("x1", "x2", "x3"),
                   ("theta_E", "phi_E"), _euler_k, _euler_k_q, _euler_k_x)


def car_with_rtr_arm(l2=0.6, l3=0.4, length=1.0):
    """The paper's robot, eq. (31), with the extension of Section 4."""
    return MobileManipulator(kinematic_car(length), rtr_arm(l2, l3),
                             euler_angles_extension())


def unicycle_with_rtr_arm(l2=0.6, l3=0.4):
    """A differential-drive platform carrying the same RTR arm."""
    return MobileManipulator(unicycle(), rtr_arm(l2, l3),
                             euler_angles_extension())
