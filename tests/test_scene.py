"""Scenes: checks, exact signed distances, barrier, node cost, clearance."""

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mobman import paper
from mobman.figures import scene_figure
from mobman.scene import MARGIN, Scene, barrier, check_scene, paper_scene

NAN, INF = float("nan"), float("inf")
SQUARE = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
PENTAGON = [(math.cos(a), math.sin(a)) for a in np.arange(5) * 2 * np.pi / 5]
PENTAGRAM = [PENTAGON[(2 * i) % 5] for i in range(5)]


# --- bad input ----------------------------------------------------------------
BAD = [
    (dict(circles=[(0, 0, -1.0)]), r"^circles\[0\]: radius must be > 0, got -1\.0$"),
    (dict(circles=[(0, 0, 1), (1, 1, 0)]), r"^circles\[1\]: radius must be > 0, got 0\.0$"),
    (dict(circles=[(NAN, 0, 1)]), r"^circles\[0\]: \(cx, cy, radius\) must be finite"),
    (dict(circles=[(0, INF, 1)]), r"^circles\[0\]: \(cx, cy, radius\) must be finite"),
    (dict(circles=[(0, 0, NAN)]), r"^circles\[0\]: \(cx, cy, radius\) must be finite"),
    (dict(circles=[(0, 0)]), r"^circles\[0\]: expected \(cx, cy, radius\), got shape \(2,\)"),
    (dict(circles=[(0, 0, 1, 2)]), r"^circles\[0\]: expected \(cx, cy, radius\), got shape \(4,\)"),
    (dict(circles=[("a", 0, 1)]), r"^circles\[0\]: expected \(cx, cy, radius\) as real"),
    (dict(circles=[(0, 0, 1j)]), r"^circles\[0\]: expected \(cx, cy, radius\) as real"),
    (dict(circles=[(0, 0, 1), [(1, 2), 3]]), r"^circles\[1\]: expected \(cx, cy, radius\)"),
    (dict(circles=5), r"^circles must be a sequence of \(cx, cy, radius\), got int$"),
    (dict(circles="abc"), r"^circles must be a sequence"),
    (dict(polygons=[SQUARE, [(0, 0), (1, 0)]]), r"^polygons\[1\]: a polygon needs at least 3 vertices, got 2$"),
    (dict(polygons=[[(0, 0), (1, 0), (2, 0)]]), r"^polygons\[0\]: all vertices are collinear \(zero area\)$"),
    (dict(polygons=[[(0, 0), (1, 0), (2, 0), (1, 1)]]), r"^polygons\[0\]: vertex 1 is collinear with its neighbours"),
    (dict(polygons=[SQUARE + [(0.0, 0.0)]]), r"^polygons\[0\]: vertex 4 repeats vertex 0 "),
    (dict(polygons=[[(0, 0), (2, 0), (2, 2), (2, 0), (0, 2)]]), r"^polygons\[0\]: vertex 3 repeats vertex 1 "),
    (dict(polygons=[[(0, 0), (2, 0), (2, 2), (1, 1), (0, 2)]]), r"^polygons\[0\]: not convex: the outline turns left at vertex 0 and right at vertex 3$"),
    (dict(polygons=[[(0, 0), (1, 1), (1, 0), (0, 1)]]), r"^polygons\[0\]: not convex"),
    (dict(polygons=[PENTAGRAM]), r"^polygons\[0\]: self-intersecting: the outline winds 2 times"),
    (dict(polygons=[[(0, 0), (1, NAN), (0, 1)]]), r"^polygons\[0\]: vertex coordinates must be finite"),
    (dict(polygons=[[(0, 0), (1, -INF), (0, 1)]]), r"^polygons\[0\]: vertex coordinates must be finite"),
    (dict(polygons=[[0, 1, 2]]), r"^polygons\[0\]: expected vertices \[\(x, y\), \.\.\.\] of shape \(m, 2\), got shape \(3,\)$"),
    (dict(polygons=[[(0, 0, 0), (1, 0, 0), (0, 1, 0)]]), r"^polygons\[0\]: expected vertices .* got shape \(3, 3\)$"),
    (dict(polygons=[[(0, 0), (1, 0, 2), (0, 1)]]), r"^polygons\[0\]: expected vertices \[\(x, y\), \.\.\.\], got a ragged"),
    (dict(polygons=[[(0, 0), ("x", 0), (0, 1)]]), r"^polygons\[0\]: expected vertices .* as real numbers"),
    (dict(polygons=7), r"^polygons must be a sequence of vertex lists"),
    (dict(footprint=0), r"^footprint must be a finite number > 0, got 0$"),
    (dict(footprint=-1.0), r"^footprint must be a finite number > 0, got -1\.0$"),
    (dict(footprint=NAN), r"^footprint must be a finite number > 0, got nan$"),
    (dict(footprint=INF), r"^footprint must be a finite number > 0, got inf$"),
    (dict(footprint="0.5"), r"^footprint must be a finite number > 0"),
    (dict(footprint=True), r"^footprint must be a finite number > 0"),
    (dict(footprint=None), r"^footprint must be a finite number > 0"),
]


@pytest.mark.parametrize("kwargs, match", BAD)
def test_bad_scene_is_one_line_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match) as info:
        Scene(**kwargs)
    assert "\n" not in str(info.value)


