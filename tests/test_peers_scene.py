"""The chapter-11 peers on the obstacle scenes: CasADi, OMPL, least_squares."""

import numpy as np
import pandas as pd
import pytest

from mobman import paper
from mobman.controls import FourierBasis
from mobman.kinematics import DEFAULT_STEPS
from mobman.peers import grids, scenes
from mobman.peers import casadi as pc
from mobman.peers import ompl as po
from mobman.peers.least_squares import least_squares_run, motion_clearance
from mobman.scene import Scene, paper_scene

ca = pytest.importorskip("casadi")
P0 = paper.initial_configuration()
SCENE = paper_scene()
#: A scene of every kind of obstacle, polygons given clockwise too.
MIXED = Scene(circles=[(1.0, -2.0, 0.7), (-2.0, 2.5, 0.3)],
              polygons=[[(0.0, 0.0), (2.0, 0.5), (1.0, 2.0)],
                        [(-3.0, -1.0), (-3.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)],
                        [(3.0, 3.0), (4.0, 3.2), (4.5, 4.0), (3.5, 4.8),
                         (2.8, 4.0)]],
              footprint=0.3)


def _nodes(start, p, steps=DEFAULT_STEPS):
    kin = paper.problem(start, steps=steps).kinematics()
    return kin, kin.session().evaluate(p, derivatives=False).q


# --- the signed distance in CasADi symbols --------------------------------

@pytest.mark.parametrize("scene", [SCENE, MIXED], ids=["paper", "mixed"])
def test_casadi_signed_distance_is_the_scenes(scene):
    rng = np.random.default_rng(17)
    xy = np.vstack([rng.uniform(-6, 6, size=(3000, 2)),
                    # near and inside every obstacle
                    *(np.asarray(c[:2]) + rng.normal(scale=0.6, size=(200, 2))
                      for c in scene.circles),
                    *(np.mean(v, axis=0) + rng.normal(scale=0.8, size=(300, 2))
                      for v in scene.polygons)])
    got = np.array(pc.signed_distance_function(scene).map(len(xy))(xy.T)).T
    want, _ = scene.obstacle_distances(xy)
    assert got.shape == want.shape == (len(xy), len(scene))
    assert np.abs(got - want).max() < 1e-12
    assert np.abs(got.min(axis=1) - scene.signed_distance(xy).value).max() < 1e-12
    assert (got < 0).any() and (got > 0).any()      # inside and outside


@pytest.mark.parametrize("bad", [None, "scene", {"circles": []}])
def test_signed_distance_function_needs_a_scene(bad):
    with pytest.raises(ValueError, match="scene must be a mobman.Scene"):
        pc.signed_distance_function(bad)


@pytest.mark.parametrize("solver", [pc.coefficient_solver,
                                    pc.multiple_shooting_solver])
def test_solvers_refuse_a_scene_of_another_type(solver):
    with pytest.raises(ValueError, match="scene must be a mobman.Scene or None"):
        solver(scene=[(1.0, 0.0, 0.5)])


# --- without a scene: today's solvers, bit for bit --------------------------

def _todays_coefficient_solve(objective, q0):
    """The coefficient-space NLP as written before scenes (commit c99c779)."""
    basis = FourierBasis(1.0, 2)
    nb, steps = basis.size, DEFAULT_STEPS
    phi = basis.samples(steps)
    p, q0s = ca.MX.sym("p", 2 * nb + 3), ca.MX.sym("q0", 4)
    lam = ca.reshape(p[:2 * nb], nb, 2).T
    u = lam @ ca.DM(phi.T)
    run = pc._rk4_step(ca, 1.0).mapaccum("rk4_grid", steps)
    qs = run(q0s, u[:, 0:2 * steps:2], u[:, 1:2 * steps:2],
             u[:, 2:2 * steps + 1:2], 1.0 / steps)
    K = ca.Function("K", [p, q0s],
                    [pc._arm(ca, qs[:, -1], p[2 * nb:], paper.L2, paper.L3)])
    n = K.size1_in(0)
    p, q0s, p0 = ca.MX.sym("p", n), ca.MX.sym("q0", 4), ca.MX.sym("p0", n)
    f = ca.sumsqr(p) if objective == "min_energy" else ca.sumsqr(p - p0)
    nlp = {"x": p, "p": ca.vertcat(q0s, p0), "f": f,
           "g": ca.sumsqr(K(p, q0s) - ca.DM(paper.YD))}
    solver = ca.nlpsol("today", "ipopt", nlp, {"expand": True,
                                               "print_time": False,
                                               "ipopt": pc.IPOPT_OPTIONS})
    sol = solver(x0=P0, p=np.concatenate([q0, P0]), lbx=-np.inf, ubx=np.inf,
                 lbg=-np.inf, ubg=(pc.TOL_MARGIN * paper.TOL) ** 2)
    return np.asarray(sol["x"]).ravel(), solver.stats()["iter_count"]


