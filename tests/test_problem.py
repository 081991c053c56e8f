"""The problem as an object, one evaluation path, the Status enum (issue 16).

A Problem is checked in one place; plan(problem) is plan(kin, p0, yd) bit
for bit; a sweep, a peers table and a bench of another robot are the same
calls with another Problem; the evaluation memo owns its keys; nothing
outside kinematics.py reads the kinematics' private state.
"""

import re
from pathlib import Path

import numpy as np
import pytest

import mobman
from mobman import Problem, Status, atlas, paper, peers, plan, report
from mobman.flows import ThetaFlow
from mobman.gains import Pseudoinverse
from mobman.jacobian import compiled_dexterity, dexterity
from mobman.model import unicycle_with_rtr_arm
from mobman.peers._cache import SerialExecutor
from mobman.problem import polar_start
from mobman.tasks import PositionTask

ROOT = Path(__file__).resolve().parents[1]
P0 = paper.initial_configuration()


def unicycle_problem(radius, angle, heading=0.0):
    """A problem builder for the unicycle with the RTR arm (module level,
    so that atlas.sweep can name it)."""
    robot = unicycle_with_rtr_arm()
    nb = 2 * 2 + 1
    p0 = np.zeros(2 * nb + robot.arm.p)
    p0[0], p0[nb] = paper.LAMBDA0
    p0[2 * nb:] = (0.0, np.pi / 2, np.pi / 4)
    return Problem(robot, polar_start(radius, angle, heading), p0,
                   PositionTask(paper.YD))


# --- Status ----------------------------------------------------------------

def test_status_is_an_int_with_a_message():
    assert Status.STALLED == 3 and int(Status.SINGULAR) == 2
    assert [int(s) for s in Status] == list(range(10))
    assert Status(0).message == "converged: ||e|| < tol"
    assert Status.STALLED.message.startswith("stalled")
    assert mobman.algorithms.MESSAGES[3] == Status.STALLED.message
    assert f"{Status.STALLED}" == "3"       # tables and f-strings: the integer


def test_plan_returns_a_status_whose_message_starts_the_runs():
    res = paper.run("Q", "adjoint")
    assert res.status is Status.STALLED
    assert res.message.startswith(res.status.message)
    ok = paper.run("P", "pinv")
    assert ok.status is Status.CONVERGED and ok.success


# --- Problem -----------------------------------------------------------------

def good():
    return dict(robot=paper.robot(), q0=paper.start_posture("P"), p0=P0,
                task=PositionTask(paper.YD))


@pytest.mark.parametrize("field, value, match", [
    ("robot", "car", r"robot must be a MobileManipulator"),
    ("q0", [1.0, 2.0], r"q0 must"),
    ("q0", [np.nan, 0, 0, 0], r"q0 must"),
    ("p0", np.zeros(12), r"p0 must"),
    ("p0", "abc", r"p0 must be an array of numbers"),
    ("task", "goal", r"task must be"),
    ("task", [0.0, 0.0], r"task must be"),
    ("gamma", 0.0, r"gamma must"),
    ("gamma", "1", r"gamma must"),
    ("tol", -1.0, r"tol must"),
    ("theta_max", np.inf, r"theta_max must"),
    ("T", 0.0, r"T must"),
    ("harmonics", 1.5, r"harmonics must"),
    ("steps", 0, r"steps must"),
    ("scene", object(), r"scene must be a mobman.Scene or None"),
    ("cost", object(), r"cost must be a mobman.costs.Cost"),
])
def test_bad_problem_is_a_one_line_value_error_naming_the_field(field, value,
                                                                match):
    args = {**good(), field: value}
    with pytest.raises(ValueError, match=match) as info:
        Problem(**args)
    assert "\n" not in str(info.value)


def test_problem_owns_read_only_copies():
    q0, p0 = paper.start_posture("P"), P0.copy()
    prob = Problem(paper.robot(), q0, p0, paper.YD)
    q0[0] = p0[0] = 99.0
    assert prob.q0[0] == 5.0 and prob.p0[0] == 0.01
    with pytest.raises(ValueError):
        prob.p0[0] = 1.0
    assert isinstance(prob.task, PositionTask)   # an array is a position task
    assert np.array_equal(prob.yd, paper.YD)


