"""The paper's figures: the robot (Fig. 1, our drawing), paths (Figs. 2-4)
and convergence (Figs. 5-7)."""

import numpy as np

from .. import paper
from ._base import LABELS, _history_figure, _new, _square_window, draw_robot

CAPTIONS = {
    2: "Platform and end-effector paths from P, Jacobian pseudoinverse.",
    3: "Platform and end-effector paths from Q, extended Jacobian.",
    4: "Platform and end-effector paths from R, adjoint Jacobian.",
    5: "Convergence of the three algorithms from P.",
    6: "Convergence of the three algorithms from Q.",
    7: "Convergence of the three algorithms from R.",
}


def robot_figure(kin, p):
    """The robot at configuration `p`: top view and side view at t = 0."""
    fig, (top, side) = _new(2, width=4.5, height=4.0)
    draw_robot(top, kin, p)
    q0 = kin.q0
    top.set(xlim=(q0[0] - 1.5, q0[0] + 1.5), ylim=(q0[1] - 1.5, q0[1] + 1.5),
            aspect="equal", xlabel="$x$", ylabel="$y$", title="top view")
    _, x = kin.split(p)
    l2, l3 = kin.robot.arm.params
    rho = [0.0, l2, l2 + l3 * np.cos(x[2])]
    height = [0.0, x[1], x[1] + l3 * np.sin(x[2])]
    side.plot([0, 0], [0, x[1]], "k-", lw=3)
    side.plot(rho[1:], height[1:], "k-", lw=2)
    side.plot([0, l2], [x[1], x[1]], "k-", lw=2)
    side.plot(rho[-1], height[-1], "ko", ms=5)
    side.axhline(0, color="0.6", lw=1)
    side.set(aspect="equal", xlim=(-0.5, 1.5), ylim=(-0.2, 2.3),
             xlabel="reach $l_2 + l_3\\cos x_3$", ylabel="height",
             title="side view of the arm")
    return fig


def paths_figure(result, title=None):
    """Platform and end-effector paths of the final configuration.

    The robot is drawn at t = 0 (grey) and t = T (black); the cross marks
    the projection of the desired position y_d.
    """
    kin = result.kin
    fig, (ax,) = _new()
    traj = result.trajectory
    ax.plot(traj.q1, traj.q2, "-", color="C0", label="platform $(q_1, q_2)$")
    ax.plot(traj.y1, traj.y2, "--", color="C3",
            label="end effector $(y_1, y_2)$")
    draw_robot(ax, kin, result.p, 0, colour="0.55")
    draw_robot(ax, kin, result.p, -1)
    ax.plot(*result.yd[:2], "x", color="C3", ms=10, mew=2, label="$y_d$")
    _square_window(ax, np.vstack([traj[["q1", "q2"]].to_numpy(),
                                  traj[["y1", "y2"]].to_numpy(),
                                  result.yd[:2]]))
    ax.set(xlabel="$x$", ylabel="$y$",
           title=title or f"{LABELS[result.algorithm]}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3,
              fontsize="small", frameon=False)
    return fig


def convergence_figure(results, title=None):
    """||e|| against theta on a log axis, one line per algorithm.

    Parameters
    ----------
    results : dict
        Algorithm name -> PlanResult, all from one start point.
    title : str, optional
        Title of the axes.
    """
    fig = _history_figure(results, lambda h: h.error, r"$\|e(\theta)\|$",
                          title, logy=True)
    ax = fig.axes[0]
    tol = next(iter(results.values())).tol
    ax.axhline(tol, color="0.5", ls=":", lw=1, label="tolerance")
    ax.legend(loc="best", fontsize="small")
    return fig


def paper_figures(results):
    """Figures 2-7 from the nine runs of :func:`mobman.paper.run_all`.

    Returns a dict figure number -> Figure.
    """
    figs = {}
    for number, (start, algorithm) in paper.FIGURES.items():
        figs[number] = paths_figure(results[start, algorithm],
                                    title=f"Fig. {number}: start {start}, "
                                    f"{LABELS[algorithm]}")
    for number, start in zip((5, 6, 7), paper.START_POINTS):
        runs = {a: results[start, a] for a in paper.ALGORITHMS}
        figs[number] = convergence_figure(
            runs, title=f"Fig. {number}: convergence from {start}")
    return figs
