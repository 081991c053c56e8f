"""The plan loop of the exponential stepper, compiled per robot.

:func:`mobman.plan` with ``method="exponential"`` spends about half of its
time in the Python around the kernel (the flow, the frozen gain, the
driver's checks). For the common case this module runs the driver loop and
the step as one compiled function (``mobman/loop_template.py``), with the
same operations in the same order on the same compiled functions, so a
run's numbers are the Python path's bit for bit
(``tests/test_compiled_loop.py`` compares every history, status and
counter).

The common case
    the exponential stepper (either controller), the gain exactly
    ``"pinv"`` without a null-space term or cost, ``"extended"`` or
    ``"adjoint"``, the forward route to the Jacobian (the default), and a
    robot whose kernel is cached on disk and whose arm's
    ``k``, ``k_q``, ``k_x`` (and the extension's ``k_q``, ``k_x``) are
    numba functions at the top level of an importable module, as the
    paper's robot and the differential drive's are (in debug mode, too:
    it checks a user's own Python functions, and those are never in the
    loop). Everything else (a URDF arm, a cost, another stepper) takes the
    Python path unchanged.

Prepared, not automatic
    The loop is compiled once per robot and machine (10-15 s; numba
    caches it next to the kernels, in :func:`mobman.kernel.cache_dir`), so
    :func:`mobman.plan` uses it only for a robot that :func:`prepare` has
    made ready in this process: a sweep of many runs (``atlas.run_batch``
    from :data:`PREPARE_FROM` runs on) and ``python -m mobman bench`` do;
    a notebook's few plans do not pay for a compilation. The environment
    variable ``MOBMAN_COMPILED_LOOP=0`` turns it off, and so does
    :func:`python_path` within a block.

Hand-over
    The compiled loop leaves every unusual step to the Python path: at the
    start of a step that would fail (a singular configuration, a value
    that is not finite, a step below the floor, the evaluation budget
    spent, a trial point equal to one the flow keeps) it returns the run's
    state, and :func:`mobman.plan` goes on in Python from there (the
    Python step computes the same numbers, so its message and counters are
    the Python path's). The step that crosses tol is cut back to the
    crossing in the loop as well (the same search, with the same
    logarithm); when the search meets one of these cases, the loop
    returns and the Python path searches again from the step's end. An
    arithmetic error inside the model is the Python path from the run's
    start.

Caches are conveniences: a loop module that cannot be written, read or
compiled is a :class:`~mobman.errors.CacheWarning` and the Python path.
"""

import contextlib
import hashlib
import os
import sys
import threading
import warnings
from collections import deque
from pathlib import Path

import numpy as np
from numba.core.errors import NumbaError

from . import frozen, jacobian, steppers
from . import kernel as _kernel
from .errors import CacheWarning
from .errors import one_line as _one_line
from .flows import FlowPoint
from .io import write_bytes
from .kinematics import Evaluation
from .status import Status

__all__ = ["prepare", "ready", "advance", "reason", "python_path",
           "PREPARE_FROM"]

_TEMPLATE = Path(__file__).with_name("loop_template.py")
_MARKER = "# MOBMAN-LOOP-START"
#: Runs of one atlas batch from which :func:`mobman.atlas.run_batch`
#: prepares the loop (loading a compiled loop takes well under a second;
#: compiling it, once per machine and robot, 10-15 s).
PREPARE_FROM = 20
#: Codes of the compiled loop's return (the template's HANDOVER_, ...).
HANDOVER, CROSSING, STOPPED = 0, 1, 2
_LOOPS = {}     # (kernel module name, arm and extension functions, sizes)
# -> module, or None when it cannot be used
_CHECKED = set()   # keys whose loop prepare() has compared with Python's
_LOCK = threading.RLock()


_OFF = []      # python_path() contexts open


def _enabled():
    return not _OFF and os.environ.get("MOBMAN_COMPILED_LOOP", "1") != "0"


@contextlib.contextmanager
def python_path():
    """Within the block, plans take the Python path (benchmarks, tests)."""
    _OFF.append(True)
    try:
        yield
    finally:
        _OFF.pop()


def _function(fn):
    """(module, name) of a numba function importable at its module's top
    level (:func:`mobman.kernel._importable`, the name bound to `fn`
    itself), else None."""
    if not hasattr(fn, "compile"):
        return None
    where = _kernel._importable(getattr(fn, "py_func", None))
    if where is None or getattr(sys.modules[where[0]], where[1]) is not fn:
        return None
    return where