SCENE = Scene(circles=[(1.0, 2.0, 0.5)], polygons=[SQUARE], footprint=0.25)
Q = np.zeros((5, 4))
BAD_CALLS = [
    (lambda: SCENE.signed_distance([1.0, 2.0, 3.0]), r"^xy must have shape \(\.\.\., 2\), got shape \(3,\)$"),
    (lambda: SCENE.signed_distance("ab"), r"^xy: expected points"),
    (lambda: SCENE.node_cost(Q, np.ones(4)), r"^weights must have shape \(5,\), got shape \(4,\)$"),
    (lambda: SCENE.node_cost(Q, [1, 1, NAN, 1, 1]), r"^weights must be finite"),
    (lambda: SCENE.node_cost(Q, np.ones(5), position=(0, 4)), r"^position must be two distinct column indices of q in 0\.\.3, got \(0, 4\)$"),
    (lambda: SCENE.node_cost(Q, np.ones(5), position=(1, 1)), r"^position must be two distinct"),
    (lambda: SCENE.node_cost(Q, np.ones(5), position=(0, 1.5)), r"^position must be two distinct"),
    (lambda: SCENE.node_cost(Q, np.ones(5), position=0), r"^position must be two distinct"),
    (lambda: SCENE.node_cost(Q, np.ones(5), position="01"), r"^position must be two distinct"),
    (lambda: SCENE.node_cost(Q, np.ones(5), margin=0.0), r"^margin must be a finite number > 0, got 0\.0$"),
    (lambda: SCENE.node_cost(np.zeros(5), np.ones(5)), r"^q_nodes must have shape \(steps \+ 1, n\) with n >= 2, got shape \(5,\)$"),
    (lambda: SCENE.clearance(np.zeros((5, 1))), r"^q_nodes must have shape"),
    (lambda: SCENE.check_start([0.0, NAN, 0.0]), r"^q0 must be finite"),
    (lambda: SCENE.check_start(np.zeros((2, 2))), r"^q0 must have shape \(n,\), got shape \(2, 2\)$"),
    (lambda: barrier(1.0, margin=-1), r"^margin must be a finite number > 0, got -1$"),
    (lambda: scene_figure(SCENE, [np.zeros(3)]), r"^paths\['path 0'\] must be planar positions of shape \(N, 2\)"),
]


@pytest.mark.parametrize("call, match", BAD_CALLS)
def test_bad_call_is_one_line_value_error(call, match):
    with pytest.raises(ValueError, match=match) as info:
        call()
    assert "\n" not in str(info.value)


def test_scene_is_immutable_data():
    s = Scene(circles=np.array([[1, 2, 0.5]]), polygons=[SQUARE], footprint=0.25)
    with pytest.raises(AttributeError, match="immutable"):
        s.footprint = 1.0
    assert s == SCENE and hash(s) == hash(SCENE)
    assert Scene(**s.as_dict()) == s
    assert eval(repr(s), {"Scene": Scene}) == s
    assert s != Scene(circles=[(1.0, 2.0, 0.5)], polygons=[SQUARE], footprint=0.3)
    assert s.names == ("circles[0]", "polygons[0]") and len(s) == 2
    assert s.describe(0) == "circles[0] (centre (1, 2), radius 0.5)"
    with pytest.raises(ValueError):
        s._polygons[0][0, 0] = 5.0          # stored arrays are read-only


def test_polygon_orientation_is_normalised():
    cw = Scene(polygons=[SQUARE[::-1]], footprint=0.1)
    ccw = Scene(polygons=[[SQUARE[-1]] + SQUARE[:-1]], footprint=0.1)
    # clockwise input: reversed, keeping the first vertex first
    assert cw.polygons[0] == ((0.0, 2.0), (0.0, 0.0), (2.0, 0.0), (2.0, 2.0))
    pts = np.random.default_rng(1).uniform(-1, 3, size=(200, 2))
    np.testing.assert_allclose(cw.signed_distance(pts).value,
                               ccw.signed_distance(pts).value, atol=1e-15)


def test_empty_scene():
    s = Scene()
    d = s.signed_distance(np.zeros((3, 2)))
    assert np.all(d.value == np.inf) and np.all(d.gradient == 0)
    assert np.all(d.obstacle == -1)
    c = s.clearance(np.zeros((4, 3)))
    assert math.isnan(c.value) and c.obstacle == -1 and c.name == ""
    cost = s.node_cost(np.ones((4, 3)), np.ones(4))
    assert cost.value == 0.0 and cost.W.shape == (4, 1, 3) and not cost.W.any()
    assert s.check_start([0.0, 0.0, 0.0]) == np.inf
    assert Scene(circles=None, polygons=None) == s


# --- known answers --------------------------------------------------------------
KNOWN = [  # xy, distance, gradient, obstacle of SCENE (footprint 0.25)
    ((1.9, 3.2), 1.5 - 0.5 - 0.25, (0.6, 0.8), 0),
    ((1.0, 2.0), -0.5 - 0.25, (1.0, 0.0), 0),        # a circle's centre: (1, 0)
    ((1.0, 1.8), -0.3 - 0.25, (0.0, -1.0), 0),
    ((1.0, 0.5), -0.5 - 0.25, (0.0, -1.0), 1),       # inside: nearest edge
    ((1.8, 1.0), -0.2 - 0.25, (1.0, 0.0), 1),
    ((1.0, 0.0), -0.25, (0.0, -1.0), 1),             # on an edge
    ((3.0, 1.0), 1.0 - 0.25, (1.0, 0.0), 1),
    ((3.0, -1.0), math.sqrt(2) - 0.25, (1 / math.sqrt(2), -1 / math.sqrt(2)), 1),
    ((-3.0, -4.0), 5.0 - 0.25, (-0.6, -0.8), 1),     # nearest: vertex (0, 0)
]


