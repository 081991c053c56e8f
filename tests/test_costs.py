"""Costs of the null-space term (16): gradients, the flow, results from P, Q, R."""

import math

import numpy as np
import pytest

from mobman import Problem, paper, plan
from mobman import costs
from mobman.costs import Dexterity, Energy, JointLimits, Obstacles
from mobman.model import MobileManipulator, kinematic_car
from mobman.report import log_slope
from mobman.robots import RTRArm
from mobman.scene import Scene, paper_scene
from mobman.status import Status

SCENE = paper_scene()
#: Declared limits of the RTR arm that the paper's p0 sits inside, near x2's
#: lower end (so the barrier is active there).
LOWER, UPPER = np.array([-3.0, -0.45, -3.0]), np.array([3.0, 3.0, 3.0])


def _central(cost, kin, p, step=1e-6):
    g = np.empty_like(p)
    for i in range(p.size):
        dp = np.zeros_like(p)
        dp[i] = step
        g[i] = (cost.value(kin.evaluate(p + dp, False), kin)
                - cost.value(kin.evaluate(p - dp, False), kin)) / (2 * step)
    return g


@pytest.fixture(scope="module")
def p_through():
    """The plain pinv flow's end from P: its motion goes through circles[0]."""
    return plan(paper.problem("P"), algorithm="pinv").p.copy()


# --- gradients ----------------------------------------------------------------
@pytest.mark.parametrize("make", [
    lambda: Obstacles(SCENE, 3.0),
    lambda: Obstacles(SCENE, 1.0, margin=1.0),
    lambda: Energy(2.0),
    lambda: JointLimits(5.0, LOWER, UPPER, margin=0.5),
    lambda: Obstacles(SCENE, 1.0) + 0.5 * Energy(1.0)],
    ids=["obstacles", "obstacles-margin", "energy", "joint-limits", "sum"])
def test_gradient_matches_central_differences(make, p_through):
    cost, kin = make(), paper.kinematics("P")
    p = p_through
    ev = kin.evaluate(p)
    g = cost.gradient(ev, kin)
    assert cost.value(ev, kin) > 0
    fd = _central(cost, kin, p)
    assert np.abs(g).max() > 0
    assert np.abs(g - fd).max() < 1e-6 * max(1.0, np.abs(g).max())


def test_obstacle_gradient_is_one_adjoint_sweep(p_through):
    kin = paper.kinematics("P").session()
    ev = kin.evaluate(p_through)
    before = kin.njev, kin.nfev
    Obstacles(SCENE, 1.0).gradient(ev, kin)
    assert (kin.njev - before[0], kin.nfev - before[1]) == (1, 0)


def test_node_gradient_states_are_the_evaluation_states(p_through):
    kin = paper.kinematics("P")
    ev = kin.evaluate(p_through)
    W = np.zeros((kin.steps + 1, 3, 4))
    C = np.empty((3, 4))
    kin.robot.arm.k_q(ev.qT, ev.x, kin.robot.arm.params, C)
    W[-1] = C
    traj, G = kin.node_gradient(p_through, W)
    assert np.array_equal(traj, ev.q)
    assert np.abs(G - ev.J[:, :G.shape[1]]).max() < 1e-12
    with pytest.raises(ValueError, match="^weights must have shape"):
        kin.node_gradient(p_through, np.zeros((3, 1, 4)))


def test_energy_value_and_sum_add():
    kin = paper.kinematics("P")
    ev = kin.evaluate(paper.initial_configuration())
    e, o = Energy(2.0), Obstacles(SCENE, 1.0)
    s = e + o
    assert s.value(ev, kin) == pytest.approx(e.value(ev, kin) + o.value(ev, kin))
    assert e.value(ev, kin) == pytest.approx(float(ev.p @ ev.p))
    assert np.array_equal((3 * e).gradient(ev, kin), 6.0 * ev.p)
    assert s.scene is SCENE and e.scene is None
    assert (0 * s).is_zero and not s.is_zero


def test_joint_limits_of_the_rtr_arm_are_none_and_the_cost_says_so():
    robot, c = paper.robot(), JointLimits(1.0)
    kin = paper.kinematics("P")
    ev = kin.evaluate(paper.initial_configuration())
    assert c.limits(robot) is None
    assert "no joint limits" in c.describe(robot)
    assert c.value(ev, kin) == 0.0 and not c.gradient(ev, kin).any()


