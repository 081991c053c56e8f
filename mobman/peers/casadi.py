"""CasADi and IPOPT on the paper's problem (4), as a CasADi user writes it.

Two transcriptions of the reaching task ||k(q(T), x) - y_d|| <= tol for the
car with the RTR arm of eq. (31):

* **coefficient space** (:func:`coefficient_solver`): the decision variable
  is the paper's p of (2) (13 numbers with 2 harmonics): Fourier coefficients of the controls
  (:class:`mobman.controls.FourierBasis`) and the joints. The platform is
  integrated by the same fixed-step RK4 as mobman's kernel (the same
  ``DEFAULT_STEPS`` grid, the controls sampled at the nodes and half steps)
  written in CasADi symbols, so K(p) is the same function as
  :meth:`mobman.EndogenousKinematics.output` up to round-off. IPOPT
  minimises the energy ||p||^2 of (2) (``"min_energy"``) or the change
  ||p - p0||^2 (``"min_change"``) under the reaching constraint.
* **direct multiple shooting** (:func:`multiple_shooting_solver`):
  piecewise-constant controls on N intervals, the posture at each interval
  end a variable, continuity as constraints, the same RK4 grid inside the
  intervals; IPOPT minimises the integral of |u|^2 plus |x|^2, the norm (2)
  over a larger control space. This is the least-energy reference.

The symbolic set-up (building the expression graph and IPOPT) is done once
per solver and timed apart from the solves; the posture q0 (and p0) are
parameters of the NLP, so one solver serves every start.

Any other robot (a URDF arm on the unicycle, say) has no CasADi model, so
:func:`callback_solver` solves the same coefficient-space NLP with K(p)
and its Jacobian J(p) of eq. (8) taken from mobman's kernel
(:meth:`mobman.EndogenousKinematics.output`, ``.jacobian``) through a
``casadi.Callback`` whose ``get_jacobian`` is J. No second derivatives of K
exist there, so IPOPT runs with a limited-memory (L-BFGS) Hessian
(:data:`CALLBACK_IPOPT_OPTIONS`): about one Jacobian of the kernel and
one or two state-only integrations per IPOPT iteration. Direct multiple
shooting needs the platform's fields in CasADi symbols, so it remains the
car's (:func:`symbolic_model` says whether a problem has them).

Obstacles (a :class:`mobman.Scene`, argument ``scene`` of both symbolic
solvers) become constraints: the footprint's signed distance to every
obstacle, :func:`signed_distance_function` (the function of
:meth:`mobman.Scene.obstacle_distances` written in CasADi symbols), is
>= 0 at every RK4 node t_1, ..., t_N of the kernel's grid (the start
t_0 is the problem's, checked by :meth:`mobman.Scene.check_start`).
mobman measures a motion's clearance along the straight segments between
the nodes (:meth:`mobman.Scene.clearance` with ``segments=True``), and a
segment between two clear nodes can cut an obstacle's corner; so by
default (``segments=True``) each node must clear by the chord allowance
``(L_-^2 + L_+^2) / (8 f)``, ``L_-``, ``L_+`` the lengths of its two segments and f
the footprint's radius. That is enough for the segments: the footprint
overlaps an obstacle C exactly when its centre is within f of some point
c of C, and a segment of length L whose ends are at least f + L^2 / (8 f)
from c stays at least f from c. ``segments=False`` constrains the nodes
only (d >= 0). Without a scene (None, or a scene without obstacles) the
NLPs are today's, expression for expression.
"""

import time

import numpy as np

from .. import paper
from ..controls import FourierBasis
from ..errors import check_choice, check_positive, check_vector
from ..kinematics import DEFAULT_STEPS
from ..scene import check_scene
from ._available import require

