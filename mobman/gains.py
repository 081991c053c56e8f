"""The gains of the theta-flows, equations (15), (16), (24), (29), by name.

An algorithm of Section 3 is a *gain* G(p), an (size, r) matrix, and the
flow it defines is

    dp/dtheta = -gamma G(p) e + nu(p),    e = K(p) - y_d,            (17)

so that the task error obeys de/dtheta = -gamma J G e + J nu. The move
``nu`` is the null-space term of (16), ``(J# J - I) omega``: as the paper
writes (16), gamma multiplies the task term only, not the null-space move.
Since J nu = 0, the move leaves the error equation untouched. Its cost
is a :class:`mobman.costs.Cost` (option ``cost`` of 'pinv', omega = grad
c in p; 'extended' takes the analogous move (J^E# J - I) grad c, sound for
the error since J J^E# = I, but an oblique projection, not a descent
direction of c in general), or the historical ``nullspace`` option.

==============  ==============================  ==============  ==========
name            gain G                          J G             paper
==============  ==============================  ==============  ==========
``"pinv"``      J#                              I               (15), (16)
``"extended"``  J^E#                            I               (24)
``"adjoint"``   J* = J^T                        D               (29)
``"damped"``    J^T (J J^T + lambda^2 I)^-1     D (D + l^2)^-1  (beyond)
==============  ==============================  ==============  ==========

:data:`ALGORITHMS` is the one table of algorithm names: the paper's three
(``paper.ALGORITHMS``), the atlas, the command line and the figures read
it. A new algorithm is a subclass of :class:`Gain` added to it.
"""

import numpy as np

from . import jacobian as jac
from .errors import LARGEST, check_positive

__all__ = ["Gain", "Pseudoinverse", "ExtendedPseudoinverse", "Adjoint",
           "Damped", "ALGORITHMS", "PAPER_ALGORITHMS", "damping_factor",
           "damped_gain", "dexterity_gradient", "DAMPING",
           "DAMPING_THRESHOLD", "FD_STEP"]

#: Damped least squares: largest damping, and the smallest singular value
#: of J below which damping starts.
DAMPING, DAMPING_THRESHOLD = 0.1, 0.1
#: Step of the finite differences in the dexterity gradient (in p).
FD_STEP = 1e-6


class Gain:
    """Base class of the gains G(p) of the theta-flow (17).

    This docstring is the specification a new gain is written against.
    A subclass provides:

    1. ``name`` (str): its key in :data:`ALGORITHMS`, and ``equation``
       (str): where the paper defines it ("" if it does not).
    2. ``options`` (dict): its keyword options and their defaults. The
       constructor takes exactly these (keyword only) and checks them,
       raising ValueError naming the option; :func:`mobman.plan` hands
       each option to the gain that declares it.
    3. ``matrix(point)``: G at a :class:`mobman.flows.FlowPoint`, an array
       of shape (size, r). The point gives ``p``, ``e``, ``J``, ``kin``
       and ``extended_jacobian()``; read, never write, its arrays. A
       configuration where G does not exist raises
       :class:`mobman.SingularConfigurationError` (the run then ends with
       status 2); any other failure is a bug and is not caught.
    4. Optionally ``move(point, G)``: the null-space move nu of (16), an
       array of shape (size,), or None (the default) for none. It is not
       scaled by gamma.
    5. Optionally ``symmetric`` (bool, default True): whether J G is a
       symmetric matrix (it is for the four gains here). The exponential
       stepper then diagonalises it; otherwise it uses a matrix
       exponential.

    The dexterity (12) of a point is its evaluation's
    (:func:`mobman.jacobian.dexterity`, the one implementation).
    """

    name = None
    equation = ""
    options = {}
    symmetric = True

    def __init__(self, **options):
        unknown = set(options) - set(self.options)
        if unknown:
            raise ValueError(f"unknown option {sorted(unknown)[0]!r} for "
                             f"algorithm {self.name!r}")
        for key, default in self.options.items():
            setattr(self, key, options.get(key, default))

    def matrix(self, point):
        """G at `point`, shape (size, r)."""
        raise NotImplementedError

    def move(self, point, G):
        """The null-space move nu of (16) at `point`, or None."""
        return None

    def __repr__(self):
        opts = ", ".join(f"{k}={getattr(self, k)!r}" for k in self.options)
        return f"{type(self).__name__}({opts})"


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


