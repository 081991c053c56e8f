"""Figures of the paper (2-7) and drawings of the robot, with matplotlib.

Every function returns a :class:`matplotlib.figure.Figure` and leaves
showing or saving it to the caller; :func:`save` writes PNG and PDF
atomically. The notebooks and ``python -m mobman reproduce`` call the same
functions.
"""

import os
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from . import paper

__all__ = ["draw_robot", "robot_figure", "paths_figure",
           "convergence_figure", "paper_figures", "save", "save_all", "atomic_write",
           "CAPTIONS"]

#: Algorithm names as printed in legends.
LABELS = {"pinv": "Jacobian pseudoinverse (15)",
          "extended": "extended Jacobian (24)",
          "adjoint": "adjoint Jacobian (29)"}
COLOURS = {"pinv": "C0", "extended": "C1", "adjoint": "C2"}
STYLES = {"pinv": "-", "extended": "--", "adjoint": "-."}
#: Drawn body length of a platform without a length parameter.
DRAWN_LENGTH = 0.8
#: Margin and smallest side of the square window of the path figures.
PATH_MARGIN, PATH_MIN_SPAN = 1.0, 4.0
#: Half width of the drawn car body, in units of the car length.
BODY_HALF_WIDTH = 0.25

CAPTIONS = {
    2: "Platform and end-effector paths from P, Jacobian pseudoinverse.",
    3: "Platform and end-effector paths from Q, extended Jacobian.",
    4: "Platform and end-effector paths from R, adjoint Jacobian.",
    5: "Convergence of the three algorithms from P.",
    6: "Convergence of the three algorithms from Q.",
    7: "Convergence of the three algorithms from R.",
}


def _new(ncols=1, width=5.5, height=4.5):
    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _square_window(ax, points, margin=PATH_MARGIN, min_span=PATH_MIN_SPAN):
    """Equal-aspect square limits around `points`, at least `min_span` wide."""
    points = np.asarray(points, dtype=float)
    centre = 0.5 * (points.min(0) + points.max(0))
    half = 0.5 * max(min_span, np.ptp(points, axis=0).max() + 2 * margin)
    ax.set(aspect="equal", xlim=(centre[0] - half, centre[0] + half),
           ylim=(centre[1] - half, centre[1] + half))


def draw_robot(ax, kin, p, index=0, colour="k", alpha=1.0):
    """Draw the robot, seen from above, at grid point `index` of [0, T].

    The platform is the car's body (from the rear axle, the posture
    point, to the front axle) with its steered front wheel, when the
    platform has a steering angle; the arm is drawn as its projection from
    the posture point to the end effector.
    """
    traj = kin.trajectory(p).iloc[index]
    pl, arm = kin.robot.platform, kin.robot.arm
    q = traj[list(pl.states)].to_numpy(dtype=float)
    y = traj[list(arm.outputs)].to_numpy(dtype=float)
    length = pl.params[0] if pl.params.size else DRAWN_LENGTH
    head = np.array([np.cos(q[2]), np.sin(q[2])])
    side = np.array([-head[1], head[0]])
    base = q[:2]
    w = BODY_HALF_WIDTH * length
    corners = [base - w * side, base + length * head - w * side,
               base + length * head + w * side, base + w * side]
    ax.add_patch(Polygon(corners, closed=True, fill=False, ec=colour,
                         alpha=alpha, lw=1.2))
    if pl.n > 3:  # steered front wheel
        wheel = np.array([np.cos(q[2] + q[3]), np.sin(q[2] + q[3])])
        front = base + length * head
        ax.plot(*np.array([front - 0.2 * wheel, front + 0.2 * wheel]).T,
                color=colour, lw=3, alpha=alpha, solid_capstyle="butt")
    ax.plot(*np.array([base, y[:2]]).T, color=colour, lw=2, alpha=alpha)
    ax.plot(*y[:2], "o", color=colour, ms=5, alpha=alpha)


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


#: Outcome classes of an atlas map: status -> (label, colour).
OUTCOMES = {0: ("converged", "#4c9f70"), 1: ("theta_max reached", "#f2b134"),
            2: ("singular configuration", "#d1495b"), 3: ("stalled", "#6c4675")}