__all__ = ["OBJECTIVES", "IPOPT_OPTIONS", "TOL_MARGIN", "SHOOTING_INTERVALS",
           "CALLBACK_IPOPT_OPTIONS", "CALLBACK_NOTE", "symbolic_model",
           "end_point_callback", "callback_solver",
           "end_point_function", "coefficient_solver", "multiple_shooting_solver",
           "signed_distance_function",
           "path_length",
           "shooting_path"]

#: Objectives of the coefficient-space NLP: name -> what it minimises.
OBJECTIVES = {"min_energy": "||p||^2, the energy of (2)",
              "min_change": "||p - p0||^2, the change from the start"}
#: IPOPT options (quiet, exact Hessian, tight constraint satisfaction).
IPOPT_OPTIONS = {"print_level": 0, "tol": 1e-10, "constr_viol_tol": 1e-12,
                 "max_iter": 500, "sb": "yes"}
#: The constraint is ||e|| <= TOL_MARGIN * tol, so that a solution on its
#: boundary also passes the flows' strict test ||e|| < tol.
TOL_MARGIN = 0.999
#: IPOPT options of :func:`callback_solver`: those of the symbolic solver,
#: with a limited-memory (L-BFGS) Hessian of the Lagrangian (the Callback
#: gives K and J, no second derivatives) keeping 30 pairs (IPOPT's default
#: of 6 stalls on the car's problem at tol 1e-10; 30 converges in ~50
#: iterations).
CALLBACK_IPOPT_OPTIONS = {**IPOPT_OPTIONS,
                          "hessian_approximation": "limited-memory",
                          "limited_memory_max_history": 30}
#: What a Callback row's message adds to IPOPT's status.
CALLBACK_NOTE = ("CasADi Callback on mobman's K and J, limited-memory "
                 "Hessian")
#: Intervals of the multiple-shooting transcription (RK4 steps per
#: interval: DEFAULT_STEPS / SHOOTING_INTERVALS).
SHOOTING_INTERVALS = 20


def _car(ca, q, u, length):
    """q' = G(q) u for the kinematic car of eq. (31)."""
    return ca.vertcat(ca.cos(q[2]) * ca.cos(q[3]) * u[0],
                      ca.sin(q[2]) * ca.cos(q[3]) * u[0],
                      ca.sin(q[3]) / length * u[0],
                      u[1])


def _arm(ca, q, x, l2, l3):
    """The RTR arm's k(q, x) of eq. (31)."""
    rho = l2 + l3 * ca.cos(x[2])
    return ca.vertcat(q[0] + rho * ca.cos(q[2] + x[0]),
                      q[1] + rho * ca.sin(q[2] + x[0]),
                      x[1] + l3 * ca.sin(x[2]))


