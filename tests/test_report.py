"""mobman.report: the analysis behind the notebooks and the report."""

import numpy as np
import pandas as pd
import pytest

from mobman import paper, report


def test_log_slope_of_an_exact_exponential():
    theta = np.linspace(0.0, 5.0, 11)
    hist = pd.DataFrame({"theta": theta, "error": 3.0 * np.exp(-0.7 * theta)})
    assert report.log_slope(hist) == pytest.approx(-0.7, abs=1e-12)


@pytest.mark.parametrize("rows", [0, 1])
def test_log_slope_needs_two_points(rows):
    hist = pd.DataFrame({"theta": np.arange(rows, dtype=float),
                         "error": np.ones(rows)})
    with pytest.raises(ValueError, match="two points"):
        report.log_slope(hist)


@pytest.mark.parametrize("start", list(paper.START_POINTS))
def test_polar_posture_is_the_paper_start(start):
    radius, angle = paper.START_POINTS[start]
    np.testing.assert_allclose(report.polar_posture(radius, angle),
                               paper.start_posture(start), atol=1e-15)


def test_run_table_labels_both_dexterities():
    results = {("P", a): paper.run("P", a) for a in paper.ALGORITHMS}
    t = report.run_table(results)
    assert list(t.algorithm) == list(paper.ALGORITHMS)
    ext = t.set_index("algorithm").min_dexterity_extended
    # the extended Jacobian is far closer to singular than J (19)
    assert ext["extended"] < 1e-3 < t.min_dexterity_J.min()
    assert np.isnan(ext["pinv"]) and np.isnan(ext["adjoint"])
    assert report.failing(t) == "none"


def test_failing_names_the_stalled_run():
    t = pd.DataFrame({"start": ["P", "Q"], "algorithm": ["pinv", "adjoint"],
                      "converged": [True, False]})
    assert report.failing(t) == "Q adjoint"


def test_lambda_max_bounds_the_adjoint_rate():
    r = paper.run("R", "adjoint")
    lam = report.lambda_max(r)
    p0 = paper.initial_configuration()
    assert lam >= np.linalg.eigvalsh(r.kin.dexterity_matrix(p0))[-1]
    # explicit Euler at h = 0.1 is beyond its stability bound on this run
    assert 0.1 * paper.GAMMA * lam > report.STABILITY_LIMIT


def test_euler_table_shape_and_the_unstable_step():
    t = report.euler_table(steps=(0.1,), q04_values=(0.0,))
    assert len(t) == 2 * 9
    euler = t[t.integration == "Euler h=0.1"].set_index(["start", "algorithm"])
    rk = t[t.integration == "RK45"].set_index(["start", "algorithm"])
    assert rk.h_gamma_lmax.isna().all() and not euler.h_gamma_lmax.isna().any()
    assert not euler.converged["R", "adjoint"] and rk.converged["R", "adjoint"]
    assert euler.converged["P", "pinv"]


def test_euler_sweep_measures_the_critical_step_along_each_run():
    t = report.euler_sweep(steps=(0.05, 0.15), starts=("R",),
                           algorithms=("adjoint",))
    assert list(t.method) == ["RK45", "Euler", "Euler"]
    assert np.isnan(t.step.iloc[0]) and list(t.step.iloc[1:]) == [0.05, 0.15]
    np.testing.assert_allclose(t.h_star * paper.GAMMA * t.lambda_max,
                               report.STABILITY_LIMIT)
    rk, small, big = (t.iloc[i] for i in range(3))
    # h* of the RK45 run is that of lambda_max along it
    assert rk.lambda_max == pytest.approx(
        report.lambda_max(paper.run("R", "adjoint")), rel=1e-12)
    # the step 0.15 is past h* and the descent from R is lost to it
    assert rk.converged and small.converged and small.step < small.h_star
    assert not big.converged and big.status == 5 and big.step > big.h_star


def test_euler_sweep_through_the_checked_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    kw = dict(steps=(0.15,), starts=("P",), algorithms=("pinv",))
    plain = report.euler_sweep(**kw)
    first = report.euler_sweep(**kw, cache_dir=tmp_path)
    second = report.euler_sweep(**kw, cache_dir=tmp_path)
    assert not first.attrs["loaded"] and second.attrs["loaded"]
    assert len(list(tmp_path.glob("report-euler-sweep-*.csv"))) == 1
    pd.testing.assert_frame_equal(plain, second, check_exact=False, rtol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    ({"steps": ()}, "steps must be positive"),
    ({"steps": (0.1, -0.1)}, "steps must be positive"),
    ({"starts": ("S",)}, "unknown start"),
    ({"algorithms": ("newton",)}, "unknown algorithm"),
])
def test_euler_sweep_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        report.euler_sweep(**kwargs)


def test_reading_effects_of_q04_include_pi_over_3():
    t = report.reading_effects(names=("q04",))
    assert t.ours.sum() == 1 and t[t.ours].reading.iloc[0] == paper.Q04
    assert np.isclose(t.reading, np.pi / 3).any()
    assert t[t.ours].failing.iloc[0] == "Q adjoint"
    assert (t.converged >= 8).all()


def test_reading_effects_rejects_an_unknown_value():
    with pytest.raises(KeyError):
        report.reading_effects(names=("x04",))


def test_outcome_of_a_stall_keeps_only_coarse_digits():
    stall = paper.run("Q", "adjoint")
    text = report.outcome(stall)
    assert text.startswith("did not converge (status 3)")
    assert f"theta ~ {stall.theta:.0f}" in text and "dexterity < 0.01" in text
    assert report.outcome(paper.run("P", "pinv")).startswith("converged at theta = 6.389")


def test_robust_table_hides_the_chaotic_columns_of_stalled_runs():
    results = {(s, "adjoint"): paper.run(s, "adjoint") for s in ("P", "Q")}
    t = report.robust_table(report.run_table(results)).set_index("start")
    assert t.evaluations["Q"] == "(varies)" and t.evaluations["P"].isdigit()
    assert t.theta_final["Q"].endswith("(stalled)")
    assert t.min_dexterity_J["Q"] == "< 0.001"


def test_reading_name_names_the_readings_of_the_scan():
    from mobman.report import READINGS, reading_name
    names = {reading_name(v) for _, values in READINGS.values() for v in values}
    assert {"π/2", "π/4", "3π/4", "π", "2π/3", "4π/3", "π/8", "π/6", "π/3", "0",
            "2", "0.5", "0.01", "0.001"} == names
    assert reading_name(np.pi / 4 + 1e-3) == f"{np.pi / 4 + 1e-3:g}"   # not a multiple


def test_styled_is_the_pages_table():
    import pandas as pd
    from mobman.report import styled
    df = pd.DataFrame({"theta_final": [1.5], "start": ["P"]})
    html = styled(df).to_html()
    assert 'class="dataframe"' in html and "theta_<wbr>final" in html
    assert "row_heading" not in html                        # no index
    assert "text-align: left" not in html
    assert "text-align: left" in styled(df, left=True).to_html()
