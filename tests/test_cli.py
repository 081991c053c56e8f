"""python -m mobman: reproduce, run, bench and its errors."""

import json
import os
import signal
import subprocess
import sys

import pandas as pd
import pytest

from mobman import io
from mobman.cli import READY_LINE, READY_VARIABLE, main

FIGURES = sorted([f"fig{n}.{ext}" for n in range(2, 8) for ext in ("png", "pdf")]
                 + ["provenance.json", "results.csv"])
#: Runs reproduce, but SIGKILLs itself halfway through writing fig5.pdf.
KILLED_RUN = """
import os, signal, sys
import mobman.io
from mobman.cli import READY_LINE, READY_VARIABLE, main
atomic_write = mobman.io.atomic_write
def dying(path, write):
    if str(path).endswith("fig5.pdf"):
        def half(tmp):
            with open(tmp, "wb") as f:
                f.write(b"%PDF-half")
            os.kill(os.getpid(), signal.SIGKILL)
        return atomic_write(path, half)
    return atomic_write(path, write)
mobman.io.atomic_write = dying
sys.exit(main(sys.argv[1:]))
"""


def mobman(*args):
    return subprocess.run([sys.executable, "-m", "mobman", *args],
                          capture_output=True, text=True)


def contents(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def check_reproduced(out):
    """What ``reproduce --out out`` must leave: every file, none empty or
    hidden, the provenance and the nine runs' table."""
    names = sorted(f.name for f in out.iterdir())
    assert names == FIGURES
    assert json.loads((out / "provenance.json").read_text())["lock_sha256"]
    for f in out.iterdir():
        assert f.stat().st_size > 0
        assert not f.name.startswith(".")
    table = pd.read_csv(out / "results.csv")
    assert list(table.columns) == ["start", "algorithm", "converged",
                                   "theta_final", "error_final",
                                   "evaluations", "min_dexterity"]
    assert len(table) == 9
    assert table.converged.sum() == 8


def test_reproduce_writes_figures_and_table(tmp_path, capsys):
    # In this process: the same command without a second interpreter's
    # imports (about 3 s); the command line itself (python -m mobman
    # reproduce) is checked by test_reproduce_is_byte_identical_... (slow).
    import matplotlib.pyplot as plt
    out = tmp_path / "figs"
    try:
        assert main(["reproduce", "--out", str(out)]) == 0
    finally:
        plt.close("all")
    assert capsys.readouterr().out.strip().endswith(
        f"wrote {len(FIGURES)} files to {out}")
    check_reproduced(out)


@pytest.mark.parametrize("args, match", [
    (("frobnicate",), "invalid choice"),
    ((), "required"),
    (("run", "S", "pinv"), "unknown start 'S'"),
    (("run", "P", "newton"), "unknown algorithm 'newton'"),
    (("reproduce", "--formats", "gif"), "--formats"),
    (("bench", "--repeat", "0"), "--repeat must be >= 1"),
    (("bench", "--number", "x"), "invalid int value"),
])
def test_bad_arguments_exit_2_with_one_line(args, match, capsys):
    # in this process (argparse's own errors exit through SystemExit)
    try:
        status = main(list(args))
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0]
    assert out == ""


def test_bad_arguments_exit_2_from_the_command_line():
    res = mobman("run", "S", "pinv")
    assert res.returncode == 2
    assert res.stderr.strip() == ("python -m mobman: error: unknown start 'S'; "
                                 "expected one of 'P', 'Q', 'R'")
    assert res.stdout == ""


def test_run_reports_outcome(capsys):
    assert main(["run", "P", "pinv"]) == 0
    assert "converged" in capsys.readouterr().out
    assert main(["run", "Q", "adjoint"]) == 1
    assert "stalled" in capsys.readouterr().out


#: ``python -m mobman`` (its entry point, :func:`mobman.cli.run_module`) with a
#: smaller plan benchmark: the checks below read the lines' labels and units,
#: not the costs, so 4 + 2 grid starts, 3 random ones and one round of timing
#: (as in test_plan_benchmark_rows) check what the 36 + 9 + 40 starts and
#: three rounds of the default did, in half a second of its ten (the random
#: row's label still names bench.RANDOM_STARTS, 40: a constant of the text).
SMALL_BENCH = """
import functools, sys
from mobman import bench
from mobman.cli import run_module
bench.plan_benchmark = functools.partial(
    bench.plan_benchmark, grid={"exponential": (2, 2), "RK45": (1, 2)},
    rounds=1, random=3)
sys.exit(run_module(sys.argv[1:]))
"""


