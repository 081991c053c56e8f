"""Source of the compiled plan loop; :mod:`mobman.compiled_loop` binds it to a robot.

This file is not imported for its functions: :mod:`mobman.compiled_loop`
copies its text into a module per robot, after a header that imports the
platform's kernel (``_states``, ``_sens``: ``rk4_states`` and
``rk4_sensitivities`` of :mod:`mobman.kernel_template`), the arm's task map
(``_k``, ``_k_q``, ``_k_x``) and the output extension's derivatives
(``_ext_k_q``, ``_ext_k_x``; the arm's again when the robot has none)
and mobman's compiled helpers (:mod:`mobman.frozen`, ...), and fixes the
sizes ``R_`` (outputs), ``N_`` (posture), ``RE_`` (extension
outputs) and the statuses it returns. numba caches the module on disk as it
does the kernels.

:func:`run` is :func:`mobman.plan`'s driver loop and
:class:`mobman.steppers.Exponential`'s step for the three built-in gains
(``"pinv"`` without a null-space term, ``"extended"``, ``"adjoint"``), the
forward route to the Jacobian and the arm's own ``k``, ``k_q``, ``k_x``:
the same operations in the same order on the same compiled functions
(:func:`mobman.frozen._pinv_frozen` and its siblings,
:func:`mobman.steppers._eig_move` and the step controller's
``steppers._factor``, :func:`mobman.jacobian.compiled_dexterity`), with
NumPy's eigenvector layout, so that a run gives the Python path's numbers
bit for bit (``tests/test_compiled_loop.py`` compares every history). The
step that crosses tol is cut back to the crossing by :func:`_crossing`,
the search of :func:`mobman.steppers.search_crossing` on its own compiled
steps (``crossing_log``, ``crossing_trial``, ``crossing_update``). It
leaves everything that is not the common case to the Python path: it
returns, with the run's state, at the start of any step that would fail
(a singular configuration, a value that is not finite, a step below the
floor, the evaluation budget spent, a trial point equal to a point the
Python flow keeps) and, after the step that crosses tol, when the
crossing search meets any of these (the Python path then searches again
from the step's end).
"""

import math

import numba
import numpy as np

# MOBMAN-LOOP-START


@numba.njit(cache=CACHE)
def _evaluate(c, q0, lam, phi, hs, p, ap, with_J, nu):
    """(q on the grid, S or an empty (N_, 0), J, y) at p, as
    :meth:`mobman.EndogenousKinematics.evaluate` computes them."""
    x = p[nu:]
    if with_J:
        traj, S = _sens(c, q0, lam, phi, hs)
    else:
        traj = _states(c, q0, lam, phi, hs)
        S = np.zeros((N_, 0))
    qT = traj[-1]
    y = np.empty(R_)
    J = np.empty((R_, p.size))
    _k(qT, x, ap, y)
    if with_J:
        C = np.empty((R_, N_))
        _k_q(qT, x, ap, C)
        _k_x(qT, x, ap, J[:, nu:])
        J[:, :nu] = C @ S
    return traj, S, J, y


@numba.njit(cache=CACHE)
def _crossing(c, q0, phi, hs, m, nb, ap, yd, nu, start_p, G, V, lam, ve,
              gamma, step_h, err_lo, err_hi, tol, iterations, accuracy,
              last):
    """:meth:`mobman.steppers.Exponential.crossing` on the step from
    start_p (its frozen flow G, V, lam, ve) of length step_h.

    ``last`` is the step's end, the point both the Python flow and its
    kinematics keep. Returns (ok, s, p(s), nfev): ok False when the
    search met what the Python path does otherwise (a point that is not
    finite, one it keeps, an output that is not finite); its counters are
    then the caller's to undo.
    """
    lo, hi = 0.0, step_h
    f_lo, f_hi = crossing_log(err_lo / tol), crossing_log(err_hi / tol)
    side, width = 0, 1e-12 * (hi - lo)
    nfev = 0
    last_any = last
    for _ in range(iterations):
        if f_hi > -accuracy or hi - lo <= width:
            break
        s = crossing_trial(lo, hi, f_lo, f_hi)
        p_s, _, _ = _eig_move(start_p, G, V, lam, ve, gamma * s)
        if not all_finite(p_s) or equal(p_s, last) or equal(p_s, last_any):
            return False, s, p_s, nfev
        lam_s = np.ascontiguousarray(p_s[:nu]).reshape(m, nb)
        _, _, _, y_s = _evaluate(c, q0, lam_s, phi, hs, p_s, ap, False, nu)
        nfev += 1
        last_any = p_s
        if not all_finite(y_s):
            return False, s, p_s, nfev
        e_s = y_s - yd
        f = crossing_log(math.sqrt(e_s @ e_s) / tol)
        lo, hi, f_lo, f_hi, side = crossing_update(lo, hi, f_lo, f_hi, side,
                                                   s, f)
    p_hi, _, _ = _eig_move(start_p, G, V, lam, ve, gamma * hi)
    return True, hi, p_hi, nfev