def _parts(kin):
    """(key, kernel module name, functions) of kin's robot, or a reason."""
    robot = kin.robot
    kernel_name = getattr(kin.kernel, "__name__", "")
    if not kernel_name.startswith("mobman_kernel_rk4_") \
            or sys.modules.get(kernel_name) is not kin.kernel:
        return "the platform's kernel is not cached on disk"
    arm, ext = robot.arm, robot.extension
    if getattr(arm, "end_point", None) is not None:
        return ("the arm is a mounted mobman.robots.Arm (a URDF arm, say), "
                "whose k, k_q, k_x run in Python; the loop needs a TaskMap "
                "of numba functions")
    fns = [getattr(arm, name, None) for name in ("k", "k_q", "k_x")]
    if ext is not None:
        fns += [ext.k_q, ext.k_x]
    where = [_function(fn) for fn in fns]
    if None in where:
        return ("the arm's (or extension's) k, k_q, k_x are not numba "
                "functions at the top level of an importable module")
    sizes = (arm.r, robot.platform.n, ext.r if ext is not None else arm.r)
    return (kernel_name, tuple(fns), sizes), kernel_name, where


def reason(kin):
    """Why the robot of `kin` (a :class:`~mobman.Problem` or an
    :class:`~mobman.EndogenousKinematics`) cannot have the compiled loop,
    or None if it can."""
    kin = _kinematics(kin)
    if not _enabled():
        return "MOBMAN_COMPILED_LOOP=0"
    parts = _parts(kin)
    return parts if isinstance(parts, str) else None


def _kinematics(obj):
    """The kinematics of a Problem, or an EndogenousKinematics itself."""
    from .kinematics import EndogenousKinematics
    from .problem import Problem
    if isinstance(obj, Problem):
        return obj.kinematics()
    if not isinstance(obj, EndogenousKinematics):
        raise TypeError("give a mobman.Problem or a mobman.EndogenousKinematics"
                        f", got {type(obj).__name__}")
    return obj


def _source(kin, kernel_name, where):
    robot = kin.robot
    lines = [f'"""Plan loop of {robot.platform.name} with {robot.arm.name}; '
             'generated by mobman.compiled_loop."""',
             "import math", "import numba", "import numpy as np",
             f"from {kernel_name} import rk4_states as _states",
             f"from {kernel_name} import rk4_sensitivities as _sens"]
    names = ["_k", "_k_q", "_k_x", "_ext_k_q", "_ext_k_x"]
    if len(where) == 3:      # no extension: the extended gain never runs
        where = where + where[1:]
    for alias, (module, name) in zip(names, where):
        lines.append(f"from {module} import {name} as {alias}")
    re_ = robot.extension.r if robot.extension is not None else robot.arm.r
    lines += ["from mobman.frozen import _pinv_frozen, _extended_frozen, "
              "_adjoint_frozen, all_finite, equal",
              "from mobman.steppers import _eig_move, _factor, crossing_log, "
              "crossing_trial, crossing_update",
              "from mobman.jacobian import compiled_dexterity",
              "CACHE = True",
              f"R_, N_, RE_ = {robot.arm.r}, {robot.platform.n}, {re_}",
              f"HANDOVER_, CROSSING_, STOPPED_ = {HANDOVER}, {CROSSING}, "
              f"{STOPPED}",
              f"CONVERGED_, STALLED_, THETA_MAX_, MAX_STEPS_ = "
              f"{int(Status.CONVERGED)}, {int(Status.STALLED)}, "
              f"{int(Status.THETA_MAX)}, {int(Status.MAX_STEPS)}", ""]
    text = _TEMPLATE.read_text()
    return "\n".join(lines) + "\n" + text[text.index(_MARKER):]


def _key(source, fns):
    """SHA-256 over the source and everything the functions reach
    (``mobman.kernel._reached``), with the versions."""
    h = hashlib.sha256(source.encode())
    h.update(_kernel._versions())
    seen_fns, seen_modules = set(), set()
    for fn in (*fns, frozen._pinv_frozen, frozen._extended_frozen,
               frozen._adjoint_frozen, frozen.all_finite, frozen.equal,
               jacobian.compiled_dexterity, steppers._eig_move,
               steppers._factor, steppers.crossing_log, steppers.crossing_trial,
               steppers.crossing_update):
        _kernel._reached(fn, h, seen_fns, seen_modules)
    return h.hexdigest()


