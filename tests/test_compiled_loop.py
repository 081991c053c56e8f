"""The compiled plan loop (mobman.compiled_loop) against the Python path.

Every comparison is exact: the loop must give the Python path's history,
status, message and counters bit for bit, and must hand every unusual
step back to it.
"""

import math
import warnings

import numpy as np
import pytest

from mobman import (EndogenousKinematics, Problem, atlas, compiled_loop,
                    differential_drive, paper, plan, steppers, your_robot)
from mobman.errors import CacheWarning
from mobman.status import Status

EXP = {"method": "exponential"}


@pytest.fixture(scope="module", autouse=True)
def prepared():
    assert compiled_loop.prepare(paper.problem("P"))


def _spy(monkeypatch):
    """Record, for each plan, whether the compiled loop ran (its rows)."""
    used = []
    original = compiled_loop.advance

    def spy(flow, stepper, tol, stalled, max_steps):
        out = original(flow, stepper, tol, stalled, max_steps)
        used.append(flow._block is not None)
        return out
    monkeypatch.setattr(compiled_loop, "advance", spy)
    return used


def _same(a, b):
    """Every field of two PlanResults, exactly."""
    assert a.status == b.status and a.message == b.message
    assert (a.njev, a.nfev, a.nsteps) == (b.njev, b.nfev, b.nsteps)
    assert a.theta == b.theta and (a.error == b.error or
                                   (math.isnan(a.error) and math.isnan(b.error)))
    assert np.array_equal(a.p, b.p)
    assert a.history.equals(b.history)
    assert list(a.history.columns) == list(b.history.columns)


def _both(problem, **options):
    with compiled_loop.python_path():
        ref = plan(problem, **options)
    return ref, plan(problem, **options)


STARTS = [(r, a, h) for r in (1.5, 4.0, 7.5) for a in (0.3, 1.4, 2.6, 4.4)
          for h in (0.0, np.pi / 2)]


@pytest.mark.parametrize("controller", ["predictive", "doubling"])
@pytest.mark.parametrize("algorithm", paper.ALGORITHMS)
def test_the_loop_gives_the_python_paths_runs_bit_for_bit(algorithm, controller,
                                                         monkeypatch):
    used = _spy(monkeypatch)
    for start in STARTS:
        ref, got = _both(paper.polar_problem(*start), algorithm=algorithm,
                         controller=controller, **EXP)
        _same(ref, got)
    assert used == [False, True] * len(STARTS)


def test_the_adjoints_failures_are_the_python_paths(monkeypatch):
    # the adjoint's failure band of the atlas: stalled and theta_max runs
    used = _spy(monkeypatch)
    seen = set()
    for radius, angle in [(1.142857, 1.382301), (1.285714, 1.382301),
                          (1.142857, 1.130973), (1.142857, 1.256637)]:
        ref, got = _both(paper.polar_problem(radius, angle, 0.0),
                         algorithm="adjoint", **EXP)
        _same(ref, got)
        seen.add(got.status)
    assert {Status.STALLED, Status.THETA_MAX} <= seen
    assert all(used[1::2])


@pytest.mark.parametrize("limits, status", [
    ({"max_steps": 3}, Status.MAX_STEPS),
    ({"theta_max": 0.7}, Status.THETA_MAX),
    ({"max_evaluations": 4}, Status.MAX_EVALUATIONS),
    ({"max_evaluations": 1}, Status.MAX_EVALUATIONS),
    ({"tol": 10.0}, Status.CONVERGED),
])
def test_limits_stop_the_loop_as_they_stop_the_python_path(limits, status,
                                                           monkeypatch):
    used = _spy(monkeypatch)
    for algorithm in paper.ALGORITHMS:
        ref, got = _both(paper.problem("Q"), algorithm=algorithm, **limits,
                         **EXP)
        assert got.status == status
        _same(ref, got)
    assert used == [False, True] * len(paper.ALGORITHMS)


