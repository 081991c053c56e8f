"""The figures added for notebooks 01-03."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from mobman import FourierBasis, figures, paper


@pytest.fixture(scope="module")
def kin():
    return paper.kinematics("P")


def test_basis_figure_draws_each_function():
    basis = FourierBasis(T=2.0, harmonics=3)
    fig = figures.basis_figure(basis, samples=51)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    lines = ax.get_lines()
    assert len(lines) == basis.size
    t = lines[3].get_xdata()
    assert t[0] == 0.0 and t[-1] == 2.0 and t.size == 51
    np.testing.assert_allclose(lines[3].get_ydata(), basis(t)[:, 3])
    assert len(fig.legends[0].get_texts()) == basis.size


def test_motions_figure_paths_and_targets(kin):
    p0 = paper.initial_configuration()
    lane = kin.pack([[3.0, 0, 0, 0, 0], [0, 0, 3.0, 0, 0]], p0[-3:])
    fig = figures.motions_figure([(kin, p0, "a"), (kin, lane, "b", paper.YD)])
    left, right = fig.axes
    assert [ax.get_title() for ax in fig.axes] == ["a", "b"]
    traj = kin.trajectory(lane)
    platform, effector = right.get_lines()[:2]
    np.testing.assert_allclose(platform.get_xydata(), traj[["q1", "q2"]].to_numpy())
    np.testing.assert_allclose(effector.get_xydata(), traj[["y1", "y2"]].to_numpy())
    # y_d is marked (and inside the window) only in the panel that asks for it
    assert any(line.get_marker() == "x" for line in right.get_lines())
    assert not any(line.get_marker() == "x" for line in left.get_lines())
    x0, x1 = right.get_xlim()
    assert x0 < paper.YD[0] < x1
    # square windows, at least min_span wide
    for ax in fig.axes:
        (a, b), (c, d) = ax.get_xlim(), ax.get_ylim()
        assert b - a == pytest.approx(d - c) and b - a >= figures.PATH_MIN_SPAN
    # two paths, the robot at t = 0 and at t = T, and the goal
    assert len(fig.legends[0].get_texts()) == 5


def test_steps_figure_reference_slope():
    steps = [10, 20, 40]
    fig = figures.steps_figure(steps, {"a": [1e-2, 1e-3, 1e-4], "b": [1e-9] * 3},
                               order=4, offset=1.0)
    (ax,) = fig.axes
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    ref = ax.get_lines()[-1].get_ydata()
    np.testing.assert_allclose(ref, [1e-2, 1e-2 / 16, 1e-2 / 256])
    assert len(ax.get_legend().get_texts()) == 3


def test_harmonics_figure():
    fig = figures.harmonics_figure([0, 1, 2], [1.0, 1.2, 1.3], 1.5, [0.5, 0.2, 0.1])
    left, right = fig.axes
    np.testing.assert_allclose(left.get_lines()[0].get_ydata(), [1.0, 1.2, 1.3])
    np.testing.assert_allclose(left.get_lines()[1].get_ydata(), [1.5, 1.5])
    assert right.get_yscale() == "log"


def test_paths_figure_shows_both_paths_the_height_and_whole_cars():
    res = paper.run("Q", "extended")
    fig = figures.paths_figure(res)
    plane, side = fig.axes
    labels = [line.get_label() for line in plane.lines]
    assert "platform path $(q_1, q_2)$" in labels
    assert "end-effector path $(y_1, y_2)$" in labels
    assert any(label.startswith("planned motion at t = T") for label in labels)
    # the height of the plan runs from the initial 1.85 to y_d's height
    height = side.lines[0].get_ydata()
    assert height[0] == pytest.approx(paper.X02 + paper.L3 * np.sin(paper.X03))
    assert abs(height[-1] - paper.YD[2]) < paper.TOL
    # no clipping: every corner of the drawn cars lies inside the window
    (a, b), (c, d) = plane.get_xlim(), plane.get_ylim()
    for patch in plane.patches:
        xy = patch.get_xy()
        assert np.all((a <= xy[:, 0]) & (xy[:, 0] <= b) & (c <= xy[:, 1]) & (xy[:, 1] <= d))
    assert "unit" in plane.get_xlabel() and "unit" in plane.get_ylabel()
    assert fig.get_figwidth() * fig.dpi >= 1000
