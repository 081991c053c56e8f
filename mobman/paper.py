"""The set-up of the paper's Section 4, and its nine runs.

Values that the scan of the paper does not let us read are *reconstructed*
(the book's reproduction report quotes the scan for each one and measures
its effect over the plausible readings); each is marked so below.

Constants
---------
L2, L3 : 0.6, 0.4
    Link lengths of the RTR arm, eq. (31).
YD : (0, 0, 1)
    Desired end-effector position.
GAMMA, TOL : 1, 1e-2
    Gain of the flows and the stopping tolerance on ||e|| (TOL is
    reconstructed: the scan shows ``10~%2``).
START_POINTS : P(5, 0), Q(5, pi/2), R(5, pi)
    Platform start positions in polar coordinates (radius, angle); the
    angles of Q and R are reconstructed (the scan shows ``¥`` and ``21``).
Q03, Q04 : 0, 0
    Initial heading (given) and steering angle (reconstructed: unreadable,
    0 by default; the outcome is the same for 0, pi/8 and pi/6).
LAMBDA0 : (0.01, -0.01)
    Constant terms of the initial controls; higher harmonics start at 0.
X01, X02, X03 : 0, pi/2, pi/4
    Initial joint positions; X02 and X03 are reconstructed (X03 = 0 would
    be an arm singularity).
FIGURES : figure number -> (start, algorithm)
    The runs of the paper's Figs. 2-4.
"""

import numpy as np
import pandas as pd

from .algorithms import PAPER_ALGORITHMS, THETA_MAX, plan
from .controls import FourierBasis
from .errors import check_choice
from .kinematics import DEFAULT_STEPS
from .model import car_with_rtr_arm
from .problem import Problem, polar_start
from .tasks import PositionTask

__all__ = ["L2", "L3", "YD", "GAMMA", "TOL", "START_POINTS", "Q03", "Q04",
           "LAMBDA0", "X01", "X02", "X03", "ALGORITHMS", "FIGURES",
           "RECONSTRUCTED", "robot", "start_posture", "kinematics",
           "initial_configuration", "problem", "polar_problem", "run", "run_all", "summary", "robustness",
           "truncation"]

L2, L3 = 0.6, 0.4
YD = np.array([0.0, 0.0, 1.0])
GAMMA = 1.0
TOL = 1e-2
START_POINTS = {"P": (5.0, 0.0), "Q": (5.0, np.pi / 2), "R": (5.0, np.pi)}
Q03 = 0.0
Q04 = 0.0
LAMBDA0 = (0.01, -0.01)
X01, X02, X03 = 0.0, np.pi / 2, np.pi / 4
#: The paper's three algorithms, in the order of the paper (an alias of
#: the names in mobman.algorithms.ALGORITHMS that have an equation).
ALGORITHMS = PAPER_ALGORITHMS
FIGURES = {2: ("P", "pinv"), 3: ("Q", "extended"), 4: ("R", "adjoint")}

#: The values the scan does not show, by name: (our value, what the scan shows).
RECONSTRUCTED = {
    "angle of Q": ("pi/2", "¥"),
    "angle of R": ("pi", "21"),
    "q04": ("0", "§"),
    "x02": ("pi/2", "2 after a line break"),
    "x03": ("pi/4", "%"),
    "tolerance": ("1e-2", "10~%2"),
}


def robot():
    """The kinematic car with the RTR arm and the Euler-angle extension."""
    return car_with_rtr_arm(L2, L3)


def start_posture(start, q04=Q04):
    """Initial platform posture q0 for start point 'P', 'Q' or 'R'."""
    radius, angle = START_POINTS[check_choice(start, "start", START_POINTS)]
    return polar_start(radius, angle, Q03, (q04,))


def kinematics(start, q04=Q04, harmonics=2, steps=DEFAULT_STEPS):
    """Kinematics (3) of the paper's robot from start point `start`, T = 1."""
    return problem(start, q04=q04, harmonics=harmonics,
                   steps=steps).kinematics()


def initial_configuration(x02=X02, x03=X03, harmonics=2):
    """The paper's initial endogenous configuration (13 numbers for h = 2).

    Controls u1 = 0.01, u2 = -0.01 (constant terms only), joints
    (X01, x02, x03). With `harmonics` other than 2 the extra coefficients
    are zero too. The sizes come from the controls (LAMBDA0, one per
    control) and the basis, not from a count written here.
    """
    lam = np.zeros((len(LAMBDA0), FourierBasis(1.0, harmonics).size))
    lam[:, 0] = LAMBDA0
    return np.concatenate([lam.ravel(), [X01, x02, x03]])


def polar_problem(radius, angle, heading=Q03, q04=Q04, x02=X02, x03=X03,
                  harmonics=2, steps=DEFAULT_STEPS):
    """The paper's problem from any polar start (radius, angle, heading).

    The car with the RTR arm, the goal YD, gamma = GAMMA, tol = TOL, T = 1;
    the problem builder of the atlas' grids of starts.
    """
    return Problem(robot(), polar_start(radius, angle, heading, (q04,)),
                   initial_configuration(x02, x03, harmonics),
                   PositionTask(YD), gamma=GAMMA, tol=TOL,
                   theta_max=THETA_MAX, T=1.0, harmonics=harmonics,
                   steps=steps)