def test_joint_limits_are_read_from_the_arm():
    class Limited(RTRArm):
        def __init__(self):
            super().__init__(paper.L2, paper.L3)
            self.lower, self.upper = LOWER.copy(), UPPER.copy()

    robot = MobileManipulator(kinematic_car(), Limited())
    lo, hi = JointLimits(1.0).limits(robot)
    assert np.array_equal(lo, LOWER) and np.array_equal(hi, UPPER)
    bad = paper.initial_configuration().copy()
    bad[-2] = -1.0
    q0 = paper.problem("P").q0
    with pytest.raises(ValueError, match="^p0: joint 'x2' = -1 is outside"):
        Problem(robot, q0, bad, paper.YD, cost=JointLimits(1.0))


# --- bad input ----------------------------------------------------------------
@pytest.mark.parametrize("call, message", [
    (lambda: Energy(-1.0), r"^weight must be a finite number >= 0, got -1\.0$"),
    (lambda: Energy(float("nan")), r"^weight must be a finite number >= 0"),
    (lambda: Energy("1"), r"^weight must be a finite number >= 0"),
    (lambda: Obstacles("scene"), r"^scene must be a mobman.Scene, got str$"),
    (lambda: Obstacles(SCENE, 1.0, margin=0.0), r"^margin must be"),
    (lambda: costs.cost("clearance"), r"^cost must be one of \["),
    (lambda: costs.cost("obstacles"), r"^cost 'obstacles' needs a scene"),
    (lambda: costs.resolve(3), r"^cost must be a mobman.costs.Cost"),
    (lambda: 2 * Energy(1.0) * -1, r"^scale must be a finite number >= 0"),
    (lambda: plan(paper.problem("P"), algorithm="adjoint", cost=Energy(1.0)),
     r"^cost applies to algorithm 'pinv' or algorithm 'extended' only"),
    (lambda: plan(paper.problem("P"), algorithm="pinv", cost="lowest"),
     r"^cost must be one of \["),
    (lambda: plan(paper.problem("P"), algorithm="pinv", nullspace="dexterity",
                  cost=Energy(1.0)), r"^give nullspace or cost, not both$"),
])
def test_bad_input_is_a_one_line_value_error(call, message):
    with pytest.raises(ValueError, match=message) as info:
        call()
    assert "\n" not in str(info.value)


def test_a_start_inside_an_obstacle_is_refused_before_any_run():
    blocked = Scene(circles=[(5.2, 0.0, 0.4)])
    with pytest.raises(ValueError, match=r"^circles\[0\] .* overlaps the start"):
        paper.problem("P").replace(scene=blocked)
    pr = paper.problem("P")
    kin = pr.kinematics()
    with pytest.raises(ValueError, match=r"^circles\[0\] .* overlaps the start"):
        plan(kin, pr.p0, pr.yd, cost=Obstacles(blocked, 1.0))
    with pytest.raises(ValueError, match=r"^circles\[0\] .* overlaps the start"):
        Problem(pr.robot, pr.q0, pr.p0, pr.task, cost=Obstacles(blocked, 1.0))


# --- the flow (16) ------------------------------------------------------------
@pytest.mark.parametrize("cost", [
    Obstacles(SCENE, 10.0), Energy(1.0), JointLimits(5.0, LOWER, UPPER, margin=0.5),
    Dexterity(1.0), Energy(1.0) + Obstacles(SCENE, 10.0)],
    ids=["obstacles", "energy", "joint-limits", "dexterity", "sum"])
def test_every_cost_keeps_the_exponential_error_decay(cost):
    res = plan(paper.problem("R"), algorithm="pinv", cost=cost, theta_max=3.0)
    assert res.status == Status.THETA_MAX
    plain = plan(paper.problem("R"), algorithm="pinv", theta_max=3.0)
    assert np.abs(res.p - plain.p).max() > 1e-3        # the move moved it
    assert log_slope(res.history) == pytest.approx(-paper.GAMMA, abs=1e-4)


@pytest.mark.parametrize("cost", [Obstacles(SCENE, 10.0), Energy(1.0)],
                         ids=["obstacles", "energy"])
def test_the_extended_move_keeps_the_decay(cost):
    kin = paper.kinematics("P")
    p = paper.initial_configuration()
    J, JE = kin.jacobian(p), kin.extended_pinv(p)
    assert np.abs(J @ JE - np.eye(3)).max() < 1e-10
    assert np.abs(J @ (JE @ J - np.eye(kin.size))).max() < 1e-10
    res = plan(paper.problem("R"), algorithm="extended", cost=cost,
               theta_max=0.5)
    assert log_slope(res.history) == pytest.approx(-paper.GAMMA, abs=1e-4)


@pytest.mark.parametrize("algorithm, method", [
    ("pinv", "RK45"), ("pinv", "exponential"), ("extended", "exponential")])
