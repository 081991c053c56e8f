"""Command line: ``python -m mobman {reproduce,bench,run}``.

A user's mistake (bad arguments, an output folder that is not a writable
folder, Ctrl-C) prints one line on stderr and exits with status 2; errors
known up front are reported before any computation. ``--debug`` shows the
traceback instead. Any other exception is a bug and shows its traceback.

Ctrl-C (SIGINT) exits with status 2 and the one line ``python -m mobman:
error: interrupted`` whenever it comes: :func:`start` installs the handler
before the package's heavy imports (``mobman/__init__.py`` calls it first
when run as ``python -m mobman``); an interrupt during those imports is
kept and acted on once they are done, one during the command unwinds it
(temporary files are removed), and one after the command (while the
interpreter shuts down) ends the process at once. For tests, the
environment variable :data:`READY_VARIABLE` makes the program write
:data:`READY_LINE` on stderr once the handler is installed (value
``start``), once the command starts (``command``), or once it is done
(``exit``; the program then waits up to :data:`EXIT_WAIT` seconds for a
signal), so that a test can send its signal at a known phase.
"""

import argparse
import os
import signal
import sys
import time
from pathlib import Path

__all__ = ["main", "start", "start_if_main", "run_module", "READY_VARIABLE",
           "READY_LINE", "EXIT_WAIT"]

#: Environment variable asking for :data:`READY_LINE` on stderr (see above).
READY_VARIABLE = "MOBMAN_READY_LINE"
#: The line written when the Ctrl-C handler is in place.
READY_LINE = "python -m mobman: ready"
#: Seconds the program waits for a signal after the command, with
#: ``MOBMAN_READY_LINE=exit``.
EXIT_WAIT = 30.0
_INTERRUPTED = "python -m mobman: error: interrupted\n"
_state = {"interrupts": 0, "reported": False, "started": False}


def _keep(signum, frame):
    """During the imports: remember the interrupt, act on it later."""
    _state["interrupts"] += 1


def _unwind(signum, frame):
    """During the command: unwind it (once), as Python's own handler does."""
    _state["interrupts"] += 1
    if _state["interrupts"] == 1:
        raise KeyboardInterrupt


def _end(signum, frame):
    """After the command: end the process at once, status 2."""
    if not _state["reported"]:
        os.write(2, _INTERRUPTED.encode())
    os._exit(2)


def _ready(phase):
    if os.environ.get(READY_VARIABLE, "") == phase:
        sys.stderr.write(READY_LINE + "\n")
        sys.stderr.flush()
        return True
    return False


def start():
    """Install the Ctrl-C handler; called before the heavy imports."""
    if not _state["started"]:
        _state["started"] = True
        signal.signal(signal.SIGINT, _keep)
        _ready("start")


def start_if_main():
    """:func:`start` if this process is ``python -m mobman`` starting up."""
    argv = list(getattr(sys, "orig_argv", ()))[1:]
    if sys.argv[:1] == ["-m"] and "-m" in argv \
            and argv[argv.index("-m") + 1:][:1] == ["mobman"]:
        start()


def _checkpoint():
    """Act on an interrupt that a library swallowed (or kept one)."""
    if _state["interrupts"]:
        raise KeyboardInterrupt


def _report():
    if not _state["reported"]:
        _state["reported"] = True
        sys.stderr.write(_INTERRUPTED)
        sys.stderr.flush()
    return 2


def run_module(argv=None):
    """``python -m mobman``: :func:`main`, with Ctrl-C exit status 2."""
    start()
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        try:
            signal.signal(signal.SIGINT, _unwind)
            if _state["interrupts"]:      # during the imports
                raise KeyboardInterrupt
            _ready("command")
            status = main(args)
        except SystemExit as exc:         # argparse: --help, a usage error
            status = exc.code if isinstance(exc.code, int) else int(bool(exc.code))
        finally:
            signal.signal(signal.SIGINT, _end)
    except KeyboardInterrupt:
        if "--debug" in args:
            raise
        status = _report()
    if _state["interrupts"]:              # one a library swallowed
        status = _report()
    sys.stdout.flush()
    if _ready("exit"):
        deadline = time.monotonic() + EXIT_WAIT
        while time.monotonic() < deadline:
            time.sleep(0.05)
    return status


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # one line, exit status 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _parser():
    parser = _Parser(prog="python -m mobman",
                     description="Reproduce Tchoń & Jakubiak (2002).")
    parser.add_argument("--debug", action="store_true",
                        help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True,
                                parser_class=_Parser)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show tracebacks of errors")
    rep = sub.add_parser("reproduce", help="write figures 2-7, results.csv "
                         "and provenance.json", parents=[common])
    rep.add_argument("--out", type=Path, default=Path("figures"),
                     help="output directory (default: figures)")
    rep.add_argument("--formats", default="png,pdf",
                     help="comma-separated figure formats (default: png,pdf)")
    bench = sub.add_parser("bench", help="time the Jacobian and the runs",
                           parents=[common])
    bench.add_argument("--repeat", type=int, default=5,
                       help="timing rounds (default: 5)")
    bench.add_argument("--number", type=int, default=2000,
                       help="Jacobians per round (default: 2000)")
    bench.add_argument("--no-atlas", action="store_true",
                       help="skip the 50 x 50 atlas (about 25 s on two cores)")
    instead = bench.add_mutually_exclusive_group()
    instead.add_argument("--scaling", type=int, nargs="?", const=100, metavar="SIDE",
                         help="print instead how a Jacobian, a plan and an atlas scale "
                         "with harmonics, starts (up to SIDE^2, default 100^2) and workers")
    instead.add_argument("--record-routes", metavar="FOLDER",
                         help="time instead both routes to the Jacobian over 0-16 harmonics "
                         "(the car with the RTR and the Panda arm; its own rounds, "
                         "mobman.bench.RECORD_OPTIONS) and write the record that notebook 02 "
                         "reads (notebooks/data; seconds with the kernels compiled, some "
                         "minutes without)")
    run = sub.add_parser("run", help="one paper run; prints its outcome "
                         "(exit status 1 if it does not converge)",
                         description="One run of the paper's set-up. Exit "
                         "status 0 if it converges, 1 if not, 2 on a usage "
                         "error.", parents=[common])
    run.add_argument("start", help="start point: P, Q or R")
    run.add_argument("algorithm", help="pinv, extended or adjoint")
    return parser


