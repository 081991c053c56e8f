"""The peers: CasADi/IPOPT and OMPL beside the flows, and the cache."""

import math
import sys
import warnings

import numpy as np
import pandas as pd
import pytest

from mobman import paper, peers
from mobman.peers import _cache, grids
from mobman.peers import casadi as pc
from mobman.peers import ompl as po

casadi = pytest.importorskip("casadi")
P0 = paper.initial_configuration()


@pytest.fixture(scope="module")
def solvers():
    """One IPOPT solver per objective for the module: building one costs
    about 0.5 s, a solve 0.05 s, and a solve keeps no state (nlpsol is
    called afresh with x0 and the parameters each time)."""
    built = {}

    def solver(objective):
        if objective not in built:
            built[objective] = pc.coefficient_solver(objective)
        return built[objective]
    return solver


@pytest.fixture(scope="module")
def min_energy(solvers):
    return solvers("min_energy")


# --- CasADi in the coefficient space ------------------------------------

def test_casadi_end_point_is_mobmans_kernel():
    K = pc.end_point_function()
    rng = np.random.default_rng(0)
    for start in paper.START_POINTS:
        kin = paper.kinematics(start)
        for _ in range(3):
            p = P0 + rng.normal(scale=2.0, size=13)
            y = np.asarray(K(p, paper.start_posture(start))).ravel()
            assert np.allclose(y, kin.output(p), rtol=0, atol=1e-12)


@pytest.mark.parametrize("objective", list(pc.OBJECTIVES))
@pytest.mark.parametrize("start", list(paper.START_POINTS))
def test_casadi_solutions_reach_the_goal_by_mobmans_kernel(objective, start,
                                                          solvers):
    solve = solvers(objective)
    r = solve(paper.start_posture(start), P0)
    assert r["ipopt_success"], r["ipopt_status"]
    err = np.linalg.norm(paper.kinematics(start).output(r["p"]) - paper.YD)
    assert err < paper.TOL
    # the minimiser sits on the constraint's boundary (the goal is not free)
    assert err == pytest.approx(pc.TOL_MARGIN * paper.TOL, rel=1e-6)


def test_min_energy_is_below_every_flow(min_energy):
    # the flows find *a* solution; IPOPT the least ||p|| on the same map
    r = min_energy(paper.start_posture("P"), P0)
    for alg in paper.ALGORITHMS:
        res = paper.run("P", alg)
        assert np.linalg.norm(r["p"]) <= np.linalg.norm(res.p) + 1e-9


def test_min_change_from_a_solution_stays_there(solvers):
    # p0 already reaches the goal (well inside tol): the nearest is p0
    kin = paper.kinematics("R")
    res = paper.run("R", "pinv", tol=1e-4)
    r = solvers("min_change")(paper.start_posture("R"), res.p)
    assert np.linalg.norm(kin.output(res.p) - paper.YD) < 1e-4
    assert np.allclose(r["p"], res.p, atol=1e-6)


def test_multiple_shooting_reaches_and_undercuts_fourier(min_energy):
    ms = pc.multiple_shooting_solver()
    for start in paper.START_POINTS:
        q0 = paper.start_posture(start)
        r = ms(q0, P0)
        assert r["ipopt_success"], r["ipopt_status"]
        # re-integrate the controls independently of CasADi
        _, q = pc.shooting_path(q0, r["controls"])
        assert np.allclose(q[-1], r["postures"][-1], atol=1e-9)
        y = paper.robot().arm.value(q[-1], r["x"])
        assert np.linalg.norm(y - paper.YD) < paper.TOL
        # a larger control space: no more than 1 % above the Fourier optimum
        fourier = np.sum(min_energy(q0, P0)["p"] ** 2)
        assert r["energy"] + r["x"] @ r["x"] <= 1.01 * fourier


# --- OMPL -----------------------------------------------------------------

def test_goal_joints_put_the_end_effector_on_the_goal():
    rng = np.random.default_rng(1)
    arm = paper.robot().arm
    for _ in range(20):
        d, a = rng.uniform(paper.L2 - paper.L3, paper.L2 + paper.L3), rng.uniform(0, 7)
        q = np.array([d * math.cos(a), d * math.sin(a), rng.uniform(-3, 3), 0.3])
        assert po._reach(q, paper.L2, paper.L3, paper.YD) == 0.0
        assert np.allclose(arm.value(q, po.goal_joints(q)), paper.YD, atol=1e-12)
    q = np.array([3.0, 4.0, 0.5, 0.0])        # d = 5: 4 beyond the reach
    err = np.linalg.norm(arm.value(q, po.goal_joints(q)) - paper.YD)
    assert err == pytest.approx(4.0) == po._reach(q, paper.L2, paper.L3, paper.YD)


