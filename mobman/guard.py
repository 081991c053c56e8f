"""Checked calls of user model functions (the guard of :mod:`mobman.model`).

numba compiles array indexing without bounds checks, so a user's model
function that writes one element past an output array corrupts memory:
the interpreter crashes, or a run "converges" on garbage. :func:`guard`
calls such a function as plain Python on NumPy arrays, which raise on any
index outside them, with its inputs read-only and its outputs filled first
with NaN and then with a sentinel (an entry equal to the fill value in both
calls was never written), then once compiled, and compares the two. Every
failure is a ValueError naming the function.

A fault may show at some inputs only (a branch on the sign of a control),
so the models are checked at several seeded points, :func:`check_points`:
both signs of every control and a spread of postures and joints. This is
the one place that draws the check points and runs the checks of a model
function (:func:`guard_points`), and the derivatives' checks: A of
``fields``, ``k_q`` and ``k_x`` against central differences
(:func:`check_fields_derivative`, :func:`check_map_derivatives`; tolerance
:data:`DERIVATIVE_RTOL`).

The debug mode (:func:`check_mode`: ``plan(..., check=True)`` or the
environment variable ``MOBMAN_CHECK_MODELS=all``) goes further: during a
run, every call of a user's model function is made as checked Python
(:func:`checked_call`), the platform integrated by :class:`CheckedKernel`
(the RK4 of ``mobman/kernel_template.py``, in NumPy).
"""

import os

import numpy as np

from .errors import one_line as _one_line

__all__ = ["guard", "guard_points", "check_points", "trusted", "check_mode",
           "derivative_points", "central_differences", "compare_derivative",
           "check_fields_derivative", "check_map_derivatives",
           "DERIVATIVE_RTOL", "FD_STEP",
           "checked_call", "CheckedKernel", "CHECK_POINTS", "CHECK_SEED",
           "CHECK_VARIABLE"]

#: Fill value that marks an output entry the function did not write.
_SENTINEL = -1.2345678901234567e300
#: Number of points at which a user's model function is checked.
CHECK_POINTS = 8
#: Seed of the generator that draws the check points.
CHECK_SEED = 2002
#: Random check postures and joints lie in [-SPREAD, SPREAD].
SPREAD = np.pi
#: Magnitudes of the random check controls: in this range.
CONTROL_RANGE = (0.5, 2.0)
#: Environment variable of the debug mode: ``all`` checks every call of
#: the user's model functions during a run; ``start`` or unset, only on
#: construction and at the start posture.
CHECK_VARIABLE = "MOBMAN_CHECK_MODELS"
_MODES = {"": False, "start": False, "all": True}


def trusted(fn):
    """True for mobman's own model functions, which skip :func:`guard`."""
    module = getattr(getattr(fn, "py_func", fn), "__module__", None) or ""
    return module.split(".")[0] == __name__.split(".")[0]


def check_mode(check=None):
    """Whether the debug mode is on: `check`, else ``$MOBMAN_CHECK_MODELS``."""
    if check is not None:
        if not isinstance(check, (bool, np.bool_)):
            raise ValueError(f"check must be True, False or None, got {check!r}")
        return bool(check)
    value = os.environ.get(CHECK_VARIABLE, "").strip().lower()
    if value not in _MODES:
        raise ValueError(f"{CHECK_VARIABLE} must be 'all', 'start' or empty, "
                         f"got {value!r}")
    return _MODES[value]


def check_points(sizes, signed=(), count=CHECK_POINTS, seed=CHECK_SEED):
    """Seeded points at which a model function is checked.

    Parameters
    ----------
    sizes : tuple of int
        Sizes of the function's input vectors, e.g. ``(n, m)`` for
        ``fields(q, u, ...)``.
    signed : tuple of int
        Indices of the inputs that are controls: the first point gives
        them +1, the second -1 in every entry.
    count : int
        Number of points (at least 3).

    Returns
    -------
    list of tuple of ndarray
        The first point is 0 for every input that is not a control (the
        construction-time point of earlier versions). The points after the
        first (the first two for controls) are a Latin hypercube: each
        coordinate takes one value in each of as many equal slices of
        [-SPREAD, SPREAD] (controls: of [-2, 2], magnitudes at least
        CONTROL_RANGE[0]), so every coordinate gets both signs and values
        near both ends.
    """
    rng = np.random.default_rng(seed)
    columns = []
    for j, size in enumerate(sizes):
        fixed = 2 if j in signed else 1
        k = count - fixed
        slices = np.array([rng.permutation(k) for _ in range(size)]).T
        unit = (slices + rng.uniform(size=(k, size))) / k      # in (0, 1)
        if j in signed:
            lo, hi = CONTROL_RANGE
            mag = lo + (hi - lo) * np.abs(2 * unit - 1)
            rows = np.vstack([np.ones(size), -np.ones(size),
                              np.where(unit < 0.5, -mag, mag)])
        else:
            rows = np.vstack([np.zeros(size), SPREAD * (2 * unit - 1)])
        columns.append(rows)
    return [tuple(col[i].copy() for col in columns) for i in range(count)]


