"""A scene seen from above: obstacles, swept footprints, closest approach."""

import itertools

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, PathPatch, Polygon
from matplotlib.path import Path

from ..scene import check_scene
from ._base import DPI, XLABEL, YLABEL, _new

__all__ = ["scene_figure", "scene_panels", "separate_labels", "atlas_maps",
           "draw_scene", "OUTCOME_STYLES"]

#: Colours of the obstacles (face, edge).
OBSTACLE_FACE, OBSTACLE_EDGE = "0.72", "0.25"
#: Opacity of a swept footprint (one fill per path: overlaps do not darken).
SWEPT_ALPHA = 0.22
#: Points on a drawn circle (the swept region is a union of such discs).
CIRCLE_POINTS = 48
#: Drawing order: obstacles, swept footprints, paths, markers.
Z_OBSTACLE, Z_SWEPT, Z_PATH, Z_MARK = 3, 1, 4, 6
#: Margin (length units) of the window around everything drawn.
WINDOW_MARGIN = 0.4
#: Distance (points) of a clearance label from its closest approach.
LABEL_OFFSET = 16
#: The gids of a clearance label (:func:`separate_labels` finds the labels
#: by it) and of a closest approach's cross (for a reader of the figure;
#: the labels keep off every mark of a single point, crosses among them).
LABEL_GID, MARK_GID = "mobman-clearance", "mobman-closest-approach"
#: The gid of an obstacle's name (labels keep off it too).
NAME_GID = "mobman-obstacle-name"
#: The gid of the thin line from a label set farther off to its point.
LEADER_GID = "mobman-clearance-leader"
#: Where :func:`separate_labels` tries a label: its own side (away from
#: the obstacle), mirrored left-right, up-down, both, then right, left, up
#: and down of its point, then the four diagonals (factors of its own side,
#: and unit vectors); all of them at LABEL_OFFSET, then at 2 and 3 times it
#: (:data:`_DISTANCES`), where a leader line joins label and point.
_PLACES = ((1, 1), (-1, 1), (1, -1), (-1, -1))
_DIAGONALS = tuple((sx * 0.5 ** 0.5, sy * 0.5 ** 0.5)
                   for sy in (-1, 1) for sx in (1, -1))
_DISTANCES = (1.0, 2.0, 3.0)
#: A leader line's cost (pixels^2, as an overlap) for each of its
#: LEADER_SAMPLES points, spread over its outer three quarters, that lies
#: in a mark or an obstacle's name.
LEADER_COST, LEADER_SAMPLES = 100.0, 16
#: Up to this many labels in one axes, :func:`separate_labels` places them
#: in every order and keeps the arrangement that overlaps least, then the
#: one with the labels nearest their points; beyond it, in the order drawn.
MAX_PERMUTED = 5
_SIDES = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))