def test_a_step_below_the_floor_is_handed_to_the_python_path(monkeypatch):
    monkeypatch.setattr(steppers, "MIN_STEP", 0.45)  # the first rejection
    used = _spy(monkeypatch)
    ref, got = _both(paper.problem("P"), algorithm="adjoint", **EXP)
    assert got.status == Status.STEP_FLOOR
    _same(ref, got)
    assert used == [False, True]


def test_a_singular_gain_is_handed_to_the_python_path(monkeypatch):
    from mobman import jacobian
    # every configuration is singular for a threshold this high
    monkeypatch.setattr(jacobian, "SINGULAR_THRESHOLD", 1e9)
    monkeypatch.setattr("mobman.frozen.SINGULAR_THRESHOLD", 1e9)
    used = _spy(monkeypatch)
    ref, got = _both(paper.problem("Q"), algorithm="pinv", **EXP)
    assert got.status == Status.SINGULAR
    _same(ref, got)
    assert used == [False, True]


def _count_crossings(monkeypatch):
    """Record the Python crossing searches (Exponential.crossing calls)."""
    calls = []
    original = steppers.Exponential.crossing

    def counted(self, tol):
        calls.append(self.theta)
        return original(self, tol)
    monkeypatch.setattr(steppers.Exponential, "crossing", counted)
    return calls


@pytest.mark.parametrize("algorithm", paper.ALGORITHMS)
def test_the_loop_cuts_the_step_back_to_the_crossing_itself(algorithm,
                                                            monkeypatch):
    used, calls = _spy(monkeypatch), _count_crossings(monkeypatch)
    converged = 0
    for start in STARTS:
        problem = paper.polar_problem(*start)
        before = len(calls)
        with compiled_loop.python_path():
            ref = plan(problem, algorithm=algorithm, **EXP)
        searched = len(calls) - before
        got = plan(problem, algorithm=algorithm, **EXP)
        _same(ref, got)
        assert len(calls) == before + searched   # none on the loop
        if ref.success:
            converged += 1
            assert searched == 1 and got.error < problem.tol
    assert converged >= len(STARTS) // 2
    assert used == [False, True] * len(STARTS)


def test_the_loops_search_steps_are_the_python_searchs():
    # one text of the search's arithmetic: the loop module calls the very
    # compiled functions that steppers.search_crossing calls
    from test_engine import c_library_logs
    loop = compiled_loop._load(paper.problem("P").kinematics())
    for name in ("crossing_log", "crossing_trial", "crossing_update"):
        assert getattr(loop, name) is getattr(steppers, name)
    differ, logs, some, some_logs = c_library_logs()
    assert [loop.crossing_log(v) for v in differ] == logs
    assert [loop.crossing_log(v) for v in some] == some_logs
    assert loop.crossing_log(0.0) == -math.inf
    assert math.isnan(loop.crossing_log(math.nan))


def test_a_crossing_over_the_budget_is_the_python_paths_search(monkeypatch):
    # the budget ends one Jacobian short of the crossing's: the loop's
    # search cannot evaluate the crossing, hands the step back, and the
    # Python path's search meets the budget too and keeps the step's end
    problem = paper.problem("P")
    with compiled_loop.python_path():
        full = plan(problem, algorithm="pinv", **EXP)
    assert full.success
    used, calls = _spy(monkeypatch), _count_crossings(monkeypatch)
    ref, got = _both(problem, algorithm="pinv",
                     max_evaluations=full.njev - 1, **EXP)
    _same(ref, got)
    assert got.success and got.njev == full.njev - 1
    assert got.theta > full.theta        # the step's end, past the crossing
    assert used == [False, True] and len(calls) == 2   # both paths searched


