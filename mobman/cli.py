"""Command line: ``python -m mobman {reproduce,bench,run}``."""

import argparse
import sys
from pathlib import Path

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # one line, exit status 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _parser():
    parser = _Parser(prog="python -m mobman",
                     description="Reproduce Tchoń & Jakubiak (2002).")
    sub = parser.add_subparsers(dest="command", required=True,
                                parser_class=_Parser)
    rep = sub.add_parser("reproduce", help="write figures 2-7 and results.csv")
    rep.add_argument("--out", type=Path, default=Path("figures"),
                     help="output directory (default: figures)")
    rep.add_argument("--formats", default="png,pdf",
                     help="comma-separated figure formats (default: png,pdf)")
    bench = sub.add_parser("bench", help="time the Jacobian and the runs")
    bench.add_argument("--repeat", type=int, default=5,
                       help="timing rounds (default: 5)")
    bench.add_argument("--number", type=int, default=2000,
                       help="Jacobians per round (default: 2000)")
    bench.add_argument("--no-atlas", action="store_true",
                       help="skip the 50 x 50 atlas (about two minutes)")
    run = sub.add_parser("run", help="one paper run; prints its outcome")
    run.add_argument("start", help="start point: P, Q or R")
    run.add_argument("algorithm", help="pinv, extended or adjoint")
    return parser


def reproduce(out, formats):
    """Compute the nine runs, then write figures and results.csv."""
    from matplotlib import rcParams

    from . import figures, paper
    from .provenance import write_provenance
    rcParams["svg.hashsalt"] = "mobman"
    table, results = paper.run_all()
    figs = figures.paper_figures(results)
    written = []
    for number, fig in figs.items():
        written += figures.save(fig, f"fig{number}", out, formats)
    written.append(figures.atomic_write(
        Path(out) / "results.csv",
        lambda tmp: table.to_csv(tmp, index=False, float_format="%.6g")))
    written.append(write_provenance(out))  # beside results.csv: commit, versions, BLAS
    return table, written


def main(argv=None):
    """Run the command line with `argv` (default: sys.argv); exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "reproduce":
            formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
            bad = [f for f in formats if f not in ("png", "pdf", "svg")]
            if bad or not formats:
                raise ValueError(f"--formats must list png, pdf or svg, got "
                                 f"{args.formats!r}")
            table, written = reproduce(args.out, formats)
            print(table.to_string(index=False))
            print(f"wrote {len(written)} files to {args.out}")
        elif args.command == "bench":
            from .bench import report
            for name in ("repeat", "number"):
                if getattr(args, name) < 1:
                    raise ValueError(f"--{name} must be >= 1")
            print(report(args.repeat, args.number, not args.no_atlas))
        elif args.command == "run":
            from . import paper
            res = paper.run(args.start, args.algorithm)
            print(f"{args.start} {args.algorithm}: {res.message}")
            return 0 if res.success else 1
    except ValueError as exc:
        sys.stderr.write(f"python -m mobman: error: {exc}\n")
        return 2
    return 0