@pytest.mark.parametrize("xy, value, gradient, obstacle", KNOWN)
def test_signed_distance_known_answers(xy, value, gradient, obstacle):
    d = SCENE.signed_distance(xy)
    assert d.value.shape == () and d.obstacle == obstacle
    assert d.value == pytest.approx(value, abs=1e-14)
    np.testing.assert_allclose(d.gradient, gradient, atol=1e-14)


def test_triangle_and_ties():
    tri = Scene(polygons=[[(0, 0), (4, 0), (0, 3)]], footprint=1.0)
    # the hypotenuse 3x + 4y = 12 is 12/5 from the origin... seen from (4, 3)
    d = tri.signed_distance([4.0, 3.0])
    assert d.value == pytest.approx(12 / 5 - 1.0, abs=1e-14)
    np.testing.assert_allclose(d.gradient, (0.6, 0.8), atol=1e-14)
    # incircle centre (1, 1): equidistant from the three edges, radius 1
    d = tri.signed_distance([1.0, 1.0])
    assert d.value == pytest.approx(-2.0, abs=1e-14)
    # a square's centre is an exact tie of its four edges: the first one
    d = Scene(polygons=[SQUARE], footprint=1.0).signed_distance([1.0, 1.0])
    np.testing.assert_array_equal(d.gradient, (0.0, -1.0))
    twin = Scene(circles=[(-1, 0, 0.5), (1, 0, 0.5)], footprint=0.1)
    assert twin.signed_distance([0.0, 0.0]).obstacle == 0      # first listed


def test_vectorised_over_any_leading_shape():
    s = paper_scene()
    pts = np.random.default_rng(2).uniform(-5, 5, size=(3, 4, 2))
    d = s.signed_distance(pts)
    assert d.value.shape == (3, 4) and d.gradient.shape == (3, 4, 2)
    for idx in np.ndindex(3, 4):
        one = s.signed_distance(pts[idx])
        assert one.value == d.value[idx] and one.obstacle == d.obstacle[idx]
        np.testing.assert_array_equal(one.gradient, d.gradient[idx])
    values, grads = s.obstacle_distances(pts)
    assert values.shape == (3, 4, 3) and grads.shape == (3, 4, 3, 2)
    np.testing.assert_array_equal(values.min(-1), d.value)
    bad = s.signed_distance([[NAN, 0.0], [0.0, INF]])
    assert np.all(np.isnan(bad.value)) and np.all(bad.obstacle == -1)


def _hull(points):
    """Convex hull (Andrew's monotone chain), counter-clockwise."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out = []
        for p in seq:
            while len(out) > 1 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                    - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]
    return half(pts) + half(pts[::-1])


def test_signed_distance_against_brute_force():
    """Random circles and convex polygons: the distance to a dense sample
    of each outline, signed by matplotlib's point-in-polygon test."""
    from matplotlib.path import Path
    rng = np.random.default_rng(11)
    polygons = [_hull(rng.uniform(-1, 1, (12, 2)) * rng.uniform(0.3, 2, 2) + c)
                for c in rng.uniform(-4, 4, (4, 2))]
    circles = [(*c, r) for c, r in zip(rng.uniform(-4, 4, (3, 2)),
                                       rng.uniform(0.2, 1.5, 3))]
    scene = Scene(circles=circles, polygons=polygons[::2] + [p[::-1] for p in polygons[1::2]],
                  footprint=0.2)
    P = rng.uniform(-6, 6, (600, 2))
    values, _ = scene.obstacle_distances(P)
    s = np.linspace(0, 1, 1001)[:-1]
    assert (values < -scene.footprint).sum() > 30      # points inside too
    for o, v in enumerate(scene.circles + scene.polygons):
        if o < len(circles):
            cx, cy, r = v
            outline = np.column_stack([cx + r * np.cos(2 * np.pi * s),
                                       cy + r * np.sin(2 * np.pi * s)])
            inside = np.hypot(P[:, 0] - cx, P[:, 1] - cy) < r
        else:
            v = np.array(v)
            w = np.roll(v, -1, axis=0)
            outline = np.vstack([a + s[:, None] * (b - a) for a, b in zip(v, w)])
            inside = Path(v).contains_points(P)
        gaps = np.hypot(*np.diff(outline, axis=0).T).max()
        brute = np.min(np.hypot(P[:, None, 0] - outline[None, :, 0],
                                P[:, None, 1] - outline[None, :, 1]), axis=1)
        brute = np.where(inside, -brute, brute) - scene.footprint
        assert np.all(np.abs(values[:, o] - brute) <= gaps), scene.names[o]
    nearest = scene.signed_distance(P)
    np.testing.assert_array_equal(nearest.value, values.min(axis=1))
    np.testing.assert_array_equal(nearest.obstacle, values.argmin(axis=1))


# --- gradients by central differences -------------------------------------------
RICH = Scene(circles=[(0.0, 0.0, 1.0), (3.0, 1.0, 0.4)],
             polygons=[[(1.5, -2.0), (3.5, -2.5), (4.0, -1.0), (2.0, -0.5)],
                       [(-3 + 1.2 * np.cos(a), 2 + 0.8 * np.sin(a))
                        for a in np.linspace(0, 2 * np.pi, 7)[:-1]]],
             footprint=0.3)


def _smooth(scene, P, gap=1e-3):
    """Points at least `gap` from the non-smooth set: the circles' centres,
    the polygons' medial axes and corners, ties between obstacles.
    Computed here from the scene's data, independently of the module."""
    values, _ = scene.obstacle_distances(P)
    top2 = np.sort(values, axis=-1)[..., :2]
    ok = top2[..., 1] - top2[..., 0] > gap
    for cx, cy, _ in scene.circles:
        ok &= np.hypot(P[..., 0] - cx, P[..., 1] - cy) > gap
    for v in scene.polygons:
        v = np.array(v)
        e = np.roll(v, -1, axis=0) - v
        n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(*e.T)[:, None]
        plane = np.einsum("...mk,mk->...m", P[..., None, :] - v, n)
        best2 = np.sort(plane, axis=-1)[..., -2:]
        inside = best2[..., 1] < 0
        ok &= ~inside | (best2[..., 1] - best2[..., 0] > gap)   # medial axis
        ok &= np.abs(best2[..., 1]) > gap                       # the outline
    return ok