def _crossing_case(start=None):
    """The loop's _crossing and its arguments for one step from P's start
    (the pinv flow frozen there, a step of theta 1, an error that falls
    from the start's below tol), with `start` in place of p0 if given."""
    from mobman import frozen
    problem = paper.problem("P")
    kin = problem.kinematics()
    loop = compiled_loop._load(kin)
    ev = kin.evaluate(problem.p0)
    G, _, sym, finite, _ = frozen._pinv_frozen(ev.J)
    assert finite
    lam, V = np.linalg.eigh(sym)
    V = np.ascontiguousarray(V)
    e = ev.y - problem.yd
    err = float(np.linalg.norm(e))
    c, q0, phi, hs, m, nb = kin.loop_arguments()
    p = problem.p0.copy() if start is None else np.asarray(start, float)
    tol = 0.5 * err
    args = [c, q0, phi, hs, m, nb, kin.robot.arm.params, problem.yd, m * nb,
            p, G, V, lam, V.T @ e, 1.0, 1.0, err, 0.25 * err, tol,
            int(steppers.CROSSING_ITERATIONS), steppers.CROSSING_RTOL,
            np.full(p.size, 7.0)]
    # the search's first trial: regula falsi between theta 0 and 1
    f_lo, f_hi = math.log(err / tol), math.log(0.25 * err / tol)
    s0 = -f_lo / (f_hi - f_lo)
    first = steppers._eig_move(p, G, V, lam, V.T @ e, s0)[0]
    return loop, args, s0, first


def test_the_loops_crossing_finishes_the_plain_case():
    # the crossing of the Python path's search over the same move, bit for bit
    from mobman.flows import norm
    loop, args, s0, first = _crossing_case()
    ok, s, p_s, nfev = loop._crossing(*args)
    kin = paper.problem("P").kinematics()
    p, G, V, lam, ve, yd = args[9], args[10], args[11], args[12], args[13], args[7]
    move = lambda t: steppers._eig_move(p, G, V, lam, ve, t)[0]      # gamma 1
    ref = steppers.search_crossing(lambda t: norm(kin.output(move(t)) - yd),
                                   0.0, 1.0, args[16], args[17], args[18])
    assert ok and s == ref and 0.0 < s < 1.0 and nfev >= 1
    assert np.array_equal(p_s, move(s))


def test_the_loops_crossing_hands_back_a_point_the_python_path_keeps():
    # the first trial point is the step's end (the point both the Python
    # flow and its kinematics keep): the loop must not evaluate it
    loop, args, s0, first = _crossing_case()
    args[-1] = first.copy()
    ok, s, p_s, nfev = loop._crossing(*args)
    assert not ok and nfev == 0 and s == s0 and np.array_equal(p_s, first)


def test_the_loops_crossing_hands_back_a_point_that_is_not_finite():
    p0 = paper.problem("P").p0.copy()
    p0[-1] = math.nan                       # a joint: the trial point is NaN
    loop, args, s0, first = _crossing_case(p0)
    ok, s, p_s, nfev = loop._crossing(*args)
    assert not ok and nfev == 0 and s == s0 and np.isnan(p_s).any()


def test_the_loops_crossing_hands_back_an_output_that_is_not_finite():
    # coefficients so large that the integration overflows: the trial
    # point is finite, its output is not, and that evaluation is counted
    p0 = paper.problem("P").p0.copy()
    p0[0] = 1e308      # u1's constant term: RK4's slope sum overflows
    loop, args, s0, first = _crossing_case(p0)
    assert np.isfinite(first).all()
    ok, s, p_s, nfev = loop._crossing(*args)
    assert not ok and nfev == 1 and s == s0 and np.array_equal(p_s, first)


def test_the_loops_crossing_hands_back_a_point_it_has_just_evaluated():
    # gamma so small that every trial point rounds to the step's start (a
    # start with no zero coordinate, which any move would change): the
    # first is evaluated, the second is that same point, which the Python
    # path's kinematics keeps (its memo): the loop hands the step back with
    # the one evaluation
    start = paper.problem("P").p0.copy()
    start[start == 0.0] = 0.5
    loop, args, s0, first = _crossing_case(start)
    args[14] = 1e-300                            # gamma
    ok, s, p_s, nfev = loop._crossing(*args)
    assert not ok and nfev == 1 and 0.0 < s < 1.0 and s != s0
    assert np.array_equal(p_s, start)