def test_weight_zero_is_the_plain_flow_bit_for_bit(algorithm, method):
    pr = paper.problem("Q")
    plain = plan(pr, algorithm=algorithm, method=method)
    zero = plan(pr, algorithm=algorithm, method=method,
                cost=Obstacles(SCENE, 0.0) + Energy(0.0))
    assert np.array_equal(plain.p, zero.p)
    assert plain.njev == zero.njev and plain.theta == zero.theta


def test_dexterity_cost_is_the_dexterity_option_bit_for_bit():
    pr = paper.problem("R")
    a = plan(pr, algorithm="pinv", nullspace="dexterity", theta_max=2.0)
    b = plan(pr, algorithm="pinv", cost=Dexterity(1.0), theta_max=2.0)
    assert np.array_equal(a.p, b.p) and a.njev == b.njev


class _Broken(costs.Cost):
    name = "broken"

    def value(self, evaluation, kin):
        return 0.0

    def gradient(self, evaluation, kin):
        return np.full(kin.size, np.nan)


def test_a_non_finite_gradient_ends_the_run_naming_the_cost():
    res = plan(paper.problem("P"), algorithm="pinv", cost=_Broken(1.0))
    assert res.status == Status.NON_FINITE and not res.success
    assert "gradient of the cost _Broken(weight=1)" in res.message


def test_a_goal_no_collision_free_motion_reaches_is_a_status():
    # a ring of obstacles around the goal's projection: every point from
    # which the arm reaches y_d lies inside one, so no motion is collision-free
    ring = Scene(circles=[(1.6 * math.cos(a), 1.6 * math.sin(a), 1.45)
                          for a in np.arange(8) * math.pi / 4], footprint=0.5)
    res = plan(paper.problem("P").replace(scene=ring), algorithm="pinv",
               method="exponential")
    assert res.status == Status.COLLIDES and res.reached and not res.success
    assert res.error < paper.TOL and res.clearance < 0
    assert "overlaps circles[" in res.message
    assert res.message.startswith(Status.COLLIDES.message)


def test_clearance_is_nan_without_a_scene_and_a_column_with_one():
    plain = plan(paper.problem("P"), algorithm="pinv")
    assert math.isnan(plain.clearance)
    assert "clearance" not in paper.summary("P", plain)
    inside = plan(paper.problem("P").replace(scene=SCENE), algorithm="pinv")
    assert inside.clearance < 0
    assert paper.summary("P", inside)["clearance"] == inside.clearance


# --- results from the paper's starts -------------------------------------------
def test_obstacle_cost_clears_the_scene_from_p_q_r():
    from mobman.obstacles_report import scene_table
    t = scene_table()
    assert t.reached.all()
    plain = t[t.run != "pinv + obstacles"]
    assert (plain.clearance < 0).all()
    # reached through an obstacle: a result with its own status, not a success
    assert (plain.status == Status.COLLIDES).all() and not plain.converged.any()
    avoid = t[t.run == "pinv + obstacles"]
    assert (avoid.clearance > 0).all() and len(avoid) == 3
    assert (avoid.status == Status.CONVERGED).all() and avoid.converged.all()
    assert (avoid.error < paper.TOL).all()


def test_energy_cost_matches_ipopt_from_p_and_r():
    pytest.importorskip("casadi")
    from mobman.obstacles_report import energy_table
    t = energy_table().set_index("start")
    for s in "PR":
        assert abs(t.ratio[s] - 1) < 0.01
    # from Q the flow ends on a lower local minimum than IPOPT from p0;
    # IPOPT started at the flow's end stays there
    assert t.ratio["Q"] < 0.99
    assert t.ipopt_from_flow_norm["Q"] == pytest.approx(t.flow_norm["Q"],
                                                        rel=0.01)


def test_bench_obstacle_gradient_spends_one_integration():
    """The gradient is one sweep (one njev); its time against a Jacobian is
    what ``python -m mobman bench`` reports, not asserted here (a timing
    assertion fails at random on a loaded machine)."""
    from mobman.bench import obstacle_gradient_cost
    row = obstacle_gradient_cost(repeat=2, number=5, points=2)
    assert row["njev_per_gradient"] == 1
    assert np.isfinite(row["ratio"]) and row["ratio"] > 0


def test_atlas_rows_in_a_scene_have_a_clearance_column(tmp_path):
    import concurrent.futures as cf
    from mobman import atlas
    from mobman.obstacles_report import scene_problem
    kw = dict(algorithms=("pinv",), executor=cf.ThreadPoolExecutor(1),
              progress=False, cache_dir=tmp_path)
    t = atlas.sweep([5.0], [0.0, np.pi], problem=scene_problem, **kw)
    assert list(t.columns) == atlas.COLUMNS + ["clearance"]
    assert (t.clearance < 0).all()          # P and R: through the obstacles
    avoid = atlas.sweep([5.0], [0.0, np.pi], problem=scene_problem,
                        problem_options={"weight": 10.0}, **kw)
    assert (avoid.clearance > 0).all() and avoid.converged.all()
    plain = atlas.sweep([5.0], [0.0], **kw)
    assert list(plain.columns) == atlas.COLUMNS