def _paths(paths):
    """``{label: (N, 2) array}`` from an array, a list or a dict."""
    if paths is None:
        return {}
    if isinstance(paths, dict):
        items = list(paths.items())
    elif isinstance(paths, np.ndarray) and paths.ndim == 2:
        items = [("path", paths)]
    else:
        items = [(f"path {i}", p) for i, p in enumerate(paths)]
    out = {}
    for label, p in items:
        arr = np.asarray(p, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 1:
            raise ValueError(f"paths[{label!r}] must be planar positions of "
                             f"shape (N, 2), got shape {arr.shape}")
        out[str(label)] = arr
    return out


def _swept(xy, radius):
    """One Path: the union of the footprint discs along `xy` and the
    rectangles between them, all counter-clockwise (filled once)."""
    a = np.linspace(0, 2 * np.pi, CIRCLE_POINTS, endpoint=False)
    ring = radius * np.column_stack([np.cos(a), np.sin(a)])
    parts = [c + ring for c in xy]
    for p0, p1 in zip(xy[:-1], xy[1:]):
        step = p1 - p0
        length = np.hypot(*step)
        if length > 0:
            side = radius * np.array([-step[1], step[0]]) / length
            parts.append(np.array([p0 - side, p1 - side, p1 + side,
                                   p0 + side]))
    verts, codes = [], []
    for part in parts:
        verts += list(part) + [part[0]]
        codes += [Path.MOVETO] + [Path.LINETO] * (len(part) - 1) + [Path.CLOSEPOLY]
    return Path(np.array(verts), codes)


def _add_swept(ax, path, **style):
    """Add the swept footprint `path` (of :func:`_swept`) to `ax` as a
    PathPatch, with the data limits that ``ax.add_patch`` would give it.

    ``add_patch`` finds a patch's limits by the extrema of every segment
    as a Bezier curve, seconds for the thousands of straight segments of a
    swept footprint (3.4 of Fig. 13.1's 4.8 s); for straight segments the
    extrema are the vertices, so their box is the same limits. For the
    paths of :func:`_swept` only (straight segments, data coordinates).
    """
    patch = PathPatch(path, **style)
    ax.add_artist(patch)
    in_autoscale = getattr(patch, "_set_in_autoscale", None)
    if in_autoscale is not None:     # as add_patch does (ax.relim counts it;
        in_autoscale(True)           # a private method of matplotlib 3.11+)
    ax.update_datalim(path.vertices[path.codes != Path.CLOSEPOLY])
    return patch


def _draw_obstacles(ax, scene, names=True):
    """The obstacles, each with its name above it (unless not `names`)."""
    name = _name if names else (lambda *args: None)
    for i, (cx, cy, r) in enumerate(scene.circles):
        ax.add_patch(Circle((cx, cy), r, fc=OBSTACLE_FACE, ec=OBSTACLE_EDGE,
                            lw=1.2, zorder=Z_OBSTACLE,
                            label="obstacle" if i == 0 else None))
        name(ax, scene.names[i], (cx, cy + r))
    nc = len(scene.circles)
    for i, v in enumerate(scene.polygons):
        ax.add_patch(Polygon(v, closed=True, fc=OBSTACLE_FACE,
                             ec=OBSTACLE_EDGE, lw=1.2, zorder=Z_OBSTACLE,
                             label="obstacle" if i + nc == 0 else None))
        v = np.array(v)
        name(ax, scene.names[nc + i], (v[:, 0].mean(), v[:, 1].max()))


def _name(ax, name, top):
    """The obstacle's name just above it (as error messages name it)."""
    ax.annotate(name, top, xytext=(0, 2), textcoords="offset points",
                ha="center", va="bottom", fontsize="x-small",
                color=OBSTACLE_EDGE, zorder=Z_MARK + 1, gid=NAME_GID)


def scene_figure(scene, paths=None, ax=None, segments=True, goal=(0.0, 0.0),
                 title=None, legend=True):
    """Obstacles, the swept footprint along platform paths, the closest
    approach of each path marked with its clearance.

    Parameters
    ----------
    scene : mobman.scene.Scene
        The obstacles and the footprint radius.
    paths : (N, 2) array, list of arrays or dict label -> array, optional
        Planar positions of the platform (e.g. the columns ``q1, q2`` of a
        result's trajectory, one row per RK4 node).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new figure, whose clearance labels
        :func:`separate_labels` keeps apart; with axes of your own, call
        it once the figure is complete).
    segments : bool
        Closest approach over the straight segments between the nodes
        (:meth:`mobman.Scene.clearance`), rather than at the nodes only.
    goal : (float, float) or None
        Where to draw the goal's projection (a cross).
    title : str, optional
        Title of the axes.
    legend : bool
        Draw the legend (to the right of the axes).

    Returns
    -------
    matplotlib.figure.Figure
    """
    check_scene(scene)
    paths = _paths(paths)
    f = scene.footprint
    points = [xy + [[s * f, s * f]] for xy in paths.values() for s in (-1, 1)]
    points += [np.array([[cx - r, cy - r], [cx + r, cy + r]])
               for cx, cy, r in scene.circles]
    points += [np.array(v) for v in scene.polygons]
    points += [np.array([goal])] if goal is not None else []
    points = np.vstack(points) if points else np.array([[-1.0, -1], [1, 1]])
    lo, hi = points.min(0) - WINDOW_MARGIN, points.max(0) + WINDOW_MARGIN
    own = ax is None        # a figure of its own: its labels separated here
    if own:
        ratio = np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.4, 1.6)
        fig, (ax,) = _new(width=7.0, height=4.4 * ratio + 1.0)
    else:
        fig = ax.figure
    _draw_obstacles(ax, scene)
    groups = []     # closest approaches near each other share one label
    for i, (label, xy) in enumerate(paths.items()):
        colour = f"C{i}"
        _add_swept(ax, _swept(xy, f), fc=colour, ec="none",
                   alpha=SWEPT_ALPHA, zorder=Z_SWEPT)
        ax.plot(*xy.T, "-", color=colour, lw=1.4, zorder=Z_PATH, label=label)
        ax.plot(*xy[0], "o", color=colour, ms=6, mfc="white", mew=1.5,
                zorder=Z_MARK)
        ax.plot(*xy[-1], "s", color=colour, ms=6, mfc="white", mew=1.5,
                zorder=Z_MARK)
        c = scene.clearance(xy, segments=segments)
        if np.isfinite(c.value):
            _mark(ax, f, c, colour)
            near = [g for g in groups if g[0].obstacle == c.obstacle
                    and np.hypot(*(g[0].xy - c.xy)) < f]
            if near:
                near[0].append(c)
            else:
                groups.append(_Group([c], colour))
    for g in groups:
        _label(ax, scene, g)
    if goal is not None:
        ax.plot(*goal, "x", color="k", ms=10, mew=2, zorder=Z_MARK,
                label="$y_d$ (projection)")
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
    ax.set(aspect="equal", xlabel=XLABEL, ylabel=YLABEL,
           title=title or f"scene, footprint radius {f:g}")
    ax.plot([], [], "o", color="0.3", mfc="white", label="start ($t = 0$)")
    ax.plot([], [], "s", color="0.3", mfc="white", label="end ($t = T$)")
    ax.plot([], [], "X", color="0.3", mec="k", mew=0.5,
            label="closest approach\n(dashed: footprint there)")
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  fontsize="x-small", frameon=False)
    if own:
        separate_labels(fig)
    return fig


