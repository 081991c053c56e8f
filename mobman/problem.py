"""What is to be solved: a motion planning problem (4) as data.

A :class:`Problem` holds everything a run reads: the robot, its start
posture q0, the initial endogenous configuration p0, the task, the gain
gamma of the flow (17), the tolerance on ||e||, the largest theta, and the
truncation of the controls (T, harmonics, RK4 steps). No numerics live
here; :meth:`Problem.kinematics` gives the map K of eq. (3) that the
algorithms evaluate. :func:`mobman.plan`, :func:`mobman.atlas.sweep`,
:func:`mobman.peers.compare` and the bench take a Problem, so another
robot is the same call with another Problem.

:func:`polar_start` is the one conversion of a start given in polar
coordinates about the goal (radius, angle) into a platform posture.
"""

import dataclasses
import functools
import hashlib
import importlib
import inspect
from dataclasses import dataclass

import numpy as np

from .controls import FourierBasis
from .errors import LARGEST, check_positive
from .kinematics import DEFAULT_STEPS, EndogenousKinematics, check_real
from .model import MobileManipulator
from .tasks import PositionTask, Task

__all__ = ["Problem", "polar_start", "builder_spec", "builder_from_spec",
           "THETA_MAX", "check_scene_and_cost"]

#: Largest theta integrated before a run is declared not convergent (the
#: default of :func:`mobman.plan`, re-exported by mobman.algorithms).
THETA_MAX = 200.0


def polar_start(radius, angle, heading=0.0, rest=()):
    """Platform posture ``(r cos a, r sin a, heading, *rest)`` of a polar start.

    Parameters
    ----------
    radius, angle : float
        Polar coordinates of the platform's position about the origin.
    heading : float
        Initial heading (the posture's third coordinate).
    rest : sequence of float
        The remaining coordinates of the posture (the car's steering
        angle q04; nothing for the unicycle).
    """
    return np.array([radius * np.cos(angle), radius * np.sin(angle),
                     float(heading), *map(float, rest)])


def builder_spec(builder, options=None, what="problem"):
    """The JSON-able description of a problem builder, for cached grids.

    A grid of runs (:func:`mobman.atlas.sweep`, the report's Euler sweep)
    ships its problems to worker processes as a builder's name and
    options, and keys its cache on them and on a hash of the builder's
    module source (so an edit of the builder is a miss).

    Parameters
    ----------
    builder : callable
        A module-level function of an importable module returning a
        :class:`Problem`.
    options : dict, optional
        Its JSON-able keyword options.
    what : str
        The argument's name, for the error message.
    """
    module = getattr(builder, "__module__", None)
    qualname = getattr(builder, "__qualname__", "")
    try:
        mod = importlib.import_module(module) if module else None
    except ImportError:
        mod = None
    if (not callable(builder) or mod is None or module == "__main__"
            or getattr(mod, qualname, None) is not builder):
        raise ValueError(f"{what} must be a module-level function of an "
                         f"importable module returning a Problem, got "
                         f"{builder!r}")
    from .tables import _jsonable
    options = dict(options or {})
    _jsonable(options, f"{what}_options")
    source = hashlib.sha256(inspect.getsource(mod).encode()).hexdigest()
    return {"builder": f"{module}:{qualname}", "options": options,
            "source": source}


def builder_from_spec(spec):
    """The builder of a :func:`builder_spec`, its options bound."""
    module, qualname = spec["builder"].split(":")
    return functools.partial(getattr(importlib.import_module(module), qualname),
                             **spec["options"])


def check_scene_and_cost(scene, cost, q0, p0, kinematics):
    """(scene, cost) of a run from (q0, p0), checked: the one place.

    The scene is a :class:`~mobman.Scene` or None
    (:func:`mobman.scene.check_scene`) whose obstacles leave the start's
    footprint at `q0` free (:meth:`mobman.Scene.check_start`); the cost
    is resolved against it (:func:`mobman.costs.resolve`) and its own
    condition at p0 holds (``cost.check_start``; ``kinematics()`` gives
    the kinematics it needs, built only then). A :class:`Problem` checks
    its fields here, and so does the thin form of :func:`mobman.plan`.
    """
    from . import costs
    from .scene import check_scene
    if check_scene(scene, none="no scene") is not None:
        scene.check_start(q0)
    cost = costs.resolve(cost, scene)
    if cost is not None:
        cost.check_start(kinematics(), p0)
    return scene, cost


