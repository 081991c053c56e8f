"""The theta-flow of one planning problem: evaluation, counters, history.

A :class:`ThetaFlow` is the right-hand side of

    dp/dtheta = -gamma G(p) e + nu(p),    e = K(p) - y_d,            (17)

for one kinematics, goal, gain (:mod:`mobman.gains`) and gamma. It owns
the evaluation at a point (one integration gives e and J; G, the
null-space move nu (16) and the dexterity (12) are derived from it on
demand, and the last point is kept), the counters of integrations, the
check that every value is finite, and the history of accepted points.
The steppers of :mod:`mobman.steppers` see the problem only through it.

A value that is not finite ends the run: the flow raises
:class:`FlowStop` with status :attr:`Status.NON_FINITE` and a message
naming where the value came from, and the stepper turns it into its
status.

Every value comes from :meth:`mobman.EndogenousKinematics.evaluate` on
the flow's own session of the kinematics
(:meth:`~mobman.EndogenousKinematics.session`): its memo and counters
are the run's, and the caller's kinematics is left alone.
"""

import functools
import math

import numpy as np
import pandas as pd

from .frozen import all_finite, equal
from .status import MESSAGES, Status

__all__ = ["ThetaFlow", "FlowPoint", "FlowStop", "MESSAGES", "Status", "norm"]

#: Status of a run that met a non-finite value, or spent its evaluations
#: (aliases of the :class:`~mobman.Status` members).
NON_FINITE, MAX_EVALUATIONS = Status.NON_FINITE, Status.MAX_EVALUATIONS


def norm(v):
    """The Euclidean norm ``math.sqrt(v @ v)`` of the error vector `v`.

    One expression for ||e|| at a point (:class:`FlowPoint`), for the
    exponential stepper's deviation and for the crossing search of the
    exponential and the SciPy steppers (Euler's does none);
    the compiled plan loop writes the same (``mobman/loop_template.py``), so
    that both paths give the same bits."""
    return math.sqrt(v @ v)


class FlowStop(Exception):
    """A run cannot go on: `status` (a :class:`~mobman.Status`) and `message`."""

    def __init__(self, status, message):
        super().__init__(message)
        self.status, self.message = Status(status), message


def _finite(a):
    return all_finite(a) if a.dtype == np.float64 else bool(np.isfinite(a).all())


class FlowPoint:
    """The flow at one configuration: p, e, J and what derives from them.

    ``p``, ``e`` (= K(p) - y_d), ``err`` (= ||e||), ``J`` (eq. (8)) and
    ``kin`` are set on creation; ``G`` (the gain), ``move`` (the
    null-space move nu of (16), or None), ``velocity`` (dp/dtheta) and
    ``dexterity`` (12) are computed when first read. Arrays are read-only.
    """

    __slots__ = ("flow", "p", "e", "err", "J", "kin", "_ev", "_G", "_move",
                 "_velocity", "_dexterity")

    def __init__(self, flow, ev):
        self.flow, self._ev, self.kin = flow, ev, flow.kin
        self.p, self.J = ev.p, ev.J
        self.e = ev.y - flow.yd
        self.err = norm(self.e)
        self._G = self._move = self._velocity = self._dexterity = None

    @property
    def G(self):
        """The gain G(p), shape (size, r)."""
        if self._G is None:
            G = np.asarray(self.flow.gain.matrix(self), dtype=float)
            want = (self.p.size, self.e.size)
            if G.shape != want:
                gain = self.flow.gain
                raise ValueError(f"the gain {type(gain).__name__} "
                                 f"(algorithm {gain.name!r}) must return a "
                                 f"matrix of shape {want} (size, r), got "
                                 f"{G.shape}")
            self.flow._check(G, "gain G (the algorithm)")
            G.flags.writeable = False
            self._G = G
        return self._G

    @property
    def move(self):
        """The null-space move nu of (16), not scaled by gamma, or None."""
        if self._move is None:
            # the term may evaluate the model (the dexterity gradient does):
            # on the run's session, so those Jacobians are the run's
            nu = self.flow.gain.move(self, self.G)
            if nu is None:
                nu = False
            else:
                nu = np.asarray(nu, dtype=float)
                if nu.shape != self.p.shape:
                    raise ValueError(
                        f"the move of the gain {type(self.flow.gain).__name__}"
                        f" must have shape {self.p.shape}, got {nu.shape}")
                self.flow._check(nu, "null-space term (16)")
            self._move = nu
        return None if self._move is False else self._move

    @property
    def velocity(self):
        """dp/dtheta = -gamma G e + nu, eq. (17) (and (16))."""
        if self._velocity is None:
            v = -self.flow.gamma * (self.G @ self.e)
            if self.move is not None:
                v = v + self.move
            self._velocity = v
        return self._velocity

    @property
    def dexterity(self):
        """Dexterity (12) at p."""
        if self._dexterity is None:
            self._dexterity = self._ev.dexterity
        return self._dexterity

    @property
    def evaluation(self):
        """The :class:`~mobman.kinematics.Evaluation` at p."""
        return self._ev

    def extended_jacobian(self):
        """Extended Jacobian (19) at p (the evaluation's, built once)."""
        return self._ev.extended_jacobian()