@pytest.mark.parametrize("objective", list(pc.OBJECTIVES))
def test_no_scene_coefficient_solver_is_todays(objective):
    q0 = paper.start_posture("P")
    want, iterations = _todays_coefficient_solve(objective, q0)
    for scene in (None, Scene()):          # an empty scene is no scene
        r = pc.coefficient_solver(objective, scene=scene)(q0, P0)
        assert np.array_equal(r["p"], want)
        assert r["iterations"] == iterations


def test_no_scene_multiple_shooting_is_todays():
    # an empty scene adds no constraint: the same NLP, the same answer
    q0 = paper.start_posture("R")
    a = pc.multiple_shooting_solver()(q0, P0)
    b = pc.multiple_shooting_solver(scene=Scene())(q0, P0)
    for key in ("controls", "postures", "x", "output"):
        assert np.array_equal(a[key], b[key])
    assert a["iterations"] == b["iterations"]


# --- with a scene: clearance constraints ------------------------------------

def test_chord_allowance_keeps_the_segments_clear():
    # on a coarse grid (40 RK4 steps) the segments between clear nodes cut
    # the obstacles; the allowance (L-^2 + L+^2) / (8 f) at the nodes
    # makes the segments clear as well
    q0 = paper.start_posture("P")
    for segments in (True, False):
        solve = pc.coefficient_solver(steps=40, scene=SCENE, segments=segments)
        r = solve(q0, P0)
        assert r["ipopt_success"], r["ipopt_status"]
        kin, q = _nodes("P", r["p"], steps=40)
        assert np.linalg.norm(kin.output(r["p"]) - paper.YD) < paper.TOL
        nodes, chords = SCENE.clearance(q), SCENE.clearance(q, segments=True)
        assert nodes.value > -1e-9 and nodes.name == "circles[0]"
        if segments:
            assert chords.value > 0
        else:
            assert chords.value < -1e-4     # a chord cuts the circle


@pytest.mark.slow
def test_ipopt_coefficients_clear_the_paper_scene_from_P():
    plain = pc.coefficient_solver()(paper.start_posture("P"), P0)
    kin, q = _nodes("P", plain["p"])
    assert SCENE.clearance(q, segments=True).value < -0.5   # through the circle
    r = pc.coefficient_solver(scene=SCENE)(paper.start_posture("P"), P0)
    assert r["ipopt_success"], r["ipopt_status"]
    kin, q = _nodes("P", r["p"])
    assert np.linalg.norm(kin.output(r["p"]) - paper.YD) < paper.TOL
    assert SCENE.clearance(q, segments=True).value >= -1e-6
    assert r["p"] @ r["p"] > plain["p"] @ plain["p"]     # the detour costs


@pytest.mark.slow
def test_multiple_shooting_clears_the_paper_scene_from_Q():
    q0 = paper.start_posture("Q")
    r = pc.multiple_shooting_solver(scene=SCENE)(q0, P0)
    assert r["ipopt_success"], r["ipopt_status"]
    q = pc.shooting_path(q0, r["controls"])[1]
    assert len(q) == DEFAULT_STEPS + 1
    assert SCENE.clearance(q, segments=True).value >= -1e-6
    err = np.linalg.norm(paper.robot().arm.value(q[-1], r["x"]) - paper.YD)
    assert err < paper.TOL


# --- OMPL's validity checker ------------------------------------------------

def test_state_validity_refuses_a_footprint_on_an_obstacle():
    clear = po.state_validity(SCENE)
    cx, cy, r = SCENE.circles[0]
    assert not clear((cx, cy))
    assert not clear((cx + r + 0.5 * SCENE.footprint, cy))   # overlapping
    assert clear((cx + r + 1.01 * SCENE.footprint, cy))
    assert clear((5.0, 0.0))
    assert po.state_validity(None)((cx, cy)) and po.state_validity(Scene())((cx, cy))
    with pytest.raises(ValueError, match="scene must be"):
        po.state_validity("paper")


