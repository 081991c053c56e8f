"""The paper's figures: the robot (Fig. 1, our drawing), paths (Figs. 2-4)
and convergence (Figs. 5-7)."""

import numpy as np

from .. import paper
from matplotlib.figure import Figure

from ._base import (DPI, DRAWN_LENGTH, LABELS, XLABEL, YLABEL, _history_figure,
                    _new, _square_window, draw_robot)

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
            aspect="equal", xlabel=XLABEL, ylabel=YLABEL,
            title="top view at t = 0")
    base = q0[:2]
    top.annotate("car body (rear to front axle)", base + [0.5, -0.25],
                 xytext=(0, -40), textcoords="offset points", ha="center",
                 fontsize="small", arrowprops=dict(arrowstyle="->", lw=0.8))
    top.annotate("arm (projection)", base + [0.45, 0.0], xytext=(0, 40),
                 textcoords="offset points", ha="center", fontsize="small",
                 arrowprops=dict(arrowstyle="->", lw=0.8))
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
             xlabel="reach $l_2 + l_3\\cos x_3$ (length unit)",
             ylabel="height (length unit)",
             title="side view of the arm")
    return fig


def paths_figure(result, title=None):
    """Platform and end-effector paths of the final configuration.

    Left: the planned motion over t in [0, T] seen from above. The
    platform path is a wide light band under the end effector's dashed
    path (the two coincide when the arm points along the heading),
    with circles at t = 0 and squares at t = T; the robot is drawn at
    t = 0 (grey) and t = T (black), with the final joint values, which
    stay fixed along the motion; the cross is the projection of y_d.
    Right: the end-effector height y3 of the plan along theta (it is
    constant along each motion, and the planner moves it from its
    initial value to y_d's).
    """
    kin = result.kin
    fig = Figure(figsize=(8.4, 5.0), layout="constrained", dpi=DPI)
    ax, side = fig.subplots(1, 2, width_ratios=(2.2, 1))
    traj = result.trajectory
    ax.plot(traj.q1, traj.q2, "-", color="C0", lw=7, alpha=0.3,
            solid_capstyle="round", label="platform path $(q_1, q_2)$")
    ax.plot(traj.y1, traj.y2, "--", color="C3", lw=1.5,
            label="end-effector path $(y_1, y_2)$")
    for col, marker, when in ((0, "o", "0"), (-1, "s", "T")):
        ax.plot(traj.q1.iloc[col], traj.q2.iloc[col], marker, color="C0",
                ms=7, mfc="none", mew=1.5)
        ax.plot(traj.y1.iloc[col], traj.y2.iloc[col], marker, color="C3",
                ms=5, label=f"t = {when}")
    draw_robot(ax, kin, result.p, 0, colour="0.55",
               label="planned motion at t = 0")
    draw_robot(ax, kin, result.p, -1,
               label="planned motion at t = T\n(joint values fixed along it)")
    ax.plot(*result.yd[:2], "x", color="C3", ms=10, mew=2, label="$y_d$")
    pl = kin.robot.platform
    length = pl.params[0] if pl.params.size else DRAWN_LENGTH
    ends = [[r.q1 + length * np.cos(r.q3), r.q2 + length * np.sin(r.q3)]
            for r in (traj.iloc[0], traj.iloc[-1])]   # the drawn cars' fronts
    _square_window(ax, np.vstack([traj[["q1", "q2"]].to_numpy(),
                                  traj[["y1", "y2"]].to_numpy(),
                                  ends, result.yd[:2]]))
    ax.set(xlabel=XLABEL, ylabel=YLABEL,
           title=title or f"{LABELS[result.algorithm]}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
              fontsize="small", frameon=False)
    h = result.history
    l3 = kin.robot.arm.params[1]
    side.plot(h.theta, h.x2 + l3 * np.sin(h.x3), "-", color="C3")
    side.axhline(result.yd[2], color="0.5", ls=":", lw=1,
                 label="$y_{d,3}$")
    side.set(xlabel=r"$\theta$ (planning)",
             ylabel="end-effector height $y_3$ (length unit)",
             title="height of the plan")
    side.legend(loc="best", fontsize="small")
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