@pytest.mark.slow
def test_bench_prints_three_methods_and_runs():
    res = subprocess.run([sys.executable, "-c", SMALL_BENCH, "bench", "--repeat", "1",
                          "--number", "50", "--no-atlas"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "kin.jacobian" in res.stdout and "solve_ivp" in res.stdout
    assert "forward differences" in res.stdout and "nine paper runs" in res.stdout
    assert "adjoint route (backward sweep)" in res.stdout
    targets = res.stdout.split("speed targets (measured above)\n")[1].splitlines()
    assert [t.split("  ")[0] for t in targets[:4]] == [
        "one plan on the bench grid", "random starts over the grid",
        "adjoint route over the forward one", "Panda's evaluation in its Jacobian"]
    assert all(t.endswith((": met", ": not met")) for t in targets[:4])
    for method in ("exponential", "RK45"):     # plan cost in J_rk4, share
        line = next(x for x in res.stdout.splitlines() if x.startswith(method))
        assert "J_rk4" in line and "%" in line


@pytest.mark.slow
def test_reproduce_is_byte_identical_and_heals_a_killed_run(tmp_path, monkeypatch):
    # provenance.json records the date of the run, or SOURCE_DATE_EPOCH's
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1765584000")
    first, second = tmp_path / "first", tmp_path / "second"
    res = mobman("reproduce", "--out", str(first))
    assert res.returncode == 0, res.stderr
    check_reproduced(first)
    killed = subprocess.run([sys.executable, "-c", KILLED_RUN, "reproduce",
                             "--out", str(second)], capture_output=True)
    assert killed.returncode == -signal.SIGKILL
    left = [p.name for p in second.iterdir() if p.name.startswith(".")]
    assert len(left) == 1 and io.TEMP_PATTERN.match(left[0])   # what a kill leaves
    assert "fig5.pdf" not in os.listdir(second)
    res = mobman("reproduce", "--out", str(second))
    assert res.returncode == 0, res.stderr
    assert sorted(os.listdir(second)) == FIGURES                # nothing left over
    assert contents(second) == contents(first)                  # the same bytes
    assert b"CreationDate" not in (first / "fig2.pdf").read_bytes()


@pytest.mark.parametrize("where, match", [
    ("file", "is not a folder"),
    ("file/sub", "is not a writable folder"),
    ("/proc/mobman-no-such-folder", "is not a writable folder"),
])
def test_a_bad_output_folder_exits_2_before_computing(tmp_path, where, match,
                                                      capsys, monkeypatch):
    from mobman import paper

    def no_runs(*args, **kwargs):
        raise AssertionError("the nine runs were computed before the check")
    monkeypatch.setattr(paper, "run_all", no_runs)
    (tmp_path / "file").write_text("x")
    out = where if where.startswith("/") else str(tmp_path / where)
    assert main(["reproduce", "--out", out]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0] and out in lines[0]
    assert (tmp_path / "file").read_text() == "x"
    with pytest.raises(ValueError, match=match):     # --debug: the traceback
        main(["reproduce", "--out", out, "--debug"])


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write read-only folders")
def test_a_read_only_output_folder_exits_2(tmp_path):
    out = tmp_path / "ro"
    out.mkdir(mode=0o555)
    res = mobman("reproduce", "--out", str(out))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def _interrupt_at(phase, *args):
    """Run ``python -m mobman args``, SIGINT it once it says it is at `phase`.

    The program writes READY_LINE on stderr at that phase (MOBMAN_READY_LINE),
    so the signal's timing does not depend on the machine's load.
    """
    env = {**os.environ, READY_VARIABLE: phase}
    proc = subprocess.Popen([sys.executable, "-m", "mobman", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    line = proc.stderr.readline()          # blocks until the program is there
    assert line.strip() == READY_LINE, line
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    return proc.returncode, stdout, stderr


@pytest.mark.parametrize("phase", ["start", "command"])
def test_sigint_exits_2_with_one_line(tmp_path, phase):
    # "start": during the heavy imports (the handler is installed before
    # them); "command": while reproduce computes or imports matplotlib
    out = tmp_path / "figs"
    status, stdout, stderr = _interrupt_at(phase, "reproduce", "--out", str(out))
    assert status == 2, stderr
    assert stderr.strip().splitlines() == ["python -m mobman: error: interrupted"]
    assert stdout == ""
    if out.exists():
        assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


def test_sigint_after_the_output_exits_2_without_a_traceback():
    status, stdout, stderr = _interrupt_at("exit", "run", "P", "pinv")
    assert stdout.startswith("P pinv: converged")
    assert status == 2, stderr
    assert stderr.strip().splitlines() == ["python -m mobman: error: interrupted"]


def test_record_routes_refuses_a_file_for_its_folder(tmp_path):
    path = tmp_path / "a-file"
    path.write_text("")
    res = mobman("bench", "--record-routes", str(path))
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip() == (f"python -m mobman: error: --record-routes "
                                  f"{path} is not a folder")
    res = mobman("bench", "--scaling", "10", "--record-routes", str(tmp_path))
    assert res.returncode == 2 and "not allowed with argument" in res.stderr
    assert not (tmp_path / "jacobian-routes.csv").exists()
