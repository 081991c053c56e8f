"""Benchmark of the Jacobian and the paper's runs: ``python -m mobman bench``.

Times, in one process and side by side:

* ``kin.jacobian`` (compiled RK4 state-and-sensitivity kernel);
* a forward-sensitivity Jacobian integrated by ``scipy.integrate.solve_ivp``
  (RK45, rtol 1e-8): what one writes with scipy alone;
* forward finite differences over ``solve_ivp`` outputs, with the steps
  ``scipy.optimize.least_squares`` takes by default (sqrt(eps) max(1, |p_i|));

each with its largest deviation from a DOP853 reference (rtol = atol =
1e-12) of the same Jacobian; then the cost of one plan, for RK45 and the
exponential stepper, in units of :func:`reference_jacobian` (a plain
compiled RK4 of the car with the RTR arm and its sensitivities, the
issue's unit), on a polar grid of starts and on seeded random starts
(:func:`random_starts`), with the kernel's share of it
(:func:`plan_benchmark`); one Jacobian of the car with the Panda against
the car with the RTR arm, and the Panda's share of it
(:func:`arm_benchmark`); the nine
runs of the paper and a 50 x 50 convergence atlas of the three algorithms
(:mod:`mobman.atlas`).

``python -m mobman bench --scaling`` prints instead how one Jacobian, one
plan and one atlas scale with the harmonics, the number of starts and the
number of workers (:func:`scaling_report`).
"""

import contextlib
import time
from math import cos, sin

import numba
import numpy as np

from . import compiled_loop, paper, variational
from .algorithms import plan
from .kernel import guarded_cache

__all__ = ["jacobian_benchmark", "plan_benchmark", "runs_benchmark",
           "report", "reference_jacobian", "Reference", "scaling_report",
           "harmonics_scaling", "grid_scaling", "worker_scaling",
           "arm_benchmark", "arm_lines", "random_starts", "controller_changes",
           "PLAN_GRID", "SCALING_GRIDS", "RANDOM_STARTS", "RANDOM_SEED",
           "RANDOM_HEADINGS", "route_lines", "target_lines", "TARGETS",
           "PAPER_HARMONICS"]

#: Configurations at which the Jacobians are timed and compared.
BENCH_POINTS = 8
REFERENCE_TOL = 1e-12
#: Side of the atlas grid timed by the benchmark.
ATLAS_GRID = 50
FD_STEP = float(np.sqrt(np.finfo(float).eps))
#: Start grid (radii x angles, heading 0, the atlas's ranges) of the plan
#: benchmark, per method: RK45 is an order of magnitude dearer.
PLAN_GRID = {"exponential": (6, 6), "RK45": (3, 3)}


@guarded_cache
@numba.njit(cache=True)
def reference_jacobian(c, ac, q0, lam, x, phi, h, q, Y, kq, kY, qs, Ys, u,
                       B, A, C, J):
    """Jacobian (8) of the car with the RTR arm, eq. (31), into `J`.

    The unit of :func:`plan_benchmark`: a plain RK4 of the posture (1) and
    its sensitivities (5) on the grid of ``kin.jacobian`` (basis samples
    `phi` at the nodes and half steps, step `h`), dense loops, the fields
    and the arm written out, every work array given by the caller (q, Y,
    kq (4, n), kY (4, n, m nb), qs, Ys, u, B, A, C), no Python in between.
    c : the car's wheel base; ac : the arm's (l2, l3); lam (m, nb); x (3,).
    """
    n, m, nb = q0.size, lam.shape[0], lam.shape[1]
    ncol = m * nb
    steps = (phi.shape[0] - 1) // 2
    for a in range(n):
        q[a] = q0[a]
        for col in range(ncol):
            Y[a, col] = 0.0
    for k in range(steps):
        for s in range(4):
            if s == 0:
                w, row = 0.0, 2 * k
            elif s < 3:
                w, row = 0.5 * h, 2 * k + 1
            else:
                w, row = h, 2 * k + 2
            prev = s - 1 if s > 0 else 0
            for a in range(n):
                qs[a] = q[a] + w * kq[prev, a]
                for col in range(ncol):
                    Ys[a, col] = Y[a, col] + w * kY[prev, a, col]
            for i in range(m):
                acc = 0.0
                for j in range(nb):
                    acc += lam[i, j] * phi[row, j]
                u[i] = acc
            # kinematic car, eq. (31): B = G(q), A = d(G u)/dq
            s2, c2, s3, c3 = sin(qs[2]), cos(qs[2]), sin(qs[3]), cos(qs[3])
            B[:, :] = 0.0
            B[0, 0] = c2 * c3
            B[1, 0] = s2 * c3
            B[2, 0] = s3 / c[0]
            B[3, 1] = 1.0
            A[:, :] = 0.0
            A[0, 2] = -u[0] * s2 * c3
            A[0, 3] = -u[0] * c2 * s3
            A[1, 2] = u[0] * c2 * c3
            A[1, 3] = -u[0] * s2 * s3
            A[2, 3] = u[0] * c3 / c[0]
            for a in range(n):
                acc = 0.0
                for i in range(m):
                    acc += B[a, i] * u[i]
                kq[s, a] = acc
                for col in range(ncol):
                    acc = 0.0
                    for b in range(n):
                        acc += A[a, b] * Ys[b, col]
                    kY[s, a, col] = acc
                for i in range(m):
                    for j in range(nb):
                        kY[s, a, i * nb + j] += B[a, i] * phi[row, j]
        h6 = h / 6.0
        for a in range(n):
            q[a] += h6 * (kq[0, a] + 2.0 * kq[1, a] + 2.0 * kq[2, a] + kq[3, a])
            for col in range(ncol):
                Y[a, col] += h6 * (kY[0, a, col] + 2.0 * kY[1, a, col]
                                   + 2.0 * kY[2, a, col] + kY[3, a, col])
    # RTR arm, eq. (31): J = [C(T) Y(T), D(T)]
    rho = ac[0] + ac[1] * cos(x[2])
    psi = q[2] + x[0]
    C[:, :] = 0.0
    C[0, 0] = 1.0
    C[1, 1] = 1.0
    C[0, 2] = -rho * sin(psi)
    C[1, 2] = rho * cos(psi)
    for r in range(3):
        for col in range(ncol):
            acc = 0.0
            for a in range(n):
                acc += C[r, a] * Y[a, col]
            J[r, col] = acc
    J[0, ncol] = -rho * sin(psi)
    J[1, ncol] = rho * cos(psi)
    J[2, ncol] = 0.0
    J[0, ncol + 1] = 0.0
    J[1, ncol + 1] = 0.0
    J[2, ncol + 1] = 1.0
    J[0, ncol + 2] = -ac[1] * sin(x[2]) * cos(psi)
    J[1, ncol + 2] = -ac[1] * sin(x[2]) * sin(psi)
    J[2, ncol + 2] = ac[1] * cos(x[2])