class _Group(list):
    """Closest approaches that share a label, and the first one's colour."""

    def __init__(self, items, colour):
        super().__init__(items)
        self.colour = colour


def _mark(ax, radius, c, colour):
    """The footprint at a closest approach (dashed) and a cross there."""
    ax.add_patch(Circle(c.xy, radius, fill=False, ec=colour, ls="--",
                        lw=1.0, zorder=Z_MARK))
    ax.plot(*c.xy, "X", color=colour, mec="k", mew=0.5, ms=8,
            zorder=Z_MARK + 1, gid=MARK_GID)


def _label(ax, scene, group):
    """``clearance <values>`` by the first of `group`'s closest approaches.

    The label is set off away from the obstacle's centre, on the side of
    the closest approach, so that it stays clear of the obstacle. The
    distinct values of the group (to two decimals) are listed in order;
    a group of one path is written in its colour, a larger one in black.
    """
    c = group[0]
    values = list(dict.fromkeys(f"{g.value:.2f}" for g in group))
    colour = group.colour if len(group) == 1 else "k"
    nc = len(scene.circles)
    centre = (np.array(scene.circles[c.obstacle][:2]) if c.obstacle < nc
              else np.mean(scene.polygons[c.obstacle - nc], axis=0))
    away = _direction(c.xy - centre)
    label = ax.annotate(f"clearance {', '.join(values)}\n({c.name})", c.xy,
                        xytext=(0.0, 0.0), textcoords="offset points",
                        fontsize="x-small",
                        color=colour, zorder=Z_MARK + 1, gid=LABEL_GID,
                        bbox=dict(fc="white", ec="none", alpha=0.75, pad=1))
    _offset(label, away)


def _direction(away):
    """`away` as a unit vector; straight down where it is (nearly) zero, as
    for a closest approach at its obstacle's centre."""
    away = np.asarray(away, dtype=float)
    norm = np.hypot(*away)
    return away / norm if norm > 1e-9 else np.array([0.0, -1.0])


