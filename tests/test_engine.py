"""The theta-flow engine: statuses instead of silent wrong results,
bounded work, the extension contract (a new stepper and a new gain
through the public base classes), and a plan that leaves kin alone."""

import math

import numpy as np
import pytest

from mobman import EndogenousKinematics, paper, plan
from mobman.algorithms import ALGORITHMS, MESSAGES, METHODS
from mobman.gains import Gain
from mobman.model import MobileManipulator, TaskMap, kinematic_car, rtr_arm
from mobman.steppers import Stepper, crossing_log, search_crossing

P0 = paper.initial_configuration()


def log_slope(history):
    return np.polyfit(history.theta, np.log(history.error), 1)[0]


def failed(res, status, *words):
    """res ended with `status`, success False, and its message says `words`."""
    assert not res.success and res.status == status, res.message
    assert res.message.startswith(MESSAGES[status])
    for w in words:
        assert w in res.message, res.message
    assert np.isfinite(res.theta)


# --- no silent wrong result ----------------------------------------------

@pytest.mark.parametrize("method", ["euler", "exponential", "RK45"])
def test_overflow_is_a_non_finite_status(method):
    p = P0.copy()
    p[0] = p[5] = 1e308
    res = plan(paper.kinematics("P"), p, paper.YD, method=method)
    failed(res, 4, "non-finite value at theta = 0", "model's fields")
    assert np.isnan(res.error)          # never a NaN with success=True


def _height_k(q, x, c, out):
    rho = c[0] + c[1] * np.cos(x[2])
    out[0] = q[0] + rho * np.cos(q[2] + x[0])
    out[1] = q[1] + rho * np.sin(q[2] + x[0])
    out[2] = x[1] + c[1] * np.sin(x[2])
    if 1.2 < out[2] < 1.5:     # a model that fails on part of the way
        out[2] = np.nan


@pytest.mark.slow
def test_nan_from_a_task_map_is_a_non_finite_status():
    arm = rtr_arm()
    broken = TaskMap("broken arm", arm.joints, arm.outputs, _height_k,
                     arm.k_q, arm.k_x, arm.params)
    kin = EndogenousKinematics(MobileManipulator(kinematic_car(), broken),
                               paper.start_posture("P"))
    for method in ("RK45", "euler", "exponential"):
        res = plan(kin, P0, paper.YD, method=method)
        failed(res, 4, "non-finite value at theta", "model's output")
        assert np.all(np.isfinite(res.history.error))
        # the steps that stay on the good side are kept
        assert res.theta > 0 or method != "euler"


def test_singular_needs_a_small_finite_dexterity():
    robot = MobileManipulator(kinematic_car(), rtr_arm(0.0, 0.0))
    kin = EndogenousKinematics(robot, [5.0, 0.0, 0.0, 0.0])
    res = plan(kin, np.zeros(kin.size), [0.0, 0.0, 1.0])
    failed(res, 2, "singular", "dexterity")
    assert res.history.dexterity.iloc[-1] < 1e-8


@pytest.mark.parametrize("value, name", [
    (P0 + 0j, "p0"), (P0.astype(object), "p0"), (P0 > 0, "p0"),
])
def test_complex_object_boolean_p0_refused(value, name):
    with pytest.raises(ValueError, match=f"{name} must be an array of real"):
        plan(paper.kinematics("P"), value, paper.YD)


def test_complex_goal_refused():
    with pytest.raises(ValueError, match="yd must be an array of real"):
        plan(paper.kinematics("P"), P0, paper.YD + 1j)


def test_unstable_euler_step_says_so_and_names_the_stable_step():
    res = paper.run("R", "adjoint", method="euler", step=0.1)
    failed(res, 5, "lambda_max(J G)", "> 2", "stable")
    stable = float(res.message.split("steps below ")[1].split()[0])
    assert 0.05 < stable < 0.1
    assert paper.run("R", "adjoint", method="euler", step=0.05).success


def test_huge_gamma_is_a_status_not_an_exception():
    res = plan(paper.kinematics("P"), P0, paper.YD, gamma=1e300,
               method="euler")
    failed(res, 5, "stable")
    res = plan(paper.kinematics("P"), P0, paper.YD, gamma=1e300)
    failed(res, 8, "floor")
    # gamma rescales theta only: the exponential stepper converges
    res = plan(paper.kinematics("P"), P0, paper.YD, gamma=1e300,
               method="exponential")
    assert res.success and res.theta * 1e300 == pytest.approx(6.4, rel=0.1)