@pytest.mark.parametrize("algorithm", paper.ALGORITHMS)
def test_a_hand_over_mid_run_and_the_python_path_goes_on(algorithm,
                                                         monkeypatch):
    # theta_max one ulp after the k-th accepted theta: the step after it is
    # shorter than an ulp of p, its trial point is the point itself (a
    # point the flow keeps), and the loop hands over at step k
    problem = paper.problem("Q")
    with compiled_loop.python_path():
        thetas = plan(problem, algorithm=algorithm, **EXP).history.theta
    k = len(thetas) // 2
    theta_max = float(np.nextafter(thetas.iloc[k], np.inf))
    used = _spy(monkeypatch)
    ref, got = _both(problem.replace(theta_max=theta_max),
                     algorithm=algorithm, **EXP)
    _same(ref, got)
    assert got.status == Status.THETA_MAX and got.nsteps > k
    assert used == [False, True]


@pytest.mark.parametrize("gamma", [0.4, 2.5])
def test_another_gamma_gives_the_python_paths_runs(gamma, monkeypatch):
    used = _spy(monkeypatch)
    for algorithm in paper.ALGORITHMS:
        for theta_max in (0.3, 60.0):     # below 1/gamma, and long runs
            ref, got = _both(paper.problem("R"), algorithm=algorithm,
                             gamma=gamma, theta_max=theta_max, **EXP)
            _same(ref, got)
    assert all(used[1::2])


def test_a_start_that_overflows_never_reaches_the_loop(monkeypatch):
    used = _spy(monkeypatch)
    problem = paper.problem("P")
    p0 = problem.p0.copy()
    p0[0] = 1e200          # the platform's motion overflows at once
    problem = problem.replace(p0=p0)
    for algorithm in paper.ALGORITHMS:
        ref, got = _both(problem, algorithm=algorithm, **EXP)
        assert got.status == Status.NON_FINITE
        _same(ref, got)
    assert not any(used)


def test_another_robot_with_a_compiled_arm_takes_the_loop(monkeypatch):
    robot = differential_drive.robot()
    problem = Problem(robot, np.array([3.0, 2.0, 0.5]),
                      paper.initial_configuration(), paper.YD)
    assert compiled_loop.reason(problem.kinematics()) is None
    assert compiled_loop.prepare(problem)
    used = _spy(monkeypatch)
    for algorithm in paper.ALGORITHMS:
        ref, got = _both(problem, algorithm=algorithm, **EXP)
        _same(ref, got)
    assert used == [False, True] * 3


@pytest.mark.parametrize("options", [
    {"method": "RK45"},
    {"method": "euler"},
    {"algorithm": "damped", "method": "exponential"},
    {"algorithm": "pinv", "nullspace": "dexterity", "method": "exponential"},
    {"algorithm": "pinv", "cost": "energy", "method": "exponential"},
])
def test_everything_else_takes_the_python_path(options, monkeypatch):
    used = _spy(monkeypatch)
    options = {"algorithm": "pinv", **options}
    got = plan(paper.problem("P"), **options)
    with compiled_loop.python_path():
        ref = plan(paper.problem("P"), **options)
    _same(ref, got)
    assert used == [False, False]


def test_debug_mode_leaves_mobmans_own_models_on_the_loop(monkeypatch):
    # check=True runs the user's model functions as checked Python; the
    # paper's robot is mobman's own, compiled either way
    used = _spy(monkeypatch)
    ref, got = _both(paper.problem("P"), algorithm="pinv", check=True, **EXP)
    _same(ref, got)
    assert used == [False, True]