def _offset(label, away):
    """Set `label` off its point by LABEL_OFFSET times the vector `away`
    (a unit vector times a distance of :data:`_DISTANCES`), aligned so
    that it extends away from the point."""
    label.xyann = tuple(LABEL_OFFSET * away)
    d = np.hypot(*away)
    label.set_horizontalalignment("left" if away[0] > 0.3 * d else "right"
                                  if away[0] < -0.3 * d else "center")
    label.set_verticalalignment("bottom" if away[1] > 0.3 * d else "top"
                                if away[1] < -0.3 * d else "center")


def _leader(ax, label):
    """A thin line from `label`, set farther off than LABEL_OFFSET, to its
    point (an artist of its own, so that the label's box stays the text's)."""
    leader = ax.annotate("", label.xy, xycoords=label.xycoords,
                         xytext=label.xyann, textcoords="offset points",
                         gid=LEADER_GID, zorder=Z_MARK,
                         annotation_clip=label.get_annotation_clip(),
                         arrowprops=dict(arrowstyle="-", lw=0.6,
                                         color=label.get_color(),
                                         shrinkA=0.0, shrinkB=5.0))
    leader.set_in_layout(False)       # the layout the labels were placed in


def separate_labels(fig):
    """Move clearance labels off each other, off the marks of points (the
    closest approaches' crosses, the starts, ends and the goal) and the
    obstacles' names, and inside their axes.

    Run once the figure is laid out (it lays it out first). Each label
    tries its own side (the side it is set off to when this is called: for
    a label of :func:`scene_figure`, away from its obstacle), that side
    mirrored left-right, up-down and both, then right, left, above and
    below its point and the four diagonals, first at LABEL_OFFSET from its
    point, then twice and three times as far, and takes the first
    placement inside the axes that overlaps no label placed before it, no
    mark and no obstacle's name and whose leader line (see below) crosses
    no mark or name; where none is free, the one that overlaps least. The
    labels of one axes are placed one after another in every order (up to
    ``MAX_PERMUTED`` labels; else in the order drawn), and the
    arrangement that overlaps least is kept, of equals the one whose
    labels are nearest their points, then the first order. A label set
    farther off than LABEL_OFFSET gets a thin line to its point. Running it
    again starts from where the labels are (and draws their lines again).
    :func:`scene_figure` (on a figure of its own) and :func:`scene_panels`
    call it; a caller who draws a scene into axes of their own calls it
    when their figure is complete.
    Returns the number of labels set off in another direction than their
    own side (at any distance).
    """
    fig.draw_without_rendering()
    moved = 0
    for ax in fig.axes:
        frame = ax.get_window_extent()
        # the marks of single points (the crosses, starts, ends, the goal)
        # and the obstacles' names
        marks = [m.get_window_extent() for m in ax.lines
                 if len(m.get_xdata()) == 1]
        marks += [t.get_window_extent() for t in ax.texts
                  if t.get_gid() == NAME_GID]
        for leader in [t for t in ax.texts if t.get_gid() == LEADER_GID]:
            leader.remove()                 # from an earlier call
        labels = [t for t in ax.texts if t.get_gid() == LABEL_GID]
        # every label's tries, their boxes and what each costs without the
        # other labels
        tries = [_tries(label) for label in labels]
        boxes, alone = [], []
        for label, places in zip(labels, tries):
            boxes.append([])
            alone.append([])
            for place in places:
                _offset(label, place)
                box = label.get_window_extent()
                boxes[-1].append(box)
                alone[-1].append(_outside(box, frame) + sum(
                    _overlap(box, b) for b in marks)
                    + _crossed(label, place, marks))
        orders = (itertools.permutations(range(len(labels)))
                  if len(labels) <= MAX_PERMUTED else [range(len(labels))])
        best = min((_arrange(order, boxes, alone, tries) for order in orders),
                   key=lambda a: a[:2])
        for i, (label, k) in enumerate(zip(labels, best[2])):
            _offset(label, tries[i][k])
            moved += not _same_direction(tries[i][k], tries[i][0])
            if _far(tries[i][k]):
                _leader(ax, label)
    return moved