# --- bounded work --------------------------------------------------------

@pytest.mark.parametrize("method", ["RK45", "exponential"])
def test_huge_coefficients_end_quickly(method):
    p = np.full(13, 1e6)
    p[10:] = P0[10:]
    res = plan(paper.kinematics("P"), p, paper.YD, algorithm="adjoint",
               method=method)
    failed(res, 8, "floor")
    assert res.njev < 200


def test_tiny_fixed_step_hits_max_steps():
    res = paper.run("P", "pinv", method="euler", step=1e-7, max_steps=300)
    failed(res, 6, "max_steps")
    assert res.nsteps == 300 and len(res.history) == 301


@pytest.mark.parametrize("method", ["RK45", "exponential", "euler"])
def test_max_evaluations_reached(method):
    res = paper.run("Q", "adjoint", method=method, max_evaluations=12)
    failed(res, 7, "(12 Jacobians)")
    assert res.njev == 12


@pytest.mark.parametrize("options, match", [
    ({"max_steps": 0}, "max_steps must be > 0"),
    ({"max_steps": 2.5}, "max_steps must be an integer"),
    ({"max_evaluations": -1}, "max_evaluations must be > 0"),
    ({"step": 0.1}, "step applies to method 'euler' only"),
    ({"damping": 0.2}, "damping applies to algorithm 'damped' only"),
    ({"rtol": 1e-3, "method": "euler"}, "rtol applies to method 'RK45'"),
    ({"method": "euler", "step": -1.0}, "step must be > 0"),
    ({"algorithm": "damped", "damping_threshold": 0}, "damping_threshold"),
])
def test_bad_options(options, match):
    with pytest.raises(ValueError, match=match):
        plan(paper.kinematics("P"), P0, paper.YD, **options)


def test_unknown_option_is_a_type_error():
    with pytest.raises(TypeError, match="unexpected option 'speed'"):
        plan(paper.kinematics("P"), P0, paper.YD, speed=2)


# --- the contract: a new stepper and a new gain --------------------------

class Heun(Stepper):
    """Explicit trapezoidal rule with fixed steps (order 2)."""

    options = {"step": 0.2}

    def __init__(self, flow, theta_max, p0, step=0.2):
        super().__init__(flow, theta_max, p0)
        self.h = step

    def _step_impl(self):
        h = min(self.h, self.theta_max - self.theta)
        v0 = self.point.velocity
        v1 = self.flow.at(self.p + h * v0).velocity
        self.point = self.flow.at(self.p + 0.5 * h * (v0 + v1))
        self.theta_old, self.theta = self.theta, self.theta + h
        self.p = self.point.p


class WeightedAdjoint(Gain):
    """G = J^T A with A = diag(weights) + a skew part: J G is not symmetric."""

    name = "weighted"
    options = {"skew": 0.3}
    symmetric = False

    def matrix(self, point):
        r = point.J.shape[0]
        A = np.eye(r) + self.skew * (np.eye(r, k=1) - np.eye(r, k=-1))
        return point.J.T @ A


def test_new_stepper_through_the_base_class():
    res = plan(paper.kinematics("P"), P0, paper.YD, method=Heun, step=0.2)
    assert res.success and res.method is Heun
    assert log_slope(res.history) == pytest.approx(-1.0, rel=0.03)
    assert res.njev == 2 * res.nsteps + 1


@pytest.mark.parametrize("method", ["RK45", "exponential", "euler", Heun])
def test_new_gain_through_the_base_class(method):
    res = plan(paper.kinematics("R"), P0, paper.YD, algorithm=WeightedAdjoint,
               method=method, **({"step": 0.02} if method == "euler" else {}))
    assert res.success, res.message
    assert repr(res.gain) == "WeightedAdjoint(skew=0.3)"
    with pytest.raises(ValueError, match="unknown option 'twist'"):
        WeightedAdjoint(twist=1.0)


def test_one_table_of_algorithm_names():
    assert paper.ALGORITHMS == ("pinv", "extended", "adjoint")
    assert set(paper.ALGORITHMS) < set(ALGORITHMS)
    assert all(issubclass(g, Gain) and g.name == n for n, g in ALGORITHMS.items())
    assert all(issubclass(s, Stepper) for s in METHODS.values())


