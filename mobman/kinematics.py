"""Instantaneous kinematics of a mobile manipulator, equation (3), and its Jacobian.

An endogenous configuration (u, x), eq. (2), is represented by the vector

    p = (lam_1[0..nb-1], ..., lam_m[0..nb-1], x_1, ..., x_p)

of Fourier coefficients of the controls (see :class:`FourierBasis`) and
joint positions; for the paper this is R^13. On this space the inner
product (2) is Euclidean, so every object of the paper is a matrix.
"""

import copy

import numpy as np
import pandas as pd

from . import jacobian as jac
from .controls import FourierBasis
from .errors import ModelError, check_positive, check_vector
from .frozen import all_finite
from .kernel import rk4_for
from .model import MobileManipulator

__all__ = ["EndogenousKinematics", "Evaluation", "DEFAULT_STEPS",
           "ADJOINT_FROM_COEFFICIENTS", "ROUTES", "DEFAULT_ROUTE", "check_real",
           "extension_of"]

#: RK4 steps on [0, T]: the Jacobian is then within 1e-8 of a tight
#: DOP853 reference at the paper's settings (see ``python -m mobman bench``).
DEFAULT_STEPS = 200

#: Control coefficients m nb from which on :meth:`EndogenousKinematics.jacobian`
#: takes the adjoint route with ``route="auto"`` (the backward sweep
#: ``rk4_sparse_costates``) instead of the forward sensitivities (5): the
#: crossover of the committed record ``notebooks/data/jacobian-routes``
#: (``python -m mobman bench --record-routes notebooks/data``, 0-16 harmonics
#: on the car with the RTR arm; ``tests/test_adjoint.py`` holds the two
#: equal). There ``kin.jacobian`` on the adjoint route over the forward one
#: was 1.25 at 0 harmonics (2 coefficients), 0.93 at 1 (6; near 1 there:
#: one earlier record had 1.01), 0.76 at 2 (10, the paper's 13 coordinates),
#: 0.57 at 4 and 0.42 at 16: the sweep's cost hardly grows with m nb, the
#: forward route's grows with n m nb.
ADJOINT_FROM_COEFFICIENTS = 6

#: The routes to the Jacobian: by size, or one of the two.
ROUTES = ("auto", "forward", "adjoint")
#: The route a kinematics takes unless told: the forward one. The two agree
#: to rounding (1e-15 relative), so "auto" would move the last bits of every
#: run, for little: with it one plan of the atlas cost 18.1 J_rk4 against
#: 18.5 forward (``python -m mobman bench --no-atlas`` with this constant set
#: to "auto", 2026-12-15), since the extended algorithm (24) also needs C_b S,
#: which the adjoint route gets by a second sweep with the weight C_b
#: (:meth:`Evaluation.extended_jacobian`). Ask for ``route="auto"`` for a
#: model with many coefficients and a gain that reads J only.
DEFAULT_ROUTE = "forward"


def check_real(value, name, size=None, ndim=1):
    """:func:`mobman.errors.check_vector`, refusing complex and object data.

    Numbers are cast to float; an array of complex numbers, objects,
    strings or booleans is a ValueError (instead of a cast that drops the
    imaginary part with only a warning).
    """
    try:
        kind = np.asarray(value).dtype.kind
    except (TypeError, ValueError):
        kind = "O"
    if kind in "USV":
        raise ValueError(f"{name} must be an array of numbers, got "
                         f"{type(value).__name__}")
    if kind not in "iuf":
        what = {"c": "complex", "O": "object", "b": "boolean"}.get(kind, "non-numeric")
        raise ValueError(f"{name} must be an array of real numbers, got "
                         f"{what} data")
    return check_vector(value, name, size, ndim)