def test_gradient_by_central_differences():
    rng = np.random.default_rng(17)
    P = rng.uniform(-5, 5, size=(4000, 2))
    P = P[_smooth(RICH, P)]
    assert len(P) > 3000
    d = RICH.signed_distance(P)
    h = 1e-6
    for k, unit in enumerate(np.eye(2)):
        fd = (RICH.signed_distance(P + h * unit).value
              - RICH.signed_distance(P - h * unit).value) / (2 * h)
        np.testing.assert_allclose(d.gradient[:, k], fd, atol=1e-7)
    # a distance function: its gradient is a unit vector (eikonal)
    np.testing.assert_allclose(np.hypot(*d.gradient.T), 1.0, atol=1e-12)
    inside = d.value < -RICH.footprint
    assert 100 < inside.sum() < len(P) - 100     # both sides are tested


# --- the barrier ------------------------------------------------------------------
def test_barrier_values_and_derivative():
    m = 0.4
    b, db = barrier([m, m + 1.0, INF, 0.0, -m, -100.0], m)
    np.testing.assert_array_equal(b[:3], 0.0)
    np.testing.assert_array_equal(db[:3], 0.0)
    assert b[3] == 1.0 and b[4] == 8.0 and np.isfinite(b[5]) and b[5] > 1e6
    assert db[3] == pytest.approx(-3 / m)
    assert np.isnan(barrier(NAN)[0]) and barrier(0.0)[0] == 1.0   # MARGIN
    assert MARGIN > 0
    d = np.random.default_rng(3).uniform(-2 * m, 2 * m, 500)
    d = d[np.abs(d - m) > 1e-4]
    h = 1e-6
    fd = (barrier(d + h, m)[0] - barrier(d - h, m)[0]) / (2 * h)
    np.testing.assert_allclose(barrier(d, m)[1], fd, rtol=1e-6, atol=1e-9)
    assert np.all(np.diff(barrier(np.sort(d), m)[0]) <= 0)   # non-increasing


def test_barrier_is_c2_at_the_margin():
    m, eps = 0.5, 1e-4
    for side in (-1, 1):
        d = m + side * eps
        b, db = barrier(d, m)
        assert b <= eps ** 3 / m ** 3 * 1.0001 and abs(db) <= 3 * eps ** 2 / m ** 3 * 1.0001
        # b'' = 6 (m - d)_+ / m^3 -> 0 from both sides
        d2 = (barrier(d + 1e-7, m)[1] - barrier(d - 1e-7, m)[1]) / 2e-7
        assert abs(d2) <= 6 * eps / m ** 3 * 1.01
    # inside, b'' is 6 (m - d) / m^3 > 0: the barrier is convex
    d = 0.1
    d2 = (barrier(d + 1e-6, m)[1] - barrier(d - 1e-6, m)[1]) / 2e-6
    assert d2 == pytest.approx(6 * (m - d) / m ** 3, rel=1e-6)


# --- the node cost ----------------------------------------------------------------
def _nodes(rng, steps=30, n=4, position=(0, 1)):
    """A wiggly path through paper_scene()'s three obstacles."""
    t = np.linspace(0, 1, steps + 1)
    x = 5 - 10 * t + 0.2 * rng.normal(size=t.size)
    y = 0.1 + 3 * np.sin(np.pi * t) + 0.2 * rng.normal(size=t.size)
    q = rng.normal(size=(steps + 1, n))
    q[:, position[0]], q[:, position[1]] = x, y
    return q


@pytest.mark.parametrize("position", [(0, 1), (2, 0)])
def test_node_cost_against_central_differences(position):
    s, rng, margin = paper_scene(), np.random.default_rng(16), 0.6
    q = _nodes(rng, position=position)
    w = rng.uniform(0.5, 1.5, len(q)) / len(q)
    cost = s.node_cost(q, w, position=position, margin=margin)
    d = s.signed_distance(q[:, list(position)]).value
    assert cost.value == pytest.approx(float(np.sum(w * barrier(d, margin)[0])))
    assert cost.W.shape == (len(q), 1, q.shape[1])
    np.testing.assert_array_equal(cost.distance, d)
    np.testing.assert_array_equal(cost.per_node, barrier(d, margin)[0])
    others = [c for c in range(q.shape[1]) if c not in position]
    assert not cost.W[:, 0, others].any()
    smooth = _smooth(s, q[:, list(position)])
    active = smooth & (d < margin)
    assert active.sum() >= 5 and (d < 0).sum() >= 3   # some nodes inside
    h = 1e-6
    for k in np.flatnonzero(smooth):
        for c in position:
            qp, qm = q.copy(), q.copy()
            qp[k, c] += h
            qm[k, c] -= h
            fd = (s.node_cost(qp, w, position, margin).value
                  - s.node_cost(qm, w, position, margin).value) / (2 * h)
            assert cost.W[k, 0, c] == pytest.approx(fd, rel=1e-5, abs=1e-10)


def test_node_cost_non_finite_nodes_give_nan():
    q = _nodes(np.random.default_rng(4))
    q[3, 0] = NAN
    cost = paper_scene().node_cost(q, np.ones(len(q)))
    assert math.isnan(cost.value) and np.isnan(cost.W[3, 0, :2]).all()
    assert np.isfinite(np.delete(cost.W, 3, axis=0)).all()