class Reference:
    """:func:`reference_jacobian` at the kinematics `kin`, arrays preallocated.

    ``ref(p)`` fills and returns ``ref.J``; only for the paper's car with
    the RTR arm (the model the reference writes out).
    """

    def __init__(self, kin):
        pl, arm = kin.robot.platform, kin.robot.arm
        n, m, nb = pl.n, pl.m, kin.basis.size
        if (n, m, arm.r, arm.p) != (4, 2, 3, 3):
            raise ValueError("the reference is written for the car with the "
                             "RTR arm of eq. (31)")
        self._fixed = (pl.params, arm.params, kin.q0.copy())
        self._grid = kin.kernel_arguments(np.zeros(kin.size))[3:]
        self._m, self._nb, self._nu = m, nb, m * nb
        self.J = np.empty((arm.r, kin.size))
        self._work = (np.empty(n), np.empty((n, m * nb)), np.zeros((4, n)),
                      np.zeros((4, n, m * nb)), np.empty(n),
                      np.empty((n, m * nb)), np.empty(m), np.empty((n, m)),
                      np.empty((n, n)), np.empty((arm.r, n)), self.J)

    def __call__(self, p):
        c, ac, q0 = self._fixed
        lam = p[:self._nu].reshape(self._m, self._nb)
        reference_jacobian(c, ac, q0, lam, p[self._nu:], *self._grid,
                           *self._work)
        return self.J


