"""Figures beyond the paper: atlas maps, damping along a run, animation."""

import numpy as np
from matplotlib.figure import Figure

from ..paper import START_POINTS
from ..status import Status

from ._base import DPI, _new, draw_robot
from .paper_figures import paths_figure

#: Outcome classes of an atlas map: status -> (label, colour).
OUTCOMES = {Status.CONVERGED: ("converged", "#4c9f70"),
            Status.THETA_MAX: ("theta_max reached", "#f2b134"),
            Status.SINGULAR: ("singular configuration", "#d1495b"),
            Status.STALLED: ("stalled", "#6c4675")}


#: Fill of the animation's footprint disc where it overlaps an obstacle
#: (Okabe-Ito vermillion).
COLLISION_FACE = "#D55E00"
#: Margin (length units) of the animation's window around a scene's parts.
SCENE_MARGIN = 0.3

#: Colour-bar labels of the numeric atlas maps: column -> what a colour means.
VALUE_LABELS = {
    "theta": "θ needed to reach ||e|| < tol, log scale\n(white: did not converge)",
    "dexterity_min": "smallest dexterity (12) along the run,\nlog scale",
    "dexterity_final": "dexterity (12) at the end of the run,\nlog scale",
    "njev": "Jacobian evaluations of the run",
    "error": "||e|| at the end of the run",
}


def paper_starts_handle():
    """Legend handle of the paper's start points as :func:`mark_paper_starts` draws them."""
    from matplotlib.lines import Line2D

    return Line2D([], [], ls="none", marker="o", ms=6, mfc="white", mec="k",
                  mew=1.2, label="the paper's starts P, Q, R")


def mark_paper_starts(ax, fontsize=11):
    """Mark the paper's starts P, Q, R (white circles, labelled) on a polar map."""
    for name, (radius, angle) in START_POINTS.items():
        ax.plot(angle, radius, "o", ms=6, mfc="white", mec="k", mew=1.2)
        ax.annotate(name, (angle, radius), xytext=(5, 5),
                    textcoords="offset points", fontsize=fontsize,
                    fontweight="bold", color="k")


