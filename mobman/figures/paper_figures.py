"""The paper's figures: the robot (Fig. 1, our drawing), paths (Figs. 2-4)
and convergence (Figs. 5-7)."""

import numpy as np

from .. import paper
from matplotlib.figure import Figure

from ._base import (COLOURS, DPI, LABELS, XLABEL, YLABEL, _new, draw_robot,
                    robot_drawing)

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
    # the arm's joints (robot.drawing) in its vertical plane: horizontal
    # distance from the base along the arm, height; the first link (the
    # mast of the RTR arm) drawn thicker
    pts = robot_drawing(kin, p, 0)[1]["joints"]
    d = pts[:, :2] - pts[0, :2]
    along = d[-1] / max(np.hypot(*d[-1]), 1e-12)
    rho, height = d @ along, pts[:, 2] - pts[0, 2]
    side.plot(rho[:2], height[:2], "k-", lw=3)
    side.plot(rho[1:], height[1:], "k-", lw=2)
    side.plot(rho[-1], height[-1], "ko", ms=5)
    side.axhline(0, color="0.6", lw=1)
    side.set(aspect="equal", xlim=(-0.5, 1.5), ylim=(-0.2, 2.3),
             xlabel="reach $l_2 + l_3\\cos x_3$ (length unit)",
             ylabel="height (length unit)",
             title="side view of the arm")
    return fig


#: Margin (length units) around the motion in the path figures, and the
#: smallest side of their window.
FIT_MARGIN, FIT_MIN_SPAN = 0.6, 2.0
#: A window this much wider than tall puts the height panel below.
WIDE = 1.6
#: Drawing order of the path figures: band, robots, path, markers.
Z_BAND, Z_PATH, Z_MARKERS = 1, 4, 6
#: Two convergence curves closer than this (in decades of ||e||, over
#: their common theta) are said to coincide.
COINCIDE_DECADES = 0.02
#: Line styles of the convergence figures, in order: distinct dashes and
#: markers, so that curves that coincide stay distinguishable.
CURVE_STYLES = (dict(ls="-", lw=3.0, alpha=0.45, marker="o", mfc="none"),
                dict(ls="--", lw=1.3, marker="x"),
                dict(ls="-.", lw=1.3, marker="^", mfc="none"),
                dict(ls=":", lw=1.5, marker="s", mfc="none"))
#: Spacing of the markers along a convergence curve (fraction of the
#: axes' diagonal; the curves' markers are staggered by a fraction of it).
CURVE_MARK_SPACING = 0.1


def _fitted_window(points, margin=FIT_MARGIN, min_span=FIT_MIN_SPAN):
    """Limits (xlim, ylim) around `points`: each side at least `min_span`."""
    points = np.asarray(points, dtype=float)
    lo, hi = points.min(0) - margin, points.max(0) + margin
    pad = np.maximum(min_span - (hi - lo), 0.0) / 2
    return (lo[0] - pad[0], hi[0] + pad[0]), (lo[1] - pad[1], hi[1] + pad[1])


def _car_corners(kin, p):
    """Corners of the drawn platform at t = 0 and t = T (to keep them inside)."""
    return np.vstack([robot_drawing(kin, p, i)[1]["outline"] for i in (0, -1)])


def _tip_heights(kin, history):
    """The end effector's height along a run's history of configurations.

    From the robot's drawing at the start posture q0 with each recorded
    x (a planar platform's base height does not depend on its posture).
    """
    cols = list(kin.robot.arm.joints)
    return np.array([kin.robot.drawing(kin.q0, x)["tip"][2]
                     for x in history[cols].to_numpy(dtype=float)])