def test_a_non_position_task_needs_with_task():
    class Other(mobman.tasks.Task):
        r = 3

    prob = Problem(**{**good(), "task": Other()})
    robot = prob.robot
    if hasattr(robot, "with_task"):
        pytest.skip("this robot has with_task (the robots helper's work)")
    with pytest.raises(ValueError, match="with_task") as info:
        prob.kinematics()
    assert "\n" not in str(info.value)


def test_paper_problem_is_the_papers_set_up():
    prob = paper.problem("Q")
    assert np.array_equal(prob.q0, paper.start_posture("Q"))
    assert np.array_equal(prob.p0, paper.initial_configuration())
    assert (prob.gamma, prob.tol, prob.T, prob.harmonics) == (
        paper.GAMMA, paper.TOL, 1.0, 2)
    other = paper.problem("R", q04=0.3, x02=2.0, harmonics=3)
    assert other.q0[3] == 0.3 and other.p0[-2] == 2.0
    assert other.size == 2 * 7 + 3 == other.kinematics().size
    with pytest.raises(ValueError, match="start"):
        paper.problem("S")


@pytest.mark.parametrize("start, algorithm", [("P", "pinv"), ("Q", "adjoint"),
                                              ("R", "extended")])
def test_plan_problem_equals_plan_kin_bit_for_bit(start, algorithm):
    prob = paper.problem(start)
    a = plan(prob, algorithm=algorithm, method="exponential")
    b = plan(paper.kinematics(start), paper.initial_configuration(), paper.YD,
             algorithm=algorithm, method="exponential")
    assert (a.status, a.theta, a.error, a.njev, a.nfev) == \
        (b.status, b.theta, b.error, b.njev, b.nfev)
    assert np.array_equal(a.p, b.p)
    assert a.history.equals(b.history)
    assert a.problem is prob and b.problem is None


def test_plan_problem_overrides_and_refuses_p0():
    prob = paper.problem("P")
    loose = plan(prob, algorithm="pinv", tol=0.5)
    assert loose.tol == 0.5 and loose.success and prob.tol == paper.TOL
    with pytest.raises(ValueError, match="p0 and yd are the problem's"):
        plan(prob, P0, paper.YD)
    with pytest.raises(ValueError, match="needs a Problem"):
        plan(paper.kinematics("P"))


def test_one_polar_start():
    q = polar_start(2.0, np.pi / 3, 0.5, (0.1,))
    assert np.array_equal(q, [2.0 * np.cos(np.pi / 3), 2.0 * np.sin(np.pi / 3),
                              0.5, 0.1])
    assert np.array_equal(report.polar_posture(2.0, np.pi / 3, 0.5, 0.1), q)
    assert polar_start(1.0, 0.0).shape == (3,)
    sources = "".join(p.read_text() for p in (ROOT / "mobman").rglob("*.py")
                      if p.name != "problem.py")
    assert not re.search(r"radius \* np\.cos\(angle\)|r \* np\.cos\(a\)", sources)


# --- another robot: the same calls with another Problem ------------------------

def test_sweep_of_the_unicycle_problem():
    radii, angles = np.array([4.0, 6.0]), np.array([0.0, np.pi / 2])
    table = atlas.sweep(radii, angles, algorithms=("pinv",), problem=unicycle_problem,
                        executor=SerialExecutor(), progress=False)
    assert len(table) == 4 and table.converged.all()
    one = plan(unicycle_problem(6.0, np.pi / 2), algorithm="pinv",
               method="exponential")
    row = table[(table.radius == 6.0) & (table.angle == np.pi / 2)].iloc[0]
    assert (row.theta, row.njev, row.status) == (one.theta, one.njev, one.status)
    assert row.x == pytest.approx(0.0, abs=1e-12) and row.y == 6.0
    with pytest.raises(ValueError, match="module-level function"):
        atlas.sweep(radii, angles, problem=lambda r, a, h: None, progress=False)
    with pytest.raises(ValueError, match="problem_options"):
        atlas.sweep(radii, angles, problem=unicycle_problem, x02=1.0,
                    progress=False)


def test_sweep_of_the_paper_is_the_default_builder():
    radii, angles = np.array([5.0]), np.array([np.pi / 2])
    table = atlas.sweep(radii, angles, algorithms=("adjoint",),
                        executor=SerialExecutor(), progress=False)
    run = paper.run("Q", "adjoint", method="exponential")
    assert (table.status.iloc[0], table.theta.iloc[0]) == (run.status, run.theta)