def _rk4_step(ca, length):
    """One RK4 step as a CasADi Function (q, u0, u_half, u1, h) -> q+."""
    q, h = ca.SX.sym("q", 4), ca.SX.sym("h")
    u0, uh, u1 = ca.SX.sym("u0", 2), ca.SX.sym("uh", 2), ca.SX.sym("u1", 2)
    k1 = _car(ca, q, u0, length)
    k2 = _car(ca, q + h / 2 * k1, uh, length)
    k3 = _car(ca, q + h / 2 * k2, uh, length)
    k4 = _car(ca, q + h * k3, u1, length)
    return ca.Function("rk4", [q, u0, uh, u1, h],
                       [q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


class _Solver:
    """An IPOPT solver with its parameters; call it per start."""

    def __init__(self, name, nlpsol, lbx, ubx, lbg, ubg, unpack,
                 setup_seconds):
        self.name, self._solver = name, nlpsol
        self._bounds = dict(lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        self._unpack = unpack
        #: Wall time of the symbolic set-up and IPOPT's construction (s).
        self.setup_seconds = setup_seconds

    def __call__(self, q0, guess, parameters):
        """Solve from posture `q0`; a dict of results (see the builders)."""
        t0 = time.perf_counter()
        sol = self._solver(x0=guess, p=parameters, **self._bounds)
        seconds = time.perf_counter() - t0
        stats = self._solver.stats()
        out = self._unpack(np.asarray(sol["x"]).ravel())
        out.update(ipopt_success=bool(stats["success"]),
                   ipopt_status=str(stats["return_status"]),
                   iterations=int(stats["iter_count"]),
                   jacobians=int(stats.get("n_call_nlp_jac_g", 0)),
                   # integrations: residuals, Jacobians, Hessians
                   evaluations=int(sum(stats.get(f"n_call_nlp_{k}", 0)
                                       for k in ("g", "jac_g", "hess_l"))),
                   seconds=seconds)
        return out


def _constrained(scene):
    """Whether `scene` (checked) adds clearance constraints: it has obstacles."""
    return check_scene(scene, none="no scene") is not None and len(scene) > 0


def signed_distance_function(scene):
    """The footprint's signed distance to each obstacle, in CasADi symbols.

    The function of :meth:`mobman.Scene.obstacle_distances`: for a circle
    (c, r), |xy - c| - r; for a convex polygon, outside it the distance
    to the nearest edge (the minimum over the edges of the distance to
    the segment), inside it the largest of the edges' plane values (minus
    the distance to the nearest edge's line); then minus the footprint's
    radius. ``ca.fmin``/``ca.fmax`` take the minima and maxima, and
    ``ca.if_else`` picks outside or inside (plane value > 0), so the
    result is :meth:`mobman.Scene.signed_distance` obstacle by obstacle
    up to round-off.

    Parameters
    ----------
    scene : mobman.Scene

    Returns
    -------
    casadi.Function
        ``signed_distance(xy)`` of the footprint's centre xy (2,) ->
        (len(scene),), one entry per obstacle in the order of
        ``scene.names``; the scene's signed distance is their minimum.
    """
    ca = require("casadi")
    check_scene(scene)
    xy = ca.SX.sym("xy", 2)
    x, y = xy[0], xy[1]
    out = [ca.sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy)) - r
           for cx, cy, r in scene.circles]
    for outline in scene.polygons:
        v = np.array(outline, float)
        e = np.roll(v, -1, axis=0) - v
        l2 = np.einsum("ij,ij->i", e, e)
        n = np.column_stack([e[:, 1], -e[:, 0]]) / np.sqrt(l2)[:, None]
        plane = dist = None
        for m in range(len(v)):
            rx, ry = x - v[m, 0], y - v[m, 1]
            h = rx * n[m, 0] + ry * n[m, 1]
            t = ca.fmin(ca.fmax((rx * e[m, 0] + ry * e[m, 1]) / l2[m], 0.0),
                        1.0)
            gx, gy = rx - t * e[m, 0], ry - t * e[m, 1]
            d = ca.sqrt(gx * gx + gy * gy)
            plane = h if plane is None else ca.fmax(plane, h)
            dist = d if dist is None else ca.fmin(dist, d)
        out.append(ca.if_else(plane > 0, dist, plane))
    values = ca.vertcat(*out) if out else ca.SX(0, 1)
    return ca.Function("signed_distance", [xy], [values - scene.footprint])


def _clearance_constraints(ca, scene, xy0, xy, segments):
    """Clearance constraints at the nodes `xy` (2, N) of a motion from
    `xy0` (2, 1): one column (obstacles fastest) and its bounds.

    Each entry is an obstacle's signed distance at a node, minus, with
    `segments`, the chord allowance ``(L_-^2 + L_+^2) / (8 f)`` of the node's
    segments (see the module's docstring); each must be >= 0.
    """
    D = signed_distance_function(scene).map(xy.size2())(xy)
    if segments:
        gaps = ca.diff(ca.horzcat(xy0, xy), 1, 1)           # (2, N)
        sq = ca.sum1(gaps * gaps)                           # L_k^2, (1, N)
        nxt = ca.horzcat(sq[:, 1:], ca.DM.zeros(1, 1))
        allowance = (sq + nxt) / (8.0 * scene.footprint)
        D = D - ca.repmat(allowance, D.size1(), 1)
    return ca.vec(D), np.zeros(D.numel()), np.full(D.numel(), np.inf)


def end_point_function(harmonics=2, steps=DEFAULT_STEPS, l2=paper.L2,
                       l3=paper.L3):
    """K(p) of eq. (3) as a CasADi Function ``K(p, q0)`` -> y (3,).

    The controls are the Fourier series (2) of the coefficients in p,
    sampled at the RK4 nodes and half steps; ``steps`` RK4 steps on
    [0, 1] (``mapaccum`` over one step), then the RTR arm of (31).
    """
    ca = require("casadi")
    p, q0, qs, y = _end_point_graph(ca, harmonics, steps, l2, l3)
    return ca.Function("K", [p, q0], [y])


def _end_point_graph(ca, harmonics, steps, l2, l3):
    """Symbols p, q0, the postures qs (4, steps) at the RK4 nodes t_1..t_N
    and the output y = K(p) of :func:`end_point_function`."""
    basis = FourierBasis(1.0, harmonics)
    nb, steps = basis.size, int(check_positive(steps, "steps", integer=True))
    phi = basis.samples(steps)                       # (2 steps + 1, nb)
    p, q0 = ca.MX.sym("p", 2 * nb + 3), ca.MX.sym("q0", 4)
    lam = ca.reshape(p[:2 * nb], nb, 2).T           # (2, nb), row per input
    u = lam @ ca.DM(phi.T)                          # (2, 2 steps + 1)
    run = _rk4_step(ca, 1.0).mapaccum("rk4_grid", steps)
    qs = run(q0, u[:, 0:2 * steps:2], u[:, 1:2 * steps:2],
             u[:, 2:2 * steps + 1:2], 1.0 / steps)
    return p, q0, qs, _arm(ca, qs[:, -1], p[2 * nb:], l2, l3)


def coefficient_solver(objective="min_energy", tol=paper.TOL, harmonics=2,
                       steps=DEFAULT_STEPS, l2=paper.L2, l3=paper.L3,
                       yd=paper.YD, scene=None, segments=True):
    """IPOPT on (4) in the coefficients p of (2), one objective.

    Parameters
    ----------
    objective : {"min_energy", "min_change"}
        See :data:`OBJECTIVES`.
    tol : float
        Reaching tolerance on ||K(p) - y_d|| (the constraint, times
        :data:`TOL_MARGIN`).
    harmonics, steps : int
        Fourier harmonics per control and RK4 steps on [0, 1], as in
        :class:`mobman.EndogenousKinematics`.
    l2, l3, yd :
        The arm of eq. (31) and the goal.
    scene : mobman.Scene, optional
        Obstacles: the footprint's signed distance to each of them
        (:func:`signed_distance_function`) is constrained >= 0 at the
        RK4 nodes t_1, ..., t_N of the kernel's grid (the postures the
        kernel integrates, as functions of p). None (or a scene without
        obstacles): today's NLP, without those constraints.
    segments : bool
        With a scene: each node clears by its chord allowance, so that
        the straight segments between the nodes clear too (see the
        module's docstring); False: the nodes only.

    Returns
    -------
    callable
        ``solve(q0, p0)`` -> dict with ``p`` (the final coefficients),
        ``output`` K(p) as CasADi computes it, ``ipopt_success``,
        ``ipopt_status``, ``iterations`` and ``seconds``; the callable's
        ``setup_seconds`` is the set-up time, ``scene`` the scene.
    """
    ca = require("casadi")
    check_choice(objective, "objective", OBJECTIVES)
    tol = check_positive(tol, "tol")
    yd = check_vector(yd, "yd", 3)
    constrained = _constrained(scene)
    t0 = time.perf_counter()
    K = end_point_function(harmonics, steps, l2, l3)
    n = K.size1_in(0)
    lbg, ubg, name = -np.inf, (TOL_MARGIN * tol) ** 2, f"coefficients_{objective}"
    if not constrained:
        p, q0, p0 = ca.MX.sym("p", n), ca.MX.sym("q0", 4), ca.MX.sym("p0", n)
        y = K(p, q0)
        g = ca.sumsqr(y - ca.DM(yd))
    else:
        p, q0, qs, y = _end_point_graph(ca, harmonics, steps, l2, l3)
        p0 = ca.MX.sym("p0", n)
        clear, lo, hi = _clearance_constraints(ca, scene, q0[:2], qs[:2, :],
                                               bool(segments))
        g = ca.vertcat(ca.sumsqr(y - ca.DM(yd)), clear)
        lbg, ubg = np.r_[lbg, lo], np.r_[ubg, hi]
        name += "_scene"
    f = ca.sumsqr(p) if objective == "min_energy" else ca.sumsqr(p - p0)
    nlp = {"x": p, "p": ca.vertcat(q0, p0), "f": f, "g": g}
    solver = ca.nlpsol(name, "ipopt", nlp,
                       {"expand": True, "print_time": False,
                        "ipopt": IPOPT_OPTIONS})
    output = K
    setup = time.perf_counter() - t0

    def unpack(x):
        return {"p": x}

    inner = _Solver(objective, solver, -np.inf, np.inf, lbg, ubg, unpack,
                    setup)

    def solve(q0_value, p0_value):
        q0_value = check_vector(q0_value, "q0", 4)
        p0_value = check_vector(p0_value, "p0", n)
        out = inner(q0_value, p0_value, np.concatenate([q0_value, p0_value]))
        out["output"] = np.asarray(output(out["p"], q0_value)).ravel()
        return out

    solve.setup_seconds = setup
    solve.objective = objective
    solve.scene = scene
    return solve


def multiple_shooting_solver(intervals=SHOOTING_INTERVALS, tol=paper.TOL,
                             steps=DEFAULT_STEPS, l2=paper.L2, l3=paper.L3,
                             yd=paper.YD, scene=None, segments=True):
    """Direct multiple shooting, piecewise-constant controls, least energy.

    Decision variables: controls U (2, N), postures Q (4, N + 1) at the
    interval ends, the three joints x. Constraints: Q[:, 0] = q0, RK4 continuity
    over each interval (``steps / N`` steps, the kernel's grid), and
    ||k(Q[:, N], x) - y_d|| <= :data:`TOL_MARGIN` tol. Objective: the
    integral of |u|^2 over [0, 1] plus |x|^2, the squared norm (2).

    With a `scene` (:class:`mobman.Scene` with obstacles), the footprint's
    signed distance to each obstacle (:func:`signed_distance_function`)
    is constrained >= 0 at every RK4 node inside every interval: the
    ``steps / N`` nodes integrated from each interval's initial posture,
    the last of them the interval's end (equal to the next posture
    variable by continuity), i.e. at t_1, ..., t_N of the kernel's grid,
    each by its chord allowance with `segments` (as
    :func:`coefficient_solver`). None (or a scene without obstacles):
    today's NLP.

    Returns
    -------
    callable
        ``solve(q0, p0)`` (p0 gives the initial guess: its constant
        controls and joints) -> dict with ``controls`` (2, N), ``postures``
        (N + 1, 4), ``x``, ``energy`` (the integral of |u|^2), ``output``,
        ``ipopt_success``, ``ipopt_status``, ``iterations``, ``seconds``.
    """
    ca = require("casadi")
    n = int(check_positive(intervals, "intervals", integer=True))
    steps = int(check_positive(steps, "steps", integer=True))
    if steps % n:
        raise ValueError(f"steps ({steps}) must be a multiple of intervals "
                         f"({n}) so that the RK4 grid is the kernel's")
    tol = check_positive(tol, "tol")
    yd = check_vector(yd, "yd", 3)
    constrained = _constrained(scene)
    t0 = time.perf_counter()
    sub, h = steps // n, 1.0 / steps
    step = _rk4_step(ca, 1.0)
    q, uk = ca.SX.sym("q", 4), ca.SX.sym("u", 2)
    qe = q
    for _ in range(sub):
        qe = step(qe, uk, uk, uk, h)
    interval = ca.Function("interval", [q, uk], [qe]).map(n)
    U, Q, x = ca.MX.sym("U", 2, n), ca.MX.sym("Q", 4, n + 1), ca.MX.sym("x", 3)
    q0 = ca.MX.sym("q0", 4)
    if not constrained:
        defects = interval(Q[:, :n], U) - Q[:, 1:]
    else:       # every RK4 node of every interval, the last one its end
        qn, nodes = q, []
        for _ in range(sub):
            qn = step(qn, uk, uk, uk, h)
            nodes.append(qn)
        inner_nodes = ca.Function("interval_nodes", [q, uk],
                                  [ca.horzcat(*nodes)]).map(n)
        qs = inner_nodes(Q[:, :n], U)                  # (4, n sub)
        defects = qs[:, sub - 1::sub] - Q[:, 1:]
    y = _arm(ca, Q[:, n], x, l2, l3)
    g = ca.vertcat(Q[:, 0] - q0, ca.vec(defects), ca.sumsqr(y - ca.DM(yd)))
    ng = 4 * (n + 1) + 1
    ubg = np.zeros(ng)
    ubg[-1] = (TOL_MARGIN * tol) ** 2
    lbg = np.zeros(ng)
    lbg[-1] = -np.inf
    name = "multiple_shooting"
    if constrained:
        clear, lo, hi = _clearance_constraints(ca, scene, Q[:2, 0], qs[:2, :],
                                               bool(segments))
        g = ca.vertcat(g, clear)
        lbg, ubg = np.r_[lbg, lo], np.r_[ubg, hi]
        name += "_scene"
    z = ca.vertcat(ca.vec(U), ca.vec(Q), x)
    f = ca.sumsqr(U) / n + ca.sumsqr(x)
    solver = ca.nlpsol(name, "ipopt",
                       {"x": z, "p": q0, "f": f, "g": g},
                       {"expand": True, "print_time": False,
                        "ipopt": IPOPT_OPTIONS})
    output = ca.Function("y", [z], [y])
    simulate = ca.Function("simulate", [q0, U], [interval(q0, U)])
    setup = time.perf_counter() - t0

    def unpack(zv):
        Uv = zv[:2 * n].reshape(n, 2).T
        Qv = zv[2 * n:2 * n + 4 * (n + 1)].reshape(n + 1, 4)
        return {"controls": Uv, "postures": Qv, "x": zv[-3:],
                "energy": float(np.sum(Uv ** 2) / n)}

    inner = _Solver("multiple_shooting", solver, -np.inf, np.inf, lbg, ubg,
                    unpack, setup)

    def solve(q0_value, p0_value):
        q0_value = check_vector(q0_value, "q0", 4)
        p0_value = check_vector(p0_value, "p0")
        nb = _car_basis_size(p0_value)
        # the initial guess: p0's constant controls held, simulated, p0's joints
        U0 = np.repeat(np.array([[p0_value[0]], [p0_value[nb]]]), n, axis=1)
        Q0 = np.asarray(simulate(q0_value, U0))        # (4, n) at the ends
        Q0 = np.column_stack([q0_value, Q0])
        guess = np.concatenate([U0.T.ravel(), Q0.T.ravel(), p0_value[-3:]])
        out = inner(q0_value, guess, q0_value)
        zv = np.concatenate([out["controls"].T.ravel(),
                             out["postures"].ravel(), out["x"]])
        out["output"] = np.asarray(output(zv)).ravel()
        return out

    solve.setup_seconds = setup
    solve.intervals = n
    solve.scene = scene
    return solve


def symbolic_model(problem):
    """Keyword options of the symbolic solvers for `problem`, or None.

    A problem has a CasADi model when it is the paper's: the kinematic car
    of eq. (31) with wheel base 1 carrying the RTR arm as a TaskMap
    (:func:`mobman.model.car_with_rtr_arm`), a position task, T = 1. Then
    the result is ``{"steps", "l2", "l3", "yd"}`` plus ``"harmonics"``
    (the coefficient solver's; multiple shooting and OMPL take the rest).
    Any other robot gets None: :func:`callback_solver` is its route.
    """
    from ..problem import Problem
    from ..tasks import PositionTask
    if not isinstance(problem, Problem):
        raise ValueError("problem must be a mobman.Problem, got "
                         f"{type(problem).__name__}")
    robot = problem.robot
    pl, arm = robot.platform, robot.arm
    if not (pl.name == "kinematic car" and pl.params.size == 1
            and pl.params[0] == 1.0 and robot.chain is None
            and arm.name == "RTR arm" and arm.params.size == 2
            and isinstance(problem.task, PositionTask)
            and problem.T == 1.0):
        return None
    return {"harmonics": problem.harmonics, "steps": problem.steps,
            "l2": float(arm.params[0]), "l3": float(arm.params[1]),
            "yd": np.array(problem.yd, float)}


def end_point_callback(kin, name="K"):
    """mobman's K(p) of eq. (3) as a CasADi Function, J(p) its Jacobian.

    A ``casadi.Callback`` with one input p (kin.size) and one output y
    (kin's r); ``has_jacobian`` is True and ``get_jacobian`` returns a
    second Callback evaluating :meth:`mobman.EndogenousKinematics.jacobian`
    (eq. (8)). Both go through `kin`'s memo: J at the last point where K
    was asked costs one integration with sensitivities, K at the last
    point where J was asked costs nothing. The returned object keeps its
    Jacobian Callback alive (CasADi does not own Python callbacks).
    """
    ca = require("casadi")
    n = kin.size
    r = kin.robot.arm.r

    def as_p(value):
        return np.asarray(value, float).ravel()

    class Jacobian(ca.Callback):
        def __init__(self, jname, opts):
            ca.Callback.__init__(self)
            self.construct(jname, opts)

        def get_n_in(self):
            return 2            # p, and the nominal output (not read)

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1) if i == 0 else ca.Sparsity(r, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(r, n)

        def eval(self, arg):
            return [ca.DM(np.array(kin.jacobian(as_p(arg[0]))))]

    class EndPoint(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.jacobian_callback = None
            self.construct(name, {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(r, 1)

        def eval(self, arg):
            return [ca.DM(kin.output(as_p(arg[0])))]

        def has_jacobian(self):
            return True

        def get_jacobian(self, jname, inames, onames, opts):
            self.jacobian_callback = Jacobian(jname, opts)
            return self.jacobian_callback

    return EndPoint()


def callback_solver(problem, objective="min_energy", tol=paper.TOL):
    """IPOPT on (4) in the coefficients of (2) for any robot, via a Callback.

    The NLP of :func:`coefficient_solver`: minimise ||p||^2
    (``"min_energy"``) or ||p - p0||^2 (``"min_change"``) subject to
    ||K(p) - y_d||^2 <= (:data:`TOL_MARGIN` tol)^2, with K and J from
    mobman's kernel through :func:`end_point_callback` (on a session of
    ``problem.kinematics()``, so its counters are the solver's own). The
    Hessian of the Lagrangian is IPOPT's limited-memory approximation
    (:data:`CALLBACK_IPOPT_OPTIONS`), not exact as in the symbolic
    solvers.

    Parameters
    ----------
    problem : mobman.Problem
        Any robot, start posture and task (y_d is ``problem.yd``).
    objective : {"min_energy", "min_change"}
    tol : float
        Reaching tolerance on ||K(p) - y_d||.

    Returns
    -------
    callable
        ``solve(p0)`` -> dict with ``p``, ``output`` (K(p) by mobman's
        kernel), ``ipopt_success``, ``ipopt_status``, ``iterations``,
        ``seconds``, ``jacobians`` (the kernel's integrations with
        sensitivities, i.e. Jacobians J) and ``evaluations`` (all of the
        kernel's integrations, with and without sensitivities); the
        callable's ``setup_seconds`` is the set-up time, ``note`` is
        :data:`CALLBACK_NOTE`.
    """
    ca = require("casadi")
    from ..problem import Problem
    if not isinstance(problem, Problem):
        raise ValueError("problem must be a mobman.Problem, got "
                         f"{type(problem).__name__}")
    check_choice(objective, "objective", OBJECTIVES)
    tol = check_positive(tol, "tol")
    t0 = time.perf_counter()
    kin = problem.kinematics().session()
    K = end_point_callback(kin)
    n, yd = kin.size, np.array(problem.yd, float)
    p, p0 = ca.MX.sym("p", n), ca.MX.sym("p0", n)
    f = ca.sumsqr(p) if objective == "min_energy" else ca.sumsqr(p - p0)
    nlp = {"x": p, "p": p0, "f": f, "g": ca.sumsqr(K(p) - ca.DM(yd))}
    solver = ca.nlpsol(f"callback_{objective}", "ipopt", nlp,
                       {"print_time": False,
                        "ipopt": CALLBACK_IPOPT_OPTIONS})
    setup = time.perf_counter() - t0
    inner = _Solver(objective, solver, -np.inf, np.inf, -np.inf,
                    (TOL_MARGIN * tol) ** 2, lambda x: {"p": x}, setup)

    def solve(p0_value):
        p0_value = check_vector(p0_value, "p0", n)
        jac0, fun0 = kin.njev, kin.nfev
        out = inner(None, p0_value, p0_value)
        jacobians = kin.njev - jac0
        out.update(jacobians=int(jacobians),
                   evaluations=int(jacobians + kin.nfev - fun0),
                   output=kin.output(out["p"]))
        return out

    solve.setup_seconds = setup
    solve.objective = objective
    solve.note = CALLBACK_NOTE
    solve.callback = K          # CasADi does not keep Python callbacks alive
    return solve


def _car_basis_size(p):
    """Coefficients per control of a p of the car with the RTR arm (2
    controls, 3 joints): (p.size - 3) / 2, an odd number; else ValueError."""
    nb, rest = divmod(p.size - 3, 2)
    if rest or nb < 1 or nb % 2 == 0:
        raise ValueError("p0 must have 2 (2 h + 1) + 3 numbers (the car's two "
                         "controls with h harmonics, the arm's three joints), "
                         f"got {p.size}")
    return nb


def shooting_path(q0, controls):
    """Postures of piecewise-constant `controls` (2, N) on [0, 1].

    Integrated with the kernel's RK4 step; returns (times, postures) with
    one row per step.
    """
    from .ompl import _car_rk4
    controls = check_vector(controls, "controls", ndim=2)
    n = controls.shape[1]
    q = [list(check_vector(q0, "q0", 4))]
    for k in range(n):
        _car_rk4(q[-1], tuple(controls[:, k]), 1.0 / n, keep=q)
    q = np.array(q)
    return np.linspace(0.0, 1.0, len(q)), q


def path_length(q0, controls):
    """Planar length of the platform's path under piecewise-constant controls."""
    q = shooting_path(q0, controls)[1]
    return float(np.sum(np.hypot(*np.diff(q[:, :2], axis=0).T)))