def _tries(label):
    """The placements :func:`separate_labels` tries for `label`, in order
    (vectors of offsets in units of LABEL_OFFSET)."""
    away = _direction(label.xyann)
    own = list(dict.fromkeys((float(away[0] * fx), float(away[1] * fy))
                             for fx, fy in _PLACES))
    sides = [*own, *(d for d in _SIDES if d not in own), *_DIAGONALS]
    return [np.array(d) * r for r in _DISTANCES for d in sides]


def _same_direction(place, other):
    """Whether two tries of :func:`_tries` point the same way (at any
    distance); a label's first try is its own side."""
    return bool(np.allclose(place / np.hypot(*place), other / np.hypot(*other)))


def _far(place):
    """Whether a label set off at `place` (of :func:`_tries`) stands
    farther than LABEL_OFFSET from its point, and so has a leader line."""
    return np.hypot(*place) > 1.5


def _crossed(label, place, marks):
    """What the leader line of `label` set off at `place` would cost: the
    pixels^2 LEADER_COST for each of LEADER_SAMPLES points along it that
    falls in a mark or a name (not counting those at the label's own
    point); 0 where the label is near enough to have none."""
    if not _far(place) or label.xycoords != "data":
        return 0.0
    start = label.axes.transData.transform(label.xy)
    end = start + np.asarray(place) * LABEL_OFFSET * label.figure.dpi / 72.0
    others = [b for b in marks if not b.contains(*start)]
    points = start + np.linspace(0.25, 1.0, LEADER_SAMPLES)[:, None] * (end - start)
    return LEADER_COST * sum(b.contains(x, y) for x, y in points for b in others)


def _arrange(order, boxes, alone, tries):
    """(total overlap, total distance, chosen try of each label) when the
    labels are placed one by one in `order`, each at its first free try
    given the labels placed before it (or its least overlapping one)."""
    placed, chosen, total = [], [0] * len(boxes), 0.0
    for i in order:
        costs = [alone[i][k] + sum(_overlap(box, b) for b in placed)
                 for k, box in enumerate(boxes[i])]
        free = [k for k, c in enumerate(costs) if c == 0.0]
        k = free[0] if free else int(np.argmin(costs))
        chosen[i] = k
        total += costs[k]
        placed.append(boxes[i][k])
    distance = sum(float(np.hypot(*tries[i][k])) for i, k in enumerate(chosen))
    return total, distance, chosen


