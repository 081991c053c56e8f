"""Linear algebra of the analytic Jacobian: equations (10)-(14), (20)-(23), (28).

These functions take a Jacobian *matrix* in coefficient coordinates. On the
truncated control space the basis is orthonormal, so the inner product (2)
is the Euclidean one, the adjoint J* of (28) is the transpose, and the
dexterity matrix (11) restricted to that space is J J^T.
"""

import numba
import numpy as np

from .errors import SingularConfigurationError
from .kernel import guarded_cache

__all__ = ["SINGULAR_THRESHOLD", "dexterity_matrix", "dexterity",
           "pseudoinverse", "pseudoinverse_and_dexterity",
           "extended_pseudoinverse", "nullspace_projector",
           "adjoint"]

#: Dexterity (12) below which a configuration is treated as singular.
SINGULAR_THRESHOLD = 1e-8


def dexterity_matrix(J):
    """Dexterity matrix J J^T, eq. (11) on the truncated space."""
    J = np.asarray(J, dtype=float)
    return J @ J.T


@guarded_cache
@numba.njit(cache=True)
def compiled_dexterity(J):
    """:func:`dexterity` on a float64 matrix, compiled (the same bits).

    numba's ``det`` and matrix product call the same LAPACK/BLAS routines
    as NumPy's; ``tests/test_problem.py`` checks the bits against
    ``np.sqrt(max(np.linalg.det(J @ J.T), 0))``.
    """
    return np.sqrt(max(np.linalg.det(J @ J.T), 0.0))


def dexterity(J):
    """Dexterity sqrt(det(J J^T)), eq. (12): the one implementation.

    Every dexterity that mobman reports (a run's history, the atlas, the
    evaluations) is this function's value.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"J must be a matrix, got shape {J.shape}")
    return float(compiled_dexterity(J))


def _right_inverse(J, p, threshold, what):
    """(J^T (J J^T)^-1, dexterity) through a QR factorisation of J^T.

    With J^T = Q R, J J^T = R^T R, so J# = Q R^-T and the dexterity (12) is
    |det R|; the factorisation keeps the error at cond(J), not cond(J)^2.
    Raises SingularConfigurationError below `threshold` (or at NaN).
    """
    J = np.asarray(J, dtype=float)
    Q, R = np.linalg.qr(J.T)
    d = float(np.abs(np.prod(np.diag(R))))
    if not d >= threshold:  # also catches NaN
        raise SingularConfigurationError(d, threshold, p, what)
    return np.linalg.solve(R, Q.T).T, d


def pseudoinverse(J, p=None, threshold=SINGULAR_THRESHOLD):
    """Right pseudoinverse J^T (J J^T)^-1, eq. (10).

    Parameters
    ----------
    J : ndarray, shape (r, N)
        Jacobian in coefficient coordinates.
    p : ndarray, optional
        The configuration, only for the error message.
    threshold : float
        Dexterity (12) below which the configuration counts as singular.

    Raises
    ------
    SingularConfigurationError
        If the dexterity is below `threshold`.
    """
    return _right_inverse(J, p, threshold, "dexterity matrix (11)")[0]


def pseudoinverse_and_dexterity(J, p=None, threshold=SINGULAR_THRESHOLD):
    """(J#, dexterity (12)) from one factorisation; see :func:`pseudoinverse`."""
    return _right_inverse(J, p, threshold, "dexterity matrix (11)")


def extended_pseudoinverse(J_ext, r, p=None, threshold=SINGULAR_THRESHOLD):
    """Extended Jacobian pseudoinverse J^E#, eqs. (22)-(23).

    The first `r` columns of the pseudoinverse (20) of the extended
    Jacobian (19): J^E# eta = J_ext# (eta, 0).
    """
    return _right_inverse(J_ext, p, threshold,
                          "extended dexterity matrix (21)")[0][:, :r]


def nullspace_projector(J, p=None, threshold=SINGULAR_THRESHOLD):
    """Projection I - J# J onto Ker J, eq. (14)."""
    J = np.asarray(J, dtype=float)
    return np.eye(J.shape[1]) - pseudoinverse(J, p, threshold) @ J


def adjoint(J):
    """Adjoint Jacobian J*, eqs. (27)-(28): the transpose in coefficients."""
    return np.asarray(J, dtype=float).T