def test_ompls_checker_refuses_a_state_inside_an_obstacle():
    pytest.importorskip("ompl")
    ob, oc = pytest.importorskip("ompl.base"), pytest.importorskip("ompl.control")
    q0 = paper.start_posture("P")
    ss, si = po._problem(ob, oc, q0, paper.TOL, paper.L2, paper.L3, paper.YD,
                         np.random.default_rng(0), SCENE)
    state = si.allocState()

    def valid(q):
        for i, v in enumerate(q):
            state[i] = v
        return si.isValid(state)
    assert valid(q0)
    assert not valid([2.5, 0.15, 0.0, 0.0])        # the circle's centre
    assert not valid([0.25, 2.85, 1.0, 0.0])       # the hexagon's
    assert not valid([20.0, 0.0, 0.0, 0.0])        # out of the box
    free, _ = po._problem(ob, oc, q0, paper.TOL, paper.L2, paper.L3, paper.YD,
                          np.random.default_rng(0))
    state = free.getSpaceInformation().allocState()
    for i, v in enumerate([2.5, 0.15, 0.0, 0.0]):
        state[i] = v
    assert free.getSpaceInformation().isValid(state)   # no scene: bounds only


def test_ompl_path_checked_at_its_states_clearance_over_its_substeps():
    pytest.importorskip("ompl")
    r = po.plan_ompl(paper.start_posture("P"), "RRT", scene=SCENE)
    assert r["success"], r["message"]
    q = r["path"]["q"]
    again = SCENE.clearance(q, segments=True)
    assert (r["clearance"], r["closest"]) == (again.value, again.name)
    # the states OMPL checked: one every STEP, i.e. every 10th RK4 substep
    every = round(po.STEP / po.SUBSTEP)
    assert SCENE.signed_distance(q[::every, :2]).value.min() >= 0


def test_plan_ompl_refuses_a_start_on_an_obstacle():
    pytest.importorskip("ompl")
    with pytest.raises(ValueError, match="overlaps the start footprint"):
        po.plan_ompl([2.5, 0.15, 0.0, 0.0], scene=SCENE)


# --- least_squares cannot avoid anything -------------------------------------

@pytest.mark.parametrize("start, obstacle", [("P", "circles[0]"),
                                             ("Q", "polygons[0]"),
                                             ("R", "polygons[1]")])
def test_least_squares_crosses_the_obstacle_on_its_way(start, obstacle):
    # measured: clearance -0.85 (P), -0.63 (Q), -0.78 (R)
    problem = paper.problem(start)
    kin = problem.kinematics()
    r = least_squares_run(kin, problem.p0, problem.yd, scene=SCENE)
    plain = least_squares_run(kin, problem.p0, problem.yd)
    assert np.array_equal(r["p"], plain["p"])        # the scene changes nothing
    assert "clearance" not in plain
    assert r["converged"] and r["clearance"] < -0.5 and r["closest"] == obstacle
    assert (r["clearance"], r["closest"]) == motion_clearance(kin, r["p"], SCENE)
    assert np.isnan(motion_clearance(kin, r["p"], Scene())[0])


# --- scenes.compare ------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    ({"scene": "paper"}, "scene must be a mobman.Scene or None"),
    ({"scene": Scene(circles=[(5.0, 0.0, 0.2)])}, r"starts\['P'\]: circles\[0\]"),
    ({"starts": ("P", "S")}, "unknown start 'S'"),
    ({"starts": "PQ"}, "starts"),
    ({"starts": ()}, "starts"),
    ({"methods": ("pinv", "IPOPT")}, "unknown method 'IPOPT'"),
    ({"methods": "pinv"}, "methods"),
    ({"methods": ()}, "methods"),
    ({"tol": 0.0}, "tol"),
    ({"budget": -1.0}, "budget"),
    ({"seed": 1.5}, "seed"),
    ({"stepper": "leapfrog"}, "stepper"),
    ({"stepper": None}, "stepper"),
    ({"weight": float("nan")}, "weight"),
    ({"weight": None}, "weight"),
])
@pytest.mark.parametrize("fn", [scenes.compare, scenes.compare_cached])
def test_compare_refuses_bad_input(fn, kwargs, match):
    with pytest.raises(ValueError, match=match) as info:
        fn(**kwargs)
    assert "\n" not in str(info.value)


