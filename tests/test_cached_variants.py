"""The cached variants of the paper's grids equal the computed ones."""

import numpy as np
import pandas as pd
import pytest

from mobman import paper, report


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    return tmp_path


@pytest.mark.parametrize("make", [
    lambda **kw: paper.robustness(q04_values=(0.0,), x02_values=(0.5,), **kw),
    lambda **kw: report.euler_table(steps=(0.1,), q04_values=(np.pi / 4,), **kw),
    lambda **kw: paper.truncation(harmonics=(1,), **kw),
], ids=["robustness", "euler_table", "truncation"])
def test_cached_equals_computed(make, cache):
    plain = make()
    first = make(cache_dir=cache)
    second = make(cache_dir=cache)
    assert not first.attrs["loaded"] and second.attrs["loaded"]
    assert len(list(cache.glob("*.csv"))) == 1
    for table in (first, second):
        pd.testing.assert_frame_equal(table.reset_index(drop=True), plain,
                                      check_dtype=False)


def test_cached_robustness_is_keyed_by_options(cache):
    grid = dict(q04_values=(0.0,), x02_values=(0.5,))
    paper.robustness(cache_dir=cache, **grid)
    other = paper.robustness(cache_dir=cache, tol=0.05, **grid)
    assert not other.attrs["loaded"]
    assert len(list(cache.glob("*.csv"))) == 2


def test_cached_robustness_needs_jsonable_options(cache):
    with pytest.raises(ValueError, match="JSON|json"):
        paper.robustness(q04_values=(0.0,), x02_values=(0.5,),
                         cache_dir=cache, y0=object())


def test_cached_reading_effects_equal_computed(cache):
    plain = report.reading_effects(names=("tolerance",))
    first = report.reading_effects(names=("tolerance",), cache_dir=cache)
    second = report.reading_effects(names=("tolerance",), cache_dir=cache)
    assert not first.attrs["loaded"] and second.attrs["loaded"]
    for table in (first, second):
        pd.testing.assert_frame_equal(table.reset_index(drop=True), plain,
                                      check_dtype=False)
