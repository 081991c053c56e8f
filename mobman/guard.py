"""Checked calls of user model functions (the guard of :mod:`mobman.model`).

numba compiles array indexing without bounds checks, so a user's model
function that writes one element past an output array corrupts memory:
the interpreter crashes, or a run "converges" on garbage. :func:`guard`
calls such a function once as plain Python on NumPy arrays, which raise
on any index outside them, with its outputs filled first with NaN and then
with a sentinel (an entry equal to the fill value in both calls was never
written), then once compiled, and compares the two. Every failure is a
ValueError naming the function.
"""

import numpy as np

from .errors import one_line as _one_line

__all__ = ["guard", "trusted"]

#: Fill value that marks an output entry the function did not write.
_SENTINEL = -1.2345678901234567e300


def trusted(fn):
    """True for mobman's own model functions, which skip :func:`guard`."""
    module = getattr(getattr(fn, "py_func", fn), "__module__", None) or ""
    return module.split(".")[0] == __name__.split(".")[0]


def guard(fn, name, inputs, shapes, finite=False):
    """Call a model function once in checked mode; ValueError naming it.

    Parameters
    ----------
    fn : numba dispatcher
        The compiled function; its ``py_func`` is the Python one.
    name : str
        Its name for messages (``"fields"``, ``"k"``, ...).
    inputs : tuple of ndarray
        The leading arguments, e.g. ``(q, u, c)``.
    shapes : tuple of tuple
        Shapes of the output arrays that follow them.
    finite : bool
        Also require finite outputs (at the start posture).

    Returns
    -------
    list of ndarray or None
        The outputs of the compiled call; None when, with `finite` False,
        the Python call raised an ArithmeticError (a model singular at the
        check point is checked again at the start posture).
    """
    py = getattr(fn, "py_func", fn)
    runs = []
    for fill in (np.nan, _SENTINEL):
        outs = [np.full(shape, fill) for shape in shapes]
        try:
            with np.errstate(all="ignore"):
                py(*[np.array(a) for a in inputs], *outs)
        except ArithmeticError as exc:
            if not finite:   # singular at the generic check point: see q0
                return None
            raise ValueError(f"{name} fails at the start configuration "
                             f"({_one_line(exc)})") from None
        except IndexError as exc:
            raise ValueError(f"{name} writes outside its output arrays of "
                             f"shapes {list(shapes)} ({exc})") from None
        except Exception as exc:
            raise ValueError(f"{name} failed on its check call with outputs "
                             f"of shapes {list(shapes)} ({_one_line(exc)})") from None
        runs.append(outs)
    for a, b, shape in zip(*runs, shapes):
        unwritten = np.argwhere(np.isnan(a) & (b == _SENTINEL))
        if unwritten.size:
            raise ValueError(f"{name} leaves entries of its {shape} output "
                             f"unwritten, e.g. {tuple(unwritten[0].tolist())}")
    outs = [np.full(shape, np.nan) for shape in shapes]
    try:
        fn(*[np.array(a) for a in inputs], *outs)
    except ArithmeticError as exc:   # numba raises on a float division by 0
        if not finite:
            return None
        raise ValueError(f"{name} fails at the start configuration "
                         f"({_one_line(exc)})") from None
    except Exception as exc:
        raise ValueError(f"{name} fails compiled with numba "
                         f"({_one_line(exc)})") from None
    for a, b in zip(runs[0], outs):
        if not np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True):
            raise ValueError(f"{name} gives different results compiled "
                             "and as Python: does it write outside its arrays?")
    if finite:
        for out in outs:
            if not np.all(np.isfinite(out)):
                raise ValueError(f"{name} gives non-finite values at the "
                                 f"start configuration: {out.tolist()}")
    return outs