def test_compare_of_the_unicycle_problem():
    prob = unicycle_problem(5.0, 0.0)
    table = peers.compare(prob, algorithms=("pinv", "adjoint"),
                          peers=("least_squares, analytic J",))
    assert list(table.start.unique()) == ["problem"]
    assert table.converged.all()
    for p in table.p:
        assert np.linalg.norm(prob.kinematics().output(p) - prob.yd) < prob.tol
    # CasADi's coefficient NLP runs through a Callback (tests/
    # test_peers_robots.py); multiple shooting needs the car's model
    with pytest.raises(ValueError, match="needs the paper's car"):
        peers.compare(prob, casadi=("casadi multiple shooting",))


def test_bench_of_the_unicycle_problem():
    from mobman import bench
    # (on the Python path: the compiled loop is tests/test_compiled_loop.py's
    # subject, and would be compiled for the unicycle only for this test)
    rows = bench.plan_benchmark(grid={"exponential": (2, 2)}, rounds=1,
                                problem=unicycle_problem, compiled=False)
    assert rows[0]["plans"] == 4 * len(paper.ALGORITHMS) and rows[0]["njev"] > 0
    kin, points = bench.bench_configurations(unicycle_problem(5.0, 0.0))
    assert kin.robot.platform.name == "unicycle" and points[0].size == kin.size


# --- one evaluation path -------------------------------------------------------

def test_evaluate_memo_owns_its_keys():
    kin = paper.kinematics("P")
    p = P0.copy()
    ev = kin.evaluate(p)
    J = ev.J.copy()
    p[0] = 0.5          # the caller edits its array
    assert ev.p[0] == 0.01 and not np.shares_memory(ev.p, p)
    assert kin.evaluate(p) is not ev and kin.njev == 2
    assert kin.evaluate(P0) is not ev          # the last one is the edited p
    assert np.array_equal(kin.evaluate(P0).J, J)
    again = kin.evaluate(P0.copy())
    assert again is kin.evaluate(P0) and kin.njev == 3
    with pytest.raises(ValueError):
        ev.J[0, 0] = 1.0


def test_evaluation_gives_k_j_dexterity_and_extended_jacobian():
    kin = paper.kinematics("Q")
    ev = kin.evaluate(P0)
    assert np.array_equal(ev.y, kin.output(P0)) and ev.J is kin.jacobian(P0)
    assert ev.dexterity == kin.dexterity(P0) == dexterity(ev.J)
    assert np.array_equal(ev.dexterity_matrix, ev.J @ ev.J.T)
    E = ev.extended_jacobian()
    assert E is ev.extended_jacobian() and E.shape == (5, 13)
    assert np.array_equal(E, kin.extended_jacobian(P0))
    assert np.array_equal(E[:3], ev.J)
    state = kin.evaluate(P0 + 0.1, derivatives=False)
    assert state.J is None and kin.nfev == 1
    with pytest.raises(ValueError, match="no Jacobian"):
        state.dexterity


def test_a_state_only_request_is_served_by_a_kept_jacobian():
    kin = paper.kinematics("R")
    kin.jacobian(P0)
    kin.output(P0)
    kin.trajectory(P0)
    assert (kin.njev, kin.nfev) == (1, 0)


def test_plan_leaves_the_callers_memo_and_counters_alone():
    kin = paper.kinematics("Q")
    J = kin.jacobian(P0)
    res = plan(kin, P0, paper.YD, algorithm="pinv", nullspace="dexterity",
               nullspace_gain=0.5, method="exponential", theta_max=1.0)
    assert kin.njev == 1 and kin.jacobian(P0) is J
    assert res.njev > 2 * kin.size     # the null-space term's are the run's


def test_flow_counts_in_its_session():
    kin = paper.kinematics("P")
    flow = ThetaFlow(kin, paper.YD, Pseudoinverse(), 1.0, 10)
    flow.at(P0)
    flow.error(P0 + 0.1)
    assert (flow.njev, flow.nfev) == (1, 1) and (kin.njev, kin.nfev) == (0, 0)


def test_one_dexterity_with_numpys_bits():
    kin = paper.kinematics("R")
    rng = np.random.default_rng(7)
    for _ in range(10):
        J = np.array(kin.jacobian(P0 + 0.5 * rng.normal(size=P0.size)))
        ref = float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
        assert dexterity(J) == ref == compiled_dexterity(J)
    assert mobman.frozen.dexterity is compiled_dexterity