def test_compare_rows_of_the_blind_methods():
    t = scenes.compare(starts=("P", "R"), methods=("pinv", "least_squares"),
                       stepper="exponential")
    assert list(t.columns) == scenes.COLUMNS
    assert list(zip(t.start, t.method)) == [
        ("P", "pinv"), ("P", "least_squares"), ("R", "pinv"),
        ("R", "least_squares")]
    # they reach the goal through the obstacles: reached, not successful
    assert t.reached.all() and not t.success.any()
    assert (t.clearance < 0).all()
    assert list(t.closest) == ["circles[0]"] * 2 + ["polygons[1]"] * 2
    for r in t.itertuples():
        kin, q = _nodes(r.start, r.p)
        assert r.error == np.linalg.norm(kin.output(r.p) - paper.YD)
        assert r.clearance == SCENE.clearance(q, segments=True).value


def test_compare_in_an_empty_scene_succeeds_where_it_reaches():
    t = scenes.compare(scene=Scene(), starts=("Q",), methods=("pinv",),
                       stepper="exponential")
    assert t.success.all() and t.clearance.isna().all()


def test_a_missing_package_is_a_row(monkeypatch):
    monkeypatch.setattr(scenes, "missing", lambda package: f"{package} is not "
                        "installed (test); install it with: pip install x")
    t = scenes.compare(starts=("P",), methods=("IPOPT, coefficients",
                                               "OMPL RRT"))
    assert not t.success.any() and not t.reached.any()
    assert list(t.message) == [
        "unavailable: casadi is not installed (test); install it with: pip install x",
        "unavailable: ompl is not installed (test); install it with: pip install x"]