def _readonly(a):
    v = np.array(a, dtype=float)
    v.flags.writeable = False
    return v


def _read_only_victim(py, inputs, outs, names):
    """The name of the input that `py` writes into (it raised 'read-only')."""
    for i, name in enumerate(names):
        args = [np.array(a, dtype=float) for a in inputs]
        args[i] = _readonly(args[i])
        try:
            with np.errstate(all="ignore"):
                py(*args, *[np.array(o) for o in outs])
        except ValueError as exc:
            if "read-only" in str(exc):
                return name
        except Exception:   # noqa: BLE001 - only the read-only one matters
            pass
    return "its inputs"


def _read_only_error(name, py, inputs, outs, names):
    victim = _read_only_victim(py, inputs, outs, names)
    what = ("the parameter vector c" if victim == "c"
            else f"its input {victim}")
    return ValueError(f"{name} writes into {what}, which is read-only: "
                      "model functions may write only into their output "
                      "arrays")


def guard(fn, name, inputs, shapes, finite=False, names=None):
    """Call a model function once in checked mode; ValueError naming it.

    Parameters
    ----------
    fn : numba dispatcher or callable
        The function: compiled (its ``py_func`` is the Python one, and the
        two results are compared) or plain Python (a task map).
    name : str
        Its name for messages (``"fields"``, ``"k"``, ...).
    inputs : tuple of ndarray
        The leading arguments, e.g. ``(q, u, c)``; read-only in the call.
    shapes : tuple of tuple
        Shapes of the output arrays that follow them.
    finite : bool
        Also require finite outputs (at the start posture).
    names : tuple of str, optional
        Names of the inputs, for messages (default ``q, u/x, c``).

    Returns
    -------
    list of ndarray or None
        The outputs of the compiled call; None when, with `finite` False,
        the Python call raised an ArithmeticError (a model singular at the
        check point is checked again at the start posture).
    """
    names = names or ("q", "u" if name == "fields" else "x", "c")
    py = getattr(fn, "py_func", fn)
    runs = []
    for fill in (np.nan, _SENTINEL):
        outs = [np.full(shape, fill) for shape in shapes]
        try:
            with np.errstate(all="ignore"):
                py(*[_readonly(a) for a in inputs], *outs)
        except ArithmeticError as exc:
            if not finite:   # singular at the generic check point: see q0
                return None
            raise ValueError(f"{name} fails at the start configuration "
                             f"({_one_line(exc)})") from None
        except IndexError as exc:
            raise ValueError(f"{name} writes outside its output arrays of "
                             f"shapes {list(shapes)} ({exc})") from None
        except ValueError as exc:
            if "read-only" in str(exc):
                raise _read_only_error(name, py, inputs, outs, names) from None
            raise ValueError(f"{name} failed on its check call with outputs "
                             f"of shapes {list(shapes)} ({_one_line(exc)})") from None
        except Exception as exc:
            raise ValueError(f"{name} failed on its check call with outputs "
                             f"of shapes {list(shapes)} ({_one_line(exc)})") from None
        runs.append(outs)
    for a, b, shape in zip(*runs, shapes):
        unwritten = np.argwhere(np.isnan(a) & (b == _SENTINEL))
        if unwritten.size:
            raise ValueError(f"{name} leaves entries of its {shape} output "
                             f"unwritten, e.g. {tuple(unwritten[0].tolist())}")
    if not hasattr(fn, "py_func"):      # plain Python (a task map): done
        if finite:
            for out in runs[0]:
                if not np.all(np.isfinite(out)):
                    raise ValueError(f"{name} gives non-finite values at the "
                                     f"start configuration: {out.tolist()}")
        return runs[0]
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
                         f"({_numba_reason(exc)})") from None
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


