"""Throughput: the compiled frozen flow of the built-in gains gives the
generic path's results, and the benchmark's reference Jacobian is the
Jacobian (8)."""

import numpy as np
import pytest

from mobman import EndogenousKinematics, bench, paper, plan, steppers
from mobman.errors import SingularConfigurationError
from mobman.flows import ThetaFlow
from mobman.frozen import _pinv_frozen, dexterity, equal, frozen
from mobman.gains import ALGORITHMS, Adjoint, Pseudoinverse
from mobman.jacobian import SINGULAR_THRESHOLD
from mobman.jacobian import dexterity as numpy_dexterity

P0 = paper.initial_configuration()
#: Starts where the adjoint flow converges and where it stalls (Q).
STARTS = [[1.0, 0.5, 0.0, 0.0], [-2.0, 1.0, np.pi / 2, 0.0],
          paper.start_posture("Q")]


def generic(name):
    """The built-in gain as a user-defined subclass: the generic path."""
    return type(f"User{name}", (ALGORITHMS[name],), {})


@pytest.mark.parametrize("name", ["pinv", "extended", "adjoint"])
@pytest.mark.parametrize("start", STARTS)
def test_compiled_and_generic_paths_agree(name, start):
    kin = EndogenousKinematics(paper.robot(), start)
    fast = plan(kin, P0, paper.YD, algorithm=name, method="exponential")
    slow = plan(kin, P0, paper.YD, algorithm=generic(name),
                method="exponential")
    assert (fast.status, fast.nsteps, fast.njev, fast.nfev) == \
        (slow.status, slow.nsteps, slow.njev, slow.nfev)
    np.testing.assert_array_equal(fast.history.to_numpy(),
                                  slow.history.to_numpy())
    assert fast.message == slow.message


def test_the_paper_stall_is_kept():
    kin = EndogenousKinematics(paper.robot(), paper.start_posture("Q"))
    assert plan(kin, P0, paper.YD, algorithm="adjoint",
                method="exponential").status == 3


def point_at(gain, p=P0, start="P"):
    flow = ThetaFlow(paper.kinematics(start), paper.YD, gain, 1.0, 100)
    return flow.at(p)


@pytest.mark.parametrize("gain", [generic("pinv")(), generic("adjoint")(),
                                  Pseudoinverse(nullspace="dexterity"),
                                  ALGORITHMS["damped"]()])
def test_other_gains_take_the_generic_path(gain):
    assert frozen(point_at(gain)) is None


@pytest.mark.parametrize("gain", [Pseudoinverse(), Adjoint(),
                                  ALGORITHMS["extended"]()])
def test_frozen_flow_is_the_gains(gain):
    pt = point_at(gain)
    G = type(gain).matrix(gain, pt)          # the generic gain
    M, lam, V, ve = frozen(pt)
    np.testing.assert_allclose(pt.G, G, atol=1e-13)
    np.testing.assert_allclose(M, pt.J @ G, atol=1e-13)
    np.testing.assert_allclose(V @ np.diag(lam) @ V.T, 0.5 * (M + M.T),
                               atol=1e-12)
    np.testing.assert_allclose(ve, V.T @ pt.e, atol=1e-14)
    assert pt.dexterity == pytest.approx(numpy_dexterity(pt.J), rel=1e-12)


def test_singular_jacobian_is_refused_on_the_compiled_path():
    J = np.zeros((3, 13))
    J[0, 0] = J[1, 1] = 1.0                  # rank 2
    assert _pinv_frozen(J)[-1] < SINGULAR_THRESHOLD

    class Rank2(ThetaFlow):
        def _integrate(self, p, derivatives):
            ev = super()._integrate(p, derivatives)
            ev.J.flags.writeable = True
            ev.J[:] = J
            return ev
    flow = Rank2(paper.kinematics("P"), paper.YD, Pseudoinverse(), 1.0, 10)
    with pytest.raises(SingularConfigurationError):
        frozen(flow.at(P0))