def check_out(out, option="--out"):
    """Make sure `out` is (or can become) a writable folder, or ValueError
    naming the `option` it came from.

    Also removes temporary files that killed earlier runs left there.
    """
    from .io import check_writable
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{option} {out} is not a folder")
    try:
        check_writable(out)
    except OSError as exc:
        raise ValueError(f"{option} {out} is not a writable folder "
                         f"({exc.strerror or exc})") from None
    return out


def reproduce(out, formats):
    """Compute the nine runs, then write figures and results.csv."""
    from . import figures, io, paper
    from .provenance import write_provenance
    _checkpoint()
    out = check_out(out)
    table, results = paper.run_all()
    figs = figures.paper_figures(results)
    written = []
    for number, fig in figs.items():
        written += figures.save(fig, f"fig{number}", out, formats)
    written.append(io.write_bytes(
        out / "results.csv",
        table.to_csv(index=False, float_format="%.6g", lineterminator="\n")))
    written.append(write_provenance(out))  # beside results.csv: commit, versions, BLAS
    return table, written


def _command(args):
    if args.command == "reproduce":
        formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
        bad = [f for f in formats if f not in ("png", "pdf", "svg")]
        if bad or not formats:
            raise ValueError(f"--formats must list png, pdf or svg, got "
                             f"{args.formats!r}")
        check_out(args.out)   # before computing
        table, written = reproduce(args.out, formats)
        print(table.to_string(index=False))
        print(f"wrote {len(written)} files to {args.out}")
    elif args.command == "bench":
        for name in ("repeat", "number"):
            if getattr(args, name) < 1:
                raise ValueError(f"--{name} must be >= 1")
        if args.record_routes is not None:
            from .bench import record_paths, record_routes
            out = check_out(args.record_routes, "--record-routes")   # before timing
            _checkpoint()
            table = record_routes(out, command="python -m mobman bench "
                                  f"--record-routes {args.record_routes}")
            cols = ["robot", "harmonics", "coordinates", "kin_jacobian_us",
                    "kin_adjoint_us", "kin_adjoint_over_kin_jacobian"]
            print(table[cols].round(2).to_string(index=False))
            n = table.attrs["crossover_coefficients"]
            print(f"crossover: the adjoint route faster from {n} coefficients on" if n
                  else "crossover: none (the adjoint route was not faster up to the "
                  "largest size)")
            print("wrote {} and {}".format(*record_paths(out)))
            return 0
        if args.scaling is not None:
            from .bench import scaling_report
            print(scaling_report(args.scaling))
            return 0
        from .bench import report
        _checkpoint()
        print(report(args.repeat, args.number, not args.no_atlas))
    elif args.command == "run":
        from . import paper
        _checkpoint()
        res = paper.run(args.start, args.algorithm)
        print(f"{args.start} {args.algorithm}: {res.message}")
        return 0 if res.success else 1
    return 0


def main(argv=None):
    """Run the command line with `argv` (default: sys.argv); exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        return _command(_parser().parse_args(argv))
    except (ValueError, OSError, KeyboardInterrupt) as exc:
        if "--debug" in argv:
            raise
        if isinstance(exc, KeyboardInterrupt):
            if _state["started"]:     # python -m mobman: reported once
                return _report()
            message = "interrupted"
        elif isinstance(exc, OSError):
            message = f"cannot write: {exc}"
        else:
            message = str(exc).strip().splitlines()[0]
        sys.stderr.write(f"python -m mobman: error: {message}\n")
        return 2