def _numba_reason(exc):
    """numba's failure in one line: what failed, and numba's reason.

    A typing error's first line names the operation ("No implementation
    of function ... found for signature:"), the line with ``>>>`` its
    signature, and the innermost ``...Error: ...`` line the reason numba
    gives for it ("cannot safely cast unicode_type to float64"); all three
    are kept.
    """
    import re
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if lines and lines[0].startswith("Failed in") and len(lines) > 1:
        lines = lines[1:]
    head = lines[0] if lines else ""
    parts = [head]
    sig = next((line for line in lines[1:] if line.startswith(">>>")), None)
    if sig:
        parts.append(sig.lstrip("> ").strip())
    reasons = [m.group(1) for line in lines[1:]
               for m in [re.match(r"^[A-Za-z]*Error: (.+)$", line)] if m
               and not m.group(1).startswith("Failed in")]
    if reasons:
        parts[-1] += f"; reason: {reasons[-1]}"
    return f"{type(exc).__name__}: {' '.join(parts)}"


def _where(names, point):
    return ", ".join(f"{n} = {np.round(v, 4).tolist()}"
                     for n, v in zip(names, point))


def guard_points(fn, name, points, params, shapes, names):
    """:func:`guard` at each of `points` (see :func:`check_points`).

    A point where the function raises an ArithmeticError is skipped (the
    model may be singular there); any other failure is a ValueError naming
    the function and the point.
    """
    for point in points:
        try:
            guard(fn, name, (*point, params), shapes, names=(*names, "c"))
        except ValueError as exc:
            raise ValueError(f"{exc} (at {_where(names, point)})") from None


# --- derivatives: A, k_q, k_x against central differences -------------------

#: Relative tolerance of the derivative checks: an entry passes when
#: |central difference - given| <= DERIVATIVE_RTOL (1 + |given| + |value|),
#: with `value` the largest magnitude of the differentiated output entry
#: at the two difference points. The difference's own error is about
#: eps^(2/3) (1e-11) relative to the scale of the function and its third
#: derivative, far below the tolerance; a wrong entry (a flipped sign, a
#: missing term) exceeds it by orders of magnitude.
DERIVATIVE_RTOL = 1e-6
#: Extra seeded random points (beyond :func:`check_points`) at which the
#: derivatives are checked.
DERIVATIVE_POINTS = 3
#: Seed of the generator of those extra points.
DERIVATIVE_SEED = 2016
#: Central-difference step of coordinate z_j: FD_STEP (1 + |z_j|), the
#: step that balances truncation (h^2) and rounding (eps / h) errors
#: (eps^(1/3), about 6.06e-6).
FD_STEP = float(np.finfo(float).eps ** (1.0 / 3.0))


def derivative_points(sizes, signed=()):
    """:func:`check_points` and DERIVATIVE_POINTS more seeded random points."""
    extra = check_points(sizes, signed, count=DERIVATIVE_POINTS + 2,
                         seed=DERIVATIVE_SEED)[2:]
    return check_points(sizes, signed) + extra


def central_differences(f, args, wrt):
    """``d f(*args) / d args[wrt]`` by central differences, with the values.

    Parameters
    ----------
    f : callable
        ``f(*args) -> ndarray (r,)``.
    args : list of ndarray
        The point.
    wrt : int
        Index of the argument to differentiate against.

    Returns
    -------
    fd : ndarray (r, len(args[wrt]))
        The central differences.
    scale : ndarray (r, len(args[wrt]))
        max(|f(z + h e_j)|, |f(z - h e_j)|) per entry (for the tolerance).

    Notes
    -----
    Coordinate z_j moves by h = FD_STEP (1 + |z_j|) each way, and the
    difference is divided by the distance between the two stored points,
    (z_j + h) - (z_j - h), the step actually taken (computed exactly when
    |z_j| >= 3h, else within half an ulp), not by 2h.
    """
    z = np.asarray(args[wrt], dtype=float)
    cols, scales = [], []
    for j in range(z.size):
        h = FD_STEP * (1.0 + abs(z[j]))
        plus, minus = z.copy(), z.copy()
        plus[j] += h
        minus[j] -= h
        width = plus[j] - minus[j]
        a = list(args)
        a[wrt] = plus
        fp = np.asarray(f(*a), dtype=float)
        a[wrt] = minus
        fm = np.asarray(f(*a), dtype=float)
        cols.append((fp - fm) / width)
        scales.append(np.maximum(np.abs(fp), np.abs(fm)))
    return np.array(cols).T.reshape(-1, z.size), np.array(scales).T.reshape(-1, z.size)


