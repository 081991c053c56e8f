"""Costs for the null-space term of the general pseudoinverse algorithm (16).

The algorithm (16) moves p along

    dp/dtheta = -gamma J# e + (J# J - I) omega,     omega = grad c(p),

so that a cost c(u, x) of the endogenous configuration descends inside
Ker J while the task error keeps e(theta) = e(0) exp(-gamma theta): since
J (J# J - I) = 0, the move does not enter de/dtheta = J dp/dtheta. The
gradient is the one of the inner product (2), which is Euclidean in the
coordinates p of :mod:`mobman.kinematics` (the Fourier basis is
orthonormal on [0, T]), so grad c is the vector of partial derivatives
dc/dp.

:class:`Cost` is the specification. The costs here are

======================  =====================================================
:class:`Obstacles`      a barrier on the platform's signed distance to a
                        :class:`mobman.Scene`, integrated over [0, T] at the
                        RK4 nodes (trapezoid rule); gradient by one adjoint
                        sweep
:class:`Energy`         the energy 1/2 ||p||^2 of (2); gradient p
:class:`JointLimits`    a barrier inside the arm's joint limits
:class:`Dexterity`      -log of the dexterity (12): the move raises it (the
                        term of chapters 4 and 9)
======================  =====================================================

Costs add (``Energy(1) + Obstacles(scene, 10)``) and scale by a number
(``0.5 * Energy(1)``). :func:`cost` builds one by name.
"""

import math

import numpy as np

from .scene import MARGIN, barrier, check_scene

__all__ = ["Cost", "Obstacles", "Energy", "JointLimits", "Dexterity", "Sum",
           "COSTS", "cost", "resolve", "trapezoid_weights", "check_gradient",
           "JOINT_MARGIN"]

#: Margin of the joint-limit barrier, as a fraction of each joint's range.
JOINT_MARGIN = 0.1


def _weight(value, name="weight"):
    ok = not isinstance(value, (bool, np.bool_, str))
    try:
        num = float(value)
    except (TypeError, ValueError):
        ok = False
    if not ok or not math.isfinite(num) or num < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return num


class Cost:
    """Base class of the costs c(u, x) of the null-space term (16).

    This docstring is the specification a new cost is written against.
    A subclass provides:

    1. ``name`` (str), its key in :data:`COSTS`, and ``weight`` (a finite
       number >= 0, set by ``Cost.__init__(self, weight)``), which
       multiplies its value and gradient.
    2. ``value(evaluation, kin)``: the weighted cost c at the
       :class:`mobman.kinematics.Evaluation` ``evaluation`` of the
       kinematics ``kin`` (a float).
    3. ``gradient(evaluation, kin)``: the weighted gradient of c in the
       coordinates p, an array of shape (kin.size,). The inner product (2)
       is Euclidean in p, so this is (dc/dp_i)_i. It must be exact (an
       adjoint sweep or a formula); finite differences belong to the
       tests (the dexterity term keeps its historical central
       differences, see :class:`Dexterity`).
    4. Optionally ``check_start(kin, p0)``: raise ValueError when the
       initial configuration already violates the barrier (default:
       nothing).
    5. Optionally ``scene``: the :class:`mobman.Scene` it reads, or None.

    ``evaluation`` and ``kin`` are read, never written; a cost may ask
    ``kin`` for more (the adjoint sweep
    :meth:`~mobman.EndogenousKinematics.node_gradient`); such work is
    counted on ``kin``. The evaluation alone does not carry the basis, the
    horizon or the compiled kernel, hence the second argument.

    ``a + b`` is a :class:`Sum`, ``s * a`` the same cost with weight
    ``s * a.weight``. ``is_zero`` is True when every weight is 0: the
    flow (16) is then the plain flow (15), bit for bit.
    """

    name = None

    def __init__(self, weight=1.0):
        self.weight = _weight(weight)

    @property
    def is_zero(self):
        return self.weight == 0.0

    @property
    def scene(self):
        return None

    def value(self, evaluation, kin):
        raise NotImplementedError

    def gradient(self, evaluation, kin):
        raise NotImplementedError

    def check_start(self, kin, p0):
        """Raise ValueError if the start already violates the barrier."""

    def terms(self):
        """The costs of this one (itself, or the terms of a Sum)."""
        return (self,)

    def __add__(self, other):
        if not isinstance(other, Cost):
            return NotImplemented
        return Sum(self.terms() + other.terms())

    def __mul__(self, scale):
        scale = _weight(scale, "scale")
        out = _copy(self)
        out.weight = scale * self.weight
        return out

    __rmul__ = __mul__

    def _args(self):
        return ""

    def __repr__(self):
        return f"{type(self).__name__}({self._args()}weight={self.weight:g})"