def test_ompl_kpiece_solves_from_P():
    pytest.importorskip("ompl")
    r = po.plan_ompl(paper.start_posture("P"), "KPIECE1", budget=5.0)
    assert r["success"], r["message"]
    q = r["path"]["q"]
    assert np.allclose(q[0], paper.start_posture("P"))
    assert np.linalg.norm(paper.robot().arm.value(q[-1], r["x"]) - paper.YD) < paper.TOL
    assert r["energy"] > 0 and r["path_length"] >= 5 - paper.L2 - paper.L3 - 1e-9


def test_ompl_reports_no_solution_within_the_budget():
    pytest.importorskip("ompl")
    r = po.plan_ompl(paper.start_posture("P"), "RRT", budget=0.2,
                     yd=np.array([30.0, 30.0, 1.0]))   # outside the box
    assert not r["success"]
    assert r["message"].startswith("no solution within 0.2 s")


# --- compare ---------------------------------------------------------------

def test_compare_rows_carry_p_checked_by_the_kernel():
    table = peers.compare(starts=("R",), algorithms=("pinv",), peers=(),
                          casadi=tuple(peers.CASADI))
    assert list(table.columns) == peers.COLUMNS
    kin = paper.kinematics("R")
    for r in table.itertuples():
        if r.method == "casadi multiple shooting":
            assert r.p is None
            continue
        assert r.converged
        assert np.linalg.norm(kin.output(r.p) - paper.YD) == pytest.approx(r.error_final)
        assert r.energy == pytest.approx(np.sum(r.p[:10] ** 2))


@pytest.mark.parametrize("package", ["casadi", "ompl"])
def test_compare_says_which_peer_is_missing(monkeypatch, package):
    for name in [m for m in list(sys.modules) if m == package
                 or m.startswith(package + ".")] + [package]:
        monkeypatch.setitem(sys.modules, name, None)   # import fails
    for sub in ("base", "control", "util"):
        monkeypatch.setitem(sys.modules, f"{package}.{sub}", None)
    # every method of the missing package, one (the quickest) of the other,
    # which still runs: the other two of it are not what this test checks
    other = ("ompl KPIECE1",) if package == "casadi" else ("casadi min_energy",)
    gone = peers.CASADI if package == "casadi" else peers.OMPL
    with pytest.warns(peers.PeerUnavailableWarning) as caught:
        table = peers.compare(starts=("R",), algorithms=("pinv",), peers=(),
                              casadi=tuple(peers.CASADI) if package == "casadi" else other,
                              ompl=tuple(peers.OMPL) if package == "ompl" else other,
                              budget=1.0)
    text = [str(w.message) for w in caught]
    assert any(package in t and peers.INSTALL in t for t in text)
    assert set(table.attrs["skipped"]) == set(gone)
    assert not set(table.method) & set(gone)
    assert {"mobman pinv", *other} <= set(table.method)


def test_summary_takes_medians_over_successes():
    t = pd.DataFrame({"method": ["a"] * 3 + ["b"] * 2,
                      "converged": [True, True, False, False, False],
                      "seconds": [1.0, 3.0, 100.0, 1.0, 1.0],
                      "energy": [2.0, 4.0, 0.0, 1.0, 1.0],
                      "path_length": [1.0, 1.0, 1.0, 1.0, 1.0],
                      "norm_p": [1.0, 2.0, 0.0, 1.0, 1.0]})
    s = peers.summary(t).set_index("method")
    assert s.loc["a", "solved"] == 2 and s.loc["a", "starts"] == 3
    assert s.loc["a", "seconds"] == 2.0 and s.loc["a", "energy"] == 3.0
    assert s.loc["b", "solved"] == 0 and np.isnan(s.loc["b", "energy"])


def test_compare_batch_rows_follow_the_tasks():
    tasks = [("R", "casadi min_energy"), ("R", "mobman pinv")]
    rows = peers.side_by_side.compare_batch(
        tasks, {"tol": paper.TOL, "budget": 1.0, "seed": 1})
    assert [r[:2] for r in rows] == tasks
    flat = peers.side_by_side._flat_columns(paper.problem("R").size)[1]
    assert all(len(r) == len(flat) for r in rows)


