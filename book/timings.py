"""Where the build's time goes: ``make timings``; also the compile step of the build.

Usage:
    python book/timings.py book/_build/timings [book/_build/.jupyter_cache]
    python book/timings.py --warm

The Makefile appends ``NAME SECONDS`` to ``book/_build/timings`` for each step it
times (install, compile, execute, sphinx, unit-tests, nbval, check-book); this
prints the latest run of each, and the execution time of each notebook stored in
the jupyter-cache.  ``--warm`` compiles (or loads from the on-disk cache) the numba
kernels the notebooks use, in two processes, before the notebooks start, so the
breakdown shows compilation apart from execution and parallel notebooks do not
compile the same kernel twice at once.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ORDER = ["install", "compile", "execute", "sphinx", "test", "unit-tests", "nbval", "check-book"]


#: The kernels the notebooks compile besides the paper's robot, split over the
#: compile step's two processes (this one first compiles the paper's robot on both
#: routes and the stepper's functions, the other one starts with OTHER_KERNELS[1]):
#: the car at other numbers of harmonics (chapters 3 and 10, the forward route only:
#: chapter 2 reads its timings of other sizes from a record) and the platforms of
#: chapter 12.
OTHER_KERNELS = (("car", 1), ("car", 3)), \
                (("car", 0), ("car", 4), ("car", 5), ("unicycle", 2), ("differential drive", 2))
#: The paper's number of harmonics: its kernel is compiled on both routes (chapter 2
#: times them at the paper's size).
PAPER_HARMONICS = 2


def warm() -> float:
    """Compile (or load) the book's kernels on both cores; seconds taken.

    This process compiles the paper's robot (2 harmonics, both routes to the
    Jacobian), the stepper's functions and the first half of
    :data:`OTHER_KERNELS`; a second process at the same time the other half.
    Without it two notebooks running at once would compile the same kernel
    side by side.
    """
    import subprocess
    t0 = time.perf_counter()
    others = subprocess.Popen([sys.executable, __file__, "--warm-others"])
    from mobman import paper
    _compile((("car", PAPER_HARMONICS),))
    # the exponential stepper's compiled functions (mobman.frozen), which the
    # notebooks' first flow would otherwise compile inside its cell
    for algorithm in paper.ALGORITHMS:
        paper.run("P", algorithm, method="exponential")
    _compile(OTHER_KERNELS[0])
    if others.wait() != 0:
        raise SystemExit(f"compile: the second compile process failed ({others.returncode})")
    return time.perf_counter() - t0


def _adjoint(kin, p):
    """kin's kernel on the adjoint route too (its first call compiles it), and
    the dense sweep of a running cost's gradient (``node_gradient``: the null-space
    costs of chapter 13, 5 s of its first cell that uses them when not compiled here)."""
    import numpy as np

    from mobman import EndogenousKinematics
    EndogenousKinematics(kin.robot, kin.q0, harmonics=kin.basis.harmonics,
                         route="adjoint").jacobian(p)
    kin.node_gradient(p, np.zeros((kin.steps + 1, 1, kin.robot.platform.n)))


def _compile(kernels) -> None:
    import numpy as np

    from mobman import EndogenousKinematics, differential_drive, paper, your_robot
    for name, h in kernels:
        if name == "car":
            kin, p = paper.kinematics("P", harmonics=h), paper.initial_configuration(harmonics=h)
            kin.jacobian(p)
            if h == PAPER_HARMONICS:
                _adjoint(kin, p)
            continue
        robot = (your_robot.robot("unicycle") if name == "unicycle"
                 else differential_drive.robot())
        q0 = np.zeros(robot.platform.n)
        q0[0] = 1.0
        kin = EndogenousKinematics(robot, q0, harmonics=h)
        kin.jacobian(np.full(kin.size, 0.1))


def latest(path: Path) -> dict[str, float]:
    steps: dict[str, float] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            name, _, value = line.partition(" ")
            try:
                steps[name] = float(value)
            except ValueError:
                continue
    return steps


def notebook_times(cache_dir: Path) -> list[tuple[str, float | None]]:
    if not cache_dir.is_dir():
        return []
    from jupyter_cache import get_cache
    rows = []
    for rec in get_cache(str(cache_dir)).list_cache_records():
        rows.append((Path(rec.uri).name, (rec.data or {}).get("execution_seconds")))
    return sorted(rows)


def main(argv: list[str]) -> int:
    if argv[1:2] == ["--warm-others"]:
        _compile(OTHER_KERNELS[1])
        return 0
    if argv[1:2] == ["--warm"]:
        print(f"compile: the notebooks' numba kernels ready in {warm():.1f} s (2 processes)")
        return 0
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    steps = latest(Path(argv[1]))
    if not steps:
        print(f"no timings yet in {argv[1]}: run make book / make test first")
        return 1
    print("step            seconds (latest run of each; compile = the notebooks' numba kernels)")
    for name in ORDER + sorted(set(steps) - set(ORDER)):
        if name in steps:
            print(f"  {name:<14}{steps[name]:8.1f}")
    rows = notebook_times(Path(argv[2])) if len(argv) > 2 else []
    if rows:
        print("notebook execution (jupyter-cache; '-' = run by nbval, not timed per notebook)")
        for name, sec in rows:
            print(f"  {name:<44}{'-' if sec is None else f'{sec:8.1f}'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
