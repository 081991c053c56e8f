"""Figures added for notebooks 08-10 (beyond the paper)."""

import numpy as np
from matplotlib.figure import Figure

from mobman import figures, paper, plan


def test_damping_figure_draws_sigma_and_damping():
    kin = paper.kinematics("Q")
    res = plan(kin, paper.initial_configuration(), paper.YD,
               algorithm="damped", damping_threshold=0.3, theta_max=1.0)
    fig = figures.damping_figure(res, threshold=0.3, title="from Q")
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    sigma, lam2 = (ax.lines[0].get_ydata() for ax in fig.axes)
    assert len(sigma) == len(res.history) == len(lam2)
    # the damping is on exactly where sigma_min is below the threshold
    np.testing.assert_array_equal(lam2 > 0, sigma < 0.3)
    assert np.all((lam2 >= 0) & (lam2 <= 0.1 ** 2))
    assert (lam2 > 0).any() and (lam2 == 0).any()


def test_atlas_figure_marks_the_paper_starts_legibly():
    import concurrent.futures as cf

    from mobman import atlas

    table = atlas.sweep([2.0, 5.0], [0.0, np.pi], algorithms=("pinv",),
                        executor=cf.ThreadPoolExecutor(1), progress=False)
    fig = figures.atlas_figure(table, "status")
    (ax,) = [a for a in fig.axes if a.name == "polar"]
    assert sorted(t.get_text() for t in ax.texts) == sorted(paper.START_POINTS)
    assert all(t.get_fontsize() >= 10 for t in ax.get_xticklabels())
    assert fig.get_figwidth() * fig.dpi >= 600