def compare_derivative(name, given, fd, scale, rows, cols, where,
                       rtol=DERIVATIVE_RTOL):
    """ValueError naming `name`, the worst entry and the deviation, if any.

    `rows`, `cols` name the output entries and the variables (for the
    message); `where` says at which point (a string).
    """
    given = np.asarray(given, dtype=float)
    bound = rtol * (1.0 + np.abs(given) + scale)
    excess = np.abs(fd - given) / bound
    if not np.all(np.isfinite(fd)):
        return
    i, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
    if excess[i, j] > 1.0:
        raise ValueError(
            f"{name} is wrong in entry [{i}, {j}] (d {rows[i]} / d {cols[j]}): "
            f"given {given[i, j]:.10g}, central differences {fd[i, j]:.10g}, "
            f"deviation {abs(fd[i, j] - given[i, j]):.3e} > tolerance "
            f"{bound[i, j]:.3e} = {rtol:g} (1 + |given| + |value|) at {where}")


def check_fields_derivative(fields, params, states, m, points=None):
    """Compare A of ``fields`` with central differences of G(q)u in q.

    At :func:`derivative_points` (both signs of every control, a spread of
    postures, DERIVATIVE_POINTS random points); a point where `fields`
    raises an ArithmeticError or gives non-finite values is skipped.
    ValueError naming ``fields``, the entry of A and the deviation.
    """
    n = len(states)
    points = points or derivative_points((n, m), signed=(1,))

    def velocity(q, u):
        B, A = np.empty((n, m)), np.empty((n, n))
        fields(q, u, params, B, A)
        return B @ u

    for q, u in points:
        try:
            with np.errstate(all="ignore"):
                B, A = np.empty((n, m)), np.empty((n, n))
                fields(q.copy(), u.copy(), params, B, A)
                fd, scale = central_differences(velocity, [q, u], 0)
        except ArithmeticError:
            continue
        if not (np.isfinite(A).all() and np.isfinite(B).all()):
            continue
        compare_derivative("fields: A = d(G(q)u)/dq", A, fd, scale,
                           [f"(G(q)u)[{s}]" for s in states], states,
                           _where(("q", "u"), (q, u)))


def check_map_derivatives(part, states, points=None, which=("k_q", "k_x")):
    """Compare k_q and k_x of a TaskMap with central differences of k.

    `part` has ``k``, ``k_q``, ``k_x``, ``params``, ``outputs``, ``joints``;
    `which` names the derivatives to check (a derived or trusted one is
    left out by the caller). A point where k raises an ArithmeticError or
    is not finite is skipped. ValueError naming the function, the entry
    and the deviation.
    """
    n, p, r = len(states), len(part.joints), len(part.outputs)
    points = points or derivative_points((n, p))
    c = part.params

    def value(q, x):
        out = np.empty(r)
        part.k(q, x, c, out)
        return out

    for q, x in points:
        where = _where(("q", "x"), (q, x))
        for name in which:
            wrt = 0 if name == "k_q" else 1
            try:
                with np.errstate(all="ignore"):
                    if not np.isfinite(value(q.copy(), x.copy())).all():
                        break
                    given = np.empty((r, (n, p)[wrt]))
                    getattr(part, name)(q.copy(), x.copy(), c, given)
                    fd, scale = central_differences(value, [q, x], wrt)
            except ArithmeticError:
                break
            if not np.isfinite(given).all():
                continue
            compare_derivative(name, given, fd, scale, part.outputs,
                               (states, part.joints)[wrt], where)


# --- the debug mode: every call checked -------------------------------------