def test_crossing_search_is_first_point_below_tol():
    # ||e(s)|| = exp(-s) crosses 0.01 at s = ln 100
    s = search_crossing(lambda s: np.exp(-s),
                        0.0, 10.0, 1.0, np.exp(-10.0), 0.01)
    assert np.exp(-s) < 0.01 and s == pytest.approx(np.log(100), rel=1e-3)


def test_crossing_search_takes_an_exact_zero_and_the_c_librarys_log():
    # an error that is exactly 0 below the crossing: ln 0 is -inf, not a
    # ValueError, and the search still ends below tol
    def err(s):
        return 0.0 if s > 1.0 else 1.0
    s = search_crossing(err, 0.0, 10.0, 1.0, 0.0, 0.01)
    assert err(s) < 0.01 and 1.0 < s < 10.0
    assert crossing_log(0.0) == -math.inf


def c_library_logs():
    """Arguments where NumPy's float64 log differs from the C library's on
    this machine (about 1 in 10^4 with AVX-512; none without), and logs."""
    x = np.exp(np.random.default_rng(0).uniform(-30.0, 30.0, 200_000))
    exact = np.array([math.log(v) for v in x.tolist()])
    differ = np.log(x) != exact
    return x[differ].tolist(), exact[differ].tolist(), x[:100].tolist(), exact[:100].tolist()


def test_crossing_log_is_the_c_librarys_where_numpys_differs():
    # the compiled loop's log is the C library's: the Python search must
    # take the same (on a machine without AVX-512 the first lists are empty
    # and the check is the plain one)
    differ, logs, some, some_logs = c_library_logs()
    assert [crossing_log(v) for v in differ] == logs
    assert [crossing_log(v) for v in some] == some_logs
    assert math.isnan(crossing_log(math.nan))


def test_crossing_update_halves_the_end_that_stays_put():
    # s below the crossing (f < 0) replaces hi; a second move of hi in a
    # row halves f_lo (Illinois), a move of lo after it does not halve f_hi
    from mobman.steppers import crossing_trial, crossing_update
    state = crossing_update(0.0, 1.0, 2.0, -1.0, 0, 0.6, -0.5)
    assert state == (0.0, 0.6, 2.0, -0.5, -1)
    state = crossing_update(*state, 0.4, -0.25)
    assert state == (0.0, 0.4, 1.0, -0.25, -1)
    assert crossing_update(*state, 0.2, 0.5) == (0.2, 0.4, 0.5, -0.25, 1)
    assert crossing_update(0.2, 0.4, 0.5, -0.25, 1, 0.3, 0.1) == \
        (0.3, 0.4, 0.1, -0.125, 1)
    # the chord's zero, and the midpoint where the chord has none inside
    # (its zero outside (lo, hi), or a NaN end)
    assert crossing_trial(0.0, 1.0, 1.0, -3.0) == 0.25
    assert crossing_trial(0.0, 1.0, 3.0, -1.0) == 0.75
    assert crossing_trial(0.0, 1.0, 1.0, 2.0) == 0.5
    assert crossing_trial(0.0, 1.0, math.nan, -1.0) == 0.5
    # a NaN value replaces lo (never hi: a NaN error is not below tol)
    state = crossing_update(0.0, 1.0, 2.0, -1.0, 0, 0.5, math.nan)
    assert state[:2] == (0.5, 1.0) and math.isnan(state[2]) and state[3:] == (-1.0, 1)


def test_crossing_search_with_the_illinois_rule_does_not_creep():
    # ln(||e|| / tol) = exp(5 (0.3 - s)) - 1, convex in s: plain regula
    # falsi moves hi only, a little each time (28 evaluations to stop);
    # with the halving, lo moves too (9)
    calls = []
    def err(s):
        calls.append(s)
        return 0.01 * math.exp(math.exp(5.0 * (0.3 - s)) - 1.0)
    s = search_crossing(err, 0.0, 1.0, err(0.0), err(1.0), 0.01)
    assert err(s) < 0.01 and 0.3 < s < 0.3 + 1e-6
    assert len(calls) - 3 < 15


def test_crossing_search_never_takes_a_nan_error_for_one_below_tol():
    def err(s):
        return math.nan if 2.0 < s < 5.0 else (1.0 if s <= 2.0 else 0.001)
    s = search_crossing(err, 0.0, 10.0, 1.0, 0.001, 0.01)
    assert err(s) < 0.01 and s >= 5.0


