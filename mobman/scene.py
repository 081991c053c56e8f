"""Scenes as data: obstacles in the plane and the platform's disc footprint.

The obstacle cost of the null-space term of the general pseudoinverse
algorithm (16) is a running cost of the platform posture,

    c(u, x) = sum_k w_k b(d(q_k)),

over the Runge-Kutta nodes q_k of the motion on [0, T] (eq. (3)), where d
is the signed distance of the platform's footprint to the obstacles and b
a smooth barrier (:func:`barrier`). This module holds the geometry only:
the value c and, for an adjoint sweep through the variational system, the
per-node gradients w_k b'(d_k) dd/dq (:meth:`Scene.node_cost`).

Geometry
--------
The platform's footprint is a disc of radius ``footprint`` centred at its
planar position (by default q[0:2], the car's rear axle). Obstacles are
circles and convex polygons. The signed distance of the footprint to an
obstacle is the Euclidean distance from the disc's centre to the obstacle
minus the footprint radius; inside a polygon, the centre's distance is
minus its distance to the nearest edge, inside a circle it is
``|x - c| - radius``. The scene's signed distance is the minimum over the
obstacles: 0 when the footprint touches an obstacle, negative when it
overlaps one, ``+inf`` in a scene without obstacles.

The signed distance is differentiable, with a unit gradient, except at a
circle's centre, on a polygon's medial axis inside it (where two edges
are nearest), and where two obstacles are equally close; there the
gradient of one of them is returned, consistently (the one listed first).

Obstacles are numbered circles first, then polygons, in the order given;
``scene.names[i]`` (``"circles[0]"``, ``"polygons[1]"``) names obstacle i
in every message and result.

>>> s = Scene(circles=[(2.0, 0.0, 0.5)], footprint=0.5)
>>> float(s.signed_distance([0.0, 0.0]).value)
1.0
"""

from math import sqrt
from typing import NamedTuple

import numba
import numpy as np
from .kernel import guarded_cache


def _cached(fn):
    """``numba.njit(cache=True)`` whose unreadable cache files are a miss."""
    return guarded_cache(numba.njit(cache=True)(fn))


__all__ = ["Scene", "Distance", "NodeCost", "Clearance", "barrier",
           "paper_scene", "check_scene", "MARGIN", "GEOMETRY_TOL"]

#: Default margin of the barrier (length units): b(d) = 0 for d >= MARGIN.
MARGIN = 0.5
#: Relative tolerance of the polygon checks: two vertices closer than
#: GEOMETRY_TOL times the polygon's size repeat, and a turn whose sine is
#: below it is collinear.
GEOMETRY_TOL = 1e-9
#: Default footprint radius: half the car's wheel base.
FOOTPRINT = 0.5


class Distance(NamedTuple):
    """Signed distance, its gradient in xy and the closest obstacle."""
    value: np.ndarray     #: (...,) signed distance, +inf without obstacles
    gradient: np.ndarray  #: (..., 2) d value / d xy
    obstacle: np.ndarray  #: (...,) index into Scene.names, -1 if none


class NodeCost(NamedTuple):
    """Integrated barrier and its per-node gradient (for the adjoint)."""
    value: float          #: sum_k w_k b(d(q_k))
    W: np.ndarray         #: (steps + 1, 1, n): w_k b'(d_k) dd/dq at node k
    distance: np.ndarray  #: (steps + 1,) the signed distances d_k
    per_node: np.ndarray  #: (steps + 1,) b(d_k), unweighted


class Clearance(NamedTuple):
    """Smallest signed distance along a motion, and where it occurs."""
    value: float          #: the minimum (NaN without obstacles)
    node: int             #: node k (segments: from node k to k + 1)
    fraction: float       #: position along that segment in [0, 1]
    obstacle: int         #: index into Scene.names, -1 if none
    name: str             #: e.g. "circles[0]", "" if none
    xy: np.ndarray        #: (2,) footprint centre at the closest approach