def problem(start, q04=Q04, x02=X02, x03=X03, harmonics=2, steps=DEFAULT_STEPS):
    """The paper's problem from start point 'P', 'Q' or 'R'.

    The reconstructed readings (q04, x02, x03, see :data:`RECONSTRUCTED`)
    and the truncation are keyword options, as in :func:`run`.
    """
    radius, angle = START_POINTS[check_choice(start, "start", START_POINTS)]
    return polar_problem(radius, angle, Q03, q04, x02, x03, harmonics, steps)


def run(start, algorithm, q04=Q04, x02=X02, x03=X03, harmonics=2, **options):
    """One of the paper's runs: `algorithm` from start point `start`.

    ``plan(problem(start, ...), algorithm=algorithm, **options)``; extra
    keyword arguments go to :func:`mobman.plan` (e.g. ``method``).
    """
    check_choice(algorithm, "algorithm", ALGORITHMS)
    return plan(problem(start, q04, x02, x03, harmonics), algorithm=algorithm,
                **options)


def summary(start, result):
    """One row of the nine-run table for `result` from `start`.

    A run in a scene (``result.scene`` not None) has a ``clearance``
    column too (:attr:`mobman.PlanResult.clearance`); the paper's runs,
    without one, keep the table's columns.
    """
    row = {"start": start, "algorithm": result.algorithm,
           "converged": bool(result.success),
           "theta_final": result.theta, "error_final": result.error,
           "evaluations": result.njev,
           "min_dexterity": float(result.history.dexterity.min())}
    if result.get("scene") is not None:
        row["clearance"] = result.clearance
    return row


def run_all(**options):
    """All nine runs. Returns (table, results keyed by (start, algorithm))."""
    results = {(s, a): run(s, a, **options) for s in START_POINTS
               for a in ALGORITHMS}
    table = pd.DataFrame([summary(s, r) for (s, _), r in results.items()])
    return table, results


def robustness(q04_values=(0.0, np.pi / 8, np.pi / 6, np.pi / 4),
               x02_values=(X02, 2.0, 0.5), cache_dir=None, **options):
    """The nine runs for each reconstructed (q04, x02): a long table.

    Columns ``q04, x02, start, algorithm, converged, theta_final``; the
    values the scan does not show are varied one grid at a time.
    With `cache_dir`, the table is loaded from (or computed into) the
    checked table cache of :func:`mobman.tables.run_cached`, one run per
    row; `options` must then be JSON-able.
    """
    tasks = [(float(q04), float(x02), start, algorithm)
             for q04 in q04_values for x02 in x02_values
             for start in START_POINTS for algorithm in ALGORITHMS]
    if cache_dir is None:
        return pd.DataFrame(robustness_batch(tasks, options),
                            columns=_ROBUSTNESS_COLUMNS)
    from .tables import run_cached
    from .peers._cache import SerialExecutor
    table = run_cached(robustness_batch, tasks, dict(options),
                       _ROBUSTNESS_COLUMNS, _ROBUSTNESS_DTYPES,
                       name="paper-robustness", executor=SerialExecutor(),
                       progress=False, cache_dir=cache_dir)
    return table


_ROBUSTNESS_COLUMNS = ["q04", "x02", "start", "algorithm", "converged",
                       "theta_final"]
_ROBUSTNESS_DTYPES = {"q04": float, "x02": float, "start": str,
                      "algorithm": str, "converged": bool,
                      "theta_final": float}


def robustness_batch(tasks, options):
    """Rows of :func:`robustness` for tasks ``(q04, x02, start, algorithm)``."""
    rows = []
    for q04, x02, start, algorithm in tasks:
        res = run(start, algorithm, q04=q04, x02=x02, **options)
        rows.append((q04, x02, start, algorithm, bool(res.success),
                     float(res.theta)))
    return rows


def truncation(harmonics=(1, 2, 3, 4, 5), cache_dir=None, **options):
    """The nine runs with 1..5 harmonics per control: a long table.

    Columns ``harmonics, start, algorithm, converged, theta_final,
    dexterity_initial`` (dexterity (12) of the initial configuration,
    which does not depend on the algorithm) and ``min_dexterity``.
    With `cache_dir`, the table is loaded from (or computed into) the
    checked table cache of :func:`mobman.tables.run_cached`, one run per
    row; `options` must then be JSON-able.
    """
    tasks = [(int(h), start, algorithm) for h in harmonics
             for start in START_POINTS for algorithm in ALGORITHMS]
    if cache_dir is None:
        return pd.DataFrame(truncation_batch(tasks, options),
                            columns=_TRUNCATION_COLUMNS)
    from .peers._cache import SerialExecutor
    from .tables import run_cached
    return run_cached(truncation_batch, tasks, dict(options),
                      _TRUNCATION_COLUMNS, _TRUNCATION_DTYPES,
                      name="paper-truncation", executor=SerialExecutor(),
                      progress=False, cache_dir=cache_dir)


_TRUNCATION_COLUMNS = ["harmonics", "start", "algorithm", "converged",
                       "theta_final", "dexterity_initial", "min_dexterity"]
_TRUNCATION_DTYPES = {"harmonics": int, "start": str, "algorithm": str,
                      "converged": bool, "theta_final": float,
                      "dexterity_initial": float, "min_dexterity": float}


def truncation_batch(tasks, options):
    """Rows of :func:`truncation` for tasks ``(harmonics, start, algorithm)``."""
    rows = []
    for h, start, algorithm in tasks:
        d0 = kinematics(start, harmonics=h).dexterity(
            initial_configuration(harmonics=h))
        res = run(start, algorithm, harmonics=h, **options)
        rows.append((h, start, algorithm, bool(res.success), float(res.theta),
                     float(d0), float(res.history.dexterity.min())))
    return rows