def _dexterity_term(kin, p, gain):
    # increase d: descend the cost -gain * log d (log: the term does not
    # grow with d itself, which would pump the controls up without bound)
    return -gain * dexterity_gradient(kin, p) / kin.dexterity(p)


class Pseudoinverse(Gain):
    """Jacobian pseudoinverse J#, eq. (15), with the null space of (16).

    Options
    -------
    nullspace : None, 'dexterity' or callable
        The null-space term of (16). A callable ``omega(kin, p)`` returns
        the gradient omega of a cost to decrease inside Ker J; the move is
        ``nu = -(I - J# J) omega``, not scaled by gamma. 'dexterity' takes
        omega = -nullspace_gain grad log d, so the move raises the
        dexterity (12).
    nullspace_gain : float
        Weight of the 'dexterity' term, >= 0.
    cost : None or mobman.costs.Cost
        A cost c of :mod:`mobman.costs`: omega = grad c in p, and the move
        is -(I - J# J) grad c (16). Not with `nullspace`. A cost whose
        weights are all 0 is no move (the plain flow (15), bit for bit);
        a non-finite gradient ends the run with status NON_FINITE naming
        the cost.
    """

    name, equation = "pinv", "(15), (16)"
    options = {"nullspace": None, "nullspace_gain": 1.0, "cost": None}

    def __init__(self, **options):
        super().__init__(**options)
        self.nullspace_gain = check_positive(self.nullspace_gain,
                                             "nullspace_gain", strict=False)
        ns = self.nullspace
        if _set_cost(self):
            if ns is not None:
                raise ValueError("give nullspace or cost, not both")
        elif ns == "dexterity":
            self._omega = lambda kin, p: _dexterity_term(kin, p,
                                                         self.nullspace_gain)
        elif ns is None or callable(ns):
            self._omega = ns
        else:
            raise ValueError("nullspace must be None, 'dexterity' or a "
                             f"function omega(kin, p), got {ns!r}")

    def matrix(self, point):
        # |det R| of the QR factorisation is the singularity test only; the
        # dexterity (12) reported is the evaluation's (one implementation)
        return jac.pseudoinverse(point.J, point.p)

    def move(self, point, G):
        if self._omega is None:
            return None
        if self._cost is not None:
            omega = _cost_gradient(self._cost, point)
            return G @ (point.J @ omega) - omega     # -(I - J# J) omega
        omega = np.asarray(self._omega(point.kin, point.p), dtype=float)
        if omega.shape != point.p.shape:
            raise ValueError(f"nullspace must return shape {point.p.shape}, "
                             f"got {omega.shape}")
        return G @ (point.J @ omega) - omega     # -(I - J# J) omega, (16)


def _set_cost(gain):
    """Check the gain's `cost` option; True if it moves (sets _omega)."""
    from .costs import Cost
    c = gain.cost
    if c is not None and not isinstance(c, Cost):
        raise ValueError("cost must be None or a mobman.costs.Cost, got "
                         f"{type(c).__name__}")
    gain._cost = None if c is None or c.is_zero else c
    gain._omega = None if gain._cost is None else _cost_gradient
    return c is not None


def _cost_gradient(cost, point):
    """grad c at the flow point, checked: shape, and finite (else the run
    ends with status NON_FINITE naming the cost)."""
    ev = point._ev       # the point's own evaluation (FlowPoint's slot)
    g = np.asarray(cost.gradient(ev, point.kin), dtype=float)
    if g.shape != point.p.shape:
        raise ValueError(f"the cost {cost!r} must return a gradient of shape "
                         f"{point.p.shape}, got {g.shape}")
    if not np.isfinite(g).all():
        from .flows import FlowStop
        from .status import Status
        raise FlowStop(Status.NON_FINITE,
                       f", from the gradient of the cost {cost!r}")
    return g