def atlas_figure(table, value="status", heading=None, title=None):
    """Maps of an atlas (:func:`mobman.atlas.sweep`), one per algorithm.

    Each start position is drawn where it is in the plane, in polar
    coordinates about the goal at the origin, coloured by `value`: ``"status"`` (the outcome),
    ``"theta"`` (theta needed, converged runs only; log scale) or a
    numeric column such as ``"dexterity_min"`` (log scale) or ``"njev"``.
    All maps share one colour scale.

    Parameters
    ----------
    table : pandas.DataFrame
        A sweep's table.
    value : str
        Column to colour by.
    heading : float, optional
        Which initial heading to show (default: the first in the table).
    title : str, optional
        Figure title.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm

    if value not in table.columns:
        raise ValueError(f"value must be a column of the table, got {value!r}")
    heading = table.heading.iloc[0] if heading is None else heading
    part = table[np.isclose(table.heading, heading)]
    algs = list(dict.fromkeys(part.algorithm))
    fig = Figure(figsize=(3.6 * len(algs), 4.2), layout="constrained")
    axes = [fig.add_subplot(1, len(algs), i + 1, projection="polar")
            for i in range(len(algs))]
    vals = part[value] if value != "theta" else part.theta[part.converged]
    shared = (float(vals.min()), float(vals.max())) if len(vals) else (None, None)
    for ax, alg in zip(axes, algs):
        t = part[part.algorithm == alg]
        radii, angles = np.unique(t.radius), np.unique(t.angle)
        grid = t.pivot_table(index="radius", columns="angle", values=value,
                             aggfunc="first").reindex(index=radii, columns=angles)
        C = grid.to_numpy(dtype=float)
        if value == "theta":
            ok = t.pivot_table(index="radius", columns="angle", values="converged",
                               aggfunc="first").reindex(index=radii, columns=angles)
            C = np.where(ok.to_numpy(dtype=bool), C, np.nan)
        if value == "status":
            cmap = ListedColormap([OUTCOMES[k][1] for k in sorted(OUTCOMES)])
            kw = dict(cmap=cmap, norm=BoundaryNorm(np.arange(-0.5, 4.5), cmap.N))
        elif value.startswith("dexterity") or value == "theta":
            kw = dict(cmap="viridis", norm=LogNorm(*shared))
        else:
            kw = dict(cmap="viridis", vmin=shared[0], vmax=shared[1])
        # close the circle: repeat the first angle at 2 pi
        A = np.append(angles, angles[0] + 2 * np.pi)
        mesh = ax.pcolormesh(A, radii, np.hstack([C, C[:, :1]]),
                             shading="nearest", **kw)
        ax.set_title(alg)
        ax.set_rlabel_position(100)
        ax.tick_params(labelsize="x-small")
    if value == "status":
        from matplotlib.patches import Patch
        fig.legend(handles=[Patch(color=c, label=l) for l, c in OUTCOMES.values()],
                   loc="outside lower center", ncol=4, fontsize="small",
                   frameon=False)
    else:
        fig.colorbar(mesh, ax=axes, shrink=0.8, label=value)
    fig.suptitle(title or f"start positions, heading q03 = {heading:.3g}")
    return fig


def animation(result, frames=40, dpi=60):
    """The robot moving over [0, T] along a run's final plan.

    Returns a :class:`matplotlib.animation.FuncAnimation`; in a notebook,
    ``IPython.display.HTML(animation(res).to_jshtml())`` embeds it as
    JavaScript (no ffmpeg needed).
    """
    from matplotlib.animation import FuncAnimation

    fig = paths_figure(result)
    fig.set_dpi(dpi)
    ax = fig.axes[0]
    steps = result.kin.steps
    index = np.linspace(0, steps, frames).round().astype(int)
    n_static = (len(ax.lines), len(ax.patches))

    def draw(k):
        for artist in ax.lines[n_static[0]:] + ax.patches[n_static[1]:]:
            artist.remove()
        draw_robot(ax, result.kin, result.p, index[k], colour="C3")
        ax.set_title(f"t = {index[k] / steps * result.kin.T:.2f}")
        return []

    return FuncAnimation(fig, draw, frames=frames, interval=80)


def save_all(figs, outdir, formats=("png", "pdf")):
    """Write ``{number: Figure}`` as ``fig<number>.<format>``; returns names."""
    return [path.name for number, fig in figs.items()
            for path in save(fig, f"fig{number}", outdir, formats)]


def atomic_write(path, write):
    """Call ``write(tmp_path)`` and move the result onto `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                               suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def save(fig, name, outdir, formats=("png", "pdf"), dpi=150):
    """Write `fig` as ``outdir/name.<format>``; returns the paths."""
    return [atomic_write(Path(outdir) / f"{name}.{fmt}",
                         lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt,
                                                          dpi=dpi))
            for fmt in formats]


def _history_figure(results, values, ylabel, title, logy):
    """One line per run of ``values(history)`` against theta."""
    fig, (ax,) = _new(height=3.8)
    plot = ax.semilogy if logy else ax.plot
    for i, (name, res) in enumerate(results.items()):
        h = res.history
        plot(h.theta, values(h), STYLES.get(name, "-"),
             color=COLOURS.get(name, f"C{i}"),
             label=LABELS.get(name, name)
             + ("" if res.success else " (did not converge)"))
    ax.set(xlabel=r"$\theta$", ylabel=ylabel, title=title)
    ax.legend(loc="best", fontsize="small")
    return fig


def dexterity_figure(results, title=None, logy=False):
    """Dexterity (12) against theta along runs, one line per run.

    Parameters
    ----------
    results : dict
        Label (an algorithm name, or any text for the legend) ->
        PlanResult.
    title : str, optional
        Title of the axes.
    logy : bool
        Logarithmic dexterity axis (to see a run near a singular
        configuration).

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _history_figure(results, lambda h: h.dexterity,
                           r"dexterity $d(\theta)$", title, logy)


def lyapunov_figure(results, title=None):
    """Lyapunov function V = ||e||^2 / 2 of (30) against theta, log axis.

    Parameters
    ----------
    results : dict
        Label (an algorithm name, or any text for the legend) ->
        PlanResult.
    title : str, optional
        Title of the axes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _history_figure(results, lambda h: 0.5 * h.error ** 2,
                           r"$V(\theta) = \frac{1}{2}\|e(\theta)\|^2$",
                           title, logy=True)


__all__ += ["dexterity_figure", "lyapunov_figure"]


# --- figures of notebooks 01-03 ----------------------------------------------

def basis_figure(basis, samples=401):
    """The orthonormal Fourier basis of the controls, eq. (2), on [0, T].

    Parameters
    ----------
    basis : FourierBasis
        The basis to draw, one line per function.
    samples : int
        Number of points in [0, T] at which the functions are drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (ax,) = _new(width=7.0, height=3.2)
    t = np.linspace(0.0, basis.T, samples)
    values = basis(t)
    for j in range(basis.size):
        kind = ("constant" if j == 0 else
                f"{'sin' if j % 2 else 'cos'} {2 * ((j + 1) // 2)}" + r"$\pi t/T$")
        ax.plot(t, values[:, j], label=rf"$\varphi_{{{j}}}$: {kind}")
    ax.set(xlabel="$t$", ylabel=r"$\varphi_j(t)$", xlim=(0.0, basis.T))
    fig.legend(loc="outside right center", fontsize="small", frameon=False)
    return fig


def motions_figure(cases, yd=None, min_span=PATH_MIN_SPAN):
    """Platform and end-effector paths over [0, T], one panel per case.

    The robot is drawn at t = 0 (grey) and t = T (black), as in
    :func:`paths_figure`, but for any configurations, not only the final
    ones of a run.

    Parameters
    ----------
    cases : sequence of (EndogenousKinematics, array_like, str[, yd])
        The kinematics, the configuration p, the panel's title and,
        optionally, that panel's desired position (overrides `yd`).
    yd : array_like, optional
        A desired position, marked with a cross in the panels.
    min_span : float
        Smallest side of each panel's square window.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = _new(len(cases), width=4.6, height=4.8)
    for ax, (kin, p, title, *target) in zip(axes, cases):
        target = target[0] if target else yd
        traj = kin.trajectory(p)
        qx, qy = kin.robot.platform.states[:2]
        yx, yy = kin.robot.arm.outputs[:2]
        ax.plot(traj[qx], traj[qy], "-", color="C0",
                label="platform $(q_1, q_2)$")
        ax.plot(traj[yx], traj[yy], "--", color="C3",
                label="end effector $(y_1, y_2)$")
        draw_robot(ax, kin, p, 0, colour="0.55")
        draw_robot(ax, kin, p, -1)
        pts = [traj[[qx, qy]].to_numpy(), traj[[yx, yy]].to_numpy()]
        pl = kin.robot.platform
        length = pl.params[0] if pl.params.size else DRAWN_LENGTH
        for row in (traj.iloc[0], traj.iloc[-1]):  # the drawn bodies' front ends
            heading = row[pl.states[2]]
            pts.append([[row[qx] + length * np.cos(heading),
                         row[qy] + length * np.sin(heading)]])
        if target is not None:
            target = np.asarray(target, dtype=float)
            ax.plot(*target[:2], "x", color="C3", ms=10, mew=2, label="$y_d$")
            pts.append(target[None, :2])
        _square_window(ax, np.vstack(pts), min_span=min_span)
        ax.set(xlabel="$x$", ylabel="$y$", title=title)
    handles = max((ax.get_legend_handles_labels() for ax in axes),
                  key=lambda hl: len(hl[1]))
    fig.legend(*handles, loc="outside lower center",
               ncol=3, fontsize="small", frameon=False)
    return fig


def steps_figure(steps, errors, order=None, title=None, offset=3.0):
    """Errors against the number of integration steps, on log-log axes.

    Parameters
    ----------
    steps : array_like
        Numbers of steps (the x axis).
    errors : dict
        Legend label -> errors, one per entry of `steps`.
    order : int, optional
        Draw a reference line of slope -`order`, starting a factor
        `offset` above the first error of the first series.
    offset : float
        Where the reference line starts (1: on the first error).
    title : str, optional
        Title of the axes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (ax,) = _new(width=6.0, height=3.8)
    steps = np.asarray(steps, dtype=float)
    for i, (label, values) in enumerate(errors.items()):
        ax.loglog(steps, values, "o-", color=f"C{i}", label=label)
    if order is not None:
        first = np.asarray(next(iter(errors.values())), dtype=float)[0]
        ax.loglog(steps, offset * first * (steps[0] / steps) ** order, ":",
                  color="0.5",
                  label=f"slope $-{order}$")
    ax.set(xlabel="RK4 steps on $[0, T]$", ylabel="max. difference", title=title)
    ax.legend(loc="best", fontsize="small")
    return fig


def harmonics_figure(harmonics, dexterity, limit, gap):
    """Truncated dexterity and the gap to the L² Gramian against harmonics.

    Parameters
    ----------
    harmonics : array_like
        Numbers of harmonics h of the truncated controls.
    dexterity : array_like
        Dexterity (12) on each truncated space.
    limit : float
        The dexterity with the L² Gramian (11), drawn as a dashed line.
    gap : array_like
        Largest eigenvalue of the L² dexterity matrix minus the truncated
        one, for each h (log axis).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (left, right) = _new(2, width=4.2, height=3.4)
    left.plot(harmonics, dexterity, "o-", color="C0", label="truncated, $J J^T$")
    left.axhline(limit, color="C3", ls="--", label=r"$L^2$, $C M C^T + D D^T$")
    left.set(xlabel="harmonics $h$", ylabel="dexterity $d$")
    left.legend(loc="lower right", fontsize="small")
    right.semilogy(harmonics, gap, "o-", color="C0")
    right.set(xlabel="harmonics $h$",
              ylabel=r"largest eigenvalue of the gap")
    return fig


__all__ += ["basis_figure", "motions_figure", "steps_figure", "harmonics_figure"]


# --- figures of notebooks 08-10 ----------------------------------------------

def damping_figure(result, damping=None, threshold=None, title=None):
    """Smallest singular value of J and the damping along a damped run.

    The damping lambda^2 of :func:`mobman.algorithms.damped_gain` is
    damping^2 (1 - (sigma_min / threshold)^2) while sigma_min < threshold,
    else 0; both are recomputed here at every recorded step of the run.

    Parameters
    ----------
    result : PlanResult
        A run of :func:`mobman.plan` (any algorithm; the damping is what
        the damped gain would use along it).
    damping, threshold : float, optional
        Largest damping and the threshold on sigma_min; default those of
        :mod:`mobman.algorithms` (``DAMPING``, ``DAMPING_THRESHOLD``).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Left: sigma_min(theta) with the threshold; right: lambda^2(theta).
    """
    from .algorithms import DAMPING, DAMPING_THRESHOLD

    damping = DAMPING if damping is None else damping
    threshold = DAMPING_THRESHOLD if threshold is None else threshold
    kin, h = result.kin, result.history
    sigma = np.array([np.linalg.svd(kin.jacobian(p), compute_uv=False)[-1]
                      for p in h[kin.names].to_numpy()])
    lam2 = np.where(sigma < threshold,
                    damping ** 2 * (1.0 - (sigma / threshold) ** 2), 0.0)
    fig, (left, right) = _new(2, width=4.2, height=3.4)
    left.plot(h.theta, sigma, ".-", color="C0", ms=3)
    left.axhline(threshold, color="C3", ls="--", lw=1, label="threshold")
    left.set(xlabel=r"$\theta$", ylabel=r"$\sigma_{\min}(J)$")
    left.legend(loc="best", fontsize="small")
    right.plot(h.theta, lam2, ".-", color="C1", ms=3)
    right.set(xlabel=r"$\theta$", ylabel=r"damping $\lambda^2$",
              ylim=(-0.05 * damping ** 2, 1.05 * damping ** 2))
    if title:
        fig.suptitle(title)
    return fig


__all__ += ["damping_figure"]