@dataclass(frozen=True, eq=False)
class Problem:
    """A motion planning problem (4): reach the task from p0.

    Parameters
    ----------
    robot : MobileManipulator
        The model (1).
    q0 : array_like, shape (n,)
        Start posture of the platform.
    p0 : array_like, shape (size,)
        Initial endogenous configuration (2): the Fourier coefficients of
        the controls, then the joints (``size = m (2 harmonics + 1) + p``).
    task : mobman.tasks.Task or array_like
        What to reach; an array is a :class:`~mobman.tasks.PositionTask`
        (y = y_d, today's computation). Any other task needs a robot with
        ``with_task(task)``, whose output is the task error (y_d = 0).
    gamma : float
        Gain gamma > 0 of the flow (17).
    tol : float
        Stop when ||e|| < tol.
    theta_max : float
        Give up at this theta.
    T, harmonics, steps :
        Control horizon, harmonics of the controls, RK4 steps on [0, T].
    scene : mobman.Scene or None
        Obstacles and the platform's footprint: the runs report their
        clearance (:attr:`mobman.PlanResult.clearance`); a start footprint
        overlapping an obstacle is a ValueError naming it.
    cost : mobman.costs.Cost, str, dict or None
        The cost of the null-space term (16) (``plan`` hands it to the
        algorithm; 'pinv' and 'extended' take one): a Cost, a name of
        :data:`mobman.costs.COSTS` (``"obstacles"`` reads `scene`) or a
        dict {name: weight}. A start that already violates its barrier is
        a ValueError.

    Notes
    -----
    Every field is checked here (the one place): bad input is a one-line
    ValueError naming the field. Arrays are kept as read-only copies.
    """

    robot: MobileManipulator
    q0: np.ndarray
    p0: np.ndarray
    task: Task
    gamma: float = 1.0
    tol: float = 1e-2
    theta_max: float = THETA_MAX
    T: float = 1.0
    harmonics: int = 2
    steps: int = DEFAULT_STEPS
    scene: object = None
    cost: object = None

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        if not isinstance(self.robot, MobileManipulator):
            raise ValueError("robot must be a MobileManipulator, got "
                             f"{type(self.robot).__name__}")
        pl, arm = self.robot.platform, self.robot.arm
        put("T", check_positive(self.T, "T"))
        put("harmonics", int(check_positive(self.harmonics, "harmonics",
                                            strict=False, integer=True)))
        put("steps", int(check_positive(self.steps, "steps", integer=True)))
        q0 = check_real(self.q0, "q0", pl.n).copy()
        size = pl.m * FourierBasis(self.T, self.harmonics).size + arm.p
        p0 = check_real(self.p0, "p0", size).copy()
        for a in (q0, p0):
            a.flags.writeable = False
        put("q0", q0)
        put("p0", p0)
        task = self.task
        if not isinstance(task, Task):
            try:
                task = PositionTask(task)
            except (TypeError, ValueError) as exc:
                raise ValueError("task must be a mobman.tasks.Task or the "
                                 f"goal y_d (array_like), got {task!r}: "
                                 f"{exc}") from None
        if isinstance(task, PositionTask):
            if task.yd.shape != (arm.r,):
                raise ValueError(f"task must have a goal of size {arm.r} "
                                 f"(the robot's output), got "
                                 f"{task.yd.shape[0]}")
            if abs(task.yd).max(initial=0.0) > LARGEST:
                raise ValueError(f"task must have coordinates of magnitude "
                                 f"<= {LARGEST:g}, got {task.yd.tolist()}")
        put("task", task)
        put("gamma", check_positive(self.gamma, "gamma"))
        put("tol", check_positive(self.tol, "tol"))
        put("theta_max", check_positive(self.theta_max, "theta_max"))
        put("cost", check_scene_and_cost(self.scene, self.cost, q0, p0,
                                         lambda: self._kin)[1])

    @property
    def yd(self):
        """The goal of the output: the task's y_d, or zeros(r) for a task
        error (see :meth:`kinematics`)."""
        if isinstance(self.task, PositionTask):
            return self.task.yd
        return np.zeros(self.task.r)

    @functools.cached_property
    def _kin(self):
        robot = self.robot
        if not isinstance(self.task, PositionTask):
            with_task = getattr(robot, "with_task", None)
            if with_task is None:
                raise ValueError(f"task {type(self.task).__name__} needs a "
                                 "robot with with_task(task) (a "
                                 "mobman.model.MobileManipulator of arm and "
                                 "mount); this robot has none")
            robot = with_task(self.task)
        return EndogenousKinematics(robot, self.q0, T=self.T,
                                    harmonics=self.harmonics,
                                    steps=self.steps)

    def kinematics(self):
        """The kinematics K of eq. (3) whose output is compared with :attr:`yd`.

        For a :class:`~mobman.tasks.PositionTask`: the robot's, y_d =
        ``task.yd``. For any other task: ``robot.with_task(task)``, whose
        output is the task error, y_d = 0. Built once per problem (runs
        evaluate it on sessions of their own).
        """
        return self._kin

    def __getstate__(self):   # the kinematics is rebuilt, never shipped
        return {k: v for k, v in self.__dict__.items() if k != "_kin"}

    @property
    def size(self):
        """Dimension of the endogenous configuration p."""
        return self.p0.size

    def replace(self, **changes):
        """A copy with `changes` (checked again)."""
        return dataclasses.replace(self, **changes)

    def __repr__(self):
        return (f"Problem({self.robot.name}, q0={self.q0.tolist()}, "
                f"task={self.task!r}, gamma={self.gamma:g}, tol={self.tol:g}, "
                f"theta_max={self.theta_max:g}, T={self.T:g}, "
                f"harmonics={self.harmonics}, steps={self.steps}"
                + ("" if self.scene is None else f", scene={self.scene!r}")
                + ("" if self.cost is None else f", cost={self.cost!r}")
                + ")")