class ExtendedPseudoinverse(Gain):
    """Extended Jacobian pseudoinverse J^E#, eqs. (22)-(24).

    Options
    -------
    cost : None or mobman.costs.Cost
        The analogue of (16) with the extended projector: the move is
        (J^E# J - I) grad c. It is sound for the task error: J J^E# = I
        (the first r rows of J^E J^E# = I), so J (J^E# J - I) = J - J = 0
        and e(theta) = e(0) exp(-gamma theta) still holds. Unlike
        I - J# J, the projector I - J^E# J is oblique (not symmetric):
        onto Ker J along the range of J^E#, so the move is a descent
        direction of c only where grad c^T (I - J^E# J) grad c > 0, which
        is not guaranteed. Weight 0 and non-finite gradients as for
        'pinv'.
    """

    name, equation = "extended", "(24)"
    options = {"cost": None}

    def __init__(self, **options):
        super().__init__(**options)
        _set_cost(self)

    def move(self, point, G):
        if self._cost is None:
            return None
        omega = _cost_gradient(self._cost, point)
        return G @ (point.J @ omega) - omega     # (J^E# J - I) omega

    def matrix(self, point):
        return jac.extended_pseudoinverse(point.extended_jacobian(),
                                          point.J.shape[0], point.p)


class Adjoint(Gain):
    """Adjoint Jacobian J* = J^T, eqs. (28)-(29)."""

    name, equation = "adjoint", "(29)"

    def matrix(self, point):
        return point.J.T


def damping_factor(sigma_min, damping=DAMPING, threshold=DAMPING_THRESHOLD):
    """Adaptive damping lambda^2 of :func:`damped_gain`.

    damping^2 (1 - (sigma_min / threshold)^2) while the smallest singular
    value `sigma_min` of J is below `threshold`, else 0. Works on arrays.
    """
    s = np.asarray(sigma_min, dtype=float)
    with np.errstate(over="ignore"):
        d2 = np.float64(damping) ** 2
        return np.where(s < threshold, d2 * (1.0 - (s / threshold) ** 2), 0.0)


def damped_gain(J, damping=DAMPING, threshold=DAMPING_THRESHOLD):
    """Damped least-squares gain J^T (J J^T + lambda^2 I)^-1.

    With the damping lambda^2 of :func:`damping_factor`, this is the
    pseudoinverse (10) away from singular configurations.
    """
    J = np.asarray(J, dtype=float)
    sigma = np.linalg.svd(J, compute_uv=False)[-1]
    lam2 = float(damping_factor(sigma, damping, threshold))
    return np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), J).T


class Damped(Gain):
    """Damped least squares (not in the paper): :func:`damped_gain`.

    Options
    -------
    damping : float
        Largest damping lambda, in [0, :data:`mobman.errors.LARGEST`]
        (its square must be finite).
    damping_threshold : float
        Smallest singular value of J below which damping starts, > 0.
    """

    name = "damped"
    options = {"damping": DAMPING, "damping_threshold": DAMPING_THRESHOLD}

    def __init__(self, **options):
        super().__init__(**options)
        self.damping = check_positive(self.damping, "damping", strict=False,
                                      upper=LARGEST)
        self.damping_threshold = check_positive(self.damping_threshold,
                                                "damping_threshold")

    def matrix(self, point):
        return damped_gain(point.J, self.damping, self.damping_threshold)


#: The algorithms by name: the one table (paper, atlas, CLI, figures).
ALGORITHMS = {g.name: g for g in (Pseudoinverse, ExtendedPseudoinverse,
                                  Adjoint, Damped)}
#: The names of the paper's three algorithms (those with an equation).
PAPER_ALGORITHMS = tuple(name for name, g in ALGORITHMS.items() if g.equation)