class Evaluation:
    """One integration of (1), and of (5) if asked, at a configuration.

    What :meth:`EndogenousKinematics.evaluate` returns: the one door to the
    numerics. Attributes (read-only arrays): ``p`` (the evaluation's own
    copy); ``q`` the posture on the RK4 grid, ``qT`` = q(T); ``x`` the
    joints; ``y`` the output K(p), eq. (3); ``S`` = dq(T)/dlam and ``J``
    the Jacobian (8), or None for a state-only integration (on the adjoint
    route, ``S`` is computed from the kept tape when first asked for).
    :attr:`dexterity_matrix` (11), :attr:`dexterity` (12) and
    :meth:`extended_jacobian` (19) are computed when asked for (the last
    two kept).
    """

    __slots__ = ("p", "q", "qT", "x", "y", "_S", "J", "robot", "_dexterity",
                 "_J_ext", "_sweep")

    def __init__(self, p, q, x, y, S, J, robot, sweep=None):
        for a in (p, q, x, y, S, J):
            if a is not None:
                a.flags.writeable = False
        self.p, self.q, self.x, self.y, self._S, self.J = p, q, x, y, S, J
        self.qT = q[-1]
        self.robot = robot
        self._dexterity = self._J_ext = None
        self._sweep = sweep

    @property
    def S(self):
        """dq(T)/dlam, shape (n, m nb), or None for a state-only evaluation.

        When the Jacobian came by the adjoint route, S is computed on first
        use from the kept tape, by the same backward sweep with the weight
        W = I at q(T) (then kept).
        """
        if self._S is None and self._sweep is not None:
            S = self._sweep()
            S.flags.writeable = False
            self._S, self._sweep = S, None
        return self._S

    @property
    def dexterity(self):
        """Dexterity sqrt(det(J J^T)), eq. (12): :func:`mobman.jacobian.dexterity`."""
        if self._dexterity is None:   # J is a float64 matrix: the compiled
            # function of jac.dexterity, without its checks (the same bits)
            self._dexterity = float(jac.compiled_dexterity(self._need_J()))
        return self._dexterity

    @property
    def dexterity_matrix(self):
        """Dexterity matrix J J^T, eq. (11) on the truncated space (a new array)."""
        return jac.dexterity_matrix(self._need_J())

    def _need_J(self):
        if self.J is None:
            raise ValueError("this evaluation has no Jacobian; call "
                             "kin.evaluate(p, derivatives=True)")
        return self.J

    def extended_jacobian(self):
        """Extended Jacobian (19): J over the output extension's (C_b S, D_b).

        The one place it is built (the extended algorithm (24), the
        report, :meth:`EndogenousKinematics.extended_jacobian`). A robot
        without an output extension is a ValueError.
        """
        if self._J_ext is None:
            J = self._need_J()
            ext = extension_of(self.robot)
            n = self.qT.shape[0]
            r, nu = J.shape[0], J.shape[1] - self.x.shape[0]
            Cb, Db = np.zeros((ext.r, n)), np.zeros((ext.r, ext.p))
            for name, out in (("k_q", Cb), ("k_x", Db)):
                try:
                    getattr(ext, name)(self.qT, self.x, ext.params, out)
                except ArithmeticError as exc:
                    raise ModelError(f"extension's {name}", exc) from exc
            out = np.empty((r + ext.r, J.shape[1]))
            # on the adjoint route, C_b S by the sweep with the weight C_b
            # (S itself is not needed)
            CbS = (Cb @ self._S if self._sweep is None
                   else self._sweep(Cb))
            out[:r], out[r:, :nu], out[r:, nu:] = J, CbS, Db
            out.flags.writeable = False
            self._J_ext = out
        return self._J_ext


def extension_of(robot):
    """The robot's output extension h of (18), or a one-line ValueError."""
    if robot.extension is None:
        raise ValueError("the robot has no output extension; give "
                         "MobileManipulator(..., extension=TaskMap(...))")
    return robot.extension


class _SensitivitySweep:
    """S(T) from a kept tape: the backward sweep with W = I at q(T)."""

    __slots__ = ("kernel", "tape", "phi", "h", "n")

    def __init__(self, kernel, tape, phi, h, n):
        self.kernel, self.tape, self.phi, self.h, self.n = kernel, tape, phi, h, n

    def __call__(self, C=None):
        """C S(T) for a weight C (r, n) at q(T); S(T) itself without one."""
        W = np.eye(self.n)[None] if C is None else np.ascontiguousarray(C)[None]
        return self.kernel.rk4_sparse_costates(self.tape, self.phi, self.h, W)


class _Memo:
    """The one memo of evaluations, and the counters of integrations.

    It keeps the last :class:`Evaluation` under a key derived from what the
    integration reads (the bytes of its own copy of p and of the model's
    parameter vectors), so editing the caller's array or a parameter in
    place is a miss, never a stale value.
    """

    __slots__ = ("key", "value", "njev", "nfev")

    def __init__(self):
        self.key = self.value = None
        #: Integrations with sensitivities (Jacobian evaluations) and
        #: state-only integrations done so far.
        self.njev = self.nfev = 0


