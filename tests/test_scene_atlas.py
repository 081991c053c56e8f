"""The atlas in a fixed scene: obstacles_report.scene_atlas, success_rates,
figures.scene.atlas_maps and the animation in a scene."""

import concurrent.futures as cf
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mobman.status import Status
from matplotlib.patches import Circle

from mobman import Scene, atlas, figures, paper, plan
from mobman import obstacles_report as orp
from mobman.figures.scene import OBSTACLE_FACE, OUTCOME_STYLES
from mobman.scene import paper_scene

#: Small grids: runs that stay cheap (the extended flow with the obstacle
#: cost can take thousands of Jacobians where it stalls).
FAST_RUNS = ("pinv", "extended", "pinv + obstacles")


def small_atlas(folder, **kwargs):
    args = dict(radii=3, angles=3, runs=FAST_RUNS, progress=False,
                cache_dir=folder, executor=cf.ThreadPoolExecutor(2))
    args.update(kwargs)
    return orp.scene_atlas(**args)


@pytest.fixture(scope="module")
def cached(tmp_path_factory):
    """The 3 x 3 atlas computed into an empty folder, then asked again."""
    folder = tmp_path_factory.mktemp("scene_atlas")
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv(atlas.WRITE_DIR_VARIABLE, raising=False)
        first = small_atlas(folder)
        files = sorted(p.name for p in Path(folder).iterdir())
        second = small_atlas(folder)
        again = sorted(p.name for p in Path(folder).iterdir())
    return first, second, files, again


def test_scene_atlas_columns_and_what_success_means(cached):
    table = cached[0]
    assert list(table.columns) == orp.ATLAS_COLUMNS
    assert len(table) == 3 * 3 * len(FAST_RUNS)
    assert list(dict.fromkeys(table.method)) == list(FAST_RUNS)
    assert table.reached.dtype == bool and table.success.dtype == bool
    ran = table[table.reason == ""]
    np.testing.assert_array_equal(ran.success,
                                  ran.reached & (ran.clearance >= 0))
    assert not (table.success & ~table.reached).any()
    assert (table.clearance[table.success] >= 0).all()
    # x, y are the polar starts about the goal
    np.testing.assert_allclose(np.hypot(table.x, table.y), table.radius)
    # the plain flows collide from P-like starts that the obstacle run clears
    by = table.set_index(["method", "radius", "angle"])
    assert by.loc[("pinv", 4.5, 0.0), "clearance"] < 0
    # reached through an obstacle: status COLLIDES, reached, no success
    assert by.loc[("pinv", 4.5, 0.0), "status"] == Status.COLLIDES
    assert by.loc[("pinv", 4.5, 0.0), "reached"]
    assert not by.loc[("pinv", 4.5, 0.0), "success"]
    assert by.loc[("pinv + obstacles", 4.5, 0.0), "success"]


def test_second_call_reads_the_cached_tables(cached):
    first, second, files, again = cached
    assert first.attrs["loaded"] is False and second.attrs["loaded"] is True
    assert len(files) == 4                        # two sweeps: CSV + JSON each
    assert files == again                         # nothing new written
    pd.testing.assert_frame_equal(first, second)


OVERLAP = Scene(circles=[(1.0, 0.0, 0.2)])     # over the start (1, 0)


def test_an_overlapping_start_is_a_row_not_an_error():
    # radii [1, 8], angle 0: the first start (1, 0) overlaps circles[0]
    table = orp.scene_atlas(radii=2, angles=1, scene=OVERLAP,
                            runs=("pinv", "pinv + obstacles"), progress=False,
                            executor=cf.ThreadPoolExecutor(1))
    assert len(table) == 4
    inside = table[table.radius == 1.0]
    assert (inside.status == atlas.NOT_RUN).all()
    assert not inside.reached.any() and not inside.success.any()
    assert (inside.reason == "start overlaps circles[0]").all()
    assert (inside.njev == 0).all() and inside.theta.isna().all()
    # its clearance is the start's signed distance: 0 - 0.2 - footprint 0.5
    np.testing.assert_allclose(inside.clearance, -0.7)
    outside = table[table.radius == 8.0]
    assert (outside.status != atlas.NOT_RUN).all() and (outside.reason == "").all()
    assert outside.reached.all()
    rates = orp.success_rates(table)
    assert rates.not_run.tolist() == [1, 1] and rates.starts.tolist() == [2, 2]
    assert orp.outcomes(inside).eq("start inside an obstacle").all()