# --- clearance ----------------------------------------------------------------------
CIRCLE = Scene(circles=[(0.0, 0.0, 0.5)], footprint=0.1)
BOX = Scene(polygons=[SQUARE], footprint=0.1)
SEGMENTS = [  # scene, two nodes, clearance over the segment, fraction, xy
    (CIRCLE, [(-2, 1), (2, 1)], 1.0 - 0.6, 0.5, (0, 1)),
    (CIRCLE, [(1, 0), (3, 0)], 1.0 - 0.6, 0.0, (1, 0)),
    (BOX, [(-1, 1), (3, 1)], -1.0 - 0.1, 0.5, (1, 1)),
    (BOX, [(4, 1), (1, 4)], math.sqrt(0.5) - 0.1, 0.5, (2.5, 2.5)),   # a vertex
    (BOX, [(3, 5), (3, -5)], 1.0 - 0.1, None, None),                  # a face
    (BOX, [(-1, 0.5), (1.5, 3)], -0.25 - 0.1, 0.5, (0.25, 1.75)),   # cuts a corner
]


@pytest.mark.parametrize("scene, nodes, value, fraction, xy", SEGMENTS)
def test_clearance_along_segments_known_answers(scene, nodes, value, fraction, xy):
    c = scene.clearance(np.array(nodes, float), segments=True)
    assert c.value == pytest.approx(value, abs=1e-13)
    assert c.node == 0 and c.obstacle == 0 and c.name == scene.names[0]
    if fraction is not None:
        assert c.fraction == pytest.approx(fraction, abs=1e-13)
        np.testing.assert_allclose(c.xy, xy, atol=1e-13)
    # at the nodes only, the segment's interior is not seen
    ends = scene.signed_distance(np.array(nodes, float)).value
    assert scene.clearance(np.array(nodes, float)).value == ends.min()
    assert scene.signed_distance(c.xy).value == pytest.approx(c.value, abs=1e-12)


def test_clearance_segments_against_dense_sampling():
    rng = np.random.default_rng(5)
    q = _nodes(rng, steps=40)
    node = RICH.clearance(q)
    seg = RICH.clearance(q, segments=True)
    d = RICH.signed_distance(q[:, :2])
    assert node.value == d.value.min() and node.node == np.argmin(d.value)
    assert node.fraction == 0.0 and node.obstacle == d.obstacle[node.node]
    s = np.linspace(0, 1, 2001)
    for k in range(len(q) - 1):   # each segment separately, every obstacle
        a, b = q[k, :2], q[k + 1, :2]
        dense, _ = RICH.obstacle_distances(a + s[:, None] * (b - a))
        exact, _ = RICH._segment_distances(a[None], b[None])
        spacing = np.hypot(*(b - a)) / (len(s) - 1)
        assert np.all(exact[0] <= dense.min(0) + 1e-12)
        assert np.all(exact[0] >= dense.min(0) - spacing)
    assert seg.value <= node.value


def test_clearance_non_finite_node():
    q = _nodes(np.random.default_rng(6))
    q[7, 1] = INF
    c = paper_scene().clearance(q)
    assert math.isnan(c.value) and c.node == 7