@numba.njit(cache=CACHE)
def run(c, q0, phi, hs, m, nb, ap, ep, yd, p, traj, S, J, y, counts,
        state, limits, constants, algorithm, doubling):
    """Run the plan from the evaluated point p until it stops or hands over.

    Parameters: the kernel's (c, q0, phi, hs; m controls of nb basis
    functions), the arm's and the extension's parameters ap, ep, the goal
    yd; the point (p, its trajectory, S, J, y); ``counts`` = (njev so far,
    nothing else); ``state`` = (theta, h, ratio, h_last) of the stepper;
    ``limits`` = (tol, theta_max, max_steps, max_evaluations, gamma, stall
    window, stall decrease, the step floor); ``constants`` = the
    exponential stepper's (EXP_RTOL, EXP_LIKELY, EXP_TARGET,
    EXP_MIN_FACTOR, EXP_MAX_FACTOR, EXP_SHRINK, EXP_GROW,
    SINGULAR_THRESHOLD, CROSSING_ITERATIONS, CROSSING_RTOL);
    ``algorithm`` 0 pinv, 1 extended, 2 adjoint; ``doubling`` the
    doubling controller.

    Returns (code, status, rows, w0, scalars, point, start): ``code``
    HANDOVER_ (the next step is Python's), CROSSING_ (the last step ended
    below tol and its crossing search is Python's: :func:`_crossing`
    could not finish it) or STOPPED_ (``status`` says why); ``rows`` the
    recorded points (theta, error, dexterity, e, p); ``w0`` the first row
    of the stall window; ``scalars`` (theta, h, ratio, h_last, nsteps,
    njev, nfev, theta_old, step_h, err_old) with
    njev and nfev the integrations done here; ``point`` (p, trajectory,
    S, J, y) where the run stands; ``start`` (p, G, V, lam, ve) of the
    frozen flow of the last step.
    """
    tol, theta_max, max_steps, max_evals, gamma, window, decrease, floor = \
        limits
    (rtol, likely, target, least, most, shrink, grow, singular, iterations,
     accuracy) = constants
    nu = m * nb
    size = p.size
    theta, hh, ratio, h_last = state
    njev0 = counts[0]
    njev = nfev = nsteps = 0
    e = y - yd
    err = math.sqrt(e @ e)
    width = 3 + R_ + size
    rows = np.empty((64, width))
    nrows = w0 = 0
    code, status = HANDOVER_, 0
    theta_old = step_h = err_old = 0.0
    G = np.zeros((size, R_))
    V = np.zeros((R_, R_))
    lam = np.zeros(R_)
    ve = np.zeros(R_)
    last = p     # the last point the Python flow keeps (flow.at)
    last_any = p     # the last point its kinematics keeps (any evaluation)
    while True:
        # the driver: record, then converged, stalled, theta_max, max_steps
        if nrows == rows.shape[0]:
            grown = np.empty((2 * nrows, width))
            grown[:nrows] = rows
            rows = grown
        row = rows[nrows]
        row[0], row[1], row[2] = theta, err, compiled_dexterity(J)
        row[3:3 + R_] = e
        row[3 + R_:] = p
        nrows += 1
        if err < tol:
            code, status = STOPPED_, CONVERGED_
            break
        start = theta - window
        while nrows - w0 > 2 and rows[w0 + 1, 0] <= start:
            w0 += 1
        if rows[w0, 0] <= start and rows[w0, 0] < theta \
                and err > (1.0 - decrease) * rows[w0, 1]:
            code, status = STOPPED_, STALLED_
            break
        if theta >= theta_max:
            code, status = STOPPED_, THETA_MAX_
            break
        if nsteps >= max_steps:
            code, status = STOPPED_, MAX_STEPS_
            break
        # the step: the frozen flow at p (mobman.frozen.frozen)
        x = p[nu:]
        if algorithm == 0:
            G, M, sym, finite, d = _pinv_frozen(J)
        elif algorithm == 1:
            Cb = np.zeros((RE_, N_))
            Db = np.zeros((RE_, size - nu))
            qT = traj[-1]
            _ext_k_q(qT, x, ep, Cb)
            _ext_k_x(qT, x, ep, Db)
            J_ext = np.empty((R_ + RE_, size))
            J_ext[:R_] = J
            J_ext[R_:, :nu] = Cb @ S
            J_ext[R_:, nu:] = Db
            G, M, sym, finite, d = _extended_frozen(J, J_ext)
        else:
            G, M, sym, finite, d = _adjoint_frozen(J)
        if not (d >= singular and finite):
            break                       # singular or not finite: Python's
        lam, V = np.linalg.eigh(sym)
        V = np.ascontiguousarray(V)     # NumPy's layout, NumPy's V^T e
        ve = V.T @ e
        tl = rtol * err
        before = (hh, ratio, h_last, njev, nfev)
        handover = False
        while True:
            h = min(hh, theta_max - theta)
            if h == hh and h < floor:
                handover = True         # the floor's FlowStop: Python's
                break
            p_new, e_pred, _ = _eig_move(p, G, V, lam, ve, gamma * h)
            if not all_finite(p_new) or equal(p_new, p) \
                    or equal(p_new, last) or equal(p_new, last_any):
                handover = True
                break
            with_J = 0 < ratio * (h / h_last) ** 2 < likely
            if with_J and njev0 + njev >= max_evals:
                handover = True
                break
            lam_new = np.ascontiguousarray(p_new[:nu]).reshape(m, nb)
            t_new, S_new, J_new, y_new = _evaluate(c, q0, lam_new, phi, hs,
                                                   p_new, ap, with_J, nu)
            e_new = y_new - yd
            last_any = p_new
            if with_J:
                njev += 1
                last = p_new
                if not (all_finite(y_new) and all_finite(J_new)):
                    handover = True
                    break
            else:
                nfev += 1
                if not all_finite(y_new):
                    handover = True
                    break
            dv = e_new - e_pred
            dev = math.sqrt(dv @ dv)
            ratio = dev / tl if tl > 0 else 0.0
            h_last = h
            if dev <= tl:
                break
            hh = h * (shrink if doubling else
                      _factor(ratio, shrink, target, least))
        if not handover and not with_J:
            if njev0 + njev >= max_evals:
                handover = True
            else:
                t_new, S_new, J_new, y_new = _evaluate(
                    c, q0, lam_new, phi, hs, p_new, ap, True, nu)
                e_new = y_new - yd
                njev += 1
                last = p_new
                if not (all_finite(y_new) and all_finite(J_new)):
                    handover = True
        if handover:    # undo the step: Python runs it again, and counts it
            hh, ratio, h_last, njev, nfev = before
            break
        if h == hh:
            hh = h * (grow if doubling else
                      _factor(ratio, most, target, least))
        theta_old, step_h, err_old = theta, h, err
        start_p = p
        theta += h
        p, traj, S, J, y, e = p_new, t_new, S_new, J_new, y_new, e_new
        err = math.sqrt(e @ e)
        nsteps += 1
        if err < tol:   # cut the step back to the crossing (Stepper._cut)
            ok, s, p_s, nf = _crossing(
                c, q0, phi, hs, m, nb, ap, yd, nu, start_p, G, V, lam, ve,
                gamma, step_h, err_old, err, tol, int(iterations), accuracy,
                p)
            if ok and not equal(p_s, p):     # else the step's end, kept
                if njev0 + njev >= max_evals:
                    ok = False
                else:
                    lam_s = np.ascontiguousarray(p_s[:nu]).reshape(m, nb)
                    t_s, S_s, J_s, y_s = _evaluate(c, q0, lam_s, phi, hs,
                                                   p_s, ap, True, nu)
                    ok = all_finite(y_s) and all_finite(J_s)
                    if ok:
                        njev += 1
                        last = last_any = p_s
                        p, traj, S, J, y = p_s, t_s, S_s, J_s, y_s
                        e = y - yd
                        err = math.sqrt(e @ e)
            if not ok:  # the Python path searches again from the step's end
                return (CROSSING_, status, rows[:nrows], w0,
                        (theta, hh, ratio, h_last, float(nsteps), float(njev),
                         float(nfev), theta_old, step_h, err_old),
                        (p, traj, S, J, y), (start_p, G, V, lam, ve))
            nfev += nf
            theta = theta_old + s
    return (code, status, rows[:nrows], w0,
            (theta, hh, ratio, h_last, float(nsteps), float(njev),
             float(nfev), theta_old, step_h, err_old),
            (p, traj, S, J, y), (p, G, V, lam, ve))