def _overlap(a, b):
    """Area (pixels^2) that two boxes share."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(w, 0.0) * max(h, 0.0)


def _outside(box, frame):
    """Area of `box` outside `frame`, weighted heavily (a label cut off
    is worse than one that touches another)."""
    return 10.0 * (box.width * box.height - _overlap(box, frame))


# --- the atlas in a fixed scene ----------------------------------------------

#: Outcome of a start (:func:`mobman.obstacles_report.outcomes`) -> (colour,
#: marker, filled). Okabe-Ito colours, safe for the common colour-vision
#: deficiencies, and a marker of its own for each, so the maps also read
#: in grey.
OUTCOME_STYLES = {"success": ("#009E73", "o", True),
                  "reached, collides": ("#D55E00", "X", True),
                  "not reached": ("#0072B2", "^", False),
                  "start inside an obstacle": ("#000000", "s", False)}
#: Marker area (points^2) of a start on an atlas map.
START_SIZE = 16
#: Side (inches) of one panel of :func:`atlas_maps`.
PANEL_SIZE = 3.6


def atlas_maps(table, scene, methods=None, goal=(0.0, 0.0),
               paper_starts=True, title=None):
    """Outcome of every start of a scene atlas, one panel per method.

    Each start is drawn where it lies in the plane, at (x, y), with the
    colour and marker of its outcome (``mobman.figures.scene.OUTCOME_STYLES``): success
    (reached y_d and clearance >= 0), reached but collides, not reached,
    start inside an obstacle (not run). The obstacles are drawn, the
    goal's projection is a cross, and each panel's title gives the
    method's success share of the starts that were run, from
    :func:`mobman.obstacles_report.success_rates`.

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`mobman.obstacles_report.scene_atlas` table (peers' rows
        appended with the same columns are welcome).
    scene : mobman.Scene
        The scene of the atlas.
    methods : sequence of str, optional
        Which methods, in this order (default: all, in the table's).
    goal : (float, float) or None
        The goal's projection on the floor (None: not drawn).
    paper_starts : bool
        Mark the paper's starts P, Q, R (white circles).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per method.
    """
    from ..obstacles_report import outcomes, success_rates
    from ..paper import START_POINTS
    from ..problem import polar_start
    check_scene(scene)
    rates = success_rates(table)
    for col in ("x", "y"):
        if col not in table.columns:
            raise ValueError(f"table must have the columns x and y; missing {col}")
    methods = list(rates.index) if methods is None else _methods(methods,
                                                                 rates.index)
    outcome = outcomes(table)
    ncols = int(np.ceil(np.sqrt(len(methods))))
    nrows = -(-len(methods) // ncols)
    fig = Figure(figsize=(PANEL_SIZE * ncols, PANEL_SIZE * nrows + 0.9),
                 layout="constrained", dpi=DPI)
    xy = table[["x", "y"]].to_numpy(dtype=float)
    # a square about the goal holding the starts, obstacles and P, Q, R
    pts = [xy, *[np.array([[cx - r, cy - r], [cx + r, cy + r]])
                 for cx, cy, r in scene.circles],
           *[np.array(v) for v in scene.polygons]]
    if paper_starts:
        pts.append(np.array([polar_start(*ra)[:2]
                             for ra in START_POINTS.values()]))
    centre = np.zeros(2) if goal is None else np.asarray(goal, dtype=float)
    half = np.nanmax(np.abs(np.vstack(pts) - centre)) + 2 * scene.footprint
    lo, hi = centre - half, centre + half
    for i, method in enumerate(methods):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        _draw_obstacles(ax, scene, names=False)   # the starts would hide them
        rows = (table.method == method).to_numpy()
        for name, (colour, marker, filled) in OUTCOME_STYLES.items():
            pick = rows & (outcome == name).to_numpy()
            ax.scatter(xy[pick, 0], xy[pick, 1], s=START_SIZE, marker=marker,
                       c=colour if filled else "none", edgecolors=colour,
                       linewidths=0.4 if filled else 0.9, zorder=Z_MARK,
                       label=name)
        if goal is not None:
            ax.plot(*goal, "x", color="k", ms=8, mew=2, zorder=Z_MARK + 1)
        if paper_starts:
            for label, (radius, angle) in START_POINTS.items():
                at = polar_start(radius, angle)[:2]
                ax.plot(*at, "o", ms=7, mfc="white", mec="k", mew=1.2,
                        zorder=Z_MARK - 1)
                ax.annotate(label, at, xytext=(5, 5), textcoords="offset points",
                            fontsize=9, fontweight="bold", zorder=Z_MARK + 1)
        r = rates.loc[method]
        run = int(r.starts - r.not_run)
        ax.set_title(f"{method}\nsuccess {r.success:.0%} ("
                     f"{round(r.success * run)} of {run} starts run)",
                     fontsize=10)
        ax.set(aspect="equal", xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
        ax.tick_params(labelsize=8)
        if i % ncols == 0:
            ax.set_ylabel(YLABEL, fontsize=8)
        if i // ncols == nrows - 1:
            ax.set_xlabel(XLABEL, fontsize=8)
    handles = [Line2D([], [], ls="none", marker=m, ms=6,
                      mfc=c if filled else "none", mec=c, label=name)
               for name, (c, m, filled) in OUTCOME_STYLES.items()]
    handles.append(Patch(fc=OBSTACLE_FACE, ec=OBSTACLE_EDGE, label="obstacle"))
    if goal is not None:
        handles.append(Line2D([], [], ls="none", marker="x", color="k", mew=2,
                              label="$y_d$ (projection)"))
    if paper_starts:
        handles.append(Line2D([], [], ls="none", marker="o", mfc="white",
                              mec="k", mew=1.2, label="the paper's P, Q, R"))
    fig.legend(handles=handles, loc="outside lower center",
               ncol=min(len(handles), 4), fontsize="small", frameon=False)
    fig.suptitle(title or f"outcome of each start, footprint radius "
                 f"{scene.footprint:g}")
    return fig


def _methods(methods, known):
    if isinstance(methods, str) or not hasattr(methods, "__iter__"):
        raise ValueError(f"methods must be a sequence of method names, got "
                         f"{methods!r}")
    methods = list(methods)
    bad = [m for m in methods if m not in set(known)]
    if not methods or bad:
        raise ValueError(f"methods: unknown method {bad[0] if bad else None!r}"
                         f"; expected names among "
                         f"{', '.join(map(repr, known))}")
    return methods


def draw_scene(ax, scene, xy, segments=True):
    """Obstacles, the swept footprint along `xy` and its closest approach.

    The still part of a scene on an existing axes (the animation's path
    axes): the obstacles (each with its name), the region swept by the
    footprint disc along the platform positions `xy` (N, 2), and the
    footprint at the closest approach (dashed, with a cross). Returns
    the :class:`mobman.scene.Clearance`.
    """
    check_scene(scene)
    xy = _paths(np.asarray(xy, dtype=float))["path"]
    f = scene.footprint
    _draw_obstacles(ax, scene)
    _add_swept(ax, _swept(xy, f), fc="C0", ec="none", alpha=SWEPT_ALPHA,
               zorder=Z_SWEPT, label=f"swept footprint (radius {f:g})")
    c = scene.clearance(xy, segments=segments)
    if np.isfinite(c.value):
        _mark(ax, f, c, "C0")
        ax.plot([], [], "X", color="C0", mec="k", mew=0.5,
                label=f"closest approach: clearance {c.value:.2f}\n({c.name})")
    return c


#: Base font size (points) of :func:`scene_panels`: its panels carry small
#: labels (clearances, obstacle names), read at a book column's width.
PANEL_FONT_SIZE = 12


def scene_panels(scene, panels, ncols=2, width=4.4, height=3.9, **options):
    """One :func:`scene_figure` panel per entry of `panels`, `ncols` a row.

    Laid out for a book's column (about 7 inches): two panels a row and a
    larger base font (``PANEL_FONT_SIZE``), so that
    the clearance labels stay legible when the figure is shrunk to the
    column. One
    legend serves every panel: in the grid's first empty cell, or below
    the grid when the panels fill it.

    Parameters
    ----------
    scene : mobman.scene.Scene
    panels : dict
        Title -> paths (as :func:`scene_figure` takes them). The paths'
        labels should be the same in every panel (the legend is the
        first panel's).
    ncols : int
        Panels a row.
    width, height : float
        Size of one panel (inches).
    **options
        Further options of :func:`scene_figure` (``segments``, ``goal``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib import rc_context

    check_scene(scene)
    if not isinstance(panels, dict) or not panels:
        raise ValueError("panels must be a non-empty dict title -> paths, "
                         f"got {panels!r}")
    if isinstance(ncols, bool) or not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise ValueError(f"ncols must be an integer >= 1, got {ncols!r}")
    ncols = min(int(ncols), len(panels))
    nrows = -(-len(panels) // ncols)
    with rc_context({"font.size": PANEL_FONT_SIZE}):
        fig = Figure(figsize=(width * ncols, height * nrows),
                     layout="constrained", dpi=DPI)
        grid = fig.add_gridspec(nrows, ncols)
        axes = [fig.add_subplot(grid[i // ncols, i % ncols])
                for i in range(len(panels))]
        for ax, (title, paths) in zip(axes, panels.items()):
            scene_figure(scene, paths, ax=ax, title=str(title), legend=False,
                         **options)
        handles, labels = axes[0].get_legend_handles_labels()
        if len(panels) < nrows * ncols:   # the legend in the first empty cell
            cell = fig.add_subplot(grid[len(panels) // ncols,
                                        len(panels) % ncols])
            cell.set_axis_off()
            cell.legend(handles, labels, loc="center", fontsize="small",
                        frameon=False)
        else:
            fig.legend(handles, labels, loc="outside lower center",
                       ncols=min(len(labels), 4), fontsize="small",
                       frameon=False)
        separate_labels(fig)
    return fig