def test_exponential_stepper_serves_the_nullspace_term():
    plain = paper.run("Q", "pinv", method="exponential")
    seek = paper.run("Q", "pinv", method="exponential",
                     nullspace="dexterity", nullspace_gain=0.5)
    assert seek.success
    assert log_slope(seek.history) == pytest.approx(-1.0, rel=0.02)
    # the term raises the dexterity it climbs (9.3 -> 16 at the end); the
    # smallest recorded value at the sharp dip near theta = 0.25 is where
    # the steps happen to land (the two runs differ there by < 2 %)
    assert seek.history.dexterity.iloc[-1] > 1.5 * plain.history.dexterity.iloc[-1]


def test_nullspace_move_is_not_scaled_by_gamma():
    # (16): the null-space move has no factor gamma, so doubling gamma
    # halves theta but leaves the move per unit theta as it is
    kin = paper.kinematics("Q")

    def omega(kin, p):
        w = np.zeros(kin.size)
        w[-3:] = p[-3:]
        return w
    from mobman.flows import ThetaFlow
    from mobman.gains import Pseudoinverse
    moves = []
    for gamma in (1.0, 2.0):
        flow = ThetaFlow(kin, paper.YD, Pseudoinverse(nullspace=omega),
                         gamma, 10)
        pt = flow.at(P0)
        moves.append(pt.velocity + gamma * (pt.G @ pt.e))
        P = np.eye(kin.size) - kin.pinv(P0) @ kin.jacobian(P0)
        np.testing.assert_allclose(moves[-1], -P @ omega(kin, P0), atol=1e-12)
    np.testing.assert_allclose(moves[0], moves[1], atol=1e-14)


# --- plan leaves kin alone; read-only state --------------------------------

def test_plan_does_not_touch_kin():
    kin = paper.kinematics("P")
    J = kin.jacobian(P0)
    njev = kin.njev
    a = plan(kin, P0, paper.YD)
    b = plan(kin, P0, paper.YD)
    assert kin.njev == njev and a.njev == b.njev > 0
    assert kin.jacobian(P0) is J and kin.njev == njev   # its cache is intact
    assert a.kin is kin


def test_q0_is_read_only():
    kin = paper.kinematics("P")
    with pytest.raises(ValueError, match="read-only"):
        kin.q0[0] = 1.0
    for name in ("q0", "T", "steps", "basis"):
        with pytest.raises(AttributeError):
            setattr(kin, name, getattr(kin, name))


def test_editing_parameters_in_place_clears_the_cache():
    kin = paper.kinematics("P")
    y = kin.output(P0).copy()
    J = kin.jacobian(P0).copy()
    kin.robot.arm.params[1] = 0.8          # a longer last link
    try:
        y2, J2 = kin.output(P0), kin.jacobian(P0)
        assert y2[2] - y[2] == pytest.approx(0.4 * np.sin(np.pi / 4))
        assert not np.allclose(J2, J)
    finally:
        kin.robot.arm.params[1] = 0.4
    np.testing.assert_array_equal(kin.output(P0), y)


@pytest.mark.parametrize("name", ["mobman.gains", "mobman.flows",
                                  "mobman.steppers", "mobman.algorithms"])
def test_engine_modules_are_documented(name):
    import importlib
    import inspect
    module = importlib.import_module(name)
    assert module.__doc__ and "(17)" in module.__doc__ + Gain.__doc__
    for attr in module.__all__:
        obj = getattr(module, attr)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert obj.__doc__, f"{name}.{attr} has no docstring"


def test_the_null_space_terms_jacobians_are_counted_and_kin_left_alone():
    """The dexterity gradient of (16) evaluates J 2 x size times per point."""
    kin = paper.kinematics("Q")
    p0 = paper.initial_configuration()
    before = (kin.njev, kin.q0.copy())
    plain = plan(kin, p0, paper.YD, algorithm="pinv", method="exponential")
    seek = plan(kin, p0, paper.YD, algorithm="pinv", method="exponential",
                nullspace="dexterity", nullspace_gain=0.5)
    assert seek.success and plain.success
    # at least one gradient (2 x size Jacobians) per accepted step
    assert seek.njev - plain.njev >= 2 * kin.size * seek.nsteps
    assert kin.njev == before[0] and np.array_equal(kin.q0, before[1])