class ThetaFlow:
    """The theta-flow (17) of one problem, seen by the steppers.

    The counters of the run are :attr:`njev` and :attr:`nfev`.

    Parameters
    ----------
    kin : EndogenousKinematics
        Evaluated through :meth:`mobman.EndogenousKinematics.evaluate`
        on a :meth:`~mobman.EndogenousKinematics.session` of it (``flow.kin``), which
        leaves its own memo and counters alone.
    yd : ndarray, shape (r,)
        Goal.
    gain : mobman.gains.Gain
        The algorithm.
    gamma : float
        Gain gamma > 0 of the task term.
    max_evaluations : int
        Integrations with sensitivities allowed; one more raises
        :class:`FlowStop` (status :data:`MAX_EVALUATIONS`).
    """

    def __init__(self, kin, yd, gain, gamma, max_evaluations):
        self.kin, self.yd, self.gain, self.gamma = (kin.session(), yd, gain,
                                                    gamma)
        self.max_evaluations = max_evaluations
        self._last = None        # the last FlowPoint
        self._rows = []
        self._block = None       # rows of the compiled loop, before _rows

    # --- evaluation ------------------------------------------------------
    def _check(self, a, source):
        if not _finite(a):
            raise FlowStop(NON_FINITE, f", from the {source}")

    @property
    def njev(self):
        """Integrations with sensitivities (Jacobian evaluations) of the run
        so far, the null-space term's included (the session's counter)."""
        return self.kin.njev

    @property
    def nfev(self):
        """State-only integrations (outputs) of the run so far."""
        return self.kin.nfev

    def _integrate(self, p, derivatives):
        if not _finite(p):
            raise FlowStop(NON_FINITE, ", from the step (the configuration p "
                           "left the floating-point range)")
        if derivatives and self.njev >= self.max_evaluations:
            raise FlowStop(MAX_EVALUATIONS, f" ({self.max_evaluations} "
                           "Jacobians)")
        ev = self.kin.evaluate(p, derivatives)
        if not (all_finite(ev.y) and (not derivatives or all_finite(ev.J))):
            self._source(ev)
        return ev

    def _source(self, ev):
        """Raise FlowStop naming where a non-finite value came from."""
        if not (_finite(ev.qT) and (ev.S is None or _finite(ev.S))):
            where = "model's fields (the platform's motion)"
        elif not _finite(ev.y):
            where = "model's output (the task map k)"
        else:
            where = "model's derivatives (the task map's k_q, k_x)"
        raise FlowStop(NON_FINITE, f", from the {where}")

    def _kept(self, p):
        """Whether the last point is at `p` (equal floats, as array_equal)."""
        last = self._last
        if last is None or p is last.p:
            return last is not None
        if not (isinstance(p, np.ndarray) and p.shape == last.p.shape):
            return False
        if p.dtype == np.float64:
            return equal(p, last.p)
        return bool((p == last.p).all())

    def at(self, p):
        """The :class:`FlowPoint` at `p` (one integration, kept)."""
        if self._kept(p):
            return self._last
        self._last = FlowPoint(self, self._integrate(
            np.array(p, dtype=float), True))
        return self._last

    def keep(self, point):
        """Keep `point` (a FlowPoint of this flow computed outside
        :meth:`at`, by :mod:`mobman.compiled_loop`) as the last; returns it."""
        self._last = point
        return point

    def error(self, p):
        """e = K(p) - y_d: a state-only integration unless `p` is kept."""
        if self._kept(p):
            return self._last.e
        return self._integrate(np.array(p, dtype=float), False).y - self.yd

    def rhs(self, theta, p):
        """dp/dtheta at `p`, eq. (17): the right-hand side for scipy."""
        return self.at(p).velocity

    # --- history ---------------------------------------------------------
    def record(self, theta, point):
        """Append the accepted `point` at `theta` to the history."""
        self._rows.append(((theta, point.err, point.dexterity), point.e,
                           point.p))

    def take_rows(self, block):
        """The first rows of the history, as one array (theta, error,
        dexterity, e, p per row): those the compiled loop recorded
        (:mod:`mobman.compiled_loop`), before any :meth:`record`."""
        if self._rows or self._block is not None:
            raise RuntimeError("take_rows() comes before any other row")
        if len(block):
            block.flags.writeable = False
            self._block = block

    def _last_block_row(self):
        row, r = self._block[-1], len(self.yd)
        return (float(row[0]), float(row[1]), float(row[2])), row[3 + r:]

    @property
    def last_row(self):
        """(theta, error, dexterity) of the last accepted point."""
        if not self._rows and self._block is not None:
            return self._last_block_row()[0]
        return self._rows[-1][0]

    def final(self, p0):
        """(theta, error, p) of the last row of :meth:`history` (p a copy)."""
        if self._rows:
            (theta, err, _), _, p = self._rows[-1]
        elif self._block is not None:
            (theta, err, _), p = self._last_block_row()
        else:
            return 0.0, math.nan, np.array(p0, dtype=float)
        return float(theta), float(err), np.array(p, dtype=float)

    def history(self, p0):
        """The accepted points as a DataFrame (see PlanResult.history).

        If not even the start `p0` could be evaluated, one row of p0 with
        NaN error, dexterity and e.
        """
        kin, rows = self.kin, self._rows
        if rows:
            data = np.hstack([np.array([r[0] for r in rows]),
                              np.array([r[1] for r in rows]),
                              np.array([r[2] for r in rows])])
            if self._block is not None:
                data = np.vstack([self._block, data])
        elif self._block is not None:
            data = self._block.copy()
        else:
            data = np.hstack([np.full((1, 3 + len(self.yd)), np.nan),
                              p0[None, :]])
            data[0, 0] = 0.0
        return pd.DataFrame(data, columns=_columns(len(self.yd),
                                                   tuple(kin.names)))


@functools.lru_cache(maxsize=64)
def _columns(r, names):
    """The history's column index (an immutable pandas Index, shared)."""
    return pd.Index(["theta", "error", "dexterity",
                     *[f"e{i + 1}" for i in range(r)], *names])