def test_the_builder_refuses_with_a_value_error_naming_the_obstacle():
    with pytest.raises(atlas.NotRun, match=r"circles\[0\].*overlaps the start"):
        orp.scene_problem(1.0, 0.0, scene=OVERLAP.as_dict())
    assert issubclass(atlas.NotRun, ValueError)
    with pytest.raises(ValueError, match="problem refuses every start"):
        orp.scene_atlas(radii=1, angles=1, scene=OVERLAP, runs=("pinv",),
                        progress=False, executor=cf.ThreadPoolExecutor(1))


def hand_made():
    """Method A: 5 starts, one inside an obstacle; B: 2 peer rows appended
    without the columns the flows have (reason, status)."""
    a = pd.DataFrame({
        "radius": 1.0, "angle": np.arange(5.0), "x": 0.0, "y": np.arange(5.0),
        "method": "A",
        "reached":   [True, True, False, False, False],
        "clearance": [0.3, -0.1, 0.2, -0.4, -0.7],
        "success":   [True, False, False, False, False],
        "status": [0, 0, 3, 1, atlas.NOT_RUN],
        "reason": ["", "", "", "", "start overlaps circles[0]"]})
    b = pd.DataFrame({"radius": 1.0, "angle": [0.0, 1.0], "x": 0.0,
                      "y": [0.0, 1.0], "method": "B", "reached": [True, True],
                      "clearance": [0.5, np.nan], "success": [True, False]})
    return pd.concat([a, b], ignore_index=True)


def test_success_rates_on_a_hand_made_table():
    rates = orp.success_rates(hand_made())
    assert list(rates.index) == ["A", "B"]
    assert rates.loc["A"].tolist() == [5, 1, 2 / 4, 2 / 4, 1 / 4]
    assert rates.loc["B"].tolist() == [2, 0, 1.0, 0.5, 0.5]   # NaN: not free
    assert orp.outcomes(hand_made()).tolist() == [
        "success", "reached, collides", "not reached", "not reached",
        "start inside an obstacle", "success", "reached, collides"]


@pytest.mark.parametrize("table, match", [
    ("not a table", "table must be a pandas.DataFrame"),
    (pd.DataFrame({"method": ["A"], "reached": [True]}),
     "missing clearance, success"),
    (hand_made().iloc[:0], "table must have at least one row"),
])
def test_success_rates_bad_input(table, match):
    with pytest.raises(ValueError, match=match):
        orp.success_rates(table)


def test_atlas_maps_one_panel_per_method_with_its_rate(cached):
    table = cached[0]
    fig = figures.atlas_maps(table, paper_scene())
    assert len(fig.axes) == len(FAST_RUNS)
    rates = orp.success_rates(table)
    for ax, method in zip(fig.axes, FAST_RUNS):
        ok = int(table[table.method == method].success.sum())
        assert ax.get_title() == (f"{method}\nsuccess {rates.success[method]:.0%}"
                                  f" ({ok} of 9 starts run)")
        starts = sum(len(c.get_offsets()) for c in ax.collections)
        assert starts == 9                        # every start drawn once
        faces = [p for p in ax.patches if p.get_facecolor()[:3]
                 == pytest.approx((0.72,) * 3)]
        assert len(faces) == len(paper_scene())   # the obstacles
    labels = [t.get_text() for t in fig.legends[0].texts]
    assert labels[:4] == list(OUTCOME_STYLES) and "obstacle" in labels


def test_atlas_maps_methods_and_bad_input():
    table = hand_made()
    fig = figures.atlas_maps(table, OVERLAP, methods=["B"], paper_starts=False)
    assert len(fig.axes) == 1 and fig.axes[0].get_title().startswith("B\n")
    with pytest.raises(ValueError, match="methods: unknown method 'C'"):
        figures.atlas_maps(table, OVERLAP, methods=["A", "C"])
    with pytest.raises(ValueError, match="scene must be a mobman.Scene"):
        figures.atlas_maps(table, None)


@pytest.fixture(scope="module")
def through():
    """The plain flow from R in the paper's scene: through the square."""
    return plan(paper.problem("R").replace(scene=paper_scene()), algorithm="pinv")