def paths_figure(result, title=None):
    """Platform and end-effector paths of the final configuration.

    The plane panel is the planned motion over t in [0, T] seen from
    above, in a window fitted to it (equal aspect; a wide motion puts the
    height panel below). The platform path is a wide light band, the end
    effector's dashed path is drawn above it (the two coincide when the
    arm points along the heading); circles mark t = 0 and squares t = T
    (hollow blue: the platform, filled red: the end effector), drawn above
    the robot, which is drawn at t = 0 (grey) and t = T (black) with the
    final joint values, fixed along the motion; the cross is the
    projection of y_d. The other panel is the end-effector height y3 of
    the plan along theta (constant along each motion; the planner moves
    it from its initial value to y_d's).
    """
    kin, traj = result.kin, result.trajectory
    points = np.vstack([traj[["q1", "q2"]].to_numpy(),
                        traj[["y1", "y2"]].to_numpy(),
                        _car_corners(kin, result.p), result.yd[:2]])
    xlim, ylim = _fitted_window(points)
    ratio = (xlim[1] - xlim[0]) / (ylim[1] - ylim[0])
    if ratio >= WIDE:
        height = min(6.0, 7.6 / ratio + 1.2)
        fig = Figure(figsize=(8.4, height + 3.4), layout="constrained", dpi=DPI)
        ax, side = fig.subplots(2, 1, height_ratios=(height, 2.4))
    else:
        fig = Figure(figsize=(8.4, 5.6), layout="constrained", dpi=DPI)
        ax, side = fig.subplots(1, 2, width_ratios=(max(ratio, 0.8) * 1.8, 1))
    ax.plot(traj.q1, traj.q2, "-", color="C0", lw=6, alpha=0.25,
            solid_capstyle="round", zorder=Z_BAND,
            label="platform path $(q_1, q_2)$")
    ax.plot(traj.y1, traj.y2, "--", color="C3", lw=1.6, zorder=Z_PATH,
            label="end-effector path $(y_1, y_2)$")
    draw_robot(ax, kin, result.p, 0, colour="0.55",
               label="planned motion at t = 0")
    draw_robot(ax, kin, result.p, -1,
               label="planned motion at t = T\n(joint values fixed along it)")
    for col, marker, when in ((0, "o", "0"), (-1, "s", "T")):
        ax.plot(traj.q1.iloc[col], traj.q2.iloc[col], marker, color="C0",
                ms=8, mfc="white", mew=1.8, zorder=Z_MARKERS,
                label=f"platform at t = {when}")
        ax.plot(traj.y1.iloc[col], traj.y2.iloc[col], marker, color="C3",
                ms=6, mec="white", mew=0.6, zorder=Z_MARKERS + 1,
                label=f"end effector at t = {when}")
    ax.plot(*result.yd[:2], "x", color="C3", ms=11, mew=2, zorder=Z_PATH + 1,
            label="$y_d$")
    ax.set(aspect="equal", xlim=xlim, ylim=ylim, xlabel=XLABEL,
           ylabel=YLABEL, title=title or f"{LABELS[result.algorithm]}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small",
              frameon=False) if ratio < WIDE else ax.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=3,
        fontsize="small", frameon=False)
    h = result.history
    side.plot(h.theta, _tip_heights(kin, h), "-", color="C3")
    side.axhline(result.yd[2], color="0.5", ls=":", lw=1,
                 label="$y_{d,3}$")
    side.set(xlabel=r"$\theta$ (planning)",
             ylabel="end-effector height $y_3$\n(length unit)",
             title="height of the plan")
    side.legend(loc="best", fontsize="small")
    return fig


def coinciding(results, decades=COINCIDE_DECADES):
    """Pairs of runs whose ||e(theta)|| curves coincide.

    Two curves coincide when log10 ||e|| differs by less than `decades`
    over their common range of theta (both interpolated on the union of
    their recorded theta). Returns a list of (name, name).
    """
    logs = {n: (r.history.theta.to_numpy(), np.log10(r.history.error.to_numpy()))
            for n, r in results.items()}
    names, pairs = list(logs), []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (ta, la), (tb, lb) = logs[a], logs[b]
            top = min(ta[-1], tb[-1])
            grid = np.union1d(ta[ta <= top], tb[tb <= top])
            if grid.size and np.max(np.abs(np.interp(grid, ta, la)
                                           - np.interp(grid, tb, lb))) < decades:
                pairs.append((a, b))
    return pairs


def convergence_figure(results, title=None):
    """||e|| against theta on a log axis, one line per run.

    Each line has its own dashes and markers (``mobman.figures.paper_figures.CURVE_STYLES``,
    markers staggered), so curves that coincide stay distinguishable;
    a note in the legend names the curves that coincide
    (:func:`coinciding`). e is the end-effector position error, in the
    length unit (the car's wheel base).

    Parameters
    ----------
    results : dict
        Name (an algorithm, or any label) -> PlanResult.
    title : str, optional
        Title of the axes.
    """
    fig, (ax,) = _new(height=3.8)
    for i, (name, res) in enumerate(results.items()):
        h = res.history
        style = dict(CURVE_STYLES[i % len(CURVE_STYLES)])
        offset = CURVE_MARK_SPACING * i / len(results)
        ax.semilogy(h.theta, h.error, color=COLOURS.get(name, f"C{i}"),
                    markevery=(offset, CURVE_MARK_SPACING),
                    ms=6, **style, label=str(LABELS.get(name, name))
                    + ("" if res.success else " (did not converge)"))
    tol = next(iter(results.values())).tol
    ax.axhline(tol, color="0.5", ls=":", lw=1, label="tolerance")
    pairs = coinciding(results)
    note = "; ".join(f"{_short(a)} and {_short(b)} coincide" for a, b in pairs)
    ax.set(xlabel=r"$\theta$",
           ylabel=r"$\|e(\theta)\|$ (length unit)", title=title)
    ax.legend(loc="best", fontsize="small", title=note or None,
              title_fontsize="small")
    return fig