def barrier(d, margin=MARGIN):
    """Barrier b(d) = ((margin - d)_+ / margin)^3 and its derivative.

    A cubic penalty: b = 0 for d >= margin, b(0) = 1, and it keeps
    growing (cubically) as the footprint goes deeper into an obstacle,
    finite for every finite d, so a motion through an obstacle gets a
    finite, large cost rather than NaN (a log barrier would be infinite
    there). b, b' and b'' vanish at d = margin: b is C^2 (its third
    derivative jumps there). b'(d) = -3 (margin - d)_+^2 / margin^3.

    Parameters
    ----------
    d : array_like
        Signed distances; +inf gives 0, NaN gives NaN.
    margin : float
        Distance beyond which the barrier is 0, > 0.

    Returns
    -------
    value, derivative : ndarray
        b(d) and b'(d), of the shape of `d`.
    """
    margin = _positive(margin, "margin")
    s = np.maximum(margin - np.asarray(d, dtype=float), 0.0) / margin
    return s ** 3, -3.0 * s ** 2 / margin


class Scene:
    """Circles, convex polygons and the platform's disc footprint.

    Immutable; every argument is checked here, once. An empty scene (no
    obstacles) is the obstacle-free problem of the paper. ``len(scene)``
    is the number of obstacles (so an empty scene is falsy: test
    ``scene is None`` for "no scene").

    Parameters
    ----------
    circles : sequence of (cx, cy, radius)
        Circular obstacles, radius > 0.
    polygons : sequence of sequences of (x, y)
        Convex polygons, at least 3 vertices, in either orientation
        (stored counter-clockwise, starting at the first vertex given);
        without repeated vertices, collinear neighbours or self-crossing.
    footprint : float
        Radius of the platform's disc footprint, > 0.

    Raises
    ------
    ValueError
        One line naming the offending obstacle, e.g.
        ``circles[1]: radius must be > 0, got -1.0``.
    """

    __slots__ = ("_circles", "_polygons", "_footprint", "_packed", "_names")

    def __init__(self, circles=(), polygons=(), footprint=FOOTPRINT):
        circ = [_circle(c, f"circles[{i}]")
                for i, c in enumerate(_sequence(circles, "circles",
                                                "(cx, cy, radius)"))]
        polys = [_polygon(p, f"polygons[{i}]")
                 for i, p in enumerate(_sequence(polygons, "polygons",
                                                 "vertex lists [(x, y), ...]"))]
        arr = np.array(circ, dtype=float).reshape(-1, 3)
        arr.flags.writeable = False
        for v in polys:
            v.flags.writeable = False
        names = tuple(f"circles[{i}]" for i in range(len(circ))) + tuple(
            f"polygons[{i}]" for i in range(len(polys)))
        for slot, value in (("_circles", arr), ("_polygons", tuple(polys)),
                            ("_footprint", _positive(footprint, "footprint")),
                            ("_packed", _pack(arr, polys)), ("_names", names)):
            object.__setattr__(self, slot, value)

    def __setattr__(self, name, value):
        raise AttributeError("Scene is immutable; build a new one")

    def __reduce__(self):    # pickles (worker processes) through its data
        d = self.as_dict()
        return (Scene, (d["circles"], d["polygons"], d["footprint"]))

    # --- data -------------------------------------------------------------
    @property
    def circles(self):
        """The circles, a tuple of (cx, cy, radius)."""
        return tuple(tuple(float(v) for v in c) for c in self._circles)

    @property
    def polygons(self):
        """The polygons, counter-clockwise, a tuple of tuples of (x, y)."""
        return tuple(tuple((float(x), float(y)) for x, y in v)
                     for v in self._polygons)

    @property
    def footprint(self):
        """Radius of the platform's disc footprint."""
        return self._footprint

    @property
    def names(self):
        """Names of the obstacles, circles first: ``"circles[0]"``, ..."""
        return self._names

    def __len__(self):
        return len(self._names)

    def as_dict(self):
        """The scene as JSON-able data; ``Scene(**s.as_dict()) == s``."""
        return {"circles": [list(c) for c in self.circles],
                "polygons": [[list(v) for v in p] for p in self.polygons],
                "footprint": self.footprint}

    def __eq__(self, other):
        return isinstance(other, Scene) and self.as_dict() == other.as_dict()

    def __hash__(self):
        return hash(repr(self))

    def __repr__(self):
        return (f"Scene(circles={list(self.circles)!r}, "
                f"polygons={[list(p) for p in self.polygons]!r}, "
                f"footprint={self.footprint!r})")

    def describe(self, i):
        """One-line description of obstacle `i` (an index into names)."""
        name = self._names[i]
        if i < len(self._circles):
            cx, cy, r = self._circles[i]
            return f"{name} (centre ({cx:g}, {cy:g}), radius {r:g})"
        v = self._polygons[i - len(self._circles)]
        return f"{name} ({len(v)} vertices around ({v[:, 0].mean():g}, " \
               f"{v[:, 1].mean():g}))"

    # --- geometry ---------------------------------------------------------
    def obstacle_distances(self, xy):
        """Signed distance of the footprint at `xy` to each obstacle.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            Centres of the footprint.

        Returns
        -------
        values : ndarray, shape (..., len(self))
        gradients : ndarray, shape (..., len(self), 2)
            Gradient in xy of each value. At a circle's centre it is
            (1, 0); on a polygon's medial axis (ties between edges), that
            of the edge listed first.
        """
        P, shape = _points(xy)
        k = len(self)
        values, gradients = np.empty((len(P), k)), np.empty((len(P), k, 2))
        _all_distances(P, *self._packed, self._footprint, values, gradients)
        return values.reshape(shape + (k,)), gradients.reshape(shape + (k, 2))

    def signed_distance(self, xy):
        """Signed distance of the footprint at `xy` to the scene.

        The minimum over the obstacles of (distance from the footprint's
        centre to the obstacle) - footprint radius, negative inside;
        exact for circles and convex polygons. Vectorised over xy.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            Centres of the footprint.

        Returns
        -------
        Distance
            ``value`` (...,), +inf without obstacles, NaN where xy is not
            finite; ``gradient`` (..., 2), its gradient in xy where it is
            differentiable (at ties the obstacle listed first, and within
            it the edge listed first; 0 without obstacles);
            ``obstacle`` (...,), the index of the closest obstacle into
            :attr:`names` (-1 without obstacles or for non-finite xy).
        """
        P, shape = _points(xy)
        value, grad = np.empty(len(P)), np.empty((len(P), 2))
        index = np.empty(len(P), dtype=np.int64)
        _nearest(P, *self._packed, self._footprint, value, grad, index)
        return Distance(value.reshape(shape), grad.reshape(shape + (2,)),
                        index.reshape(shape))

    # --- along a motion -----------------------------------------------------
    def node_cost(self, q_nodes, weights, position=(0, 1), margin=MARGIN):
        """Integrated barrier over the RK4 nodes, and its per-node gradient.

        The obstacle cost of (16) at the nodes q_k of a motion (eq. (3)),
        c = sum_k w_k b(d(q_k)), with `weights` w_k a quadrature rule on
        [0, T] and b the :func:`barrier`.

        Parameters
        ----------
        q_nodes : array_like, shape (steps + 1, n)
            Platform postures at the nodes. Non-finite rows give a NaN
            value and NaN gradients (no error: the caller reports them).
        weights : array_like, shape (steps + 1,)
            Finite quadrature weights w_k.
        position : (int, int)
            Columns of q holding the planar position (x, y).
        margin : float
            Margin of the barrier, > 0.

        Returns
        -------
        NodeCost
            ``value`` the float c; ``W`` of shape (steps + 1, 1, n)
            with W[k, 0, :] = w_k b'(d_k) dd/dq (q_k), zero outside the
            `position` columns: the weights an adjoint sweep takes to give
            the gradient of c in the controls; ``distance`` the d_k and
            ``per_node`` the b(d_k), so that value = sum_k w_k per_node[k].
            W is the exact gradient wherever d is differentiable at q_k
            (see :meth:`signed_distance`); b(d) is then C^2 in q_k.
        """
        q = _nodes(q_nodes)
        i, j = _position(position, q.shape[1])
        w = _finite(weights, "weights", (q.shape[0],))
        dist = self.signed_distance(q[:, [i, j]])
        b, db = barrier(dist.value, margin)
        W = np.zeros((q.shape[0], 1, q.shape[1]))
        W[:, 0, i] = w * db * dist.gradient[:, 0]
        W[:, 0, j] = w * db * dist.gradient[:, 1]
        return NodeCost(float(w @ b), W, dist.value, b)

    def clearance(self, q_nodes, position=(0, 1), segments=False):
        """Minimum signed distance along a motion sampled at nodes.

        By default it is the minimum over the nodes only (what the cost
        sees); with ``segments=True`` it is the exact minimum over the
        straight segments between consecutive nodes (for a convex
        obstacle the signed distance is convex along a segment). Between
        nodes the true RK4 motion is curved, not straight: either value
        approximates the minimum over [0, T] to within the node spacing.

        Parameters
        ----------
        q_nodes : array_like, shape (steps + 1, n) or (steps + 1, 2)
            Postures at the nodes (or planar positions, with the default
            `position`).
        position : (int, int)
            Columns of q holding the planar position (x, y).
        segments : bool
            Refine along the straight segments between nodes.

        Returns
        -------
        Clearance
            NaN (node -1) for an empty scene; NaN at the first non-finite
            node if there is one.
        """
        q = _nodes(q_nodes)
        i, j = _position(position, q.shape[1])
        xy = q[:, [i, j]]
        nan = Clearance(np.nan, -1, 0.0, -1, "", np.full(2, np.nan))
        bad = np.flatnonzero(~np.all(np.isfinite(xy), axis=1))
        if not len(self) or bad.size:
            return nan._replace(node=int(bad[0]) if bad.size else -1)
        if segments and len(xy) > 1:
            values, fractions = self._segment_distances(xy[:-1], xy[1:])
        else:
            values, _ = self.obstacle_distances(xy)
            fractions = np.zeros_like(values)
        k, o = np.unravel_index(np.argmin(values), values.shape)
        t = float(fractions[k, o])
        point = xy[k] + t * (xy[min(k + 1, len(xy) - 1)] - xy[k])
        return Clearance(float(values[k, o]), int(k), t, int(o),
                         self._names[o], point)

    def _segment_distances(self, a, b):
        """Exact minimum signed distance over segments [a, b] per obstacle,
        and where along each segment (a fraction in [0, 1])."""
        cols, fracs = [], []
        ab = b - a
        l2 = np.einsum("ij,ij->i", ab, ab)
        for cx, cy, r in self._circles:
            rel = np.array([cx, cy]) - a
            t = np.clip(np.einsum("ij,ij->i", rel, ab)
                        / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
            foot = a + t[:, None] * ab - [cx, cy]
            cols.append(np.hypot(foot[:, 0], foot[:, 1]) - r)
            fracs.append(t)
        nc = len(self._circles)
        ends = [self.obstacle_distances(x)[0][:, nc:] + self._footprint
                for x in (a, b)]
        start, normals = self._packed[2], self._packed[5]
        for i, v in enumerate(self._polygons):
            n = normals[start[i]:start[i + 1]]
            val, t = _segment_polygon(a, ab, l2, v, n, ends[0][:, i],
                                      ends[1][:, i])
            cols.append(val)
            fracs.append(t)
        return (np.column_stack(cols) - self._footprint, np.column_stack(fracs))

    def check_start(self, q0, position=(0, 1)):
        """Raise ValueError if an obstacle overlaps the start footprint.

        Returns the start's signed distance (+inf without obstacles).
        Touching (distance 0) is allowed; overlap (distance < 0) is not.
        """
        q0 = _finite(q0, "q0", None)
        i, j = _position(position, q0.size)
        values, _ = self.obstacle_distances(q0[[i, j]])
        hit = np.flatnonzero(values < 0)
        if hit.size:
            o = hit[np.argmin(values[hit])]
            more = f" (and {hit.size - 1} more)" if hit.size > 1 else ""
            raise ValueError(
                f"{self.describe(o)} overlaps the start footprint (radius "
                f"{self._footprint:g} at ({q0[i]:g}, {q0[j]:g})): signed "
                f"distance {values[o]:.3g} < 0{more}")
        return float(values.min()) if values.size else np.inf


#: What None stands for in :func:`check_scene`'s ``none``.
NONE_MEANS = ("error", "no scene", "paper")


def check_scene(scene, name="scene", none="error", dicts=False):
    """The one check of a scene argument; returns a :class:`Scene` or None.

    Every function of mobman that takes a scene checks it here, so each
    says the same thing about a wrong one: a one-line ValueError naming
    `name`, what it accepts and the type it got (or, for a dict, what is
    wrong with it).

    Parameters
    ----------
    scene : Scene, dict, None
        The argument.
    name : str
        The argument's name in the message.
    none : {"error", "no scene", "paper"}
        What None means: a scene is needed (None is an error), there is
        no scene (None is returned), or the paper's scene
        (:func:`paper_scene` is returned).
    dicts : bool
        Also accept a scene's :meth:`Scene.as_dict` (the form a cached
        table's parameters keep), returned as the Scene it describes.

    Examples
    --------
    >>> check_scene(None, none="no scene") is None
    True
    >>> check_scene("paper")
    Traceback (most recent call last):
    ...
    ValueError: scene must be a mobman.Scene, got str
    """
    if none not in NONE_MEANS:
        raise ValueError(f"none must be one of {', '.join(map(repr, NONE_MEANS))}, "
                         f"got {none!r}")
    if scene is None and none == "no scene":
        return None
    if scene is None and none == "paper":
        return paper_scene()
    if dicts and isinstance(scene, dict):
        try:
            return Scene(**scene)
        except TypeError as exc:        # a key that Scene does not take
            raise ValueError(f"{name}: a dict of Scene's arguments "
                             f"(as_dict()) was expected: {exc}") from None
    if not isinstance(scene, Scene):
        accepted = ", its as_dict()" if dicts else ""
        if none != "error":
            accepted += " or None"
            if none == "paper":
                accepted += " (the paper's scene)"
        raise ValueError(f"{name} must be a mobman.Scene{accepted}, got "
                         f"{type(scene).__name__}")
    return scene


def paper_scene():
    """Three obstacles across the plain flows' platform paths.

    From the paper's starts P(5, 0), Q(0, 5) and R(-5, 0) the plain
    pseudoinverse and extended flows drive the platform nearly straight
    to the goal's neighbourhood (P and R along the x axis, Q down the y
    axis, bending to x > 0 for the pseudoinverse flow). One obstacle
    sits across each: a circle on P's path, a regular hexagon on Q's
    (between the two flows' paths), an axis-aligned square on R's. The
    circle and the square are centred a little above the x axis, so that
    the paths through them are off their medial axes and the barrier's
    gradient pushes to one side. Each obstacle stays more than 1.5 from
    the goal's projection (0, 0), which the arm reaches from up to 1
    away, and off the start footprints. The footprint is a disc of
    radius 0.5 (half the wheel base) about the rear axle.

    ===========  ==========================================
    circles[0]   centre (2.5, 0.15), radius 0.5
    polygons[0]  hexagon, centre (0.25, 2.85), circumradius 0.7
    polygons[1]  square, centre (-3, 0.1), half side 0.55/sqrt 2
    ===========  ==========================================
    """
    hexagon = [(0.25 + 0.7 * np.cos(a), 2.85 + 0.7 * np.sin(a))
               for a in np.arange(6) * np.pi / 3 + np.pi / 6]
    square = [(-3.0 + 0.55 * np.cos(a), 0.1 + 0.55 * np.sin(a))
              for a in np.arange(4) * np.pi / 2 + np.pi / 4]
    return Scene(circles=[(2.5, 0.15, 0.5)],
                 polygons=[[(round(x, 6), round(y, 6)) for x, y in hexagon],
                           [(round(x, 6), round(y, 6)) for x, y in square]],
                 footprint=FOOTPRINT)


# --- geometry kernels -------------------------------------------------------
def _pack(circles, polygons):
    """Obstacles as flat arrays for the compiled kernels: circles (k, 3);
    all polygons' vertices, edges, squared edge lengths and outward unit
    normals stacked, polygon i in rows start[i]:start[i + 1]; and each
    polygon's bounding circle (vertex mean, largest vertex distance)."""
    if polygons:
        v = np.vstack(polygons)
        e = np.vstack([np.roll(p, -1, axis=0) - p for p in polygons])
    else:
        v = e = np.zeros((0, 2))
    l2 = np.einsum("ij,ij->i", e, e)
    normals = np.column_stack([e[:, 1], -e[:, 0]]) / np.sqrt(l2)[:, None]
    start = np.cumsum([0] + [len(p) for p in polygons]).astype(np.int64)
    bound = np.zeros((len(polygons), 3))
    for i, p in enumerate(polygons):
        bound[i, :2] = p.mean(axis=0)
        bound[i, 2] = np.hypot(*(p - bound[i, :2]).T).max()
    out = (circles, v, start, e, l2, normals, bound)
    for arr in out:
        arr.flags.writeable = False
    return out


@_cached
def _obstacle(x, y, o, C, V, S, E, L2, N):
    """Distance (without the footprint) of (x, y) to obstacle o, gradient.

    Circles: |x - c| - r, gradient (1, 0) at the centre. Polygons: the
    distance to the nearest edge outside, minus the distance to the
    nearest edge's line inside (the largest plane value); ties go to the
    edge listed first.
    """
    kc = C.shape[0]
    if o < kc:
        dx, dy = x - C[o, 0], y - C[o, 1]
        r = sqrt(dx * dx + dy * dy)
        if r > 0.0:
            return r - C[o, 2], dx / r, dy / r
        return -C[o, 2], 1.0, 0.0
    p = o - kc
    plane, inner = -np.inf, S[p]
    dist, fx, fy = np.inf, 0.0, 0.0
    for m in range(S[p], S[p + 1]):
        rx, ry = x - V[m, 0], y - V[m, 1]
        h = rx * N[m, 0] + ry * N[m, 1]
        if h > plane:
            plane, inner = h, m
        t = min(max((rx * E[m, 0] + ry * E[m, 1]) / L2[m], 0.0), 1.0)
        gx, gy = rx - t * E[m, 0], ry - t * E[m, 1]
        d = sqrt(gx * gx + gy * gy)
        if d < dist:
            dist, fx, fy = d, gx, gy
    if plane > 0.0 and dist > 0.0:
        return dist, fx / dist, fy / dist
    return plane, N[inner, 0], N[inner, 1]


@_cached
def _all_distances(P, C, V, S, E, L2, N, B, f, values, gradients):
    """values[i, o], gradients[i, o] for every point i and obstacle o."""
    for i in range(P.shape[0]):
        x, y = P[i, 0], P[i, 1]
        ok = np.isfinite(x) and np.isfinite(y)
        for o in range(values.shape[1]):
            if ok:
                d, gx, gy = _obstacle(x, y, o, C, V, S, E, L2, N)
                values[i, o], gradients[i, o, 0], gradients[i, o, 1] = \
                    d - f, gx, gy
            else:
                values[i, o] = gradients[i, o, 0] = gradients[i, o, 1] = np.nan


@_cached
def _nearest(P, C, V, S, E, L2, N, B, f, value, gradient, index):
    """The nearest obstacle of every point (the first one at ties).

    A polygon whose bounding circle is no nearer than the best so far is
    skipped (|x - centre| - radius is a lower bound of its distance).
    """
    k = C.shape[0] + S.shape[0] - 1
    for i in range(P.shape[0]):
        x, y = P[i, 0], P[i, 1]
        value[i], gradient[i, 0], gradient[i, 1], index[i] = np.inf, 0.0, 0.0, -1
        if not (np.isfinite(x) and np.isfinite(y)):
            value[i] = gradient[i, 0] = gradient[i, 1] = np.nan
            continue
        for o in range(k):
            if o >= C.shape[0]:
                b = o - C.shape[0]
                dx, dy = x - B[b, 0], y - B[b, 1]
                if sqrt(dx * dx + dy * dy) - B[b, 2] - f >= value[i]:
                    continue
            d, gx, gy = _obstacle(x, y, o, C, V, S, E, L2, N)
            if d - f < value[i]:
                value[i], gradient[i, 0], gradient[i, 1], index[i] = \
                    d - f, gx, gy, o


def _segment_polygon(a, ab, l2, v, n, d0, d1):
    """Exact min over segments a + t ab (t in [0, 1]) of the signed distance
    to a convex polygon (vertices v, outward normals n), and its t.

    Inside, the signed distance is the largest plane value, a maximum of
    affine functions of t: its minimum is at t = 0, 1 or where two of them
    cross. If that minimum is > 0 the segment misses the polygon, and the
    distance is reached at an end (d0, d1: the ends' distances) or at a
    vertex's foot on the segment.
    """
    alpha = a @ n.T - np.einsum("mk,mk->m", v, n)       # n_i.(a - v_i)
    beta = ab @ n.T                                     # n_i.(b - a)
    ii, jj = np.triu_indices(len(v), 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (alpha[:, jj] - alpha[:, ii]) / (beta[:, ii] - beta[:, jj])
    cross = np.where(np.isfinite(cross), np.clip(cross, 0.0, 1.0), 0.0)
    rows, zero, one = np.arange(len(a)), np.zeros(len(a)), np.ones(len(a))
    cand = np.column_stack([zero, one, cross])
    g = np.max(alpha[:, None, :] + cand[..., None] * beta[:, None, :], axis=2)
    best = np.argmin(g, axis=1)
    inside_val, inside_t = g[rows, best], cand[rows, best]
    rel = v[None] - a[:, None, :]                       # (S, m, 2)
    tv = np.clip(np.einsum("smk,sk->sm", rel, ab)
                 / np.where(l2 > 0, l2, 1.0)[:, None], 0.0, 1.0)
    foot = rel - tv[..., None] * ab[:, None, :]
    allv = np.column_stack([d0, d1, np.hypot(foot[..., 0], foot[..., 1])])
    allt = np.column_stack([zero, one, tv])
    k = np.argmin(allv, axis=1)
    inside = inside_val <= 0
    return (np.where(inside, inside_val, allv[rows, k]),
            np.where(inside, inside_t, allt[rows, k]))


# --- checks -----------------------------------------------------------------
def _positive(value, name):
    ok = not isinstance(value, (bool, np.bool_, str))
    try:
        num = float(value)
    except (TypeError, ValueError):
        ok = False
    if not ok or not np.isfinite(num) or num <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return num


def _sequence(items, name, what):
    if items is None:
        return []
    if isinstance(items, (str, bytes, dict)) or not hasattr(items, "__len__"):
        raise ValueError(f"{name} must be a sequence of {what}, got "
                         f"{type(items).__name__}")
    return list(items)


def _numbers(value, name, what):
    try:
        arr = np.asarray(value)
        kind = arr.dtype.kind
        arr = arr.astype(float) if kind in "iuf" else arr
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {what}, got a ragged or "
                         f"non-numeric {type(value).__name__}") from None
    if kind not in "iuf":
        raise ValueError(f"{name}: expected {what} as real numbers, got "
                         f"{value!r}")
    return arr


def _circle(c, name):
    arr = _numbers(c, name, "(cx, cy, radius)")
    if arr.shape != (3,):
        raise ValueError(f"{name}: expected (cx, cy, radius), got shape "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: (cx, cy, radius) must be finite, got "
                         f"{tuple(arr.tolist())}")
    if arr[2] <= 0:
        raise ValueError(f"{name}: radius must be > 0, got {float(arr[2])!r}")
    return arr


def _polygon(p, name):
    v = _numbers(p, name, "vertices [(x, y), ...]")
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"{name}: expected vertices [(x, y), ...] of shape "
                         f"(m, 2), got shape {v.shape}")
    if len(v) < 3:
        raise ValueError(f"{name}: a polygon needs at least 3 vertices, got "
                         f"{len(v)}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: vertex coordinates must be finite, got "
                         f"{v.tolist()}")
    size = np.ptp(v, axis=0).max()
    gap = np.hypot(*(v[:, None, :] - v[None]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(gap <= GEOMETRY_TOL * size, 1))
    if i.size:
        raise ValueError(f"{name}: vertex {j[0]} repeats vertex {i[0]} "
                         f"(give each vertex once, without closing the "
                         f"outline)")
    e = np.roll(v, -1, axis=0) - v
    length = np.hypot(e[:, 0], e[:, 1])
    prev, nxt = np.roll(e, 1, axis=0), e                 # edges at vertex k
    sine = (prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0]) / (
        np.roll(length, 1) * length)
    flat = np.flatnonzero(np.abs(sine) <= GEOMETRY_TOL)
    if flat.size == len(v):
        raise ValueError(f"{name}: all vertices are collinear (zero area)")
    if flat.size:
        raise ValueError(f"{name}: vertex {flat[0]} is collinear with its "
                         f"neighbours (degenerate); drop it")
    if np.any(sine > 0) and np.any(sine < 0):
        left, right = np.flatnonzero(sine > 0)[0], np.flatnonzero(sine < 0)[0]
        raise ValueError(f"{name}: not convex: the outline turns left at "
                         f"vertex {left} and right at vertex {right}")
    turning = np.arctan2(sine * np.roll(length, 1) * length,
                         np.einsum("ij,ij->i", prev, nxt)).sum()
    winds = int(round(abs(turning) / (2 * np.pi)))
    if winds != 1:
        raise ValueError(f"{name}: self-intersecting: the outline winds "
                         f"{winds} times around its interior")
    return v if sine[0] > 0 else np.vstack([v[:1], v[:0:-1]])


