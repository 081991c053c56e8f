"""Benchmark of the Jacobian and the paper's runs: ``python -m mobman bench``.

Times, in one process and side by side:

* ``kin.jacobian`` (compiled RK4 state-and-sensitivity kernel);
* a forward-sensitivity Jacobian integrated by ``scipy.integrate.solve_ivp``
  (RK45, rtol 1e-8): what one writes with scipy alone;
* forward finite differences over ``solve_ivp`` outputs, with the steps
  ``scipy.optimize.least_squares`` takes by default (sqrt(eps) max(1, |p_i|));

each with its largest deviation from a DOP853 reference (rtol = atol =
1e-12) of the same Jacobian; then the cost of one plan in reference
Jacobians with the kernel's share of it (:func:`plan_benchmark`), the nine
runs of the paper and a 50 x 50 convergence atlas of the three algorithms
(:mod:`mobman.atlas`).
"""

import time

import numpy as np

from . import paper, variational

__all__ = ["jacobian_benchmark", "plan_benchmark", "runs_benchmark",
           "report"]

#: Configurations at which the Jacobians are timed and compared.
BENCH_POINTS = 8
REFERENCE_TOL = 1e-12
#: Side of the atlas grid timed by the benchmark.
ATLAS_GRID = 50
FD_STEP = float(np.sqrt(np.finfo(float).eps))
#: Start grid (radii x angles, heading 0, the atlas's ranges) of the plan
#: benchmark, per method: RK45 is an order of magnitude dearer.
PLAN_GRID = {"exponential": (6, 6), "RK45": (3, 3)}


def _best(fn, args_list, repeat, number):
    """Best time per call over `repeat` rounds of `number` calls."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for i in range(number):
            fn(args_list[i % len(args_list)])
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def bench_configurations():
    """The paper's initial configuration and points along the P run.

    The run's configurations have controls of order one, where the
    integration is harder than at the nearly still initial configuration.
    """
    kin = paper.kinematics("P")
    run = paper.run("P", "pinv")
    hist = run.history[kin.names].to_numpy()
    idx = np.linspace(0, len(hist) - 1, BENCH_POINTS - 1).astype(int)
    return kin, [paper.initial_configuration()] + [hist[i] for i in idx]


def jacobian_benchmark(repeat=5, number=2000):
    """Rows (name, seconds per Jacobian, max deviation from reference)."""
    kin, points = bench_configurations()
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


def _kernel_times(kin, points, number=500):
    """Seconds per bare kernel call: (with sensitivities, state only)."""
    pl, k = kin.robot.platform, kin._kernel
    args = [(pl.params, kin._q0k, p[:kin._nu].reshape(pl.m, kin.basis.size),
             kin._phi, kin.T / kin.steps) for p in points]
    sens = _best(lambda a: k.rk4_sensitivities(*a), args, 3, number)
    states = _best(lambda a: k.rk4_states(*a), args, 3, number)
    return sens, states


def plan_benchmark(grid=None, rounds=3):
    """Cost of one plan with the atlas's options, in reference Jacobians.

    The reference Jacobian is one ``kin.jacobian`` at a new configuration
    (the compiled sensitivity kernel and the product C(T) S), timed side
    by side with the plans, in rounds, keeping the best of each. The
    kernel's share is the time of the bare kernel calls the plans made
    (``njev`` with sensitivities, ``nfev`` state-only), over the plans'
    time.

    Returns
    -------
    list of dict
        One per method of :data:`PLAN_GRID`: ``method``, ``plans``,
        ``jacobians`` (cost of a plan in reference Jacobians), ``njev``,
        ``nfev`` (mean per plan), ``kernel_share``, ``plan_seconds``,
        ``reference_seconds``.
    """
    from . import atlas
    from .algorithms import plan
    from .kinematics import EndogenousKinematics
    grid = PLAN_GRID if grid is None else grid
    kin, points = bench_configurations()
    robot, p0 = kin.robot, paper.initial_configuration()
    rows = []
    for method, (nr, na) in grid.items():
        radii, angles = atlas.polar_grid(nr, na)
        kins = [EndogenousKinematics(robot, [r * np.cos(a), r * np.sin(a),
                                             0.0, paper.Q04])
                for r in radii for a in angles]
        options = {**atlas.ATLAS_OPTIONS, "method": method}
        best_plan = best_ref = np.inf
        for _ in range(rounds):
            best_ref = min(best_ref, _best(kin.jacobian, points, 1, 400))
            t0 = time.perf_counter()
            res = [plan(k, p0, paper.YD, algorithm=alg, **options)
                   for alg in paper.ALGORITHMS for k in kins]
            best_plan = min(best_plan, (time.perf_counter() - t0) / len(res))
        sens, states = _kernel_times(kin, points)
        njev = np.mean([r.njev for r in res])
        nfev = np.mean([r.nfev for r in res])
        rows.append({"method": method, "plans": len(res),
                     "jacobians": best_plan / best_ref, "njev": njev,
                     "nfev": nfev,
                     "kernel_share": (njev * sens + nfev * states) / best_plan,
                     "plan_seconds": best_plan, "reference_seconds": best_ref})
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
    lines += ["", "one plan with the atlas's options (paper.ALGORITHMS from a "
              "polar grid of starts), in reference Jacobians (one "
              "kin.jacobian at a new point, timed side by side)",
              f"{'method':12s} {'plans':>5s} {'cost':>12s} {'njev':>6s} "
              f"{'nfev':>6s} {'kernel share':>12s}"]
    for row in plan_benchmark():
        lines.append(f"{row['method']:12s} {row['plans']:5d} "
                     f"{row['jacobians']:6.1f} J_ref {row['njev']:6.1f} "
                     f"{row['nfev']:6.1f} {100 * row['kernel_share']:10.0f} %")
    seconds, table = runs_benchmark()
    ok = int(table.converged.sum())
    lines += ["", f"nine paper runs (paper.run_all): {seconds:.2f} s, "
              f"{ok} of 9 converged, {int(table.evaluations.sum())} "
              "Jacobian evaluations"]
    if with_atlas:
        import os
        seconds, table = atlas_benchmark()
        counts = table.groupby("algorithm").converged.mean()
        lines.append(
            f"atlas {ATLAS_GRID} x {ATLAS_GRID} x 3 algorithms ({len(table)} runs, "
            f"exponential stepper, {os.cpu_count()} processes): {seconds:.1f} s; "
            "converged " + ", ".join(f"{a} {100 * c:.1f} %" for a, c in counts.items()))
    return "\n".join(lines)
