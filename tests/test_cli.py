"""python -m mobman: reproduce, run, bench and its errors."""

import json
import subprocess
import sys

import pandas as pd
import pytest


def mobman(*args):
    return subprocess.run([sys.executable, "-m", "mobman", *args],
                          capture_output=True, text=True)


def test_reproduce_writes_figures_and_table(tmp_path):
    out = tmp_path / "figs"
    res = mobman("reproduce", "--out", str(out))
    assert res.returncode == 0, res.stderr
    names = sorted(f.name for f in out.iterdir())
    assert names == sorted([f"fig{n}.{ext}" for n in range(2, 8)
                            for ext in ("png", "pdf")] + ["provenance.json", "results.csv"])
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


@pytest.mark.parametrize("args, match", [
    (("frobnicate",), "invalid choice"),
    ((), "required"),
    (("run", "S", "pinv"), "unknown start 'S'"),
    (("run", "P", "newton"), "unknown algorithm 'newton'"),
    (("reproduce", "--formats", "gif"), "--formats"),
    (("bench", "--repeat", "0"), "--repeat must be >= 1"),
    (("bench", "--number", "x"), "invalid int value"),
])
def test_bad_arguments_exit_2_with_one_line(args, match):
    res = mobman(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0]
    assert res.stdout == ""


def test_run_reports_outcome():
    ok = mobman("run", "P", "pinv")
    assert ok.returncode == 0 and "converged" in ok.stdout
    stall = mobman("run", "Q", "adjoint")
    assert stall.returncode == 1 and "stalled" in stall.stdout


@pytest.mark.slow
def test_bench_prints_three_methods_and_runs():
    res = mobman("bench", "--repeat", "1", "--number", "50", "--no-atlas")
    assert res.returncode == 0, res.stderr
    assert "kin.jacobian" in res.stdout and "solve_ivp" in res.stdout
    assert "forward differences" in res.stdout and "nine paper runs" in res.stdout
    for method in ("exponential", "RK45"):     # plan cost in J_rk4, share
        line = next(x for x in res.stdout.splitlines() if x.startswith(method))
        assert "J_rk4" in line and "%" in line