def test_the_animation_draws_the_scene_and_a_moving_footprint(through):
    assert through.clearance < 0
    frames = 21
    anim = figures.animation(through, frames=frames, dpi=40)
    fig = anim._fig
    paths, side, still, moving = fig.axes
    obstacles = [p for p in paths.patches
                 if p.get_facecolor()[:3] == pytest.approx((0.72,) * 3)]
    assert len(obstacles) == len(paper_scene())
    swept = [t for t in paths.get_legend().texts if "swept" in t.get_text()]
    assert len(swept) == 1
    filled = []
    for k in range(frames):
        anim._func(k)
        discs = [p for p in moving.patches if isinstance(p, Circle)]
        assert len(moving.patches) == 2 and len(discs) == 1   # robot + disc
        filled.append(discs[0].get_fill())
    # the frames where the footprint overlaps the square are filled
    xy = through.trajectory[["q1", "q2"]].to_numpy()
    index = np.linspace(0, through.kin.steps, frames).round().astype(int)
    inside = paper_scene().signed_distance(xy[index]).value < 0
    assert inside.any() and filled == inside.tolist()
    np.testing.assert_allclose(moving.get_position().bounds,
                               paths.get_position().bounds)
    assert anim.to_jshtml().count("data:image/png;base64") == frames


@pytest.mark.parametrize("kwargs, match", [
    (dict(runs=("pinv", "bogus")), r"runs: unknown run 'bogus'"),
    (dict(runs="pinv"), "runs must be a sequence"),
    (dict(runs=()), "runs must name at least one run"),
    (dict(runs=("pinv", "pinv")), "runs must not repeat"),
    (dict(radii=0), "radii must be > 0"),
    (dict(radii=2.5), "radii must be an integer"),
    (dict(angles="20"), "angles must be an integer"),
    (dict(weight=0.0), "weight must be > 0"),
    (dict(heading=float("nan")), "heading must be a finite number"),
    (dict(scene=Scene()), "scene must hold at least one obstacle"),
    (dict(scene="paper"), "scene must be a mobman.Scene"),
])
def test_scene_atlas_bad_input_is_one_line(kwargs, match):
    with pytest.raises(ValueError, match=match) as err:
        orp.scene_atlas(progress=False, **kwargs)
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_scene_atlas_default_runs_on_a_small_grid():
    """All four runs (the extended flow with the cost stalls from some
    starts after thousands of Jacobians: about 10 s here)."""
    table = orp.scene_atlas(radii=3, angles=3, progress=False,
                            executor=cf.ThreadPoolExecutor(2))
    assert list(dict.fromkeys(table.method)) == list(orp.ATLAS_RUNS)
    rates = orp.success_rates(table)
    assert (rates.starts == 9).all() and (rates.not_run == 0).all()
    # (16) with the obstacle cost clears every start its plain flow hits
    by = table.set_index(["method", "radius", "angle"]).sort_index()
    hit = by.loc["pinv"].clearance < 0
    assert hit.any() and by.loc["pinv + obstacles"].success[hit].all()
    assert not (table.success & ~table.reached).any()


@pytest.mark.parametrize("grid", [5, (5,), (5, 5, 5), "55", (0, 5), (5, 2.5)])
def test_peer_atlas_bad_ompl_grid_is_one_line(grid):
    with pytest.raises(ValueError, match="ompl_grid"):
        orp.peer_atlas(2, 2, grid)


@pytest.mark.slow
def test_peer_atlas_rows_append_to_the_scene_atlas(tmp_path):
    pytest.importorskip("casadi")
    pytest.importorskip("ompl")
    # radii 1, 4.5, 8 at angle 0; the start at 4.5 overlaps circles[0]
    scene = Scene(circles=[(4.5, 0.2, 0.3), (2.5, 0.15, 0.5)])
    peers = orp.peer_atlas(3, 1, (1, 1), scene=scene, cache_dir=tmp_path)
    assert set(peers.method) == {"IPOPT, coefficients", "OMPL KPIECE1",
                                 "OMPL RRT", "IPOPT, multiple shooting",
                                 "least_squares"}
    lsq = peers[peers.method == "least_squares"].set_index("radius")
    assert lsq.reason[4.5].startswith("start overlaps circles[0]")
    assert lsq.reached[8.0] and lsq.clearance[8.0] < 0   # blind: through circles[1]
    ip = peers[peers.method == "IPOPT, coefficients"].set_index("radius")
    assert ip.reason[4.5].startswith("start overlaps circles[0]")
    assert not ip.success[4.5] and not ip.reached[4.5]
    assert ip.success[8.0] and ip.clearance[8.0] >= 0
    assert ip.reason[8.0] == "" and ip.reason[1.0] == ""
    assert not (peers.success & ~peers.reached).any()
    rates = orp.success_rates(peers)
    assert rates.loc["IPOPT, coefficients", "not_run"] == 1
    again = orp.peer_atlas(3, 1, (1, 1), scene=scene, cache_dir=tmp_path)
    assert again.attrs["loaded"]
    pd.testing.assert_frame_equal(peers, again)