def _load(kin):
    """The loop module of kin's robot (loaded, or written and loaded), or
    None with a CacheWarning."""
    parts = _parts(kin)
    if isinstance(parts, str):
        return None
    key, kernel_name, where = parts
    if key in _LOOPS:
        return _LOOPS[key]
    module = None
    try:
        source = _source(kin, kernel_name, where)
        digest = _key(source, key[1])
        stem = f"loop_{kernel_name[len('mobman_kernel_'):]}_{digest[:12]}"
        folder = _kernel.cache_dir()
        path = folder / f"{stem}.py"
        try:
            current = path.read_text()
        except (OSError, UnicodeDecodeError):
            current = None
        if current != source:
            if current is not None:
                warnings.warn(f"mobman: loop cache file {path} is damaged; "
                              "rewriting it", CacheWarning, stacklevel=3)
            write_bytes(path, source)
        module = _import(path, f"mobman_loop_{stem}")
    except Exception as exc:    # noqa: BLE001 (a cache is a convenience)
        warnings.warn(f"mobman: the compiled plan loop is unusable "
                      f"({_one_line(exc)}); plans take the Python path",
                      CacheWarning, stacklevel=3)
    _LOOPS[key] = module
    return module


def _import(path, modname):
    def guard(mod):       # its own dispatchers, not those it imports
        for value in vars(mod).values():
            if hasattr(value, "_cache") and \
                    getattr(value.py_func, "__module__", None) == modname:
                _kernel.guarded_cache(value)
    return _kernel._import_generated(path, modname, guard)


def prepare(problem):
    """Make the compiled loop ready for `problem`'s robot; whether it is.

    Loads the robot's loop module (writing it first if needed), then runs
    `problem` (without its cost) with each built-in gain the robot can take
    on both paths: the first run compiles the loop or loads it from
    numba's cache, and the loop is kept only if every run gives the Python
    path's history, status and counters bit for bit (its linear algebra
    is numba's, from SciPy's LAPACK; NumPy's could be another build). A
    robot outside the common case (see the module's docstring,
    :func:`reason`) is False, and so is a loop that cannot be built or
    does not agree (a :class:`~mobman.errors.CacheWarning`; plans then take
    the Python path).
    """
    from .problem import Problem
    if not isinstance(problem, Problem):
        raise TypeError("prepare() needs a mobman.Problem (its start is run "
                        f"on both paths), got {type(problem).__name__}")
    kin = problem.kinematics()
    if not _enabled():
        return False
    with _LOCK:
        if _load(kin) is None:
            return False
        key = _parts(kin)[0]
        if key in _CHECKED:
            return _LOOPS[key] is not None
        try:
            why = _disagreement(problem, kin)
        except Exception as exc:   # noqa: BLE001 (numba cannot compile it)
            why = f"it cannot be compiled ({_one_line(exc)})"
        _CHECKED.add(key)
        if why is None and _LOOPS[key] is None:
            return False      # numba refused it (advance() warned)
        if why is not None:
            _LOOPS[key] = None
            warnings.warn(f"mobman: the compiled plan loop of "
                          f"{kin.robot.name} is not used: {why}; plans take "
                          "the Python path", CacheWarning, stacklevel=2)
            return False
        return True


def _disagreement(problem, kin):
    """None if `problem`'s runs agree on both paths, else a reason."""
    from .algorithms import plan
    algorithms = ["pinv", "adjoint"] + (["extended"] if kin.robot.extension
                                        is not None else [])
    for algorithm in algorithms:
        runs = []
        for off in (True, False):
            with python_path() if off else contextlib.nullcontext():
                try:
                    res = plan(kin, problem.p0, problem.yd,
                               algorithm=algorithm, gamma=problem.gamma,
                               tol=problem.tol, theta_max=problem.theta_max,
                               method="exponential")
                except (ArithmeticError, np.linalg.LinAlgError,
                        ValueError) as exc:
                    res = type(exc).__name__
            runs.append(res)
        ref, got = runs
        if isinstance(ref, str) or isinstance(got, str):
            if ref != got:
                return f"the {algorithm} run differs ({ref!r}, {got!r})"
            continue
        if not (ref.history.equals(got.history) and ref.status == got.status
                and (ref.njev, ref.nfev, ref.nsteps) ==
                (got.njev, got.nfev, got.nsteps)):
            return (f"its {algorithm} run from the problem's start differs "
                    "from the Python path's")
    return None


def ready(kin):
    """Whether plans on the robot of `kin` (a Problem or an
    EndogenousKinematics) take the compiled loop now."""
    kin = _kinematics(kin)
    if not _enabled():
        return False
    parts = _parts(kin)
    return not isinstance(parts, str) and parts[0] in _CHECKED \
        and _LOOPS.get(parts[0]) is not None