def test_the_adjoint_route_takes_the_python_path(monkeypatch):
    used = _spy(monkeypatch)
    pr = paper.problem("P")
    kin = EndogenousKinematics(pr.robot, pr.q0, route="adjoint")
    plan(kin, pr.p0, pr.yd, algorithm="pinv", **EXP)
    assert used == [False]


def test_a_urdf_arm_says_why_it_has_no_loop():
    robot = your_robot.robot("car")
    kin = EndogenousKinematics(robot, [4.0, 1.0, 0.0, 0.0])
    why = compiled_loop.reason(kin)
    assert why is not None and "mounted mobman.robots.Arm" in why
    assert not compiled_loop.ready(kin)


def test_the_loops_functions_take_a_problem_or_a_kinematics():
    problem = paper.problem("P")
    assert compiled_loop.reason(problem) is None
    assert compiled_loop.reason(problem.kinematics()) is None
    assert compiled_loop.ready(problem) and compiled_loop.ready(
        problem.kinematics())
    for bad in (problem.robot, "P", None):
        with pytest.raises(TypeError, match="Problem or a mobman"):
            compiled_loop.reason(bad)
        with pytest.raises(TypeError, match="Problem or a mobman"):
            compiled_loop.ready(bad)
    with pytest.raises(TypeError, match="needs a mobman.Problem"):
        compiled_loop.prepare(problem.kinematics())


def test_the_environment_variable_turns_it_off(monkeypatch):
    used = _spy(monkeypatch)
    monkeypatch.setenv("MOBMAN_COMPILED_LOOP", "0")
    assert not compiled_loop.ready(paper.problem("P").kinematics())
    assert compiled_loop.reason(paper.problem("P").kinematics()) == \
        "MOBMAN_COMPILED_LOOP=0"
    plan(paper.problem("P"), algorithm="pinv", **EXP)
    assert used == [False]


def test_an_unwritable_cache_is_a_warning_and_the_python_path(tmp_path,
                                                              monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("MOBMAN_CACHE_DIR", str(blocker))   # kernels/ under a file
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())
    with pytest.warns(CacheWarning, match="compiled plan loop is unusable"):
        assert not compiled_loop.prepare(paper.problem("P"))
    used = _spy(monkeypatch)
    with warnings.catch_warnings():
        warnings.simplefilter("error")     # no second warning per plan
        plan(paper.problem("P"), algorithm="pinv", **EXP)
    assert used == [False]


def test_an_atlas_batch_prepares_the_loop_from_prepare_from_runs(monkeypatch):
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())
    settings = {"q04": paper.Q04, "x02": paper.X02, "x03": paper.X03,
                "harmonics": 2, "options": dict(atlas.ATLAS_OPTIONS)}
    kin = paper.problem("P").kinematics()
    few = [(4.0, 1.0, 0.0, alg) for alg in paper.ALGORITHMS] * \
        compiled_loop.PREPARE_FROM
    few = few[:compiled_loop.PREPARE_FROM - 1]
    python = atlas.run_batch(few, settings)
    assert not compiled_loop.ready(kin)
    rows = atlas.run_batch(few + few[:1], settings)
    assert compiled_loop.ready(kin)
    assert rows == python + python[:1]    # the Python path's rows
    rk45 = dict(settings, options={"method": "RK45"})
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())
    atlas.run_batch(few + few[:1], rk45)
    assert not compiled_loop.ready(kin)