def checked_call(fn, name, n_inputs=3):
    """`fn` as checked Python, with the calling convention of the model.

    The returned function takes the inputs and the output arrays; it
    fills the outputs with a sentinel, calls the Python function with
    read-only inputs, and raises a ValueError naming `name` when it
    writes outside its outputs, into its inputs, or leaves an output entry
    unwritten. Arithmetic errors pass through (the run's status 4).
    """
    py = getattr(fn, "py_func", fn)

    def call(*args):
        inputs, outs = args[:n_inputs], args[n_inputs:]
        for out in outs:
            out.fill(_SENTINEL)
        try:
            py(*[_readonly(a) for a in inputs], *outs)
        except IndexError as exc:
            raise ValueError(f"{name} writes outside its output arrays of "
                             f"shapes {[o.shape for o in outs]} ({exc}) at "
                             f"{_where(('q', 'u/x'), inputs)}") from None
        except ValueError as exc:
            if "read-only" in str(exc):
                raise _read_only_error(name, py, inputs, outs,
                                       ("q", "u" if name == "fields" else "x",
                                        "c")) from None
            raise
        for out in outs:
            unwritten = np.argwhere(out == _SENTINEL)
            if unwritten.size:
                raise ValueError(
                    f"{name} leaves entries of its {out.shape} output "
                    f"unwritten, e.g. {tuple(unwritten[0].tolist())}, at "
                    f"{_where(('q', 'u/x'), inputs)}")
    return call


class CheckedKernel:
    """The RK4 kernel of ``mobman/kernel_template.py`` in NumPy, checked.

    Same stages and results (to rounding) as the compiled kernel, with
    every call of the platform's ``fields`` made by :func:`checked_call`.
    """

    def __init__(self, platform):
        self.n, self.m = platform.n, platform.m
        self.fields = checked_call(platform.fields, "fields")

    def _rk4(self, c, q0, lam, phi, h, forced):
        n, m = self.n, self.m
        nb = lam.shape[1]
        ncol = m * nb if forced else 0
        steps = (phi.shape[0] - 1) // 2
        traj = np.empty((steps + 1, n))
        traj[0] = q0
        q, Y = np.array(q0, dtype=float), np.zeros((n, ncol))
        B, A = np.empty((n, m)), np.empty((n, n))
        for k in range(steps):
            kq, kY = [], []
            for s, (w, row) in enumerate(((0.0, 2 * k), (0.5 * h, 2 * k + 1),
                                          (0.5 * h, 2 * k + 1),
                                          (h, 2 * k + 2))):
                qs = q + w * kq[-1] if s else q.copy()
                u = lam @ phi[row]
                self.fields(qs, u, c, B, A)
                kq.append(B @ u)
                if forced:
                    Ys = Y + w * kY[-1] if s else Y
                    kY.append(A @ Ys + (B[:, :, None] * phi[row][None, None, :]
                                        ).reshape(n, ncol))
            q = q + h / 6.0 * (kq[0] + 2.0 * kq[1] + 2.0 * kq[2] + kq[3])
            if forced:
                Y = Y + h / 6.0 * (kY[0] + 2.0 * kY[1] + 2.0 * kY[2] + kY[3])
            traj[k + 1] = q
        return traj, Y

    def rk4_states(self, c, q0, lam, phi, h):
        """The posture at the grid points, shape (steps + 1, n)."""
        return self._rk4(c, q0, lam, phi, h, False)[0]

    def rk4_sensitivities(self, c, q0, lam, phi, h):
        """(q at the grid, dq(T)/dlam of shape (n, m nb))."""
        return self._rk4(c, q0, lam, phi, h, True)


class CheckedPart:
    """A Platform or TaskMap whose user functions are :func:`checked_call`.

    Every other attribute is the part's own; mobman's functions stay
    compiled.
    """

    _FUNCTIONS = ("fields", "k", "k_q", "k_x")
    #: the debug mode calls k, k_q and k_x one by one, checked
    end_point = None

    def __init__(self, part):
        self._part = part
        for name in self._FUNCTIONS:
            fn = getattr(part, name, None)
            if fn is not None and not trusted(fn):
                setattr(self, name, checked_call(fn, name))

    def __getattr__(self, attr):
        return getattr(self._part, attr)

    def value(self, q, x):
        return type(self._part).value(self, q, x)

    def derivatives(self, q, x):
        return type(self._part).derivatives(self, q, x)


class CheckedRobot:
    """A MobileManipulator seen through :class:`CheckedPart`."""

    def __init__(self, robot):
        self._robot = robot
        self.platform = CheckedPart(robot.platform)
        self.arm = CheckedPart(robot.arm)
        self.extension = (None if robot.extension is None
                          else CheckedPart(robot.extension))

    def __getattr__(self, attr):
        return getattr(self._robot, attr)