def _copy(c):
    out = object.__new__(type(c))
    out.__dict__.update(c.__dict__)
    return out


def trapezoid_weights(T, steps):
    """Trapezoid weights on the steps + 1 uniform nodes of [0, T]."""
    w = np.full(steps + 1, T / steps)
    w[0] = w[-1] = 0.5 * T / steps
    return w


class Obstacles(Cost):
    """Obstacle clearance: a barrier on the platform's signed distance.

    c = weight * sum_k w_k b(d(q_k)) over the RK4 nodes q_k of the motion
    on [0, T] (trapezoid weights w_k), with d the signed distance of the
    footprint to the scene (:meth:`mobman.Scene.signed_distance`) and b
    the cubic :func:`mobman.scene.barrier` of margin `margin`.

    Its gradient in the controls is one adjoint sweep
    (:meth:`mobman.EndogenousKinematics.node_gradient`): the tape of the
    motion, the weights W[k] = weight w_k b'(d_k) dd/dq (q_k) of
    :meth:`mobman.Scene.node_cost`, and the backward costates; the joints
    do not move the platform, so their part is 0. Exact wherever d is
    differentiable at the nodes.

    Parameters
    ----------
    scene : mobman.Scene
    weight : float
        >= 0.
    margin : float
        Distance beyond which the barrier is 0, > 0.
    position : (int, int)
        Columns of the posture holding the footprint's centre (x, y).
    """

    name = "obstacles"

    def __init__(self, scene, weight=1.0, margin=MARGIN, position=(0, 1)):
        check_scene(scene)
        super().__init__(weight)
        barrier(0.0, margin)          # checks the margin
        self._scene, self.margin = scene, float(margin)
        self.position = tuple(position)

    @property
    def scene(self):
        return self._scene

    def _nodes(self, kin, q):
        return self._scene.node_cost(q, trapezoid_weights(kin.T, kin.steps),
                                     self.position, self.margin)

    def value(self, evaluation, kin):
        return self.weight * self._nodes(kin, evaluation.q).value

    def gradient(self, evaluation, kin):
        g = np.zeros(kin.size)
        if self.weight == 0.0 or not len(self._scene):
            return g
        _, G = kin.node_gradient(
            evaluation.p, lambda q: self.weight * self._nodes(kin, q).W)
        g[:G.shape[1]] = G[0]
        return g

    def check_start(self, kin, p0):
        self._scene.check_start(kin.q0, self.position)

    def _args(self):
        return f"{len(self._scene)} obstacles, margin={self.margin:g}, "


class Energy(Cost):
    """The energy c = weight ||p||^2 / 2 of (2); its gradient is weight p.

    Along (16) its limit is a least-norm solution of K(p) = y_d near the
    flow's path (a critical point of ||p||^2 on the fibre).
    """

    name = "energy"

    def value(self, evaluation, kin):
        p = evaluation.p
        return 0.5 * self.weight * float(p @ p)

    def gradient(self, evaluation, kin):
        return self.weight * np.array(evaluation.p)


