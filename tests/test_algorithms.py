"""The theta-flows (15), (16), (24), (29) and the paper's outcome."""

import numpy as np
import pytest

from mobman import EndogenousKinematics, SingularConfigurationError, paper, plan
from mobman.model import MobileManipulator, kinematic_car, rtr_arm


def log_slope(history):
    return np.polyfit(history.theta, np.log(history.error), 1)[0]


@pytest.mark.parametrize("algorithm", ["pinv", "extended"])
@pytest.mark.parametrize("gamma", [1.0, 2.5])
def test_exponential_rate_is_gamma(algorithm, gamma):
    # e(theta) = e(0) exp(-gamma theta) along (15) and (24)
    for start in paper.START_POINTS:
        res = paper.run(start, algorithm, gamma=gamma)
        assert res.success
        assert log_slope(res.history) == pytest.approx(-gamma, rel=0.02)
        e0 = res.history.error.iloc[0]
        assert res.theta == pytest.approx(np.log(e0 / res.tol) / gamma, rel=0.02)


def test_error_direction_is_kept_along_pinv():
    # de/dtheta = -gamma e: e(theta) stays parallel to e(0)
    h = paper.run("Q", "pinv").history
    E = h[["e1", "e2", "e3"]].to_numpy()
    unit = E / np.linalg.norm(E, axis=1, keepdims=True)
    np.testing.assert_allclose(unit, np.broadcast_to(unit[0], unit.shape),
                               atol=1e-4)


@pytest.mark.parametrize("start", list(paper.START_POINTS))
def test_adjoint_lyapunov_function_never_increases(start):
    # V = ||e||^2 / 2 along (29): dV/dtheta = -gamma e^T D e <= 0
    V = 0.5 * paper.run(start, "adjoint").history.error.to_numpy() ** 2
    assert np.all(np.diff(V) <= 1e-12 * V[:-1])


def test_paper_outcome(paper_runs):
    table, results = paper_runs
    outcome = {(r.start, r.algorithm): r.converged for r in table.itertuples()}
    assert outcome == {(s, a): not (s == "Q" and a == "adjoint")
                       for s in "PQR" for a in paper.ALGORITHMS}
    stall = results["Q", "adjoint"]
    assert stall.status == 3
    assert "stalled" in stall.message and "singular" in stall.message
    # it stalls because the dexterity collapses, not for lack of theta
    assert stall.history.dexterity.iloc[-1] < 1e-3 * stall.history.dexterity.iloc[0]
    assert stall.error > 1.0
    for key, res in results.items():
        if res.success:
            assert res.error <= res.tol
            assert np.linalg.norm(res.kin.output(res.p) - paper.YD) <= res.tol * 1.0001


def test_history_columns(paper_runs):
    _, results = paper_runs
    res = results["P", "pinv"]
    h = res.history
    assert list(h.columns[:3]) == ["theta", "error", "dexterity"]
    assert list(h.columns[-13:]) == res.kin.names
    assert h.theta.is_monotonic_increasing
    np.testing.assert_array_equal(h[res.kin.names].to_numpy()[-1], res.p)
    assert res.njev > 0 and res.nsteps == len(h) - 1


def test_newton_method_is_euler_with_unit_step():
    res = paper.run("R", "pinv", method="euler", step=1.0)
    assert res.success and res.nsteps <= 6
    # Newton converges faster than e^-theta
    assert res.history.error.iloc[2] < 1e-2 * res.history.error.iloc[0]


def test_euler_small_steps_follow_the_flow():
    res = paper.run("P", "pinv", method="euler", step=0.05)
    assert res.success
    assert log_slope(res.history) == pytest.approx(-1.0, rel=0.05)


def test_dexterity_nullspace_term():
    plain = paper.run("Q", "pinv")
    seek = paper.run("Q", "pinv", nullspace="dexterity", nullspace_gain=0.5)
    assert seek.success
    # the task error is untouched: same exponential rate
    assert log_slope(seek.history) == pytest.approx(-1.0, rel=0.02)
    # the self-motion raises the dexterity along the way
    assert seek.history.dexterity.min() > plain.history.dexterity.min()
    assert seek.history.dexterity.iloc[-1] > plain.history.dexterity.iloc[-1]


def test_custom_nullspace_term_moves_inside_kernel():
    # pull the joints towards x = 0 inside Ker J
    kin = paper.kinematics("P")

    def towards_zero(kin, p):
        omega = np.zeros(kin.size)
        omega[-3:] = p[-3:]
        return omega

    res = plan(kin, paper.initial_configuration(), paper.YD,
               nullspace=towards_zero)
    assert res.success
    assert log_slope(res.history) == pytest.approx(-1.0, rel=0.02)


@pytest.fixture(scope="module")
def degenerate():
    # an arm of zero length: y = (q1, q2, x2); with the car at rest and
    # heading 0 the direction q2 cannot be reached to first order
    robot = MobileManipulator(kinematic_car(), rtr_arm(0.0, 0.0))
    return EndogenousKinematics(robot, [5.0, 0.0, 0.0, 0.0])


def test_singular_configuration_raises_with_dexterity(degenerate):
    p = np.zeros(degenerate.size)
    assert degenerate.dexterity(p) < 1e-12
    for method in (degenerate.pinv, degenerate.nullspace_projector):
        with pytest.raises(SingularConfigurationError, match="singular") as info:
            method(p)
        assert info.value.dexterity < 1e-12
        np.testing.assert_array_equal(info.value.p, p)


def test_singular_configuration_in_plan(degenerate):
    p = np.zeros(degenerate.size)
    res = plan(degenerate, p, [0.0, 0.0, 1.0])
    assert not res.success and res.status == 2
    assert "singular configuration" in res.message
    assert "theta = 0" in res.message and "dexterity" in res.message
    assert np.all(np.isfinite(res.p))


def test_theta_max_reached():
    res = paper.run("P", "adjoint", theta_max=1.0)
    assert not res.success and res.status == 1
    assert res.theta == pytest.approx(1.0)
    assert "theta_max" in res.message