# --- the start ------------------------------------------------------------------------
def test_check_start_names_the_overlapping_obstacle():
    s = Scene(circles=[(9.0, 9.0, 1.0), (0.3, 0.0, 0.2)],
              polygons=[[(-1, -1), (-0.2, -1), (-0.2, 1), (-1, 1)]], footprint=0.5)
    with pytest.raises(ValueError, match=r"^circles\[1\] \(centre \(0\.3, 0\), "
                       r"radius 0\.2\) overlaps the start footprint \(radius 0\.5 "
                       r"at \(0, 0\)\): signed distance -0\.4 < 0 \(and 1 more\)$"):
        s.check_start([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^polygons\[0\] .* -0\.3 < 0$"):
        Scene(polygons=s.polygons, footprint=0.5).check_start([0.0, 0.0])
    # position: the planar position in other columns of q
    with pytest.raises(ValueError, match=r"^circles\[1\]"):
        s.check_start([7.0, 0.0, 0.0], position=(1, 2))
    touching = Scene(circles=[(1.0, 0.0, 0.5)], footprint=0.5)
    assert touching.check_start([0.0, 0.0]) == 0.0


# --- the paper's scene ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def plain_clearances(paper_runs):
    _, results = paper_runs
    s = paper_scene()
    return {key: [s.clearance(r.trajectory[["q1", "q2"]].to_numpy(),
                              segments=seg) for seg in (False, True)]
            for key, r in results.items()}


def test_paper_scene_blocks_the_plain_flows(plain_clearances):
    for start in paper.START_POINTS:
        for algorithm in ("pinv", "extended"):
            nodes, segments = plain_clearances[start, algorithm]
            assert nodes.value < -0.3, (start, algorithm, nodes)
            assert segments.value <= nodes.value
            assert segments.name == nodes.name
    # each start's paths run into the obstacle across them
    assert {plain_clearances[s, "pinv"][0].name for s in "PQR"} == {
        "circles[0]", "polygons[0]", "polygons[1]"}


def test_paper_scene_leaves_starts_and_goal_free(paper_runs):
    s = paper_scene()
    assert 2 <= len(s) <= 4
    for start in paper.START_POINTS:
        assert s.check_start(paper.start_posture(start)) > 0
    # the arm reaches at most l2 + l3 from the platform: the platform
    # ends within that of y_d's projection, where there are no obstacles
    reach = paper.L2 + paper.L3
    r, a = np.meshgrid(np.linspace(0, reach, 21), np.linspace(0, 2 * np.pi, 73))
    disc = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
    assert s.signed_distance(disc).value.min() > 0
    _, results = paper_runs
    for r in results.values():
        end = r.trajectory[["q1", "q2"]].to_numpy()[-1]
        assert s.signed_distance(end).value > 0


# --- the figure ----------------------------------------------------------------------------
def test_scene_figure_draws_obstacles_paths_and_closest_approach():
    s = paper_scene()
    path = np.column_stack([np.linspace(5, -1, 61), np.full(61, 0.05)])
    fig = scene_figure(s, {"through P": path, "far": path + [0, 3.5]})
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.texts]
    for name in s.names:
        assert name in texts
    for xy in (path, path + [0, 3.5]):
        c = s.clearance(xy, segments=True)
        assert f"clearance {c.value:.2f}\n({c.name})" in texts
    lines = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_array_equal(lines["through P"].get_xydata(), path)
    FigureCanvasAgg(fig).draw()          # renders
    # paths with the same closest approach share one label
    fig = scene_figure(s, [path, path + [0.01, 0.0], path + [0, 3.5]])
    labels = [t.get_text() for t in fig.axes[0].texts
              if t.get_text().startswith("clearance")]
    assert len(labels) == 2
    fig2 = Figure()
    ax2 = fig2.add_subplot()
    assert scene_figure(Scene(), [path], ax=ax2) is fig2
    assert not any(t.get_text().startswith("clearance") for t in ax2.texts)


# --- documentation ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["mobman.scene", "mobman.figures.scene"])
def test_doctests_and_docstrings(name):
    import doctest
    import importlib
    import inspect
    module = importlib.import_module(name)
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert failures == 0 and (tried > 0 or name.startswith("mobman.figures"))
    assert module.__doc__
    for attr in module.__all__:
        obj = getattr(module, attr)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert obj.__doc__, f"{name}.{attr} has no docstring"


def test_scene_panels_draws_one_panel_per_entry_and_one_legend():
    from mobman.figures import scene_panels
    s = paper_scene()
    path = np.column_stack([np.linspace(5, 0, 50), np.zeros(50)])
    fig = scene_panels(s, {"P": {"a": path, "b": path + [0, 1]},
                           "Q": {"a": path[:, ::-1], "b": path[:, ::-1] + [1, 0]}})
    assert len(fig.axes) == 2 and [a.get_title() for a in fig.axes] == ["P", "Q"]
    assert all(a.get_legend() is None for a in fig.axes) and len(fig.legends) == 1
    with pytest.raises(ValueError, match="^panels must be a non-empty dict"):
        scene_panels(s, {})


@pytest.mark.parametrize("ncols", [0, 1.5, True, "2"])
def test_scene_panels_rejects_a_bad_ncols(ncols):
    from mobman.figures import scene_panels
    path = np.column_stack([np.linspace(5, 0, 50), np.zeros(50)])
    with pytest.raises(ValueError, match="^ncols must be an integer >= 1, got"):
        scene_panels(paper_scene(), {"P": {"a": path}}, ncols=ncols)


def test_scene_panels_puts_the_legend_in_the_empty_cell_and_scales_its_labels():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from mobman.figures import scene_panels
    from mobman.figures.scene import PANEL_FONT_SIZE
    s = paper_scene()
    path = np.column_stack([np.linspace(5, 0, 50), np.zeros(50)])
    fig = scene_panels(s, {t: {"a": path, "b": path + [0, 1]} for t in "PQR"})
    FigureCanvasAgg(fig).draw()
    assert tuple(fig.get_size_inches()) == (2 * 4.4, 2 * 3.9)      # two rows of two
    panels, cell = fig.axes[:3], fig.axes[3]
    assert [a.get_title() for a in panels] == ["P", "Q", "R"] and not fig.legends
    assert not cell.axison and cell.get_legend() is not None
    assert [t.get_text() for t in cell.get_legend().get_texts()][:3] == ["obstacle", "a", "b"]
    names = [t for t in panels[0].texts if t.get_text() == "circles[0]"]
    assert names and names[0].get_fontsize() == pytest.approx(PANEL_FONT_SIZE * 0.694, rel=1e-2)


def _label_boxes(fig, marks=False):
    """(axes box, clearance label boxes[, cross boxes]) per axes of a
    laid-out `fig`."""
    from mobman.figures.scene import LABEL_GID, MARK_GID
    fig.draw_without_rendering()
    return [(ax.get_window_extent(),
             [t.get_window_extent() for t in ax.texts if t.get_gid() == LABEL_GID])
            + ((([m.get_window_extent() for m in ax.lines if m.get_gid() == MARK_GID]),)
               if marks else ())
            for ax in fig.axes]


def _apart_and_inside(frame, boxes, marks=()):
    return (all(not a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
            and not any(a.overlaps(m) for a in boxes for m in marks)
            and all(frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0
                    and b.y1 <= frame.y1 for b in boxes))


def test_clearance_labels_keep_apart_and_inside_their_axes():
    from mobman.figures import scene_panels, separate_labels
    # two paths pass over one circle a little apart: two closest approaches
    # farther apart than the footprint, two labels set off upwards, side
    # by side
    s = Scene(circles=[(0.0, 0.0, 1.0)], footprint=0.2)
    x = np.linspace(-3.0, 3.0, 61)
    paths = {"a": np.column_stack([x, 1.35 + 0.3 * (x + 0.4) ** 2]),
             "b": np.column_stack([x, 1.35 + 0.3 * (x - 0.4) ** 2])}
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    scene_figure(s, paths, ax=fig.add_subplot(), legend=False)   # axes of one's own
    ((frame, boxes),) = _label_boxes(fig)
    assert len(boxes) == 2 and boxes[0].overlaps(boxes[1])       # the case
    assert separate_labels(fig) >= 1
    ((frame, boxes, marks),) = _label_boxes(fig, marks=True)
    assert len(boxes) == 2 and len(marks) == 2
    assert _apart_and_inside(frame, boxes, marks)        # off the crosses too
    # one path above the other: the first label, on its own side, would
    # cover the second path's cross
    stacked = {"a": np.column_stack([x, 1.35 + 0.3 * x ** 2]),
               "b": np.column_stack([x, 1.85 + 0.3 * x ** 2])}
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    scene_figure(s, stacked, ax=fig.add_subplot(), legend=False)
    ((frame, boxes, marks),) = _label_boxes(fig, marks=True)
    assert len(boxes) == 2 and boxes[0].overlaps(marks[1])      # the case
    separate_labels(fig)
    ((frame, boxes, marks),) = _label_boxes(fig, marks=True)
    assert _apart_and_inside(frame, boxes, marks)
    # a figure of scene_figure's own, and scene_panels, separate them
    for fig in (scene_figure(s, paths), scene_panels(s, {"P": paths, "Q": paths})):
        laid = [(f, b, m) for f, b, m in _label_boxes(fig, marks=True) if b]
        assert laid and all(_apart_and_inside(f, b, m) for f, b, m in laid)


def _one_label(mark_size):
    """Axes with one clearance label at (0, 0), set off to the right, and a
    mark of `mark_size` points at that point."""
    from mobman.figures.scene import LABEL_GID, _offset
    fig = Figure(figsize=(4.0, 4.0), dpi=100)
    ax = fig.add_subplot(xlim=(-10.0, 10.0), ylim=(-10.0, 10.0))
    ax.plot([0.0], [0.0], "s", ms=mark_size)
    label = ax.annotate("clearance 0.10\n(circles[0])", (0.0, 0.0),
                        xytext=(0.0, 0.0), textcoords="offset points", fontsize="x-small",
                        gid=LABEL_GID)
    _offset(label, np.array([1.0, 0.0]))
    return fig, ax, label


def test_a_label_with_no_free_place_nearby_goes_farther_with_a_leader():
    from mobman.figures import separate_labels
    from mobman.figures.scene import LABEL_OFFSET, LEADER_GID
    leaders = lambda ax: [t for t in ax.texts if t.get_gid() == LEADER_GID]
    # a mark of half-size 26 pt covers every place at 16 pt; at 32 pt the
    # label's own side is free
    fig, ax, label = _one_label(52.0)
    assert separate_labels(fig) == 0     # its own side, farther: not moved
    fig.draw_without_rendering()
    assert np.allclose(label.xyann, (2 * LABEL_OFFSET, 0.0))
    assert not label.get_window_extent().overlaps(ax.lines[0].get_window_extent())
    assert len(leaders(ax)) == 1 and leaders(ax)[0].xy == label.xy
    assert not leaders(ax)[0].get_in_layout()    # the layout stays the one placed in
    separate_labels(fig)                          # again: still one leader
    assert len(leaders(ax)) == 1
    # with a small mark the label stays at its own side, with no leader
    fig, ax, label = _one_label(6.0)
    assert separate_labels(fig) == 0
    assert np.allclose(label.xyann, (LABEL_OFFSET, 0.0)) and not leaders(ax)
    # a label set off by nothing takes _label's default side, below
    label.xyann = (0.0, 0.0)
    separate_labels(fig)
    assert np.allclose(label.xyann, (0.0, -LABEL_OFFSET))


def test_a_leader_line_keeps_off_other_marks(monkeypatch):
    # boxed in as above, the label's own side at 32 pt is free, but its
    # leader would cross a small mark between the big one's edge and the
    # label: the label takes the mirrored side instead; priced at nothing,
    # the leader would cross it
    from mobman.figures import scene as sc
    for cost, side in ((sc.LEADER_COST, -1.0), (0.0, 1.0)):
        monkeypatch.setattr(sc, "LEADER_COST", cost)
        fig, ax, label = _one_label(52.0)
        ax.plot([2.0], [0.0], "o", ms=6.0)
        sc.separate_labels(fig)
        assert np.allclose(label.xyann, (side * 2 * sc.LABEL_OFFSET, 0.0))


def test_labels_are_placed_in_the_order_that_keeps_them_nearest():
    # label 0 drawn first takes its first place, the only near place of
    # label 1, which must then go twice as far; the other order leaves
    # both near
    from matplotlib.transforms import Bbox
    from mobman.figures.scene import _arrange
    box = lambda x: Bbox([[x, 0.0], [x + 1.0, 1.0]])
    boxes = [[box(0.0), box(5.0)], [box(0.5), box(10.0)]]
    alone = [[0.0, 0.0], [0.0, 0.0]]
    tries = [[np.array([1.0, 0.0]), np.array([0.0, 1.0])],
             [np.array([1.0, 0.0]), np.array([2.0, 0.0])]]
    assert _arrange((0, 1), boxes, alone, tries) == (0.0, 3.0, [0, 1])
    assert _arrange((1, 0), boxes, alone, tries) == (0.0, 2.0, [1, 0])


def test_chapter_13_panel_p_labels_cover_no_mark(monkeypatch):
    # Fig. 13.1's panel P: the two labels crowd each other below the circle;
    # in the order drawn the black one covered the green cross (or, moved
    # off it, pushed the green label across the name "circles[0]"); every
    # order tried, both labels are clear of every mark, name and each other
    from mobman import obstacles_report as report
    from mobman.figures import scene as sc
    runs = report.scene_runs(paper_scene(), starts=("P",), method="exponential")
    paths = {"P": {r: res.trajectory[["q1", "q2"]].to_numpy()
                   for (_, r), (res, _) in runs.items()}}

    def clear(fig):
        ((frame, boxes, marks),) = _label_boxes(fig, marks=True)[:1]
        ax = fig.axes[0]
        names = [t.get_window_extent() for t in ax.texts if t.get_gid() == sc.NAME_GID]
        points = [m.get_window_extent() for m in ax.lines if len(m.get_xdata()) == 1]
        return len(boxes) == 2 and _apart_and_inside(frame, boxes, [*names, *points])

    assert clear(sc.scene_panels(paper_scene(), paths))
    monkeypatch.setattr(sc, "MAX_PERMUTED", 0)            # the order drawn only
    assert not clear(sc.scene_panels(paper_scene(), paths))


def test_swept_footprint_has_add_patch_s_limits_and_pixels():
    # _add_swept skips add_patch's Bezier extrema; the data limits must be
    # those add_patch gives, and so the autoscaled view and the pixels
    from matplotlib.patches import PathPatch
    from mobman.figures.scene import _add_swept, _swept
    t = np.linspace(0.0, 3.0, 40)
    xy = np.column_stack([4.0 * np.cos(t), 2.5 * np.sin(t) - 1.0])
    path = _swept(xy, 0.35)
    images, limits = [], []
    for add in (lambda ax: ax.add_patch(PathPatch(path, fc="C0", alpha=0.3)),
                lambda ax: _add_swept(ax, path, fc="C0", alpha=0.3)):
        fig = Figure(figsize=(3.0, 2.0), dpi=50)
        ax = fig.add_subplot()
        patch = add(ax)
        assert patch in ax.patches
        ax.autoscale_view()                  # the view from the data limits
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        limits.append((ax.dataLim.bounds, ax.get_xlim(), ax.get_ylim(),
                       patch.get_clip_box().bounds))
        images.append(np.asarray(canvas.buffer_rgba()).copy())
        ax.relim()          # relim counts it too
        limits.append((ax.dataLim.bounds,))
    assert limits[0] == limits[2] and limits[1] == limits[3]
    assert limits[1][0][2] > 8.0             # the band's width, not (0, 0, 1, 1)
    assert np.array_equal(images[0], images[1])
    blue = images[0][..., 2].astype(int) - images[0][..., 0]
    assert (blue > 20).sum() > 500           # the band is drawn, in view


# --- check_scene: the one check of a scene argument -------------------------

@pytest.mark.parametrize("none, expected", [("no scene", None), ("paper", paper_scene())])
def test_check_scene_none(none, expected):
    assert check_scene(None, none=none) == expected


def test_check_scene_returns_the_scene_and_reads_its_dict():
    s = paper_scene()
    assert check_scene(s) is s
    assert check_scene(s.as_dict(), dicts=True) == s


@pytest.mark.parametrize("kwargs, message", [
    (dict(), r"^scene must be a mobman.Scene, got NoneType$"),
    (dict(none="no scene"), r"^scene must be a mobman.Scene or None, got str$"),
    (dict(none="paper"), r"^scene must be a mobman.Scene or None \(the paper's scene\), got str$"),
    (dict(none="paper", dicts=True),
     r"^scene must be a mobman.Scene, its as_dict\(\) or None \(the paper's scene\), got str$"),
    (dict(name="problem.scene"), r"^problem.scene must be a mobman.Scene, got str$"),
])
def test_check_scene_messages(kwargs, message):
    bad = None if not kwargs else "paper"
    with pytest.raises(ValueError, match=message):
        check_scene(bad, **kwargs)


def test_check_scene_rejects_a_dict_unless_asked():
    with pytest.raises(ValueError, match=r"got dict$"):
        check_scene(paper_scene().as_dict())


def test_check_scene_checks_its_own_option():
    with pytest.raises(ValueError, match=r"^none must be one of 'error', 'no scene', 'paper', got 'none'$"):
        check_scene(None, none="none")


def test_check_scene_names_a_bad_key_of_a_scene_dict():
    bad = dict(paper_scene().as_dict(), walls=[])
    with pytest.raises(ValueError, match=r"^scene: a dict of Scene's arguments \(as_dict\(\)\) was expected: .*walls"):
        check_scene(bad, dicts=True)


@pytest.mark.parametrize("draw", ["scene_figure", "scene_panels", "draw_scene"])
@pytest.mark.parametrize("scene", [None, "paper"])
def test_the_scene_figures_check_their_scene(draw, scene):
    import mobman.figures as figures
    path = np.column_stack([np.linspace(5, 0, 50), np.zeros(50)])
    args = {"scene_figure": (scene, {"a": path}), "scene_panels": (scene, {"P": {"a": path}}),
            "draw_scene": (Figure().add_subplot(), scene, path)}[draw]
    with pytest.raises(ValueError, match=r"^scene must be a mobman.Scene, got "):
        getattr(figures, draw)(*args)


def test_scene_runs_take_a_scene_s_dict_like_the_atlas():
    from mobman.obstacles_report import scene_runs
    runs = scene_runs(paper_scene().as_dict(), starts=("P",), runs=("pinv",))
    assert runs["P", "pinv"][0].scene == paper_scene()
    with pytest.raises(ValueError, match=r"^scene must be a mobman.Scene, its as_dict\(\) or None"):
        scene_runs("paper", starts=("P",), runs=("pinv",))