class JointLimits(Cost):
    """A smooth barrier inside the arm's joint limits.

    c = weight sum_i [b(x_i - lower_i) + b(upper_i - x_i)], b the cubic
    :func:`mobman.scene.barrier` with margin ``margin`` times the joint's
    range (infinite limits contribute nothing). The limits are the
    robot's: ``robot.chain.lower/upper`` of an arm of :mod:`mobman.robots`
    (a URDF arm's ``<limit>`` elements), or `lower`, `upper` given here.
    A robot without limits (the paper's RTR arm) has c = 0 and gradient 0:
    :meth:`limits` then returns None and ``describe`` says so.
    """

    name = "joint_limits"

    def __init__(self, weight=1.0, lower=None, upper=None,
                 margin=JOINT_MARGIN):
        super().__init__(weight)
        self.margin = _weight(margin, "margin")
        if not 0 < self.margin <= 0.5:
            raise ValueError(f"margin must be in (0, 0.5] (a fraction of the "
                             f"joint range), got {margin!r}")
        self._given = None
        if lower is not None or upper is not None:
            if lower is None or upper is None:
                raise ValueError("lower and upper must be given together")
            lo = np.asarray(lower, dtype=float).ravel()
            hi = np.asarray(upper, dtype=float).ravel()
            if lo.shape != hi.shape or np.isnan(lo).any() \
                    or np.isnan(hi).any() or (lo >= hi).any():
                raise ValueError("lower and upper must be arrays of one size "
                                 f"with lower < upper, got {lower!r}, {upper!r}")
            self._given = (lo, hi)

    def limits(self, robot):
        """(lower, upper) of the robot's joints, or None if it has none."""
        if self._given is not None:
            lo, hi = self._given
        else:
            chain = getattr(robot, "chain", None)
            if chain is None:
                return None
            lo, hi = (np.asarray(chain.lower, float),
                      np.asarray(chain.upper, float))
        if lo.size != robot.arm.p:
            raise ValueError(f"lower, upper must have {robot.arm.p} entries "
                             f"(the arm's joints), got {lo.size}")
        if not (np.isfinite(lo) | np.isfinite(hi)).any():
            return None
        return lo, hi

    def describe(self, robot):
        """One line: the limits the cost reads, or that there are none."""
        lim = self.limits(robot)
        if lim is None:
            return (f"{robot.name}: no joint limits; the joint-limit cost is "
                    "0")
        return f"{robot.name}: limits {lim[0].tolist()} .. {lim[1].tolist()}"

    def _parts(self, robot, x):
        lim = self.limits(robot)
        if lim is None:
            return np.zeros_like(x), np.zeros_like(x)
        lo, hi = lim
        rng = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        margin = self.margin * rng
        val, der = np.zeros_like(x), np.zeros_like(x)
        for bound, sign in ((lo, 1.0), (hi, -1.0)):
            ok = np.isfinite(bound)
            d = np.where(ok, sign * (x - np.where(ok, bound, 0.0)), np.inf)
            # the cubic barrier of mobman.scene with a margin per joint
            s = np.maximum(margin - d, 0.0) / margin
            b, db = s ** 3, -3.0 * s ** 2 / margin
            val += np.where(ok, b, 0.0)
            der += np.where(ok, sign * db, 0.0)
        return val, der

    def value(self, evaluation, kin):
        val, _ = self._parts(kin.robot, np.asarray(evaluation.x, float))
        return self.weight * float(val.sum())

    def gradient(self, evaluation, kin):
        g = np.zeros(kin.size)
        _, der = self._parts(kin.robot, np.asarray(evaluation.x, float))
        g[kin.size - kin.robot.arm.p:] = self.weight * der
        return g

    def check_start(self, kin, p0):
        lim = self.limits(kin.robot)
        if lim is None:
            return
        x = np.asarray(p0, float)[kin.size - kin.robot.arm.p:]
        bad = np.flatnonzero((x < lim[0]) | (x > lim[1]))
        if bad.size:
            j = bad[0]
            raise ValueError(f"p0: joint {kin.robot.arm.joints[j]!r} = "
                             f"{x[j]:g} is outside its limits "
                             f"[{lim[0][j]:g}, {lim[1][j]:g}]")


class Dexterity(Cost):
    """c = -weight log d, d the dexterity (12): the move raises d.

    Today's dexterity term of (16) (``plan(..., nullspace="dexterity",
    nullspace_gain=weight)``) behind the cost interface, bit for bit: its
    gradient is that term's, by central differences
    (:func:`mobman.gains.dexterity_gradient`), the one cost whose
    gradient is not exact (the dexterity's derivative would need second
    derivatives of the motion).
    """

    name = "dexterity"

    def value(self, evaluation, kin):
        return -self.weight * math.log(evaluation.dexterity)

    def gradient(self, evaluation, kin):
        from .gains import dexterity_gradient
        p = evaluation.p
        return -self.weight * dexterity_gradient(kin, p) / kin.dexterity(p)


