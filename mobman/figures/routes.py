"""The cost of the Jacobian (8) by its two routes (notebook 02)."""

import numpy as np

from ._base import _new

__all__ = ["jacobian_routes_figure"]


def jacobian_routes_figure(table, extra=None, title=None):
    """Time of one ``kin.jacobian`` by the forward and the adjoint route.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`mobman.bench.jacobian_routes` of one robot over several
        harmonics: drawn as two lines against the coordinates of p.
    extra : pandas.DataFrame, optional
        Another robot's table (e.g. a 7-joint arm at one number of
        harmonics): drawn as separate markers, labelled by its ``robot``.
    title : str, optional
        Title of the axes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    for name, t in (("table", table), ("extra", extra)):
        if t is None:
            continue
        missing = {"coordinates", "kin_jacobian_us", "kin_adjoint_us",
                   "robot"} - set(t.columns)
        if missing or len(t) == 0:
            raise ValueError(f"{name} must be a non-empty table of "
                             "mobman.bench.jacobian_routes")
    fig, (ax,) = _new(width=6.0, height=3.8)
    x = np.asarray(table.coordinates, dtype=float)
    robot = table.robot.iloc[0]
    ax.plot(x, table.kin_jacobian_us, "o-", color="C0",
            label=f"forward sensitivities (5), {robot}")
    ax.plot(x, table.kin_adjoint_us, "s-", color="C1",
            label=f"adjoint sweep, {robot}")
    if extra is not None:
        xe = np.asarray(extra.coordinates, dtype=float)
        name = extra.robot.iloc[0]
        ax.plot(xe, extra.kin_jacobian_us, "o", color="C0", mfc="none",
                ms=9, label=f"forward, {name}")
        ax.plot(xe, extra.kin_adjoint_us, "s", color="C1", mfc="none",
                ms=9, label=f"adjoint, {name}")
    ax.set(xlabel="coordinates of $p$ ($m n_b + p$)",
           ylabel="one Jacobian (µs)", title=title)
    tops = [t[c].max() for t in (table, extra) if t is not None
            for c in ("kin_jacobian_us", "kin_adjoint_us")]
    ax.set_ylim(0.0, 1.55 * max(tops))   # headroom: the legend above the data
    ax.legend(loc="upper left", fontsize="small")
    return fig