def _points(xy):
    P = _numbers(xy, "xy", "points (..., 2)")
    if P.ndim < 1 or P.shape[-1] != 2:
        raise ValueError(f"xy must have shape (..., 2), got shape {P.shape}")
    return np.ascontiguousarray(P.reshape(-1, 2), dtype=float), P.shape[:-1]


def _nodes(q_nodes):
    q = _numbers(q_nodes, "q_nodes", "postures (steps + 1, n)")
    if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] < 2:
        raise ValueError(f"q_nodes must have shape (steps + 1, n) with n >= 2,"
                         f" got shape {q.shape}")
    return q


def _finite(value, name, shape):
    arr = _numbers(value, name, "real numbers")
    if arr.ndim != 1 or (shape is not None and arr.shape != shape):
        want = shape if shape is not None else "(n,)"
        raise ValueError(f"{name} must have shape {want}, got shape "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _position(position, n):
    ok = (isinstance(position, (tuple, list)) and len(position) == 2
          and all(isinstance(k, (int, np.integer))
                  and not isinstance(k, (bool, np.bool_)) for k in position))
    i, j = position if ok else (0, 0)
    if not ok or i == j or not (0 <= i < n and 0 <= j < n):
        raise ValueError(f"position must be two distinct column indices of q "
                         f"in 0..{n - 1}, got {position!r}")
    return i, j