def _broken_template(tmp_path, monkeypatch):
    """A loop template that numba cannot compile, in a cache of its own."""
    text = compiled_loop._TEMPLATE.read_text().replace(
        "    nu = m * nb\n", "    nu = m * nb + no_such_name\n", 1)
    assert "no_such_name" in text
    template = tmp_path / "loop_template.py"
    template.write_text(text)
    monkeypatch.setattr(compiled_loop, "_TEMPLATE", template)
    monkeypatch.setenv("MOBMAN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())


def test_a_loop_numba_cannot_compile_is_a_warning_and_the_python_path(
        tmp_path, monkeypatch):
    _broken_template(tmp_path, monkeypatch)
    with pytest.warns(CacheWarning, match="cannot be compiled"):
        assert compiled_loop.prepare(paper.problem("P")) is False
    assert not compiled_loop.ready(paper.problem("P").kinematics())
    used = _spy(monkeypatch)
    with warnings.catch_warnings():
        warnings.simplefilter("error")     # refused once, then quiet
        ref, got = _both(paper.problem("P"), algorithm="pinv", **EXP)
    _same(ref, got)
    assert used == [False, False]


def test_a_loop_that_disagrees_with_the_python_path_is_not_used(monkeypatch):
    monkeypatch.setattr(compiled_loop, "_LOOPS", dict(compiled_loop._LOOPS))
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())
    original = compiled_loop.advance

    def off_by_one(flow, stepper, tol, stalled, max_steps):
        out = original(flow, stepper, tol, stalled, max_steps)
        if flow._block is not None:      # a counter the loop got wrong
            flow.kin.keep(None, njev=1)
        return out
    monkeypatch.setattr(compiled_loop, "advance", off_by_one)
    with pytest.warns(CacheWarning, match="differs from the Python path"):
        assert compiled_loop.prepare(paper.problem("P")) is False
    monkeypatch.setattr(compiled_loop, "advance", original)
    assert not compiled_loop.ready(paper.problem("P").kinematics())
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())   # (for the others)
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    assert compiled_loop.prepare(paper.problem("P"))


@pytest.mark.slow
def test_a_damaged_loop_file_is_rewritten_with_a_warning(tmp_path,
                                                         monkeypatch):
    import sys
    monkeypatch.setenv("MOBMAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())
    assert compiled_loop.prepare(paper.problem("P"))     # compiled here
    [path] = (tmp_path / "kernels").glob("loop_*.py")
    path.write_text(path.read_text()[:200])              # truncated
    sys.modules.pop(f"mobman_loop_{path.stem}")
    monkeypatch.setattr(compiled_loop, "_LOOPS", {})
    monkeypatch.setattr(compiled_loop, "_CHECKED", set())
    with pytest.warns(CacheWarning, match="damaged; rewriting"):
        assert compiled_loop.prepare(paper.problem("P"))
    ref, got = _both(paper.problem("Q"), algorithm="adjoint", **EXP)
    _same(ref, got)


def test_the_loop_modules_numba_caches_are_guarded():
    import numba

    from mobman import kernel
    guarded = type(kernel.guarded_cache(numba.njit(cache=True)(lambda v: v))._cache)
    module = compiled_loop._load(paper.problem("P").kinematics())
    dispatchers = [v for v in vars(module).values()
                   if isinstance(v, numba.core.registry.CPUDispatcher)
                   and v.py_func.__module__ == module.__name__]
    assert {d.py_func.__name__ for d in dispatchers} >= {"run", "_evaluate"}
    assert all(type(d._cache) is guarded for d in dispatchers)


def test_rows_from_the_loop_come_first():
    from mobman.flows import ThetaFlow
    from mobman.gains import Pseudoinverse
    pr = paper.problem("P")
    flow = ThetaFlow(pr.kinematics(), pr.yd, Pseudoinverse(), 1.0, 100)
    flow.record(0.0, flow.at(pr.p0))
    with pytest.raises(RuntimeError, match="before any other row"):
        flow.take_rows(np.zeros((1, 3 + 3 + pr.p0.size)))


def test_prepare_refuses_a_robot_outside_the_common_case():
    robot = your_robot.robot("car")
    q0 = np.array([4.0, 1.0, 0.0, 0.0])
    kin = EndogenousKinematics(robot, q0)
    problem = Problem(robot, q0, np.zeros(kin.size), paper.YD)
    assert compiled_loop.prepare(problem) is False