@pytest.mark.parametrize("call, match", [
    (lambda: peers.compare(casadi=("casadi nope",)), "unknown casadi method"),
    (lambda: peers.compare(ompl=("ompl nope",)), "unknown ompl method"),
    (lambda: peers.compare(tol=0.0), "tol must be > 0"),
    (lambda: pc.coefficient_solver("nope"), "unknown objective"),
    (lambda: pc.coefficient_solver(tol=-1.0), "tol must be > 0"),
    (lambda: pc.multiple_shooting_solver(intervals=7), "multiple of intervals"),
    (lambda: pc.multiple_shooting_solver(intervals=0), "intervals must be > 0"),
    (lambda: po.plan_ompl(np.zeros(4), "nope"), "unknown planner"),
    (lambda: po.plan_ompl(np.zeros(4), budget=0.0), "budget must be > 0"),
    (lambda: po.plan_ompl(np.zeros(3)), "q0 must have shape"),
    (lambda: grids.casadi_atlas([1.0], [0.0], objectives=("x",)), "unknown objective"),
    (lambda: grids.ompl_atlas([1.0], [0.0], planners=("x",)), "unknown planner"),
])
def test_bad_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# --- the cache stand-in (contracts.md item 3) ------------------------------

CALLS = []


def square_batch(tasks, settings):
    CALLS.append(len(tasks))
    return [(t[0], t[0] ** 2 * settings["k"]) for t in tasks]


def _run(folder, tasks=((1.0,), (2.0,), (3.0,)), k=1.0,
         run=_cache.run_cached):
    return run(square_batch, list(tasks), {"k": k},
                             ["a", "b"], {"a": float, "b": float},
                             name="test", executor=_cache.SerialExecutor(),
                             progress=False, cache_dir=folder)


def test_run_cached_computes_loads_and_validates(tmp_path, monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    CALLS.clear()
    t = _run(tmp_path)
    assert not t.attrs["loaded"] and list(t.b) == [1.0, 4.0, 9.0]
    again = _run(tmp_path)
    assert again.attrs["loaded"] and again.equals(t) and len(CALLS) == 1
    _run(tmp_path, k=2.0)                       # other settings: a miss
    assert len(CALLS) == 2
    csv = next(p for p in tmp_path.glob("test-*.csv")
               if p.read_text().count("\n") == 4 and "4" in p.read_text()
               and "8" not in p.read_text())
    csv.write_text(csv.read_text().replace("9", "10"))   # corrupted content
    with pytest.warns(UserWarning, match="content hash differs"):
        assert not _run(tmp_path).attrs["loaded"] and len(CALLS) == 3


def test_run_cached_writes_to_the_write_dir(tmp_path, monkeypatch):
    write = tmp_path / "build"
    monkeypatch.setenv("MOBMAN_ATLAS_WRITE_DIR", str(write))
    _run(tmp_path / "tracked")
    assert list(write.glob("test-*.csv")) and not (tmp_path / "tracked").exists()
    assert _run(tmp_path / "tracked").attrs["loaded"]


def test_run_cached_warns_when_it_cannot_write(tmp_path, monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.warns(UserWarning, match="cannot save the table"):
        t = _run(blocker / "sub")
    assert list(t.b) == [1.0, 4.0, 9.0]


def test_the_run_cached_in_use_computes_then_loads(tmp_path, monkeypatch):
    # the run_cached the grids use
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    first = _run(tmp_path, run=_cache.run_cached)
    again = _run(tmp_path, run=_cache.run_cached)
    assert not first.attrs["loaded"] and again.attrs["loaded"]
    assert list(again.b) == [1.0, 4.0, 9.0]


def test_casadi_atlas_rows_check_with_the_kernel(tmp_path):
    t = grids.casadi_atlas([2.0, 6.0], [0.0, 3.0], progress=False,
                           executor=_cache.SerialExecutor(), cache_dir=tmp_path)
    assert len(t) == 4 and list(t.columns) == grids.CASADI_COLUMNS
    from mobman import EndogenousKinematics
    for row, p in zip(t.itertuples(), grids.coefficients(t)):
        kin = EndogenousKinematics(paper.robot(), [row.x, row.y, 0.0, 0.0])
        err = np.linalg.norm(kin.output(p) - paper.YD)
        assert err == pytest.approx(row.error) and row.converged == (err < paper.TOL)


def test_flat_p_columns_round_trip():
    """p stored as p0 .. p{size-1} comes back as one column: arrays, and
    None where the method had no coefficients."""
    import pandas as pd

    from mobman.peers._cache import flat_columns, p_cells, unflatten_p
    ps, flat, dtypes = flat_columns(["start", "p", "error"], 3, {"start": str})
    assert ps == ["p0", "p1", "p2"] and flat == ["start", "error", *ps]
    assert dtypes == {"start": str, "error": float, "p0": float, "p1": float,
                      "p2": float}
    rows = [("P", 0.5) + p_cells(np.array([1.0, -2.0, 3.5]), 3),
            ("Q", 0.1) + p_cells(None, 3)]
    table = pd.DataFrame(rows, columns=flat)
    table.attrs["tol"] = 0.01
    back = unflatten_p(table, ps)
    assert list(back.columns) == ["start", "error", "p"]
    assert back.p[0].tolist() == [1.0, -2.0, 3.5] and back.p[1] is None
    assert back.attrs == {"tol": 0.01}