class EndogenousKinematics:
    """The map K(u, x) = k(q(T), x) of eq. (3) and its derivatives.

    Parameters
    ----------
    robot : MobileManipulator
        The model: platform, arm and (optionally) output extension.
    q0 : array_like, shape (n,)
        Initial posture of the platform.
    T : float
        Control horizon, > 0.
    harmonics : int
        Harmonics of the Fourier controls (the paper: 2).
    steps : int
        RK4 steps on [0, T].
    route : {"auto", "forward", "adjoint"}
        Default :data:`DEFAULT_ROUTE` (``forward``). How :meth:`jacobian`
        gets C(T) S(T): ``forward`` integrates the n x
        m nb sensitivities (5); ``adjoint`` integrates the states keeping A
        and B at every RK4 stage, then r x n costates backward (the
        discrete adjoint: the same exact derivative, to rounding); ``auto``
        takes the adjoint route from :data:`ADJOINT_FROM_COEFFICIENTS`
        control coefficients on (measured), and the forward route when the
        model's sparsity pattern did not hold along the trajectory.

    Notes
    -----
    Every value comes from :meth:`evaluate` (the one door to the
    numerics): it integrates the platform with the compiled RK4 kernel of
    :mod:`mobman.kernel`, and the sensitivities with it, so the Jacobian
    is the exact derivative of :meth:`output` as computed. The last
    evaluation is kept, so asking for the output, the Jacobian and the
    dexterity at the same `p` integrates once; :attr:`njev` and
    :attr:`nfev` count the integrations. :meth:`session` gives a twin
    with its own memo and counters.

    The state is read-only: ``q0`` is an immutable array, and the kept
    evaluation is keyed on `p` and on the model's parameter vectors too,
    so editing those in place cannot return a stale value; everything it
    keeps is its own copy (never a view of the caller's `p`).

    An arithmetic error raised by a model function (a division by zero)
    is a :class:`mobman.errors.ModelError` naming the function.
    """

    def __init__(self, robot, q0, T=1.0, harmonics=2, steps=DEFAULT_STEPS,
                 route=DEFAULT_ROUTE):
        if not isinstance(robot, MobileManipulator):
            raise ValueError("robot must be a MobileManipulator, got "
                             f"{type(robot).__name__}")
        self.robot = robot
        self._q0 = check_real(q0, "q0", robot.platform.n).copy()
        self._q0.flags.writeable = False
        robot.check_start(self._q0)  # user models: finite at q0 (mobman.guard)
        # the kernel gets a private writable copy (a read-only array would
        # be another numba signature, compiled once more)
        self._q0k = self._q0.copy()
        self._basis = FourierBasis(T, harmonics)
        self._steps = int(check_positive(steps, "steps", integer=True))
        self._phi = self._basis.samples(self._steps)
        self._kernel = rk4_for(robot.platform, self.basis.size)
        pl = robot.platform
        self._nu = pl.m * self.basis.size
        if route not in ROUTES:
            raise ValueError(f"route must be one of {', '.join(ROUTES)}, "
                             f"got {route!r}")
        self._route = route
        self._adjoint = (route == "adjoint" or (
            route == "auto" and self._nu >= ADJOINT_FROM_COEFFICIENTS))
        self._memo = _Memo()

    @property
    def route(self):
        """The route to the Jacobian asked for: ``auto``, ``forward`` or
        ``adjoint`` (see the class); :attr:`adjoint_route` says which is taken."""
        return self._route

    @property
    def adjoint_route(self):
        """Whether :meth:`jacobian` takes the adjoint route (by size, or asked)."""
        return self._adjoint

    @property
    def njev(self):
        """Integrations with sensitivities so far (Jacobian evaluations)."""
        return self._memo.njev

    @property
    def nfev(self):
        """State-only integrations so far (outputs, trajectories)."""
        return self._memo.nfev

    def session(self):
        """This kinematics with a memo and counters of its own.

        The same model, start, basis and compiled kernel; evaluating it
        leaves this object's memo and counters alone (a run of
        :func:`mobman.plan` works on one).
        """
        twin = copy.copy(self)
        twin._memo = _Memo()
        return twin

    @property
    def q0(self):
        """Initial posture of the platform (read-only)."""
        return self._q0

    @property
    def basis(self):
        """The Fourier basis of the controls (fixed at construction)."""
        return self._basis

    @property
    def T(self):
        """Control horizon (fixed at construction)."""
        return self._basis.T

    @property
    def steps(self):
        """RK4 steps on [0, T] (fixed at construction)."""
        return self._steps

    @property
    def kernel(self):
        """The compiled RK4 kernel of the platform (benchmarks time it bare)."""
        return self._kernel

    def kernel_arguments(self, p):
        """(c, q0, lam, phi, h): the arguments of the kernel's
        ``rk4_states`` and ``rk4_sensitivities`` at `p` (for benchmarks;
        everything else evaluates through :meth:`evaluate`)."""
        p = self.check(p)
        return (self.robot.platform.params, self._q0k,
                p[:self._nu].reshape(self.robot.platform.m, self.basis.size),
                self._phi, self.T / self.steps)

    def loop_arguments(self):
        """(c, q0, phi, h, m, nb): the kernel's arguments that do not
        depend on p, for :mod:`mobman.compiled_loop`, which integrates
        outside :meth:`evaluate` and hands back with :meth:`keep`."""
        pl = self.robot.platform
        return (pl.params, self._q0k, self._phi, self.T / self.steps, pl.m,
                self.basis.size)

    def keep(self, evaluation, njev=0, nfev=0):
        """Count `njev` and `nfev` integrations done outside
        :meth:`evaluate` (by :mod:`mobman.compiled_loop`, with the same
        kernel) and, given one, keep `evaluation` as the last."""
        memo = self._memo
        memo.njev += int(njev)
        memo.nfev += int(nfev)
        if evaluation is not None:
            memo.key, memo.value = self._key(evaluation.p), evaluation

    # --- coordinates -----------------------------------------------------
    @property
    def size(self):
        """Dimension of the (truncated) endogenous configuration space."""
        return self._nu + self.robot.arm.p

    @property
    def names(self):
        """Names of the coordinates of p, e.g. ``u1[0]`` … ``x3``."""
        out = []
        for c in self.robot.platform.controls:
            out += self.basis.names(c)
        return out + list(self.robot.arm.joints)

    def __repr__(self):
        return (f"EndogenousKinematics({self.robot.name}, q0={self.q0.tolist()}, "
                f"T={self.T:g}, harmonics={self.basis.harmonics}, "
                f"steps={self.steps})")

    def check(self, p, name="p"):
        """`p` as a finite real vector of the right size, or ValueError."""
        return check_real(p, name, self.size)

    def split(self, p):
        """(lam, x): the (m, nb) control coefficients and the joints."""
        p = self.check(p)
        m, nb = self.robot.platform.m, self.basis.size
        return p[:self._nu].reshape(m, nb), p[self._nu:]

    def pack(self, lam, x):
        """Inverse of :meth:`split`."""
        m, nb = self.robot.platform.m, self.basis.size
        lam = check_vector(lam, "lam", (m, nb), ndim=2)
        x = check_vector(x, "x", self.robot.arm.p)
        return np.concatenate([lam.ravel(), x])

    # --- integration -----------------------------------------------------
    def _key(self, p):
        # the parameters are part of the key: an in-place edit is a miss
        r = self.robot
        ext = r.extension.params.tobytes() if r.extension is not None else b""
        return (p.tobytes(), r.platform.params.tobytes(),
                r.arm.params.tobytes(), ext)

    def evaluate(self, p, derivatives=True):
        """The :class:`Evaluation` at `p`, behind the one memo.

        Parameters
        ----------
        p : array_like, shape (size,)
            Endogenous configuration (the memo keeps its own copy, so the
            caller may edit `p` afterwards).
        derivatives : bool
            Also integrate the sensitivities (5) and form the Jacobian (8);
            otherwise ``S`` and ``J`` may be None and the integration costs
            about 40 % of one with sensitivities.

        Notes
        -----
        The last evaluation is kept: asking again at the same `p` (and the
        same model parameters) returns it, and a state-only request is
        served by a kept evaluation with sensitivities. :attr:`njev` and
        :attr:`nfev` count the integrations actually done.
        """
        if not (type(p) is np.ndarray and p.dtype == np.float64
                and p.shape == (self.size,) and all_finite(p)):
            p = self.check(p)       # the fast path above is check's case
        memo, key = self._memo, self._key(p)
        ev = memo.value
        if memo.key == key and (not derivatives or ev.J is not None):
            return ev
        ev = self._integrate(p.copy(), derivatives)
        memo.key, memo.value = key, ev
        if derivatives:
            memo.njev += 1
        else:
            memo.nfev += 1
        return ev

    def _sizes(self):
        """(robot, platform, arm, lam shape, r, n, size, h), kept per robot."""
        robot = self.robot
        sizes = self.__dict__.get("_sizes_kept")
        if sizes is None or sizes[0] is not robot:
            pl, arm = robot.platform, robot.arm
            sizes = (robot, pl, arm, (pl.m, self.basis.size), arm.r, pl.n,
                     self.size, self.T / self.steps)
            self._sizes_kept = sizes
        return sizes

    def _integrate(self, p, derivatives):
        """:meth:`evaluate` on a float vector the caller owns, unchecked."""
        _, pl, arm, shape, r, n, size, h = self._sizes()
        nu = self._nu
        lam = p[:nu].reshape(shape)
        stage = "fields"
        sweep = tape = None
        try:
            if derivatives and self._adjoint:
                q, tape, held = self._kernel.rk4_sparse_tape(
                    pl.params, self._q0k, lam, self._phi, h)
                if not held:   # the pattern did not hold: go forward
                    tape = None
            if derivatives and tape is None:
                q, S = self._kernel.rk4_sensitivities(pl.params, self._q0k,
                                                      lam, self._phi, h)
            elif derivatives:
                S = None
            else:
                q = self._kernel.rk4_states(pl.params, self._q0k, lam,
                                            self._phi, h)
                S = None
            qT, x = q[-1], p[nu:]
            y = np.empty(r)
            stage = "k"
            J = None
            fused = arm.end_point if derivatives else None
            if fused is not None:   # a mounted Arm: its chain once
                C, J = np.empty((r, n)), np.empty((r, size))
                fused(qT, x, arm.params, y, C, J[:, nu:])
            else:
                arm.k(qT, x, arm.params, y)
            if derivatives:
                if fused is None:
                    C, J = np.empty((r, n)), np.empty((r, size))
                    stage = "k_q"
                    arm.k_q(qT, x, arm.params, C)
                    stage = "k_x"
                    arm.k_x(qT, x, arm.params, J[:, nu:])
                if tape is None:
                    np.matmul(C, S, out=J[:, :nu])
                else:   # G = C(T) S(T) by the backward sweep
                    J[:, :nu] = self._kernel.rk4_sparse_costates(
                        tape, self._phi, h, C[None])
                    sweep = _SensitivitySweep(self._kernel, tape, self._phi,
                                              h, n)
        except ArithmeticError as exc:
            raise ModelError(stage, exc) from exc
        return Evaluation(p, q, x, y, S, J, self.robot, sweep)

    def checked(self):
        """A copy whose user model functions run as checked Python (debug).

        See :mod:`mobman.guard`: every call of the user's ``fields``,
        ``k``, ``k_q``, ``k_x`` is made as plain Python with bounds checks
        and a check that every output entry is written; mobman's own
        functions stay compiled. Used by ``plan(..., check=True)``.
        """
        from .guard import CheckedKernel, CheckedRobot, trusted
        twin = copy.copy(self)
        twin.robot = CheckedRobot(self.robot)
        twin._adjoint = False   # checked runs take the forward route
        if not trusted(self.robot.platform.fields):
            twin._kernel = CheckedKernel(self.robot.platform)
        twin.__dict__.pop("_sizes_kept", None)
        twin._memo = _Memo()
        return twin

    def forget(self):
        """Drop the kept evaluation (the next one integrates afresh)."""
        self._memo.key = self._memo.value = None

    def trajectory(self, p):
        """Platform and end-effector motion over [0, T] at configuration `p`.

        Returns
        -------
        pandas.DataFrame
            Columns ``t``, the posture coordinates and the outputs (the
            end-effector path with the joints held at x), one row per RK4
            grid point.
        """
        ev = self.evaluate(p, derivatives=False)
        q, x = ev.q, ev.x
        arm = self.robot.arm
        y = np.array([arm.value(qk, x) for qk in q])
        t = np.linspace(0.0, self.T, self.steps + 1)
        data = {"t": t}
        data.update({s: q[:, i] for i, s in enumerate(self.robot.platform.states)})
        data.update({s: y[:, i] for i, s in enumerate(arm.outputs)})
        return pd.DataFrame(data)

    def node_gradient(self, p, weights):
        """(trajectory, G): one adjoint sweep of a running cost on the nodes.

        G = sum_k W[k] dq_k/dlam, the exact derivative of the RK4 nodes
        q_0 .. q_steps of the computed motion, from one forward pass that
        keeps the tape (``rk4_tape``) and one backward sweep
        (``rk4_costates``) of ``mobman/kernel_template.py``; no
        sensitivities (5) are formed. It counts as one Jacobian evaluation
        (:attr:`njev`) and leaves the kept evaluation alone.

        Parameters
        ----------
        p : array_like, shape (size,)
            Endogenous configuration.
        weights : array_like or callable
            W of shape (steps + 1, r, n), or a function of the node
            postures (steps + 1, n) returning it (weights that depend on
            the motion, such as a barrier's gradient).

        Returns
        -------
        trajectory : ndarray, shape (steps + 1, n)
            The postures at the nodes (those of :meth:`evaluate`, bit for
            bit).
        G : ndarray, shape (r, m nb)
            The weighted derivatives along the control coefficients (the
            joints x do not move the platform).
        """
        p = self.check(p)
        _, pl, _, shape, _, n, _, h = self._sizes()
        lam = np.ascontiguousarray(p[:self._nu].reshape(shape))
        try:
            traj, As, Bts = self._kernel.rk4_tape(pl.params, self._q0k, lam,
                                                  self._phi, h)
        except ArithmeticError as exc:
            raise ModelError("fields", exc) from exc
        W = weights(traj) if callable(weights) else weights
        W = np.ascontiguousarray(W, dtype=float)
        if W.ndim != 3 or W.shape[0] not in (1, traj.shape[0]) \
                or W.shape[2] != n:
            raise ValueError(f"weights must have shape ({traj.shape[0]}, r, "
                             f"{n}), got {W.shape}")
        self._memo.njev += 1
        return traj, self._kernel.rk4_costates(As, Bts, self._phi, h, W)

    def final_posture(self, p):
        """The platform posture q(T) = phi_{q0,T}(u), eq. (3)."""
        return self.evaluate(p, derivatives=False).qT

    # --- the kinematics and its Jacobians -------------------------------
    def output(self, p):
        """End-effector position K(u, x) = k(q(T), x), eq. (3) (a copy)."""
        return self.evaluate(p, derivatives=False).y.copy()

    def extended_output(self, p):
        """Extended kinematics (K, h(q(T), x)), eq. (18)."""
        ext = extension_of(self.robot)
        ev = self.evaluate(p, derivatives=False)
        return np.concatenate([ev.y, ext.value(ev.qT, ev.x)])

    def jacobian(self, p):
        """Analytic Jacobian J(u, x), eq. (8), shape (r, size).

        Columns are the derivatives of :meth:`output` along the
        coordinates of `p`: C(T) times the sensitivities of q(T) (the
        integral term of (8)) for the control coefficients, D(T) for the
        joints. The array is read-only (it is the kept evaluation's).
        """
        return self.evaluate(p).J

    def extended_jacobian(self, p):
        """Extended Jacobian (19): the Jacobian of :meth:`extended_output`."""
        extension_of(self.robot)
        return self.evaluate(p).extended_jacobian()

    def mobility_matrix(self, p):
        """Mobility matrix M on the truncated space, eq. (11): S S^T."""
        S = self.evaluate(p).S
        return S @ S.T

    def dexterity_matrix(self, p):
        """Dexterity matrix (11) on the truncated space: J J^T."""
        return self.evaluate(p).dexterity_matrix

    def dexterity(self, p):
        """Dexterity sqrt(det D), eq. (12), on the truncated space."""
        return self.evaluate(p).dexterity
    def pinv(self, p, threshold=jac.SINGULAR_THRESHOLD):
        """Jacobian pseudoinverse J#, eq. (10), shape (size, r)."""
        return jac.pseudoinverse(self.jacobian(p), p, threshold)

    def extended_pinv(self, p, threshold=jac.SINGULAR_THRESHOLD):
        """Extended Jacobian pseudoinverse J^E#, eq. (23), shape (size, r)."""
        r = self.robot.arm.r
        return jac.extended_pseudoinverse(self.extended_jacobian(p), r, p,
                                          threshold)

    def nullspace_projector(self, p, threshold=jac.SINGULAR_THRESHOLD):
        """Projection I - J# J onto Ker J, eq. (14)."""
        return jac.nullspace_projector(self.jacobian(p), p, threshold)

    def adjoint(self, p):
        """Adjoint Jacobian J*, eq. (28), shape (size, r)."""
        return jac.adjoint(self.jacobian(p))
