"""Analysis behind the notebooks and the reproduction report.

Everything the book states about a result is computed here once, from
the public API (:func:`mobman.plan`, :mod:`mobman.paper`), so that the
notebooks and the report only call and print:

==========================  ===============================================
function                    what
==========================  ===============================================
:func:`log_slope`           fitted slope of ln||e|| against theta (Sec. 3)
:func:`polar_posture`       platform posture from polar start coordinates
:func:`run_table`           the nine-run table, with both dexterities
:func:`lambda_max`          largest eigenvalue of the dexterity matrix (11)
:func:`euler_table`         outcome of each run under explicit Euler steps
:func:`reading_effects`     outcome over the readings of the unreadable
                            values of the scan
:func:`failing`             which runs of a table did not converge
:func:`outcome`             a run's outcome with reproducible digits only
:func:`robust_table`        a run table printed the same way
==========================  ===============================================
"""

import numpy as np
import pandas as pd

from . import jacobian as jac
from . import paper
from .algorithms import plan
from .kinematics import EndogenousKinematics

__all__ = ["log_slope", "polar_posture", "run_table", "lambda_max", "outcome",
           "robust_table", "NEAR_SINGULAR",
           "euler_table", "reading_effects", "failing", "READINGS",
           "STABILITY_LIMIT"]

#: Explicit Euler on de/dtheta = -gamma D e is stable while
#: h * gamma * lambda_max(D) stays below this bound.
STABILITY_LIMIT = 2.0

#: Plausible readings of each unreadable value of the scan: name ->
#: (keyword of :func:`paper.run` or of the start angles, readings). The
#: first reading is ours.
READINGS = {
    "angle of Q": ("Q", (np.pi / 2, np.pi / 4, 3 * np.pi / 4)),
    "angle of R": ("R", (np.pi, 2 * np.pi / 3, 4 * np.pi / 3)),
    "q04": ("q04", (0.0, np.pi / 8, np.pi / 6, np.pi / 4, np.pi / 3)),
    "x02": ("x02", (np.pi / 2, 2.0, 0.5)),
    "x03": ("x03", (np.pi / 4, np.pi / 6, np.pi / 3, np.pi / 2)),
    "tolerance": ("tol", (1e-2, 1e-3)),
}


def log_slope(history):
    """Slope of a straight line fitted to ln||e|| against theta.

    Along (15) and (24) the error is e(0) exp(-gamma theta), so the slope
    is -gamma.

    Parameters
    ----------
    history : pandas.DataFrame
        A run's history, with columns ``theta`` and ``error``.
    """
    if len(history) < 2:
        raise ValueError("a log-slope needs at least two points of history")
    return float(np.polyfit(history.theta, np.log(history.error), 1)[0])


def polar_posture(radius, angle, heading=0.0, q04=0.0):
    """Platform posture q0 = (r cos a, r sin a, heading, q04) of a start."""
    return np.array([radius * np.cos(angle), radius * np.sin(angle),
                     float(heading), float(q04)])


def lambda_max(result):
    """Largest eigenvalue of the dexterity matrix (11) along a run."""
    kin, cols = result.kin, list(result.kin.names)
    return max(float(np.linalg.eigvalsh(kin.dexterity_matrix(p))[-1])
               for p in result.history[cols].to_numpy())


def _extended_dexterity(result):
    kin, cols = result.kin, list(result.kin.names)
    return min(jac.dexterity(kin.extended_jacobian(p))
               for p in result.history[cols].to_numpy())


def run_table(results):
    """The runs of :func:`paper.run_all` as a table.

    ``min_dexterity_J`` is the smallest dexterity (12) of J along the run;
    for the extended runs ``min_dexterity_extended`` is the smallest
    dexterity of the extended Jacobian (19), which the extended flow
    inverts (NaN for the other algorithms: not applicable).
    """
    rows = []
    for (start, alg), r in results.items():
        rows.append({"start": start, "algorithm": alg,
                     "converged": bool(r.success), "theta_final": r.theta,
                     "error_final": r.error, "evaluations": r.njev,
                     "min_dexterity_J": float(r.history.dexterity.min()),
                     "min_dexterity_extended": (_extended_dexterity(r)
                                                if alg == "extended"
                                                else np.nan)})
    return pd.DataFrame(rows)


def failing(table):
    """The runs of a table that did not converge, as ``"Q adjoint"``."""
    bad = table[~table.converged.astype(bool)]
    return ", ".join(f"{s} {a}" for s, a in zip(bad.start, bad.algorithm)) \
        or "none"