def test_compiled_dexterity_is_numpys():
    kin = paper.kinematics("R")
    rng = np.random.default_rng(1)
    for _ in range(10):
        J = kin.jacobian(P0 + 0.5 * rng.normal(size=P0.size))
        assert dexterity(J) == numpy_dexterity(J)


def test_compiled_equal_is_numpys():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 3))
    for b in (a.copy(), a + 1e-16 * (a == a.max()), np.where(a == a.min(), np.nan, a)):
        assert equal(a, b) == bool((a == b).all())
    nan = np.full(3, np.nan)
    assert not equal(nan, nan.copy())
    assert equal(np.r_[0.0], np.r_[-0.0])


def test_the_flow_keeps_its_last_point_by_value():
    """A new array equal to the last point's p is the kept point: no new
    integration; a different one (or a NaN) is integrated."""
    kin = paper.kinematics("P")
    flow = ThetaFlow(kin, paper.YD, Pseudoinverse(), 1.0, 100)
    point = flow.at(P0)
    assert flow.at(P0.copy()) is point and flow.njev == 1
    assert flow.error(np.array(P0)) is point.e and flow.nfev == 0
    moved = P0.copy()
    moved[-1] += 1e-12
    assert flow.at(moved) is not point and flow.njev == 2
    assert len(flow.history(P0).columns) == 3 + 3 + P0.size


def test_reference_jacobian_is_the_jacobian():
    kin, points = bench.bench_configurations()
    ref = bench.Reference(kin)
    for p in points:
        np.testing.assert_allclose(ref(p), kin.jacobian(p), rtol=0,
                                   atol=1e-12)


