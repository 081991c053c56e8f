"""The exponential stepper's frozen flow for the built-in gains, compiled.

Each step of :class:`mobman.steppers.Exponential` freezes, at the point p,
the gain G (15) or (29), the matrix M = J G of the error equation, its
eigen-decomposition and the dexterity (12). For the built-in gains
``"pinv"`` (without a null-space term), ``"extended"`` and ``"adjoint"``
this module does
all of that in one compiled call, with the same factorisations as the
generic path (QR of J^T for J#, as :func:`mobman.jacobian.pseudoinverse`,
and of the extended Jacobian (19) for J^E#; J J^T for the adjoint's D);
the dexterity is :func:`mobman.jacobian.dexterity`, already compiled
(re-exported here as :func:`dexterity`); every other gain, including subclasses of these, takes the generic path through
``Gain.matrix``. :func:`frozen` is the one entry point.

The compiled functions are cached on disk by numba (``cache=True``) through
:func:`mobman.kernel.guarded_cache`: an unreadable cache file in the
package's ``__pycache__`` is a miss with a warning, never an exception.
"""

import numba
import numpy as np

from .errors import SingularConfigurationError
from .gains import Adjoint, ExtendedPseudoinverse, Pseudoinverse
from .jacobian import SINGULAR_THRESHOLD
from .jacobian import compiled_dexterity as dexterity
from .kernel import guarded_cache

__all__ = ["frozen", "dexterity", "all_finite", "equal"]

try:    # numpy.linalg.eigh without its Python wrapper (M is finite here)
    from numpy.linalg import _umath_linalg

    def _eigh(a):
        return _umath_linalg.eigh_lo(a, signature="d->dd")
except (ImportError, AttributeError):    # pragma: no cover
    _eigh = np.linalg.eigh


def _cached(fn):
    """numba.njit(cache=True), with unreadable cache files a miss."""
    return guarded_cache(numba.njit(cache=True)(fn))


@_cached
def _qr_dexterity(A):
    """Q, R of A^T and |det R|: the factorisation's singularity test."""
    Q, R = np.linalg.qr(A.T)
    d = 1.0
    for i in range(R.shape[0]):
        d *= R[i, i]
    return Q, R, abs(d)


@_cached
def all_finite(a):
    """Whether every entry of `a` is finite (np.isfinite(a).all()), compiled."""
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


@_cached
def equal(a, b):
    """Whether float arrays of one shape are equal entry by entry, compiled.

    As ``(a == b).all()``: NaN equals nothing.
    """
    fa, fb = a.ravel(), b.ravel()
    for i in range(fa.size):
        if not fa[i] == fb[i]:
            return False
    return True


@numba.njit(inline="always")
def _with_symmetric(G, M, d):
    """(G, M, (M + M^T) / 2, whether G is finite, d): what :func:`frozen`
    reads, from one compiled call (elementwise, so the bits of NumPy's
    0.5 * (M + M.T))."""
    return G, M, 0.5 * (M + M.T), all_finite(G), d


@_cached
def _pinv_frozen(J):
    """(G = J#, M = J G, sym(M), G finite, |det R|) from a QR of J^T."""
    Q, R, d = _qr_dexterity(J)
    r = J.shape[0]
    if not d >= SINGULAR_THRESHOLD:
        return _with_symmetric(J.T.copy(), np.zeros((r, r)), d)
    G = np.linalg.solve(R, np.ascontiguousarray(Q.T)).T.copy()
    return _with_symmetric(G, J @ G, d)


@_cached
def _extended_frozen(J, J_ext):
    """(G = J^E#, M = J G, sym(M), G finite, |det R| of the extended
    Jacobian (19))."""
    Q, R, d = _qr_dexterity(J_ext)
    r = J.shape[0]
    if not d >= SINGULAR_THRESHOLD:
        return _with_symmetric(J.T.copy(), np.zeros((r, r)), d)
    G = np.linalg.solve(R, np.ascontiguousarray(Q.T)).T[:, :r].copy()
    return _with_symmetric(G, J @ G, d)


@_cached
def _adjoint_frozen(J):
    """(G = J^T, M = D = J J^T (11), sym(M), G finite, 1)."""
    G = J.T.copy()
    return _with_symmetric(G, J @ G, 1.0)


def frozen(point):
    """The frozen flow at a FlowPoint from the compiled path, or None.

    Returns (M, lam, V, V^T e) and sets the point's gain, for
    a gain that is exactly :class:`~mobman.gains.Pseudoinverse` without a
    null-space term, :class:`~mobman.gains.ExtendedPseudoinverse` or
    :class:`~mobman.gains.Adjoint`; None for
    any other gain (the caller then takes the generic path). A singular
    configuration raises :class:`~mobman.SingularConfigurationError` as
    the pseudoinverse does.
    """
    gain = point.flow.gain
    kind = type(gain)
    if kind is Pseudoinverse and gain._omega is None:
        G, M, sym, finite, d = _pinv_frozen(point.J)
        if not d >= SINGULAR_THRESHOLD:
            raise SingularConfigurationError(d, SINGULAR_THRESHOLD, point.p,
                                             "dexterity matrix (11)")
    elif kind is Adjoint:
        G, M, sym, finite, _ = _adjoint_frozen(point.J)
    elif kind is ExtendedPseudoinverse and gain._omega is None:
        G, M, sym, finite, d_ext = _extended_frozen(point.J,
                                                    point.extended_jacobian())
        if not d_ext >= SINGULAR_THRESHOLD:
            raise SingularConfigurationError(d_ext, SINGULAR_THRESHOLD,
                                             point.p, "extended dexterity "
                                             "matrix (21)")
    else:
        return None
    if not finite:
        point.flow._check(G, "gain G (the algorithm)")   # raises FlowStop
    # numpy's eigh, as the generic path (LAPACK builds differ in the last
    # bits, and M = J J# is nearly I, whose eigenvectors are ill-posed)
    lam, V = _eigh(sym)
    ve = V.T @ point.e
    G.flags.writeable = False
    point._G, point._move = G, False
    # the dexterity (12) of the history is the evaluation's (one
    # implementation, mobman.jacobian.dexterity), not |det R| of the QR
    return M, lam, V, ve