class Sum(Cost):
    """A weighted sum of costs: value and gradient add."""

    name = "sum"

    def __init__(self, costs):
        costs = tuple(costs)
        if not costs or not all(isinstance(c, Cost) for c in costs):
            raise ValueError("a Sum needs one or more mobman.costs.Cost, got "
                             f"{costs!r}")
        self.costs, self.weight = costs, 1.0

    @property
    def is_zero(self):
        return self.weight == 0.0 or all(c.is_zero for c in self.costs)

    @property
    def scene(self):
        scenes = [c.scene for c in self.costs if c.scene is not None]
        return scenes[0] if scenes else None

    def terms(self):
        if self.weight == 1.0:
            return self.costs
        return tuple(self.weight * c for c in self.costs)

    def value(self, evaluation, kin):
        return self.weight * sum(c.value(evaluation, kin) for c in self.costs
                                 if not c.is_zero)

    def gradient(self, evaluation, kin):
        live = [c for c in self.costs if not c.is_zero]
        g = live[0].gradient(evaluation, kin)
        for c in live[1:]:
            g = g + c.gradient(evaluation, kin)
        return g if self.weight == 1.0 else self.weight * g

    def check_start(self, kin, p0):
        for c in self.costs:
            c.check_start(kin, p0)

    def __repr__(self):
        inner = " + ".join(map(repr, self.costs))
        return inner if self.weight == 1.0 else f"{self.weight:g} * ({inner})"


#: The costs by name (for :func:`cost` and ``plan(..., cost="energy")``).
COSTS = {c.name: c for c in (Obstacles, Energy, JointLimits, Dexterity)}


def cost(name, weight=1.0, scene=None, **options):
    """The cost `name` of :data:`COSTS` with `weight` (and `scene`)."""
    if not isinstance(name, str) or name not in COSTS:
        raise ValueError(f"cost must be one of {sorted(COSTS)}, got {name!r}")
    if name == "obstacles":
        if scene is None:
            raise ValueError("cost 'obstacles' needs a scene (a mobman.Scene:"
                             " Problem(scene=...) or plan(scene=...))")
        return Obstacles(scene, weight, **options)
    return COSTS[name](weight, **options)


def resolve(value, scene=None):
    """A Cost from a Cost, a name, or a dict {name: weight}; None stays.

    Bad input (an unknown name, a bad weight, another type) is a one-line
    ValueError.
    """
    if value is None or isinstance(value, Cost):
        return value
    if isinstance(value, str):
        return cost(value, scene=scene)
    if isinstance(value, dict) and value:
        parts = [cost(k, w, scene=scene) for k, w in value.items()]
        return parts[0] if len(parts) == 1 else Sum(parts)
    raise ValueError("cost must be a mobman.costs.Cost, one of "
                     f"{sorted(COSTS)} or a dict {{name: weight}}, got "
                     f"{value!r}")


def check_gradient(cost, kin, p, step=1e-6):
    """Largest gap between a cost's gradient and its central differences.

    Compares ``cost.gradient`` at `p` with the central differences
    (c(p + s e_i) - c(p - s e_i)) / 2s of ``cost.value``, one coordinate
    at a time (2 n state-only integrations). Returns the largest absolute
    gap divided by max(1, the largest component of the gradient): about
    step^2 times the third derivative for a smooth cost, so around 1e-8
    with the default step; a wrong gradient gives a gap of order 1.

    Parameters
    ----------
    cost : Cost
    kin : mobman.EndogenousKinematics
    p : (kin.size,) array
    step : float
        The difference step s, > 0.
    """
    if not isinstance(cost, Cost):
        raise ValueError("cost must be a mobman.costs.Cost, got "
                         f"{type(cost).__name__}")
    p = kin.check(p, "p")
    step = _weight(step, "step")
    if step == 0.0:
        raise ValueError("step must be > 0, got 0")
    g = np.asarray(cost.gradient(kin.evaluate(p), kin), dtype=float)
    fd = np.empty_like(g)
    for i in range(p.size):
        dp = np.zeros_like(p)
        dp[i] = step
        fd[i] = (cost.value(kin.evaluate(p + dp, False), kin)
                 - cost.value(kin.evaluate(p - dp, False), kin)) / (2 * step)
    return float(np.abs(g - fd).max() / max(1.0, np.abs(g).max()))
