"""The history figures added for notebooks 04-06."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from mobman import figures, paper


@pytest.fixture(scope="module")
def runs():
    return {"pinv": paper.run("R", "pinv"), "from R": paper.run("R", "adjoint")}


@pytest.mark.parametrize("logy", [False, True])
def test_dexterity_figure(runs, logy):
    fig = figures.dexterity_figure(runs, title="t", logy=logy)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert len(ax.get_lines()) == 2
    assert ax.get_yscale() == ("log" if logy else "linear")
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(),
                               runs["pinv"].history.dexterity)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        figures.LABELS["pinv"], "from R"]


def test_lyapunov_figure(runs):
    fig = figures.lyapunov_figure(runs)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log"
    lines = ax.get_lines()
    assert len(lines) == 2
    np.testing.assert_allclose(lines[1].get_ydata(),
                               0.5 * runs["from R"].history.error ** 2)


def test_failed_run_is_marked():
    res = paper.run("Q", "adjoint")
    fig = figures.dexterity_figure({"adjoint": res}, logy=True)
    (text,) = fig.axes[0].get_legend().get_texts()
    assert text.get_text().endswith("(did not converge)")