def test_dexterity_cost_reproduces_notebook_09s_dexterity_seeking_run():
    kin, p0 = paper.kinematics("Q"), paper.initial_configuration()
    a = plan(kin, p0, paper.YD, algorithm="pinv", nullspace="dexterity",
             nullspace_gain=0.5)
    b = plan(kin, p0, paper.YD, algorithm="pinv", cost=Dexterity(0.5))
    assert a.success and np.array_equal(a.p, b.p)
    assert a.njev == b.njev and a.theta == b.theta


def test_a_problem_with_a_scene_and_a_cost_pickles():
    import pickle
    from mobman.obstacles_report import scene_problem
    pr = scene_problem(5.0, 0.0, weight=10.0)
    back = pickle.loads(pickle.dumps(pr))
    assert back.scene == pr.scene and repr(back.cost) == repr(pr.cost)
    a = plan(pr, algorithm="pinv")
    b = plan(back, algorithm="pinv")
    assert np.array_equal(a.p, b.p) and a.clearance == b.clearance


def test_joint_limits_of_a_urdf_arm_come_from_its_file():
    pytest.importorskip("pinocchio")
    from mobman.robots import panda
    arm = panda()
    robot = MobileManipulator(kinematic_car(), arm)
    lo, hi = JointLimits(1.0).limits(robot)
    assert np.array_equal(lo, arm.lower) and np.array_equal(hi, arm.upper)
    assert np.isfinite(lo).all() and (lo < hi).all()
    assert "limits" in JointLimits(1.0).describe(robot)


# --- the chapter's helpers --------------------------------------------------------
class _WrongEnergy(Energy):
    """Energy with a gradient off by a factor 2 (check_gradient must see it)."""

    def gradient(self, evaluation, kin):
        return 2.0 * super().gradient(evaluation, kin)


def test_check_gradient_passes_exact_gradients_and_catches_a_wrong_one(p_through):
    kin = paper.kinematics("P")
    assert costs.check_gradient(Obstacles(SCENE, 10.0), kin, p_through) < 1e-7
    assert costs.check_gradient(Energy(1.0), kin, p_through) < 1e-7
    assert costs.check_gradient(_WrongEnergy(1.0), kin, p_through) > 0.4


@pytest.mark.parametrize("call, message", [
    (lambda kin, p: costs.check_gradient("energy", kin, p), "^cost must be a mobman.costs.Cost"),
    (lambda kin, p: costs.check_gradient(Energy(1.0), kin, p, step=0), "^step must be > 0"),
    (lambda kin, p: costs.check_gradient(Energy(1.0), kin, p, step=-1), "^step must be a finite number"),
    (lambda kin, p: costs.check_gradient(Energy(1.0), kin, p[:3]), "p"),
])
def test_check_gradient_bad_input(call, message):
    kin = paper.kinematics("P")
    with pytest.raises(ValueError, match=message):
        call(kin, paper.initial_configuration())


def test_decay_table_gives_the_rate_gamma_for_every_cost():
    from mobman.obstacles_report import decay_table
    t = decay_table({"obstacles": Obstacles(SCENE, 10.0), "energy": Energy(1.0)},
                    theta_max=2.0)
    assert list(t.cost) == ["obstacles", "energy"]
    assert np.allclose(t.slope, -paper.GAMMA, atol=1e-4)
    assert (t.moved > 1e-3).all()
    with pytest.raises(ValueError, match="^costs must be a non-empty dict"):
        decay_table({})


def test_projected_moves_orthogonal_descends_oblique_is_longer():
    from mobman.obstacles_report import projected_moves
    t = projected_moves(Obstacles(SCENE, 10.0), method="exponential")
    assert list(t.start) == ["P", "Q", "R"]
    assert (t.rate_orthogonal < 0).all()                 # (16) descends c
    # I - J#J is an orthogonal projector: <g, (J#J - I) g> = -|(J#J - I) g|^2
    assert np.allclose(t.rate_orthogonal, -t.orthogonal ** 2, rtol=1e-8)
    assert (t.orthogonal <= t.gradient * (1 + 1e-12)).all()  # a projection
    assert (t.oblique > t.orthogonal).all()
    assert (t.rate_oblique > 0).any()                    # uphill somewhere
