"""Figures of the peers chapter: success maps and motions side by side."""

import numpy as np
from matplotlib.figure import Figure

from ._base import DPI, _new, _square_window
from .beyond import mark_paper_starts, paper_starts_handle

__all__ = ["success_maps_figure", "peer_motions_figure"]

#: Colours of the two outcomes of a success map.
SUCCESS_COLOURS = ("#d1495b", "#4c9f70")   # not reached, reached
#: Most maps in one row of :func:`success_maps_figure`; more wrap to the next.
MAPS_PER_ROW = 3
#: Label of the goal's mark in :func:`peer_motions_figure`: the planar view
#: shows the point on the floor below the end-effector goal y_d.
GOAL_LABEL = "end-effector goal $y_d$, seen from above"


def success_maps_figure(maps, title=None):
    """Polar success maps, one per method, on the same grid of starts.

    At most ``MAPS_PER_ROW`` maps a row, so that the
    maps and their labels stay legible at the book's width; the paper's
    starts P, Q, R are marked.

    Parameters
    ----------
    maps : dict
        Title -> table with columns ``radius``, ``angle`` and ``converged``
        (a :func:`mobman.atlas.sweep` table restricted to one algorithm,
        or a :func:`mobman.peers.grids.casadi_atlas` table for one
        objective).
    title : str, optional
        Figure title.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    if not maps:
        raise ValueError("maps must hold at least one table")
    ncols = min(len(maps), MAPS_PER_ROW)
    nrows = -(-len(maps) // ncols)
    fig = Figure(figsize=(3.0 * ncols, 3.6 * nrows + 0.6), layout="constrained",
                 dpi=DPI)
    fig.get_layout_engine().set(hspace=0.06)   # room for the angle labels
    cmap = ListedColormap(SUCCESS_COLOURS)
    norm = BoundaryNorm([-0.5, 0.5, 1.5], cmap.N)
    for i, (name, t) in enumerate(maps.items()):
        ax = fig.add_subplot(nrows, ncols, i + 1, projection="polar")
        radii, angles = np.unique(t.radius), np.unique(t.angle)
        grid = t.pivot_table(index="radius", columns="angle",
                             values="converged", aggfunc="first")
        C = grid.reindex(index=radii, columns=angles).to_numpy(dtype=float)
        A = np.append(angles, angles[0] + 2 * np.pi)
        ax.pcolormesh(A, radii, np.hstack([C, C[:, :1]]), shading="nearest",
                      cmap=cmap, norm=norm)
        ax.set_title(f"{name}\n{int(np.nansum(C))} of {C.size}",
                     fontsize=11)
        ax.set_rlabel_position(100)
        ax.set_rticks([2, 4, 6, 8])
        ax.tick_params(labelsize=9)
        mark_paper_starts(ax, fontsize=10)
    fig.legend(handles=[Patch(color=c, label=l) for c, l in
                        zip(SUCCESS_COLOURS, ("not reached", "reached"))]
               + [paper_starts_handle()],
               loc="outside lower center", ncol=3, fontsize="medium",
               frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def peer_motions_figure(motions, goal=(0.0, 0.0), title=None):
    """Platform paths in the plane and |u(t)|^2, one line per method.

    Parameters
    ----------
    motions : dict
        Label -> (t, q, u): times (k,), postures (k, 4) and control values
        (k, 2) along the motion (``u`` may be None).
    goal : (float, float)
        Horizontal position of the goal, marked with a star.
    title : str, optional
        Figure title.
    """
    if not motions:
        raise ValueError("motions must hold at least one motion")
    fig, (ax, bx) = _new(2, width=5.0, height=4.3)
    pts = [np.asarray(goal, float)[None, :]]
    for i, (name, (t, q, u)) in enumerate(motions.items()):
        q = np.asarray(q, float)
        style = ("-", "--", "-.", ":")[i % 4]
        ax.plot(q[:, 0], q[:, 1], style, color=f"C{i}", label=name)
        pts.append(q[:, :2])
        if u is not None:
            u = np.asarray(u, float)
            bx.plot(t, np.sum(u ** 2, axis=1), style, color=f"C{i}", label=name,
                    drawstyle="steps-post" if len(t) < 100 else "default")
    q0 = np.asarray(next(iter(motions.values()))[1], float)[0]
    ax.plot(*q0[:2], "ko", label="start")
    ax.plot(*goal, "k*", markersize=12, label=GOAL_LABEL)
    _square_window(ax, np.vstack(pts))
    ax.set(xlabel="$q_1$", ylabel="$q_2$", title="platform paths")
    ax.legend(fontsize="x-small", loc="best")
    bx.set(xlabel="t", ylabel="$|u(t)|^2$", yscale="log",
           title="control power")
    if title:
        fig.suptitle(title)
    return fig