def _short(name):
    """A run's name without its equation number, for the legend's note."""
    return str(LABELS.get(name, name)).split(" (")[0]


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


#: Lower edge of the h* axis of :func:`euler_sweep_figure`; smaller h* are
#: drawn on it as downward triangles.
HSTAR_FLOOR = 1e-3
#: Markers of the algorithms in :func:`euler_sweep_figure`, in order.
SWEEP_MARKERS = (dict(marker="o", ms=8, mfc="none", mew=1.5),
                 dict(marker="s", ms=4), dict(marker="^", ms=5))


def euler_sweep_figure(sweep):
    """Explicit Euler on the paper's runs: :func:`mobman.report.euler_sweep`.

    One column per start point. Top: theta at convergence of each Euler
    run against the step h, beside theta of the RK45 run (dotted); a run
    that did not converge is a cross along the top. Bottom: the smallest critical step
    h* = 2 / (gamma lambda_max(D)) along each Euler run, on a log axis,
    with the line h* = h: a run below it took steps past the bound of (30)
    somewhere (values below ``mobman.figures.paper_figures.HSTAR_FLOOR`` are drawn on the edge).
    """
    starts = list(dict.fromkeys(sweep.start))
    fig = Figure(figsize=(4.0 * len(starts), 6.4), layout="constrained",
                 dpi=DPI)
    axes = fig.subplots(2, len(starts), sharex=True, squeeze=False)
    for j, start in enumerate(starts):
        top, bottom = axes[0, j], axes[1, j]
        part = sweep[sweep.start == start]
        euler = part[part.method == "Euler"]
        for i, alg in enumerate(dict.fromkeys(part.algorithm)):
            colour = COLOURS.get(alg, f"C{i}")
            run = euler[euler.algorithm == alg].sort_values("step")
            ok = run.converged.to_numpy(dtype=bool)
            top.plot(run.step[ok], run.theta_final[ok], "-",
                     color=colour, lw=0.8, label=LABELS.get(alg, alg),
                     **SWEEP_MARKERS[i % len(SWEEP_MARKERS)])
            top.plot(run.step[~ok], np.full((~ok).sum(), 0.95), "x", color=colour,
                     ms=8, mew=2,
                     transform=top.get_xaxis_transform())
            rk = part[(part.method == "RK45") & (part.algorithm == alg)]
            if rk.converged.iloc[0]:
                top.axhline(rk.theta_final.iloc[0], color=colour, ls=":", lw=1)
            hs = run.h_star.to_numpy()
            low = hs < HSTAR_FLOOR
            bottom.semilogy(run.step[~low], hs[~low], "-", color=colour,
                            lw=1, **SWEEP_MARKERS[i % len(SWEEP_MARKERS)])
            bottom.semilogy(run.step[low], np.full(low.sum(), HSTAR_FLOOR),
                            "v", color=colour, ms=6)
        lo, hi = top.get_ylim()
        top.set_ylim(lo, hi + 0.15 * (hi - lo))    # room for the crosses
        h = np.sort(euler.step.unique())
        bottom.plot(h, h, "k--", lw=1, label="$h^* = h$")
        bottom.set_ylim(HSTAR_FLOOR / 1.6, None)
        top.set(title=f"start {start}",
                ylabel=r"$\theta$ at convergence" if j == 0 else None)
        bottom.set(xlabel="Euler step $h$",
                   ylabel="smallest $h^*$ along the run" if j == 0 else None)
    fig.suptitle(r"Explicit Euler on the paper's runs; "
                 r"$h^* = 2/(\gamma\,\lambda_{\max}(\mathcal{D}))$",
                 fontsize="medium")
    axes[0, 0].plot([], [], "kx", mew=2, label="did not converge")
    axes[0, 0].plot([], [], "k:", lw=1, label="RK45 (converged)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    more, names = axes[1, 0].get_legend_handles_labels()
    fig.legend(handles + more, labels + names, loc="outside lower center",
               ncol=3, fontsize="small", frameon=False)
    return fig