def atlas_figure(table, value="status", heading=None, title=None,
                 paper_starts=True):
    """Maps of an atlas (:func:`mobman.atlas.sweep`), one per algorithm.

    Each start position is drawn where it is in the plane, in polar
    coordinates about the goal at the origin, coloured by `value`: ``"status"`` (the outcome),
    ``"theta"`` (theta needed, converged runs only; log scale) or a
    numeric column such as ``"dexterity_min"`` (log scale) or ``"njev"``.
    All maps share one colour scale. The paper's start points P, Q, R are
    marked (white circles) and named in the legend; the legend (outcomes)
    or the colour bar (``mobman.figures.beyond.VALUE_LABELS``) says what a colour means.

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
    paper_starts : bool
        Mark the paper's P, Q, R and fix the radial ticks at 2, 4, 6, 8
        (the paper's problem); False for another robot's sweep.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm

    if value not in table.columns:
        raise ValueError(f"value must be a column of the table, got {value!r}")
    heading = table.heading.iloc[0] if heading is None else heading
    part = table[np.isclose(table.heading, heading)]
    algs = list(dict.fromkeys(part.algorithm))
    fig = Figure(figsize=(3.3 * len(algs), 4.5), layout="constrained", dpi=DPI)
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
        ax.tick_params(labelsize=10)
        if paper_starts:
            ax.set_rticks([2, 4, 6, 8])
            mark_paper_starts(ax)
    handles = [paper_starts_handle()] if paper_starts else []
    if value == "status":
        from matplotlib.patches import Patch
        handles = [Patch(color=c, label=l) for l, c in OUTCOMES.values()] + handles
    else:
        fig.colorbar(mesh, ax=axes, shrink=0.8,
                     label=VALUE_LABELS.get(value, value))
    if handles:
        fig.legend(handles=handles, loc="outside lower center",
                   ncol=len(handles), fontsize="small", frameon=False)
    fig.suptitle(title or f"start positions, heading q03 = {heading:.3g}")
    return fig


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
    from ..algorithms import DAMPING, DAMPING_THRESHOLD, damping_factor

    damping = DAMPING if damping is None else damping
    threshold = DAMPING_THRESHOLD if threshold is None else threshold
    kin, h = result.kin, result.history
    sigma = np.array([np.linalg.svd(kin.jacobian(p), compute_uv=False)[-1]
                      for p in h[kin.names].to_numpy()])
    lam2 = damping_factor(sigma, damping, threshold)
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


def animation(result, frames=40, dpi=60):
    """The robot moving over [0, T] along a run's final plan.

    Returns a :class:`matplotlib.animation.FuncAnimation`; in a notebook,
    ``IPython.display.HTML(animation(res).to_jshtml())`` embeds it as
    JavaScript (no ffmpeg needed). Each frame is the figure of
    :func:`mobman.figures.paths_figure` with the robot drawn at one of
    `frames` instants evenly spread over [0, T] (red) and the instant
    written in the corner.

    A run in a scene (``result.scene`` with obstacles) also shows the
    obstacles, the footprint's swept region and its closest approach
    (:func:`mobman.figures.scene.draw_scene`), the window widened to
    hold them, and the footprint disc moving with the robot (dashed;
    filled vermillion at the instants it overlaps an obstacle).

    The paths, axes and legend do not move, so they are rendered once, at
    `dpi`, into an image that fills the figure; a frame draws only that
    image, the robot (and its footprint) and one label, on a transparent
    axes laid exactly over the path axes. (Drawing the whole figure for
    every frame cost about 0.25 s a frame, most of it laying out the same
    text again; matplotlib draws each frame twice when it saves an
    animation.)
    """
    from matplotlib.animation import FuncAnimation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.patches import Circle

    frames = int(frames)
    if frames < 1:
        raise ValueError(f"frames must be a positive integer, got {frames}")
    fig = paths_figure(result)
    scene = getattr(result, "scene", None)
    scene = scene if scene is not None and len(scene) else None
    xy = result.trajectory[["q1", "q2"]].to_numpy()
    if scene is not None:
        _scene_still(fig.axes[0], scene, xy)
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()                       # the layout, once, and the still picture
    background = np.asarray(canvas.buffer_rgba()).copy()
    fig.set_layout_engine("none")
    ax = fig.axes[0]
    where, xlim, ylim = ax.get_position(), ax.get_xlim(), ax.get_ylim()
    for axes in fig.axes:
        axes.set_visible(False)
    still = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    still.imshow(background, extent=(0.0, 1.0, 0.0, 1.0), aspect="auto",
                 interpolation="nearest")
    still.set_axis_off()
    moving = fig.add_axes(where)       # the path axes' data coordinates
    moving.set(xlim=xlim, ylim=ylim, aspect="auto")
    moving.set_axis_off()
    clock = moving.text(0.02, 0.97, "", transform=moving.transAxes,
                        ha="left", va="top", fontsize="small")
    steps = result.kin.steps
    index = np.linspace(0, steps, frames).round().astype(int)
    hits = (scene.signed_distance(xy[index]).value < 0 if scene is not None
            else np.zeros(frames, bool))

    def draw(k):
        for artist in moving.lines + moving.patches:
            artist.remove()
        if scene is not None:     # under the robot
            moving.add_patch(Circle(xy[index[k]], scene.footprint, ls="--",
                                    lw=1.0, ec="k", fill=bool(hits[k]),
                                    fc=COLLISION_FACE, alpha=0.6))
        draw_robot(moving, result.kin, result.p, index[k], colour="C3")
        clock.set_text(f"t = {index[k] / steps * result.kin.T:.2f}")
        return []

    return FuncAnimation(fig, draw, frames=frames, interval=80)


def _scene_still(ax, scene, xy):
    """The scene on the path axes of :func:`paths_figure`: obstacles,
    swept footprint, closest approach; the window widened to hold the
    swept region and the closest obstacle; the legend made again with
    the scene's entries (as paths_figure places it)."""
    from .scene import draw_scene

    c = draw_scene(ax, scene, xy)
    f = scene.footprint
    pts = [xy - f, xy + f, [ax.get_xlim()[0], ax.get_ylim()[0]],
           [ax.get_xlim()[1], ax.get_ylim()[1]]]
    if c.obstacle >= 0:
        nc = len(scene.circles)
        if c.obstacle < nc:
            cx, cy, r = scene.circles[c.obstacle]
            pts.append([[cx - r, cy - r], [cx + r, cy + r]])
        else:
            pts.append(scene.polygons[c.obstacle - nc])
    pts = np.vstack(pts)
    lo, hi = pts.min(0) - SCENE_MARGIN, pts.max(0) + SCENE_MARGIN
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
    wide = ax.get_subplotspec().get_gridspec().nrows == 2   # paths_figure's WIDE
    if wide:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=3,
                  fontsize="small", frameon=False)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  fontsize="small", frameon=False)