def euler_table(steps=(0.1, 0.05), q04_values=(0.0, np.pi / 4)):
    """Each paper run under RK45 and under explicit Euler at each step.

    The paper does not say how it integrated theta. Explicit Euler on the
    adjoint's error dynamics de/dtheta = -gamma D e (30) is stable only
    while h gamma lambda_max(D) < 2 (:data:`STABILITY_LIMIT`).

    Returns
    -------
    pandas.DataFrame
        One row per (q04, integrator, start, algorithm): ``q04``,
        ``integration`` ("RK45" or "Euler h=<step>"), ``start``,
        ``algorithm``, ``converged``, ``theta_final``, ``h_gamma_lmax``
        (h gamma lambda_max(D) along the RK45 run, for each step; NaN for
        RK45 itself).
    """
    rows = []
    for q04 in q04_values:
        for start in paper.START_POINTS:
            for alg in paper.ALGORITHMS:
                ref = paper.run(start, alg, q04=q04)
                lam = lambda_max(ref)
                rows.append(dict(q04=q04, integration="RK45", start=start,
                                 algorithm=alg, converged=bool(ref.success),
                                 theta_final=ref.theta, h_gamma_lmax=np.nan))
                for h in steps:
                    r = paper.run(start, alg, q04=q04, method="euler", step=h)
                    rows.append(dict(q04=q04, integration=f"Euler h={h:g}",
                                     start=start, algorithm=alg,
                                     converged=bool(r.success),
                                     theta_final=r.theta,
                                     h_gamma_lmax=h * paper.GAMMA * lam))
    return pd.DataFrame(rows)


def _runs_with(name, value):
    """The nine runs with one unreadable value set to `value`."""
    key, _ = READINGS[name]
    rows = []
    for start in paper.START_POINTS:
        for alg in paper.ALGORITHMS:
            if key in paper.START_POINTS:
                radius, angle = paper.START_POINTS[start]
                if start == key:
                    angle = value
                kin = EndogenousKinematics(paper.robot(),
                                           polar_posture(radius, angle))
                r = plan(kin, paper.initial_configuration(), paper.YD, alg,
                         gamma=paper.GAMMA, tol=paper.TOL)
            else:
                r = paper.run(start, alg, **{key: value})
            rows.append({"start": start, "algorithm": alg,
                         "converged": bool(r.success), "theta_final": r.theta})
    return pd.DataFrame(rows)


def reading_effects(names=tuple(READINGS)):
    """The nine runs for each plausible reading of each unreadable value.

    Returns
    -------
    pandas.DataFrame
        One row per (value, reading): ``value``, ``reading``, ``ours``
        (the reading the book uses), ``failing`` (the runs that do not
        converge, see :func:`failing`), ``converged`` (how many of nine)
        and ``theta_shift`` (largest |theta_final - ours| over the runs
        that converge under both readings).
    """
    base = _runs_with("q04", paper.Q04)
    rows = []
    for name in names:
        _, readings = READINGS[name]
        for i, value in enumerate(readings):
            t = base if i == 0 else _runs_with(name, value)
            ok = t.converged & base.converged
            shift = np.abs(t.theta_final[ok] - base.theta_final[ok])
            rows.append({"value": name, "reading": value, "ours": i == 0,
                         "failing": failing(t),
                         "converged": int(t.converged.sum()),
                         "theta_shift": float(shift.max()) if ok.any()
                         else np.nan})
    return pd.DataFrame(rows)


#: Below this dexterity (12) a stalled run is near a singular configuration
#: (the threshold of :func:`mobman.plan`'s messages).
NEAR_SINGULAR = 1e-3
#: The bound :func:`outcome` prints for the final dexterity of a stall: a
#: decade above NEAR_SINGULAR, so that a dexterity near 1e-3 does not print
#: differently on different machines.
STALL_BOUND = 1e-2


def outcome(result, digits=3):
    """A run's outcome in words, with only the digits any machine repeats.

    A converged run ends at a well-conditioned theta, printed with
    `digits` decimals. A run that stalls near a singular configuration
    stops where a stall test fires on a nearly frozen flow: its theta,
    dexterity and Jacobian count move with the last bits of the
    arithmetic, so only coarse values and a bound are given.
    """
    if result.success:
        return f"converged at theta = {result.theta:.{digits}f}"
    dex = float(result.history.dexterity.iloc[-1])
    near = (f"dexterity < {STALL_BOUND:g}" if dex < STALL_BOUND
            else f"dexterity {dex:.1f}")
    return (f"did not converge (status {result.status}): ||e|| = "
            f"{result.error:.1f} at theta ~ {result.theta:.0f}, {near}")


def robust_table(table):
    """A run table (:func:`run_table` or :func:`paper.run_all`) as text
    columns that carry only reproducible digits (see :func:`outcome`)."""
    out = table.copy()
    ok = table.converged.astype(bool)
    dcol = "min_dexterity_J" if "min_dexterity_J" in table else "min_dexterity"
    out["theta_final"] = [f"{t:.4f}" if c else f"~{t:.0f} (stalled)"
                          for t, c in zip(table.theta_final, ok)]
    out["error_final"] = [f"{e:.2e}" if c else f"{e:.1f}"
                          for e, c in zip(table.error_final, ok)]
    out["evaluations"] = [str(n) if c else "(varies)"
                          for n, c in zip(table.evaluations, ok)]
    out[dcol] = [f"{d:.3f}" if d >= NEAR_SINGULAR else f"< {NEAR_SINGULAR:g}"
                 for d in table[dcol]]
    if "min_dexterity_extended" in table:
        out["min_dexterity_extended"] = [
            "" if np.isnan(d) else f"{d:.1e}" for d in
            table.min_dexterity_extended]
    return out
