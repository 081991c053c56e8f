"""Errors raised by mobman, and the argument checks that raise them."""

import numpy as np

__all__ = ["SingularConfigurationError", "CacheWarning", "check_vector",
           "check_positive", "check_choice", "one_line"]


class CacheWarning(UserWarning):
    """A cached kernel or table could not be used or written.

    The cache is treated as a miss (the result is recomputed) or, when it
    cannot be written, the computed result is returned unsaved.
    """


class SingularConfigurationError(ArithmeticError):
    """The Jacobian is not onto: the dexterity matrix (11) is singular.

    Raised by the pseudoinverses (10) and (23) at a configuration whose
    dexterity (12) is below the regularity threshold.

    Attributes
    ----------
    dexterity : float
        Dexterity ``sqrt(det D)`` at the configuration, eq. (12).
    threshold : float
        The threshold it fell below.
    p : ndarray
        The endogenous configuration (coefficient vector).
    """

    def __init__(self, dexterity, threshold, p, what="dexterity matrix"):
        self.dexterity = float(dexterity)
        self.threshold = float(threshold)
        self.p = np.array(p, dtype=float)
        super().__init__(
            f"singular configuration: {what} is not positive definite "
            f"(dexterity {self.dexterity:.3e} < threshold {self.threshold:.1e})")


def check_vector(value, name, size=None, ndim=1):
    """Return `value` as a finite float array, or raise ValueError.

    Parameters
    ----------
    value : array_like
        The argument to check.
    name : str
        Its name, used in the error message.
    size : int or tuple of int, optional
        Expected length (``ndim=1``) or shape.
    ndim : int
        Expected number of dimensions.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, "
                         f"got {type(value).__name__}") from None
    shape = (size,) if isinstance(size, (int, np.integer)) else size
    if arr.ndim != ndim or (shape is not None and arr.shape != tuple(shape)):
        want = f"shape {tuple(shape)}" if shape is not None else f"{ndim}-d"
        raise ValueError(f"{name} must have {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    return arr


def check_positive(value, name, strict=True, integer=False):
    """Return `value` as a float (or int) that is > 0 (>= 0), or raise."""
    kind = "an integer" if integer else "a number"
    try:
        ok_type = not isinstance(value, (bool, np.bool_))
        num = int(value) if integer else float(value)
        ok_type = ok_type and (not integer or num == value)
    except (TypeError, ValueError):
        ok_type = False
    if not ok_type or not np.isfinite(num):
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    if (strict and num <= 0) or (not strict and num < 0):
        bound = "> 0" if strict else ">= 0"
        raise ValueError(f"{name} must be {bound}, got {value!r}")
    return num


def check_choice(value, name, choices):
    """Return `value` if it is one of `choices`, else raise ValueError."""
    if value not in choices:
        valid = ", ".join(repr(c) for c in choices)
        raise ValueError(f"unknown {name} {value!r}; expected one of {valid}")
    return value


def one_line(exc):
    """``"Type: first line of the message"`` of an exception, for warnings.

    numba's errors start with the failing compiler stage; the line after
    it says what went wrong, so that one is used.
    """
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if lines and lines[0].startswith("Failed in") and len(lines) > 1:
        lines = lines[1:]
    return f"{type(exc).__name__}: {lines[0] if lines else ''}"