def test_a_failing_method_is_a_row(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("the solver broke")
    monkeypatch.setattr(scenes, "least_squares_run", broken)
    t = scenes.compare(starts=("P",), methods=("least_squares",))
    assert not t.success.item()
    assert t.message.item() == "failed: RuntimeError: the solver broke"


def test_compare_cached_reads_its_table_and_keys_the_scene(tmp_path,
                                                          monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    kw = dict(starts=("R",), methods=("pinv", "least_squares"),
              stepper="exponential", cache_dir=tmp_path)
    first = scenes.compare_cached(**kw)
    again = scenes.compare_cached(**kw)
    assert not first.attrs["loaded"] and again.attrs["loaded"]
    pd.testing.assert_frame_equal(first.drop(columns="p"),
                                  again.drop(columns="p"))
    assert all(np.array_equal(a, b) for a, b in zip(first.p, again.p))
    other = Scene(circles=[(-3.0, 0.1, 0.4)])
    moved = scenes.compare_cached(scene=other, **kw)
    assert not moved.attrs["loaded"]
    assert len(list(tmp_path.glob("peers-scene-*.csv"))) == 2
    assert first.closest.tolist() == ["polygons[1]"] * 2
    assert moved.closest.tolist() == ["circles[0]"] * 2


def test_summary_counts_successes_and_the_least_clearance():
    t = pd.DataFrame({"method": ["a", "a", "b"], "success": [True, False, False],
                      "reached": [True, True, False],
                      "clearance": [0.2, -0.1, np.nan], "energy": [3.0, 5.0, 1.0],
                      "path_length": [1.0, 2.0, 3.0], "seconds": [0.1, 0.2, 0.3]})
    s = scenes.summary(t).set_index("method")
    assert s.loc["a", ["solved", "reached", "starts"]].tolist() == [1, 2, 2]
    assert s.loc["a", "clearance"] == -0.1 and s.loc["a", "energy"] == 3.0
    assert s.loc["b", "solved"] == 0 and np.isnan(s.loc["b", "energy"])


@pytest.mark.slow
def test_compare_from_P_every_method():
    pytest.importorskip("ompl")
    # OMPL's budget: 1 s, not 5. Seeded, RRT finds its path in about 0.05 s
    # (the same path as with 5 s); KPIECE1 finds none from P with either
    # budget and spends all of it: the table's successes are those of 5 s.
    t = scenes.compare(starts=("P",), stepper="exponential",
                       budget=1.0).set_index("method")
    assert t.loc["OMPL RRT", "success"]      # so the checks below cover it
    assert list(t.index) == list(scenes.METHODS)
    assert not t.loc["pinv", "success"] and t.loc["pinv", "reached"]
    assert t.loc["pinv + obstacles", "success"]
    assert t.loc["IPOPT, coefficients", "success"]
    assert t.loc["IPOPT, multiple shooting", "success"]
    assert not t.loc["least_squares", "success"]
    assert (t.loc[t.success, "clearance"] >= 0).all()
    ok = t.loc[t.reached]
    assert (ok.error < paper.TOL).all()


# --- grids with a scene ----------------------------------------------------------

#: A scene whose circle covers the polar start (radius 3, angle 0).
ON_START = Scene(circles=[(3.0, 0.0, 0.4)])


def test_casadi_grid_start_on_an_obstacle_is_a_row(tmp_path, monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    t = grids.casadi_atlas([3.0], [0.0], scene=ON_START, progress=False,
                           cache_dir=tmp_path)
    assert list(t.columns) == grids.CASADI_SCENE_COLUMNS
    row = t.iloc[0]
    assert not row.converged and not row.success and np.isnan(row.clearance)
    assert "circles[0]" in row.status and "overlaps the start footprint" in row.status
    assert len(list(tmp_path.glob("peers-casadi-scene-*.csv"))) == 1
    assert not list(tmp_path.glob("peers-casadi-[0-9a-f]*.csv"))


def test_ompl_grid_start_on_an_obstacle_is_a_row():
    t = grids.ompl_atlas([3.0], [0.0], planners=("RRT",), scene=ON_START,
                         progress=False)
    assert list(t.columns) == grids.OMPL_SCENE_COLUMNS
    row = t.iloc[0]
    assert not row.converged and not row.success
    assert "overlaps the start footprint" in row.message


@pytest.mark.parametrize("fn", [grids.casadi_atlas, grids.ompl_atlas])
def test_grids_refuse_a_scene_of_another_type(fn):
    with pytest.raises(ValueError, match="scene must be a mobman.Scene or None"):
        fn([3.0], [0.0], scene=SCENE.as_dict(), progress=False)


@pytest.mark.slow
def test_grids_with_a_scene_report_clearance_and_success():
    pytest.importorskip("ompl")
    radii, angles = [3.0, 5.0], [0.0]
    ip = grids.casadi_atlas(radii, angles, scene=ON_START, progress=False)
    assert ip.status.iloc[0].startswith("circles[0]")   # on the start
    row = ip.iloc[1]                                    # from (5, 0)
    assert row.converged and row.success and row.clearance >= 0
    kin, q = _nodes("P", grids.coefficients(ip)[1])
    assert row.clearance == ON_START.clearance(q, segments=True).value
    og = grids.ompl_atlas(radii, angles, planners=("RRT",), scene=ON_START,
                          progress=False)
    assert not og.converged.iloc[0]
    assert og.success.iloc[1] == (og.converged.iloc[1]
                                  and og.clearance.iloc[1] >= 0)


# --- scenes.grid ---------------------------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    (dict(methods=("pinv",)), "^methods must not name the flows"),
    (dict(methods=("nope",)), "method"),
    (dict(scene="paper"), "scene"),
    (dict(tol=0), "tol"),
    (dict(radii=[]), "radii"),
])
def test_grid_bad_input_is_one_line(kwargs, message):
    args = dict(radii=[4.5], angles=[0.0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        scenes.grid(**args)


@pytest.mark.slow
def test_grid_rows_recheck_and_overlapping_starts(tmp_path):
    pytest.importorskip("casadi")
    scene = Scene(circles=[(4.5, 0.2, 0.3), (2.5, 0.15, 0.5)])
    g = scenes.grid([4.5, 8.0], [0.0], scene=scene, cache_dir=tmp_path)
    assert list(g.columns) == scenes.GRID_COLUMNS
    by = g.set_index(["method", "radius"])
    for m in scenes.GRID_METHODS:
        assert not by.reached[m, 4.5] and "overlaps the start footprint" in by.message[m, 4.5]
    # least_squares is blind: it reaches y_d through circles[1]
    assert by.reached["least_squares", 8.0] and by.clearance["least_squares", 8.0] < 0
    assert not by.success["least_squares", 8.0]
    # multiple shooting with the clearance constraints: reached and clear
    assert by.success["IPOPT, multiple shooting", 8.0]
    assert by.clearance["IPOPT, multiple shooting", 8.0] >= 0
    again = scenes.grid([4.5, 8.0], [0.0], scene=scene, cache_dir=tmp_path)
    assert again.attrs["loaded"]