def test_history_dexterity_is_the_evaluations():
    res = paper.run("P", "pinv")
    kin = paper.kinematics("P")
    ps = res.history[kin.names].to_numpy()
    for i in (0, len(ps) // 2, len(ps) - 1):
        assert res.history.dexterity.iloc[i] == kin.dexterity(ps[i])


def test_no_private_kinematics_state_outside_kinematics():
    offenders = []
    for path in (ROOT / "mobman").rglob("*.py"):
        if path.name == "kinematics.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"\bkin\w*\._[a-z]", line) or \
                    re.search(r"\._last_states|\._integrate\(p|\._extension\(", line):
                offenders.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def unicycle_start(start):
    """The unicycle problem from the paper's start names (for euler_sweep)."""
    radius, angle = paper.START_POINTS[start]
    return unicycle_problem(radius, angle)


def test_report_euler_sweep_of_the_unicycle_problem():
    table = report.euler_sweep(steps=(0.1,), starts=("P",),
                               algorithms=("pinv",), problem=unicycle_start)
    assert list(table.method) == ["RK45", "Euler"] and table.converged.all()
    rk = plan(unicycle_start("P"), algorithm="pinv")
    assert table.theta_final.iloc[0] == rk.theta
    paper_table = report.euler_sweep(steps=(0.1,), starts=("P",),
                                     algorithms=("pinv",))
    assert paper_table.theta_final.iloc[0] == paper.run("P", "pinv").theta


def test_a_task_robot_is_asked_with_task():
    robot = paper.robot()
    asked = []

    def with_task(task):
        asked.append(task)
        return robot

    class Other(mobman.tasks.Task):
        r = 3

    object.__setattr__(robot, "with_task", with_task)
    task = Other()
    prob = Problem(robot, paper.start_posture("P"), P0, task)
    kin = prob.kinematics()
    assert asked == [task] and kin.robot is robot
    assert np.array_equal(prob.yd, np.zeros(3))
    assert prob.kinematics() is kin          # built once


def test_a_non_finite_step_is_a_status_not_an_exception():
    from mobman.flows import FlowStop
    flow = ThetaFlow(paper.kinematics("P"), paper.YD, Pseudoinverse(), 1.0, 10)
    p = P0.copy()
    p[0] = np.inf
    for call in (flow.at, flow.error):
        with pytest.raises(FlowStop) as info:
            call(p)
        assert info.value.status is Status.NON_FINITE
        assert "left the floating-point range" in info.value.message
    assert flow.njev == 0


def test_evaluate_checks_what_it_is_given():
    kin = paper.kinematics("P")
    for bad, match in ((P0[:5], "p must have shape"), ("x", "array of numbers"),
                       (np.full(13, np.nan), "p must be finite"),
                       (P0.astype(complex), "complex")):
        with pytest.raises(ValueError, match=match):
            kin.evaluate(bad)
    assert kin.evaluate(list(P0)).J.shape == (3, 13)


def test_scene_and_cost_are_checked_in_one_place():
    from mobman.problem import check_scene_and_cost
    from mobman.scene import Scene, paper_scene
    pr = paper.problem("P")
    built = []

    def kinematics():
        built.append(True)
        return pr.kinematics()
    # no cost: the kinematics is not built
    assert check_scene_and_cost(None, None, pr.q0, pr.p0, kinematics) \
        == (None, None)
    scene = paper_scene()
    assert check_scene_and_cost(scene, None, pr.q0, pr.p0, kinematics) \
        == (scene, None) and not built
    # a cost is resolved against the scene and checked at the start
    got, cost = check_scene_and_cost(scene, "obstacles", pr.q0, pr.p0,
                                     kinematics)
    assert got is scene and cost.scene is scene and built == [True]
    # the start footprint inside an obstacle, and a wrong scene: the same
    # messages from a Problem and from plan's thin form
    blocked = Scene(circles=[(float(pr.q0[0]), float(pr.q0[1]), 0.2)])
    for bad, match in ((blocked, r"^circles\[0\] .* overlaps the start "
                                 r"footprint"),
                       ("paper", r"^scene must be a mobman\.Scene or None, "
                                 r"got str$")):
        with pytest.raises(ValueError, match=match):
            check_scene_and_cost(bad, None, pr.q0, pr.p0, kinematics)
        with pytest.raises(ValueError, match=match):
            pr.replace(scene=bad)
        with pytest.raises(ValueError, match=match):
            plan(pr.kinematics(), pr.p0, pr.yd, scene=bad)