class _FrozenStart:
    """The frozen point of the last step, as ``Exponential._move`` reads
    it (its p and G)."""

    __slots__ = ("p", "G")

    def __init__(self, p, G):
        self.p, self.G = p, G


def _algorithm(gain):
    from .gains import Adjoint, ExtendedPseudoinverse, Pseudoinverse
    kind = type(gain)
    if kind is Pseudoinverse and gain._omega is None:
        return 0
    if kind is ExtendedPseudoinverse and gain._omega is None:
        return 1
    if kind is Adjoint:
        return 2
    return None


def advance(flow, stepper, tol, stalled, max_steps):
    """Run the started plan on the compiled loop; (status, resume).

    ``status`` is the run's :class:`~mobman.Status` when the loop stopped
    it (converged at the start, stalled, theta_max, max_steps), else None;
    ``resume`` True means the driver's checks of the current point are
    done and its next action is ``stepper.step(tol)``. (None, False) when
    the loop does not apply: the driver goes on as without it.
    """
    if type(stepper) is not steppers.Exponential or stepper.nsteps \
            or not _enabled():
        return None, False
    algorithm = _algorithm(flow.gain)
    kin = flow.kin
    if algorithm is None or kin.adjoint_route:
        return None, False
    parts = _parts(kin)
    loop = None if isinstance(parts, str) else _LOOPS.get(parts[0])
    if loop is None:     # (prepare() runs it before it has checked it)
        return None, False
    robot = kin.robot
    if algorithm == 1 and robot.extension is None:
        return None, False
    pt = stepper.point
    ev = pt.evaluation
    scale = min(1.0 / flow.gamma, stepper.theta_max)
    ext_params = (robot.extension.params if robot.extension is not None
                  else robot.arm.params)
    c, q0, phi, hs, m, nb = kin.loop_arguments()
    try:
        out = loop.run(
            c, q0, phi, hs, m, nb, robot.arm.params, ext_params,
            flow.yd, ev.p.copy(), ev.q.copy(), ev.S.copy(), ev.J.copy(),
            ev.y.copy(), (flow.njev,),
            (stepper.theta, stepper.h, stepper._ratio, stepper._h_last),
            (float(tol), float(stepper.theta_max), float(max_steps),
             float(flow.max_evaluations), float(flow.gamma),
             float(stalled.window), float(stalled.decrease),
             steppers.MIN_STEP * scale),
            (steppers.EXP_RTOL, steppers.EXP_LIKELY, steppers.EXP_TARGET,
             steppers.EXP_MIN_FACTOR, steppers.EXP_MAX_FACTOR,
             steppers.EXP_SHRINK, steppers.EXP_GROW,
             jacobian.SINGULAR_THRESHOLD,
             float(steppers.CROSSING_ITERATIONS), steppers.CROSSING_RTOL),
            algorithm, stepper.controller == "doubling")
    except (ArithmeticError, np.linalg.LinAlgError):
        return None, False      # the model's error: the Python path's
    except NumbaError as exc:   # it cannot be compiled for these arguments
        _LOOPS[parts[0]] = None
        warnings.warn(f"mobman: the compiled plan loop of {robot.name} "
                      f"cannot be compiled ({_one_line(exc)}); plans take "
                      "the Python path", CacheWarning, stacklevel=3)
        return None, False
    code, status, rows, w0, scalars, point, start = out
    (theta, h, ratio, h_last, nsteps, njev, nfev, theta_old, step_h,
     err_old) = scalars
    flow.take_rows(rows)
    stalled.points = deque(zip(rows[w0:, 0].tolist(), rows[w0:, 1].tolist()))
    ev = None
    if nsteps:
        p, traj, S, J, y = point
        ev = Evaluation(p, traj, p[p.size - robot.arm.p:], y, S, J, robot)
        stepper.point = flow.keep(FlowPoint(flow, ev))
        stepper.p = stepper.point.p
    kin.keep(ev, njev, nfev)
    stepper.theta, stepper.nsteps = theta, int(nsteps)
    stepper.h, stepper._ratio, stepper._h_last = h, ratio, h_last
    if code == STOPPED:
        return Status(status), False
    if code == CROSSING:
        start_p, G, V, lam, ve = start
        start_p.flags.writeable = G.flags.writeable = False   # as pt.p, pt.G
        stepper.theta_old, stepper.step_h = theta_old, step_h
        stepper.err_old = err_old
        stepper._frozen = (_FrozenStart(start_p, G), None, None, None)
        stepper._eig = (lam, V, ve)
        stepper.nsteps -= 1           # after_step counts the step
        stepper.after_step(tol)
        return None, False
    return None, True