def _best(fn, args_list, repeat, number):
    """Best time per call over `repeat` rounds of `number` calls."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for i in range(number):
            fn(args_list[i % len(args_list)])
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def bench_configurations(problem=None):
    """A problem's p0 and points along its pinv run (default: the paper's P).

    The run's configurations have controls of order one, where the
    integration is harder than at the nearly still initial configuration.
    """
    problem = paper.problem("P") if problem is None else problem
    kin = problem.kinematics()
    run = plan(problem, algorithm="pinv")
    hist = run.history[kin.names].to_numpy()
    idx = np.linspace(0, len(hist) - 1, BENCH_POINTS - 1).astype(int)
    return kin, [problem.p0.copy()] + [hist[i] for i in idx]


def jacobian_benchmark(repeat=5, number=2000, problem=None):
    """Rows (name, seconds per Jacobian, max deviation from reference), for
    a :class:`mobman.Problem` (default: the paper's P)."""
    kin, points = bench_configurations(problem)
    refs = [variational.jacobian_ivp(kin, p, REFERENCE_TOL, REFERENCE_TOL)
            for p in points]

    def dev(fn):
        return max(np.abs(fn(p) - r).max() for p, r in zip(points, refs))

    def fd(p):
        # least_squares' default: forward steps sqrt(eps) * max(1, |p_i|)
        return variational.jacobian_fd(
            lambda z: variational.output_ivp(kin, z), p, step=FD_STEP,
            central=False, relative=True)

    def ivp(p):
        return variational.jacobian_ivp(kin, p, 1e-8, 1e-10, method="RK45")

    kin.jacobian(points[0])  # compile or load the kernel
    # consecutive calls use different points, so no cached value is reused
    rows = [("mobman kin.jacobian (RK4 kernel, 200 steps)",
             _best(kin.jacobian, points, repeat, number), dev(kin.jacobian)),
            ("solve_ivp sensitivities (RK45, rtol 1e-8)",
             _best(ivp, points, 3, 8), dev(ivp)),
            ("forward differences over solve_ivp (DOP853, rtol 1e-8)",
             _best(fd, points, 3, 8), dev(fd))]
    return rows


def _per_call(fn, items, number):
    """Seconds per call of `fn` over `number` calls cycling through `items`."""
    t0 = time.perf_counter()
    for i in range(number):
        fn(items[i % len(items)])
    return (time.perf_counter() - t0) / number


def arm_benchmark(rounds=7, number=500, problem=None):
    """The Jacobian of car + Panda against car + RTR, and the arm's share.

    One round times, one after the other, `number` Jacobians (8) of the
    Panda on the paper's car (:func:`mobman.your_robot.polar_problem`, or
    `problem`), `number` of the paper's car with the RTR arm (problem P),
    and `number` evaluations of the Panda's task map at t = T (k, k_q and
    k_x of eq. (6) at the final posture of each configuration: the
    pinocchio chain and the mounting, what a Jacobian adds to the
    platform's integration). Each figure is the median over `rounds`
    interleaved rounds, so a busy machine slows all three alike; the
    arm's share is the median of the per-round ratios (the issue's
    target: at most 10 %).

    Returns
    -------
    dict
        ``panda_seconds``, ``rtr_seconds`` (one Jacobian), ``arm_seconds``
        (one evaluation of the arm at T), ``arm_share`` (arm / car + Panda
        Jacobian), ``panda_size``, ``rtr_size`` (coordinates of p).
    """
    from . import your_robot
    rounds = max(int(rounds), 1)
    number = max(int(number), 1)
    if problem is None:
        problem = your_robot.polar_problem(2.0, 0.75 * np.pi, platform="car")
    kin, points = bench_configurations(problem)
    rtr_kin, rtr_points = bench_configurations()
    arm = kin.robot.arm
    r, n, p_arm = arm.r, kin.robot.platform.n, arm.p
    y, C, D = np.empty(r), np.empty((r, n)), np.empty((r, p_arm))
    finals = [(kin.evaluate(p, derivatives=False).q[-1].copy(),
               np.asarray(p[kin.size - p_arm:], dtype=float).copy())
              for p in points]

    def evaluate_arm(qx):   # what a Jacobian spends on the arm at T
        q, x = qx
        if arm.end_point is not None:
            arm.end_point(q, x, arm.params, y, C, D)
        else:
            arm.k(q, x, arm.params, y)
            arm.k_q(q, x, arm.params, C)
            arm.k_x(q, x, arm.params, D)

    kin.jacobian(points[0])
    rtr_kin.jacobian(rtr_points[0])   # compile or load the kernels
    evaluate_arm(finals[0])           # and the arm's compiled chain rule
    times = np.array([(_per_call(kin.jacobian, points, number),
                       _per_call(rtr_kin.jacobian, rtr_points, number),
                       _per_call(evaluate_arm, finals, number))
                      for _ in range(rounds)])
    return {"panda_seconds": float(np.median(times[:, 0])),
            "rtr_seconds": float(np.median(times[:, 1])),
            "arm_seconds": float(np.median(times[:, 2])),
            "arm_share": float(np.median(times[:, 2] / times[:, 0])),
            "panda_size": kin.size, "rtr_size": rtr_kin.size}


def arm_lines(arms):
    """The output block of :func:`arm_benchmark`'s result, as lines."""
    return ["Jacobian of another robot: the Panda (7 joints, URDF through "
            f"pinocchio) on the car, {arms['panda_size']} coordinates, "
            f"against the car with the RTR arm, {arms['rtr_size']}; medians "
            "of interleaved rounds",
            f"car + Panda Jacobian {arms['panda_seconds'] * 1e6:8.1f} µs",
            f"car + RTR Jacobian   {arms['rtr_seconds'] * 1e6:8.1f} µs "
            f"({arms['panda_seconds'] / arms['rtr_seconds']:.2f}x)",
            f"Panda's evaluation at T (k, k_q, k_x) "
            f"{arms['arm_seconds'] * 1e6:.1f} µs: "
            f"{100 * arms['arm_share']:.1f} % of one car + Panda Jacobian "
            "(target <= 10 %)"]


def _units(reference, kin, points, number=100, start=0):
    """CPU seconds per call of the reference, kin.jacobian and bare kernels.

    CPU time of this process (``time.process_time``), so that other
    processes on the machine weigh on the plans and the units alike;
    `number` calls of each at the points from index `start` on, in turn
    (each call at another configuration than the one before).
    """
    k = kin.kernel
    args = [kin.kernel_arguments(p) for p in points]
    calls = {"reference": (reference, points),
             "jacobian": (kin.jacobian, points),
             "sensitivities": (lambda a: k.rk4_sensitivities(*a), args),
             "states": (lambda a: k.rk4_states(*a), args)}
    out = {}
    for name, (fn, items) in calls.items():
        t0 = time.process_time()
        for i in range(start, start + number):
            fn(items[i % len(items)])
        out[name] = (time.process_time() - t0) / number
    return out


#: Calls of each unit timed after every plan of :func:`plan_benchmark`.
UNIT_CALLS = 2


#: Random starts of the plan benchmark: how many, the seed, and the
#: headings (alternating over the starts); radius uniform on the atlas's
#: [1, 8], angle uniform on [0, 2 pi).
RANDOM_STARTS, RANDOM_SEED, RANDOM_HEADINGS = 40, 18, (0.0, np.pi / 2)


def random_starts(n=RANDOM_STARTS, seed=RANDOM_SEED):
    """`n` seeded random starts (radius, angle, heading) of the plan benchmark.

    Radius uniform on [1, 8], angle uniform on [0, 2 pi), the headings of
    :data:`RANDOM_HEADINGS` in turn.
    """
    rng = np.random.default_rng(seed)
    radii = rng.uniform(1.0, 8.0, n)
    angles = rng.uniform(0.0, 2 * np.pi, n)
    return [(float(r), float(a), RANDOM_HEADINGS[i % len(RANDOM_HEADINGS)])
            for i, (r, a) in enumerate(zip(radii, angles))]


def plan_benchmark(grid=None, rounds=3, problem=None, random=RANDOM_STARTS,
                   options=None, compiled=True):
    """Cost of one plan with the atlas's options, in reference Jacobians.

    The plans are those of a problem builder ``problem(radius, angle,
    heading) -> mobman.Problem`` (default :func:`mobman.paper.polar_problem`)
    over a polar grid of starts, heading 0, and (with `random` > 0, for the
    exponential stepper) over `random` seeded random starts
    (:func:`random_starts`); the unit is measured on the paper's car (the
    reference is written for it).

    The unit is one :func:`reference_jacobian` (a plain compiled RK4 of
    the state and its sensitivities, preallocated arrays, called
    directly) at a new configuration, timed side by side with the plans,
    in CPU time: ``UNIT_CALLS`` calls of each unit (``_units``)
    after every plan, averaged over each algorithm's chunk of plans, so
    that a busy machine, or one whose speed drifts within a chunk, slows
    both alike; the cost is the median over `rounds`. The kernel's share is the time of the bare kernel calls
    the plans made (``njev`` with sensitivities, ``nfev`` state-only),
    over the plans' time. `options` are added to the atlas's plan options
    (e.g. ``{"controller": "doubling"}``). With `compiled` the exponential
    plans take the compiled loop (:func:`mobman.compiled_loop.prepare`, as
    an atlas sweep's do), else the Python path.

    Returns
    -------
    list of dict
        One per method of :data:`PLAN_GRID` (``starts`` "grid"), then one
        for the random starts (``starts`` "random"): ``method``,
        ``starts``, ``plans``, ``jacobians`` (cost of a plan in reference
        Jacobians), ``njev``, ``nfev`` (mean per plan), ``kernel_share``,
        ``loop_share`` (the share of the plans' time spent in the compiled
        loop, :func:`mobman.compiled_loop.advance`, its kernel calls
        included; the rest is Python around it; nearly 0 on the Python
        path, where it returns at once),
        ``plan_seconds``, ``reference_seconds``, ``jacobian_seconds`` (one
        ``kin.jacobian``).
    """
    from . import atlas
    grid = PLAN_GRID if grid is None else grid
    build = paper.polar_problem if problem is None else problem
    kin, points = bench_configurations()
    reference = Reference(kin)
    sets = []
    for method, (nr, na) in grid.items():
        radii, angles = atlas.polar_grid(nr, na)
        sets.append((method, "grid",
                     [build(r, a, 0.0) for r in radii for a in angles]))
    if random and "exponential" in grid:
        sets.append(("exponential", "random",
                     [build(*s) for s in random_starts(random)]))
    rows = []
    for method, starts, problems in sets:
        loop = compiled and method == "exponential" and \
            compiled_loop.prepare(problems[0])
        with contextlib.nullcontext() if loop else compiled_loop.python_path():
            rows.append(dict(_plan_cost(method, starts, problems, rounds, kin,
                                        points, reference, options or {}),
                             loop="compiled" if loop else "python"))
    return rows


@contextlib.contextmanager
def _time_in_loop():
    """The CPU seconds spent in :func:`mobman.compiled_loop.advance` (the
    compiled run, with its kernel calls) while inside, as ``spent[0]``.

    :func:`mobman.plan` calls it through the module, so it is timed by
    putting a timing wrapper in its place for the duration (on the Python
    path it returns at once).
    """
    spent = [0.0]
    original = compiled_loop.advance

    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - t0

    compiled_loop.advance = timed
    try:
        yield spent
    finally:
        compiled_loop.advance = original


def _plan_cost(method, starts, problems, rounds, kin, points, reference,
               extra):
    """One row of :func:`plan_benchmark`."""
    from . import atlas
    options = {**atlas.ATLAS_OPTIONS, "method": method, **extra}
    ratios, share, in_loop, seconds, res = [], [], [], [], []
    for _ in range(rounds):
        for alg in paper.ALGORITHMS:     # one chunk: plan, units, plan, ...
            chunk, t, measured = [], 0.0, []
            with _time_in_loop() as spent:
                for i, pr in enumerate(problems):
                    t0 = time.process_time()
                    chunk.append(plan(pr, algorithm=alg, **options))
                    t += time.process_time() - t0
                    # the units after every plan, so that a machine whose
                    # speed drifts within a chunk slows both alike
                    measured.append(_units(reference, kin, points, UNIT_CALLS,
                                           UNIT_CALLS * i))
            units = {k: float(np.mean([u[k] for u in measured]))
                     for k in measured[0]}
            in_loop.append(spent[0] / t)
            t /= len(chunk)
            njev = np.mean([r.njev for r in chunk])
            nfev = np.mean([r.nfev for r in chunk])
            ratios.append(t / units["reference"])
            share.append((njev * units["sensitivities"]
                          + nfev * units["states"]) / t)
            seconds.append((t, units["reference"], units["jacobian"]))
            res += chunk
    # chunks of one algorithm differ in length: the ratio of sums per
    # round, the median over rounds
    per_round = len(paper.ALGORITHMS)
    cost = [sum(s[0] for s in seconds[i:i + per_round])
            / sum(s[1] for s in seconds[i:i + per_round])
            for i in range(0, len(seconds), per_round)]
    k = int(np.argsort(cost)[len(cost) // 2])
    rnd = seconds[k * per_round:(k + 1) * per_round]
    res = res[:len(res) // rounds]
    return {
        "method": method, "starts": starts, "plans": len(res),
        "jacobians": cost[k],
        "njev": np.mean([r.njev for r in res]),
        "nfev": np.mean([r.nfev for r in res]),
        "kernel_share": float(np.median(share)),
        "loop_share": float(np.median(in_loop)),
        "plan_seconds": float(np.mean([s[0] for s in rnd])),
        "reference_seconds": float(np.median([s[1] for s in rnd])),
        "jacobian_seconds": float(np.median([s[2] for s in rnd]))}


def controller_changes(n=ATLAS_GRID, before=None, after=None):
    """Starts of the n x n atlas whose outcome the step controller changes.

    The atlas (:func:`mobman.atlas.sweep`, heading 0, the atlas options) is
    run with the exponential stepper's ``controller="doubling"`` (the
    earlier default) and ``"predictive"`` (the default); `before` and
    `after` may be given as such tables instead (any headings: notebook 08
    passes its 50 x 50 x 3 sweeps). Returns the rows where ``converged`` or
    ``status`` differ: radius, angle, heading, algorithm, per controller
    the status, converged, error and njev (suffixes ``_doubling``,
    ``_predictive``), and ``neighbours_differ``: how many of the start's
    grid neighbours (one radius or one angle step away, the same heading
    and algorithm, in `before`) have the other outcome under the doubling
    controller, that is, whether the start lies on the edge of a band.
    """
    from . import atlas
    radii, angles = atlas.polar_grid(n, n)
    keys = ["radius", "angle", "heading", "algorithm"]
    tables = []
    for table, controller in ((before, "doubling"), (after, "predictive")):
        if table is None:
            table = atlas.sweep(radii, angles, progress=False,
                                controller=controller)
        tables.append(table[keys + ["status", "converged", "error", "njev"]])
    both = tables[0].merge(tables[1], on=keys,
                           suffixes=("_doubling", "_predictive"))
    changed = ((both.status_doubling != both.status_predictive)
               | (both.converged_doubling != both.converged_predictive))
    rows = both[changed].reset_index(drop=True)
    grid = tables[0].set_index(keys).converged
    r_axis = np.unique(tables[0].radius.to_numpy())
    a_axis = np.unique(tables[0].angle.to_numpy())
    differ = []
    for row in rows.itertuples():
        i, j = np.searchsorted(r_axis, row.radius), np.searchsorted(a_axis, row.angle)
        near = [(r_axis[i + d], row.angle) for d in (-1, 1)
                if 0 <= i + d < len(r_axis)]
        near += [(row.radius, a_axis[(j + d) % len(a_axis)]) for d in (-1, 1)]
        differ.append(sum(
            bool(grid.get((r, a, row.heading, row.algorithm),
                          row.converged_doubling) != row.converged_doubling)
            for r, a in near))
    rows["neighbours_differ"] = np.array(differ, dtype=int)
    return rows


def runs_benchmark():
    """(seconds for the nine runs, their table)."""
    paper.run("P", "pinv")
    t0 = time.perf_counter()
    table, _ = paper.run_all()
    return time.perf_counter() - t0, table


def atlas_benchmark(n=ATLAS_GRID):
    """(seconds, table) of an n x n atlas of the three algorithms, heading 0,
    on a process pool over the local cores, without the cache."""
    from . import atlas
    radii, angles = atlas.polar_grid(n, n)
    table = atlas.sweep(radii, angles, progress=False)
    return table.attrs["seconds"], table


def report(repeat=5, number=2000, with_atlas=True):
    """The benchmark as text."""
    rows = jacobian_benchmark(repeat, number)
    base = rows[0][1]
    lines = ["Jacobian at the paper's settings (T = 1, 2 harmonics, 13 "
             f"coordinates), {BENCH_POINTS} configurations; deviation is the "
             "largest |J - J_ref|, J_ref by DOP853 at rtol = atol = 1e-12",
             f"{'method':53s} {'time':>11s} {'ratio':>8s} {'deviation':>10s}"]
    for name, t, d in rows:
        lines.append(f"{name:53s} {t * 1e6:8.1f} µs {t / base:7.1f}x {d:10.1e}")
    plans = plan_benchmark()
    lines += ["", "one plan with the atlas's options (paper.ALGORITHMS from a "
              "polar grid of starts), in reference Jacobians J_rk4 (one "
              "bench.reference_jacobian, a plain compiled RK4 of the state "
              "and its sensitivities, at a new point, CPU time side by "
              f"side: {plans[0]['reference_seconds'] * 1e6:.0f} µs; one "
              "kin.jacobian is "
              f"{plans[0]['jacobian_seconds'] / plans[0]['reference_seconds']:.2f} "
              "J_rk4)",
              f"{'method':12s} {'loop':>8s} {'starts':>6s} {'plans':>5s} "
              f"{'cost':>12s} {'njev':>6s} {'nfev':>6s} {'kernel share':>12s} "
              f"{'in loop':>7s}"]
    grid_cost = {r["method"]: r["jacobians"] for r in plans
                 if r["starts"] == "grid"}
    exp = {"exponential": PLAN_GRID["exponential"]}
    # the same plans on the Python path (the same numbers, bit for bit),
    # and the earlier default controller, on the same grid, for comparison
    plans += plan_benchmark(grid=exp, random=0, compiled=False)
    plans += [dict(row, method="exp/doubling") for row in plan_benchmark(
        grid=exp, random=0, options={"controller": "doubling"})]
    for row in plans:
        ratio = ("" if row["starts"] == "grid" else
                 f"  ({row['jacobians'] / grid_cost[row['method']]:.2f}x the "
                 f"grid's; {RANDOM_STARTS} starts, seed {RANDOM_SEED}, "
                 "radius 1-8, headings 0 and pi/2)")
        if row["starts"] == "grid" and row["method"] == "exponential" \
                and row["loop"] == "python":
            ratio = (f"  ({row['jacobians'] / grid_cost['exponential']:.2f}x "
                     "the compiled loop's)")
        lines.append(f"{row['method']:12s} {row['loop']:>8s} "
                     f"{row['starts']:>6s} {row['plans']:5d} "
                     f"{row['jacobians']:6.1f} J_rk4 {row['njev']:6.1f} "
                     f"{row['nfev']:6.1f} {100 * row['kernel_share']:10.0f} % "
                     f"{100 * row['loop_share']:5.0f} %" + ratio)
    routes = jacobian_routes(harmonics=(PAPER_HARMONICS,), dense=False)
    lines += ["", *route_lines(routes)]
    arms = arm_benchmark()
    lines += ["", *arm_lines(arms)]
    seconds, table = runs_benchmark()
    ok = int(table.converged.sum())
    lines += ["", f"nine paper runs (paper.run_all): {seconds:.2f} s, "
              f"{ok} of 9 converged, {int(table.evaluations.sum())} "
              "Jacobian evaluations"]
    lines.append(obstacle_gradient_line())
    if with_atlas:
        import os
        seconds, table = atlas_benchmark()
        counts = table.groupby("algorithm").converged.mean()
        lines.append(
            f"atlas {ATLAS_GRID} x {ATLAS_GRID} x 3 algorithms ({len(table)} runs, "
            f"exponential stepper, {os.cpu_count()} processes): {seconds:.1f} s; "
            "converged " + ", ".join(f"{a} {100 * c:.1f} %" for a, c in counts.items()))
    lines += ["", *target_lines(plans, routes, arms)]
    return "\n".join(lines)


#: Harmonics of the route line of :func:`report`: the paper's size (13
#: coordinates on the car with the RTR arm).
PAPER_HARMONICS = 2
#: The targets that :func:`report` measures, with the bound each must meet:
#: one plan's cost on the bench grid in J_rk4, the random starts' cost over
#: the grid's, ``kin.jacobian`` on the adjoint route over the forward route
#: at the paper's size, and the Panda's evaluation at T as a share of one
#: car + Panda Jacobian.
TARGETS = {"plan": 15.0, "random": 1.2, "adjoint": 0.6, "arm": 0.10}


def route_lines(routes):
    """The output block of :func:`jacobian_routes` at one size, as lines."""
    row = routes.iloc[0]
    return ["Jacobian by the two routes at the paper's size "
            f"({int(row.harmonics)} harmonics, {int(row.coordinates)} "
            "coordinates; kin.jacobian with route='forward' and 'adjoint', "
            "medians of interleaved rounds)",
            f"forward route (sensitivities (5))  {row.kin_jacobian_us:8.1f} µs",
            f"adjoint route (backward sweep)     {row.kin_adjoint_us:8.1f} µs "
            f"({row.kin_adjoint_over_kin_jacobian:.2f}x; largest relative "
            f"deviation {row.deviation:.1e})"]


def target_lines(plans, routes, arms=None):
    """The measured values of :data:`TARGETS` side by side with their
    bounds, each marked met or not met, as lines.

    `plans` are the rows of :func:`plan_benchmark`: the plan targets read
    the compiled exponential plans on the grid and on the random starts (a
    target whose rows are missing, as with the compiled loop turned off, is
    "not measured"); `routes` is a :func:`jacobian_routes` table whose first
    row is the paper's size; `arms` the result of :func:`arm_benchmark`
    (None: that target not measured). A value is compared unrounded, and
    printed with at least the digits of the line above that shows it.
    """
    def row(starts):
        return next((r for r in plans if r["method"] == "exponential"
                     and r["starts"] == starts and r.get("loop") == "compiled"),
                    None)
    grid, rand = row("grid"), row("random")
    measured = {
        "plan": None if grid is None else grid["jacobians"],
        "random": (None if grid is None or rand is None
                   else rand["jacobians"] / grid["jacobians"]),
        "adjoint": float(routes.kin_adjoint_over_kin_jacobian.iloc[0]),
        "arm": None if arms is None else arms["arm_share"]}
    shown = {"plan": ("one plan on the bench grid", "{:.2f} J_rk4".format,
                      "{:g} J_rk4".format),
             "random": ("random starts over the grid", "{:.2f}x".format,
                        "{:g}x".format),
             "adjoint": ("adjoint route over the forward one", "{:.2f}x".format,
                         "{:g}x".format),
             "arm": ("Panda's evaluation in its Jacobian",
                     lambda v: f"{100 * v:.1f} %", lambda v: f"{100 * v:g} %")}
    lines = ["speed targets (measured above)"]
    for name, bound in TARGETS.items():
        label, show, show_bound = shown[name]
        value = measured[name]
        if value is None:
            why = " (the compiled loop is off)" if name in ("plan", "random") else ""
            verdict, value = "not measured" + why, "-"
        else:
            verdict, value = "met" if value <= bound else "not met", show(value)
        lines.append(f"{label:36s} {value:>11s}, target <= {show_bound(bound)}: "
                     f"{verdict}")
    return lines


# --- the cost curve: python -m mobman bench --scaling -----------------------

#: Harmonics per control of the scaling rows (2 h + 1 coefficients each).
SCALING_HARMONICS = (1, 2, 4, 8, 16)
#: Sides of the square start grids (10^2 to 100^2 starts) of the grid rows.
SCALING_GRIDS = (10, 32, 100)
#: Side of the atlas of the worker rows.
SCALING_ATLAS = 50
#: The grid and worker rows run one algorithm, so that the whole curve takes
#: a minute or two on two cores; every start is one plan, as in the atlas.
SCALING_ALGORITHMS = ("pinv",)


def _best_cpu(fn, items, repeat, number):
    """Best CPU seconds of this process per call over `repeat` rounds."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for i in range(number):
            fn(items[i % len(items)])
        best = min(best, (time.process_time() - t0) / number)
    return best


def harmonics_scaling(harmonics=SCALING_HARMONICS, number=200, repeat=3):
    """One Jacobian and one plan against the number of harmonics.

    CPU time of this process, so that other processes on the machine do
    not weigh on the rows.

    Returns
    -------
    list of dict
        Per h: ``harmonics``, ``size`` (coordinates of p), ``ready``
        (wall seconds to compile or load the kernel), ``jacobian`` (best
        seconds per ``kin.jacobian`` over `repeat` rounds of `number`
        calls at new configurations), ``plan`` (best over `repeat` rounds
        of the seconds per plan of the nine paper runs with the atlas's
        options) and ``njev`` (mean Jacobians per plan).
    """
    from . import atlas
    from .algorithms import plan
    rows = []
    for h in harmonics:
        t0 = time.perf_counter()
        kin = paper.kinematics("P", harmonics=h)
        p0 = paper.initial_configuration(harmonics=h)
        kin.jacobian(p0)
        ready = time.perf_counter() - t0
        rng = np.random.default_rng(2002)
        points = [rng.normal(scale=0.5, size=kin.size) for _ in range(16)]
        jac = _best_cpu(kin.jacobian, points, repeat, number)
        tasks = [(paper.kinematics(s, harmonics=h), a)
                 for s in paper.START_POINTS for a in paper.ALGORITHMS]
        runs = []

        def one(task):
            runs.append(plan(task[0], p0, paper.YD, algorithm=task[1],
                             **atlas.ATLAS_OPTIONS))

        one(tasks[0])                   # anything compiled on first use
        per_plan = _best_cpu(one, tasks, repeat, len(tasks))
        rows.append({"harmonics": h, "size": kin.size, "ready": ready,
                     "jacobian": jac, "plan": per_plan,
                     "njev": float(np.mean([r.njev for r in runs[1:]]))})
    return rows


def _atlas_wall(side, executor, algorithms):
    from . import atlas
    radii, angles = atlas.polar_grid(side, side)
    t0 = time.perf_counter()
    table = atlas.sweep(radii, angles, algorithms=algorithms,
                        executor=executor, progress=False)
    return time.perf_counter() - t0, len(table)


def grid_scaling(sides=SCALING_GRIDS, algorithms=SCALING_ALGORITHMS, workers=2):
    """Wall seconds of an atlas against the number of starts.

    On a pool of `workers` local processes (started anew for each grid,
    included in the time). Rows: ``side``, ``runs``, ``seconds``.
    """
    import concurrent.futures as cf
    rows = []
    for side in sides:
        with cf.ProcessPoolExecutor(workers) as pool:
            seconds, runs = _atlas_wall(side, pool, algorithms)
        rows.append({"side": side, "runs": runs, "seconds": seconds})
    return rows


def worker_scaling(side=SCALING_ATLAS, algorithms=SCALING_ALGORITHMS):
    """Wall seconds of one side x side atlas on 1 and 2 local processes and
    on a Dask LocalCluster of 2 single-threaded worker processes.

    Rows: ``executor``, ``workers``, ``seconds`` (start-up of the pool or
    cluster excluded, the workers' first imports and kernel loads
    included), ``runs``.
    """
    import concurrent.futures as cf
    rows = []
    for n in (1, 2):
        with cf.ProcessPoolExecutor(n) as pool:
            seconds, runs = _atlas_wall(side, pool, algorithms)
        rows.append({"executor": f"{n} local process{'es' if n > 1 else ''}",
                     "workers": n, "seconds": seconds, "runs": runs})
    import logging

    import distributed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster, \
            distributed.Client(cluster) as client:
        seconds, runs = _atlas_wall(side, client.get_executor(), algorithms)
    rows.append({"executor": "Dask LocalCluster, 2 workers", "workers": 2,
                 "seconds": seconds, "runs": runs})
    return rows


def scaling_report(largest=SCALING_GRIDS[-1]):
    """The cost curve as text: harmonics, grid size and workers, one process.

    Parameters
    ----------
    largest : int
        Side of the largest start grid (default 100: 10^2 to 100^2
        starts). A smaller value shortens the run: the grids are those of
        :data:`SCALING_GRIDS` up to it and `largest` itself, the worker
        rows' atlas is ``min(SCALING_ATLAS, largest)`` square, and below
        10 only 1 and 2 harmonics are timed.
    """
    import os
    largest = int(largest)
    if largest < 1:
        raise ValueError(f"--scaling must be a grid side >= 1, got {largest}")
    sides = sorted({s for s in SCALING_GRIDS if s <= largest} | {largest})
    harmonics = SCALING_HARMONICS if largest >= 10 else SCALING_HARMONICS[:2]
    side = min(SCALING_ATLAS, largest)
    algs = ", ".join(SCALING_ALGORITHMS)
    lines = [f"cost curve on {os.cpu_count()} cores (wall and CPU seconds of this "
             "machine, side by side in one process)", "",
             "harmonics: one kin.jacobian (CPU time, best of rounds, new points) "
             "and one plan (the nine paper runs, exponential stepper)",
             f"{'h':>3s} {'size':>5s} {'kernel ready':>12s} {'jacobian':>11s} "
             f"{'per coeff.':>10s} {'plan':>9s} {'njev':>6s}"]
    hrows = harmonics_scaling(harmonics)
    for r in hrows:
        lines.append(f"{r['harmonics']:3d} {r['size']:5d} {r['ready']:10.1f} s "
                     f"{r['jacobian'] * 1e6:8.1f} µs {r['jacobian'] / r['size'] * 1e6:7.2f} µs "
                     f"{r['plan'] * 1e3:6.1f} ms {r['njev']:6.1f}")
    lines += ["", f"grid size: one atlas ({algs}, heading 0) on 2 local processes, "
              "pool start-up included",
              f"{'starts':>10s} {'runs':>6s} {'wall':>9s} {'per run':>10s}"]
    for r in grid_scaling(sides):
        lines.append(f"{r['side']:4d} x {r['side']:<3d} {r['runs']:6d} "
                     f"{r['seconds']:7.1f} s {r['seconds'] / r['runs'] * 1e3:7.2f} ms")
    wrows = worker_scaling(side)
    base = wrows[0]["seconds"]
    lines += ["", f"workers: one {side} x {side} atlas ({algs}); speed-up against one "
              "process, and the ideal linear one",
              f"{'executor':30s} {'wall':>9s} {'speed-up':>9s} {'ideal':>6s} "
              f"{'efficiency':>10s}"]
    for r in wrows:
        speed = base / r["seconds"]
        lines.append(f"{r['executor']:30s} {r['seconds']:7.1f} s {speed:8.2f}x "
                     f"{r['workers']:5d}x {100 * speed / r['workers']:9.0f} %")
    return "\n".join(lines)


def jacobian_routes(harmonics=range(1, 17), repeat=41, number=20, points=8,
                    robot=None, q0=None, dense=True):
    """Cost of one Jacobian (8) by the forward and the adjoint route.

    For each number of harmonics, on the paper's car with the RTR arm from
    start P (r = 3 outputs, n = 4 states, m = 2 controls), or on `robot`
    from `q0`, times side by side, in rounds that interleave the routes
    (the machine may be busy):

    * ``kin_jacobian``: ``kin.jacobian`` on the forward route (today's
      route before the sweep: its Python layer, the check, the kept
      evaluation);
    * ``kin_adjoint``: ``kin.jacobian`` on the adjoint route (the same
      Python layer);
    * ``forward``: ``rk4_sensitivities`` (n x m nb sensitivities (5)
      integrated forward), then C S and D;
    * ``adjoint``: ``rk4_sparse_tape`` (the states, and A and B at the
      model's sparsity pattern at every stage), C = k_q at q(T),
      ``rk4_sparse_costates`` (r x n costates backward, G = C S), then D;
    * ``dense_adjoint``: the same with the dense tape (``rk4_tape``,
      ``rk4_costates``: every entry of A and B kept and multiplied);
    * ``endpoint``: the arm's k_q and k_x at q(T), which all routes call;
    * ``tape`` and ``costates``: the adjoint's two kernel calls alone.

    Parameters
    ----------
    harmonics : iterable of int
        Numbers of harmonics; the coordinates are m (2 H + 1) + p.
    repeat : int
        Rounds; every time is the median over rounds (``time.perf_counter``),
        every ratio the median over rounds of the ratio within the round
        (the two routes timed next to each other, so a load that changes
        between rounds cancels).
    number : int
        Calls per route and round, cycling over `points` seeded random
        configurations (consecutive calls differ, so nothing kept is reused).
    robot : mobman.model.MobileManipulator or None
        None: the paper's robot from start P.
    q0 : array_like or None
        The start of `robot` (None: the origin).
    dense : bool
        Whether to time ``dense_adjoint`` too. False leaves its two kernel
        functions uncompiled (about 2.6 s per number of harmonics on a
        first run; notebook 02 shows only the two ``kin.jacobian`` routes),
        and its columns NaN.

    Returns
    -------
    pandas.DataFrame
        One row per harmonics: ``robot``, ``harmonics``, ``coefficients``
        (m nb), ``coordinates``, the times in µs (``<name>_us``),
        ``adjoint_over_forward``, ``adjoint_over_kin_jacobian``,
        ``kin_adjoint_over_kin_jacobian``, ``dense_adjoint_over_kin_jacobian``
        and ``deviation`` (largest |J_adjoint - J_forward| over
        max |J_forward|, over the points, both through ``kin.jacobian``).
        ``attrs["crossover"]``: the smallest number of harmonics from which
        on ``kin.jacobian`` is faster on the adjoint route
        (``kin_adjoint_over_kin_jacobian`` < 1 there and at every larger
        one timed; None if it never is); ``attrs["crossover_coefficients"]``
        the coefficients m nb there.
    """
    import pandas as pd
    from .errors import check_positive
    from .kinematics import EndogenousKinematics
    repeat = check_positive(repeat, "repeat", integer=True)
    number = check_positive(number, "number", integer=True)
    points = check_positive(points, "points", integer=True)
    rows = []
    for H in harmonics:
        if robot is None:
            base = paper.kinematics("P", harmonics=int(H))
        else:
            start = np.zeros(robot.platform.n) if q0 is None else q0
            base = EndogenousKinematics(robot, start, harmonics=int(H))
        kin_f, kin_a = (EndogenousKinematics(
            base.robot, base.q0, T=base.T, harmonics=int(H), steps=base.steps,
            route=route) for route in ("forward", "adjoint"))
        pl, arm, k = kin_f.robot.platform, kin_f.robot.arm, kin_f.kernel
        nu, r, n, size = pl.m * kin_f.basis.size, arm.r, pl.n, kin_f.size
        rng = np.random.default_rng(18)
        ps = [rng.normal(scale=0.8, size=size) for _ in range(points)]
        # the kernel's arguments at each p: (c, q0, lam, phi, h)
        args = [kin_f.kernel_arguments(p) for p in ps]
        c, q0k, _, phi, h = args[0]
        lams = [a[2] for a in args]

        def forward(i):
            p = ps[i]
            q, S = k.rk4_sensitivities(c, q0k, lams[i], phi, h)
            C, J = np.empty((r, n)), np.empty((r, size))
            arm.k_q(q[-1], p[nu:], arm.params, C)
            arm.k_x(q[-1], p[nu:], arm.params, J[:, nu:])
            np.matmul(C, S, out=J[:, :nu])
            return J

        def adjoint(i):
            p = ps[i]
            q, tape, _ = k.rk4_sparse_tape(c, q0k, lams[i], phi, h)
            C, J = np.empty((1, r, n)), np.empty((r, size))
            arm.k_q(q[-1], p[nu:], arm.params, C[0])
            arm.k_x(q[-1], p[nu:], arm.params, J[:, nu:])
            J[:, :nu] = k.rk4_sparse_costates(tape, phi, h, C)
            return J

        def dense_adjoint(i):
            p = ps[i]
            q, As, Bts = k.rk4_tape(c, q0k, lams[i], phi, h)
            C, J = np.empty((1, r, n)), np.empty((r, size))
            arm.k_q(q[-1], p[nu:], arm.params, C[0])
            arm.k_x(q[-1], p[nu:], arm.params, J[:, nu:])
            J[:, :nu] = k.rk4_costates(As, Bts, phi, h, C)
            return J

        qT = [k.rk4_states(c, q0k, lam, phi, h)[-1] for lam in lams]
        C1 = np.ones((1, r, n))
        tapes = [k.rk4_sparse_tape(c, q0k, lam, phi, h)[1] for lam in lams[:2]]
        C_out, D_out = np.empty((r, n)), np.empty((r, arm.p))

        def endpoint(i):
            arm.k_q(qT[i], ps[i][nu:], arm.params, C_out)
            arm.k_x(qT[i], ps[i][nu:], arm.params, D_out)

        calls = {"kin_jacobian": lambda i: kin_f.jacobian(ps[i]),
                 "kin_adjoint": lambda i: kin_a.jacobian(ps[i]),
                 "forward": forward, "adjoint": adjoint,
                 "dense_adjoint": dense_adjoint, "endpoint": endpoint,
                 "tape": lambda i: k.rk4_sparse_tape(c, q0k, lams[i], phi, h),
                 "costates": lambda i: k.rk4_sparse_costates(
                     tapes[i % 2], phi, h, C1)}
        if not dense:
            del calls["dense_adjoint"]
        deviation = 0.0
        for i in range(points):
            Jf = kin_f.jacobian(ps[i])
            for J in (kin_a.jacobian(ps[i]), adjoint(i)):
                deviation = max(deviation,
                                float(np.abs(J - Jf).max() / np.abs(Jf).max()))
        times = {name: [] for name in calls}
        order = list(calls)
        for rnd in range(repeat):
            # a short round per route, the order rotated every round
            for name in order[rnd % len(order):] + order[:rnd % len(order)]:
                fn = calls[name]
                t0 = time.perf_counter()
                for j in range(number):
                    fn(j % points)
                times[name].append((time.perf_counter() - t0) / number)
        t = {name: np.array(v) for name, v in times.items()}

        t.setdefault("dense_adjoint", np.full(repeat, np.nan))

        def ratio(a, b):
            return float(np.median(t[a] / t[b]))
        rows.append({"robot": kin_f.robot.name, "harmonics": int(H),
                     "coefficients": nu, "coordinates": size,
                     **{f"{name}_us": float(np.median(v)) * 1e6
                        for name, v in t.items()},
                     "adjoint_over_forward": ratio("adjoint", "forward"),
                     "adjoint_over_kin_jacobian":
                         ratio("adjoint", "kin_jacobian"),
                     "kin_adjoint_over_kin_jacobian":
                         ratio("kin_adjoint", "kin_jacobian"),
                     "dense_adjoint_over_kin_jacobian":
                         ratio("dense_adjoint", "kin_jacobian"),
                     "deviation": deviation})
    table = pd.DataFrame(rows)
    faster = (table.kin_adjoint_over_kin_jacobian < 1.0).to_numpy()
    crossover = coefficients = None
    for i in range(len(table)):
        if faster[i:].all():
            crossover = int(table.harmonics.iloc[i])
            coefficients = int(table.coefficients.iloc[i])
            break
    table.attrs["crossover"] = crossover
    table.attrs["crossover_coefficients"] = coefficients
    return table


__all__ += ["jacobian_routes"]


# --- the recorded route timings of notebook 02 -------------------------------

#: Harmonics and timing rounds of the recorded route timings (notebook 02):
#: one kernel per number of harmonics is compiled, about 9 s each (both
#: routes), so a book build reads the record instead of timing them. From 0
#: harmonics (2 coefficients), so that the record bounds the crossover from
#: below as well.
RECORD_HARMONICS = tuple(range(0, 17))
#: Timing options of :func:`record_routes` (those of :func:`jacobian_routes`).
RECORD_OPTIONS = {"repeat": 21, "number": 20, "points": 8, "dense": False}
#: The record's file stem (CSV table and JSON of how it was made).
RECORD_NAME = "jacobian-routes"


def record_paths(folder):
    """(CSV, JSON) paths of the route record in `folder`."""
    from pathlib import Path
    return tuple(Path(folder) / f"{RECORD_NAME}{ext}" for ext in (".csv", ".json"))


def record_routes(folder, harmonics=RECORD_HARMONICS, panda=True,
                  command=None):
    """Time both routes over `harmonics` and write the record to `folder`.

    :func:`jacobian_routes` (options :data:`RECORD_OPTIONS`) on the paper's
    car with the RTR arm and, with `panda`, on the car with the 7-joint
    Panda arm (URDF), one after the other in this process; written as
    ``jacobian-routes.csv`` (both tables, one row per robot and harmonics)
    and ``jacobian-routes.json`` (the crossover, the options, `command`,
    the call that made it, and :func:`mobman.provenance.build_record`:
    commit, date, CPU, BLAS; the lock by its hash, not its path), each
    written atomically. ``python -m mobman bench --record-routes FOLDER``
    calls it; notebook 02 reads it with :func:`recorded_routes`. Returns
    the table.
    """
    import json
    from pathlib import Path

    import pandas as pd

    from .io import write_bytes
    from .provenance import build_record
    harmonics = tuple(int(h) for h in harmonics)
    if not harmonics:
        raise ValueError("harmonics must not be empty")
    folder = Path(folder)
    car = jacobian_routes(harmonics, **RECORD_OPTIONS)
    parts = [car]
    if panda:   # the Panda on the paper's car, as in arm_benchmark
        from .your_robot import robot
        parts.append(jacobian_routes(harmonics, robot=robot("car", extension=False),
                                     **RECORD_OPTIONS))
    table = pd.concat(parts, ignore_index=True).drop(
        columns=["dense_adjoint_us", "dense_adjoint_over_kin_jacobian"])
    provenance = build_record()
    provenance.pop("lock", None)      # a path of this machine
    meta = {"crossover": car.attrs["crossover"],
            "crossover_coefficients": car.attrs["crossover_coefficients"],
            "harmonics": list(harmonics), "options": RECORD_OPTIONS,
            "command": command or (f"mobman.bench.record_routes("
                                   f"{str(folder)!r}, harmonics="
                                   f"{list(harmonics)}, panda={panda})"),
            "provenance": provenance}
    csv, js = record_paths(folder)
    write_bytes(csv, table.to_csv(index=False))
    write_bytes(js, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    table.attrs.update(meta)
    return table


def recorded_routes(folder):
    """The record of :func:`record_routes` in `folder`: the table, with the
    JSON's entries in ``attrs`` (``crossover_coefficients``, ``command``,
    ``provenance`` ...). A missing file is a FileNotFoundError naming the
    command that writes it."""
    import json

    import pandas as pd
    csv, meta = record_paths(folder)
    for path in (csv, meta):
        if not path.is_file():
            raise FileNotFoundError(
                f"no route record at {path}: write it with python -m mobman "
                f"bench --record-routes {folder}")
    table = pd.read_csv(csv)
    table.attrs.update(json.loads(meta.read_text()))
    return table


__all__ += ["record_routes", "recorded_routes", "record_paths", "RECORD_HARMONICS",
            "RECORD_OPTIONS"]


# --- the obstacle cost's gradient (issue 17, item 7) -------------------------

def obstacle_gradient_cost(repeat=21, number=20, points=8, scene=None,
                           weight=10.0):
    """Cost of one gradient of :class:`mobman.costs.Obstacles`, in Jacobians.

    On the paper's car with the RTR arm from start P in
    :func:`mobman.scene.paper_scene`, at `points` seeded random
    configurations: the time of ``cost.gradient(ev, kin)`` (one tape, the
    barrier's node weights, one costate sweep; the evaluation ``ev`` is
    the flow point's, already there) over the time of one Jacobian
    evaluation ``kin.evaluate(p)`` at a new point, in interleaved rounds
    (median over rounds of the ratio within a round), and the integrations
    the gradient counts (``njev``).

    Returns
    -------
    dict
        ``gradient_us``, ``jacobian_us`` (medians), ``ratio`` and
        ``njev_per_gradient``.
    """
    from .costs import Obstacles
    from .errors import check_positive
    from .scene import check_scene
    repeat = check_positive(repeat, "repeat", integer=True)
    number = check_positive(number, "number", integer=True)
    points = check_positive(points, "points", integer=True)
    scene = check_scene(scene, none="paper")
    kin = paper.kinematics("P").session()
    cost = Obstacles(scene, weight)
    rng = np.random.default_rng(17)
    ps = [paper.initial_configuration() + rng.normal(scale=0.5, size=kin.size)
          for _ in range(points)]
    evs = [kin.evaluate(p) for p in ps]
    cost.gradient(evs[0], kin)       # compile / warm
    before = kin.njev
    cost.gradient(evs[0], kin)
    per = kin.njev - before
    tg, tj, ratios = [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for i in range(number):
            cost.gradient(evs[i % points], kin)
        t1 = time.perf_counter()
        for i in range(number):
            kin.forget()
            kin.evaluate(ps[i % points])
        t2 = time.perf_counter()
        tg.append((t1 - t0) / number)
        tj.append((t2 - t1) / number)
        ratios.append(tg[-1] / tj[-1])
    return {"gradient_us": float(np.median(tg)) * 1e6,
            "jacobian_us": float(np.median(tj)) * 1e6,
            "ratio": float(np.median(ratios)), "njev_per_gradient": per}


def obstacle_gradient_line(**options):
    """The bench's line for :func:`obstacle_gradient_cost`."""
    row = obstacle_gradient_cost(**options)
    return (f"obstacle cost gradient (paper_scene, start P, one adjoint "
            f"sweep): {row['gradient_us']:.0f} µs = {row['ratio']:.2f} "
            f"Jacobian evaluations ({row['jacobian_us']:.0f} µs each), "
            f"{row['njev_per_gradient']} integration counted")