@pytest.mark.slow
def test_reference_refuses_another_model():
    from mobman.model import MobileManipulator, rtr_arm, unicycle
    kin = EndogenousKinematics(MobileManipulator(unicycle(), rtr_arm()),
                               [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="car with the RTR arm"):
        bench.Reference(kin)


def test_plan_benchmark_rows():
    from mobman import compiled_loop
    advance = compiled_loop.advance
    grid, rand = bench.plan_benchmark(grid={"exponential": (1, 2)},
                                      rounds=1, random=3)
    assert (grid["starts"], rand["starts"]) == ("grid", "random")
    assert grid["plans"] == 2 * len(paper.ALGORITHMS)
    assert rand["plans"] == 3 * len(paper.ALGORITHMS)
    for row in (grid, rand):
        assert row["jacobians"] > 0 and row["njev"] > 0
        assert 0 < row["kernel_share"] < 1
        # the compiled loop holds the kernel's calls but the start's: more
        # of the time than the kernel's share less one Jacobian, not all
        assert row["kernel_share"] * 0.5 < row["loop_share"] < 1
        assert row["loop"] == "compiled"
    python, rk45 = bench.plan_benchmark(grid={"exponential": (1, 2),
                                              "RK45": (1, 1)},
                                        rounds=1, random=0, compiled=False)
    assert (python["loop"], rk45["loop"]) == ("python", "python")
    # entered, but it returns at once: a check of the stepper, no run
    assert 0 <= python["loop_share"] < 0.02 and 0 <= rk45["loop_share"] < 0.02
    assert compiled_loop.advance is advance          # the timer is taken out
    # the same runs on either path: the same counts
    assert (python["njev"], python["nfev"]) == (grid["njev"], grid["nfev"])


def test_target_lines_compare_the_compiled_rows_with_their_bounds():
    """The targets block reads the compiled exponential rows (not the Python
    path's, listed first here), the routes' ratio and the arm's share; a
    value equal to its bound meets it, one just above does not, and a
    target with nothing measured says so."""
    import pandas as pd
    bound = bench.TARGETS

    def plans(plan, random, loop="compiled"):
        return [{"method": "exponential", "starts": "grid", "loop": "python",
                 "jacobians": 1.0},                     # never read
                {"method": "exp/doubling", "starts": "grid",
                 "loop": "compiled", "jacobians": 1.0},
                {"method": "exponential", "starts": "grid", "loop": loop,
                 "jacobians": plan},
                {"method": "exponential", "starts": "random", "loop": loop,
                 "jacobians": plan * random}]

    def verdicts(plan, random, adjoint, arm, loop="compiled"):
        routes = pd.DataFrame({"kin_adjoint_over_kin_jacobian": [adjoint]})
        out = bench.target_lines(plans(plan, random, loop), routes,
                                 None if arm is None else {"arm_share": arm})
        assert out[0].startswith("speed targets") and len(out) == 5
        return [line.rsplit(": ", 1)[1] for line in out[1:]]

    at = verdicts(bound["plan"], bound["random"], bound["adjoint"], bound["arm"])
    assert at == ["met"] * 4
    above = verdicts(bound["plan"] * 1.001, bound["random"] * 1.001,
                     bound["adjoint"] * 1.001, bound["arm"] * 1.001)
    assert above == ["not met"] * 4
    assert verdicts(20.0, 1.0, 0.5, 0.05) == ["not met", "met", "met", "met"]
    off = verdicts(20.0, 1.0, 0.5, None, loop="python")
    assert off == ["not measured (the compiled loop is off)"] * 2 + [
        "met", "not measured"]
    lines = bench.target_lines(plans(15.04, 1.0),
                               pd.DataFrame({"kin_adjoint_over_kin_jacobian": [0.5]}),
                               {"arm_share": 0.067})
    assert "15.04 J_rk4, target <= 15 J_rk4: not met" in lines[1]
    assert "6.7 %, target <= 10 %: met" in lines[4]


def test_route_lines_name_the_size_and_the_ratio():
    routes = bench.jacobian_routes(harmonics=(bench.PAPER_HARMONICS,),
                                   dense=False, repeat=2, number=2, points=2)
    out = bench.route_lines(routes)
    assert "13 coordinates" in out[0] and len(out) == 3
    ratio = routes.kin_adjoint_over_kin_jacobian.iloc[0]
    assert f"({ratio:.2f}x;" in out[2] and routes.deviation.iloc[0] < 1e-12


def test_random_starts_are_seeded_and_in_range():
    starts = bench.random_starts(40)
    assert starts == bench.random_starts(40) != bench.random_starts(40, 1)
    r, a, h = np.array(starts).T
    assert ((1 <= r) & (r <= 8)).all() and ((0 <= a) & (a < 2 * np.pi)).all()
    assert set(h[::2]) == {0.0} and set(h[1::2]) == {np.pi / 2}


def test_controller_option_is_checked():
    kin = paper.kinematics("P")
    with pytest.raises(ValueError, match="controller must be one of"):
        plan(kin, P0, paper.YD, method="exponential", controller="pid")


def test_controller_factor_follows_the_h2_growth():
    from mobman import steppers
    def f(ratio, most):                           # the stepper's bounds
        return steppers._factor(ratio, most, steppers.EXP_TARGET,
                                steppers.EXP_MIN_FACTOR)
    assert f(0.0, 4.0) == 4.0                     # no deviation: the most
    ratio = 0.2                                   # inside the bounds
    h = f(ratio, 4.0)
    assert ratio * h ** 2 == pytest.approx(steppers.EXP_TARGET)
    assert f(1e6, 0.5) == steppers.EXP_MIN_FACTOR  # a wild miss: the least
    assert f(1.5, steppers.EXP_SHRINK) <= steppers.EXP_SHRINK


@pytest.mark.parametrize("name", ["pinv", "extended", "adjoint"])
def test_predictive_controller_rejects_fewer_trials(name):
    """Over a few atlas starts, the predictive controller reaches the same
    outcomes with fewer integrations than doubling after each step."""
    runs = {}
    for controller in ("doubling", "predictive"):
        runs[controller] = [
            plan(paper.polar_problem(r, a, 0.0), algorithm=name,
                 method="exponential", controller=controller)
            for r, a, _ in bench.random_starts(6)]
    for old, new in zip(runs["doubling"], runs["predictive"]):
        assert old.status == new.status
    cost = {c: sum(r.njev + r.nfev for r in rs) for c, rs in runs.items()}
    assert cost["predictive"] < 0.8 * cost["doubling"]


def test_predictive_is_the_default_controller():
    stepper = steppers.METHODS["exponential"]
    assert stepper.options["controller"] == "predictive"
    res = plan(paper.problem("P"), method="exponential")
    again = plan(paper.problem("P"), method="exponential", controller="predictive")
    assert res.theta == again.theta and res.njev == again.njev
    with pytest.raises(ValueError, match="controller must be one of"):
        plan(paper.problem("P"), method="exponential", controller="halving")


def test_controller_changes_marks_starts_on_the_edge_of_a_band():
    """Given both tables: the changed rows only, and for each how many grid
    neighbours had the other outcome under the doubling controller."""
    import pandas as pd
    radii, angles = [1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0]
    rows = [(r, a, 0.0, "adjoint") for r in radii for a in angles]
    before = pd.DataFrame(rows, columns=["radius", "angle", "heading", "algorithm"])
    # a band: angle 1.0 fails at every radius under the doubling controller
    before["converged"] = before.angle != 1.0
    before["status"] = np.where(before.converged, 0, 3)
    before["error"], before["njev"] = 0.01, 20
    after = before.copy()
    flip = (after.radius == 2.0) & (after.angle.isin([1.0, 3.0]))
    after.loc[flip, "converged"] = ~after.loc[flip, "converged"]
    after.loc[flip, "status"] = np.where(after.loc[flip, "converged"], 0, 3)
    changed = bench.controller_changes(before=before, after=after)
    assert list(zip(changed.radius, changed.angle)) == [(2.0, 1.0), (2.0, 3.0)]
    # (2, 1) fails inside the band: its angle neighbours 0 and 2 converge;
    # (2, 3) converges, and so do all four neighbours (angle 0 wraps round)
    assert list(changed.neighbours_differ) == [2, 0]
    assert list(changed.converged_predictive) == [True, False]


def test_compiled_frozen_gives_numpys_symmetric_part_and_the_finite_flag():
    """One compiled call returns sym(M) with NumPy's bits of 0.5 (M + M^T),
    and whether G is finite (the flow's check, without a second call)."""
    from mobman.frozen import _adjoint_frozen, _extended_frozen
    kin = paper.kinematics("P")
    pt = ThetaFlow(kin, paper.problem("P").yd, Pseudoinverse(), 1.0, 100).at(P0)
    J = np.array(pt.J)
    for out in (_pinv_frozen(J), _adjoint_frozen(J),
                _extended_frozen(J, np.array(pt.extended_jacobian()))):
        G, M, sym, finite, _ = out
        assert np.array_equal(sym, 0.5 * (M + M.T)) and finite is True
    bad = J.copy()
    bad[0, 0] = np.inf
    assert _adjoint_frozen(bad)[3] is False
    G, M, sym, finite, d = _pinv_frozen(np.zeros((3, 13)))   # singular
    assert d < SINGULAR_THRESHOLD and finite is True and not sym.any()


def test_a_non_finite_gain_on_the_compiled_path_is_a_flow_stop():
    """The compiled call's finite flag stops the run as the generic check
    does: FlowStop, status NON_FINITE, naming the gain."""
    import types

    from mobman.flows import FlowStop
    from mobman.status import Status
    flow = ThetaFlow(paper.kinematics("P"), paper.problem("P").yd, Adjoint(),
                     1.0, 100)
    good = flow.at(P0)
    J = np.array(good.J)
    J[1, 4] = np.inf                          # G = J^T is not finite
    point = types.SimpleNamespace(flow=flow, J=J, e=good.e, p=good.p)
    with pytest.raises(FlowStop, match="from the gain G") as info:
        frozen(point)
    assert info.value.status is Status.NON_FINITE
