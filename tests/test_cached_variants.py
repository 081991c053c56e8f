"""The cached variants of the paper's grids equal the computed ones."""

import shutil

import numpy as np
import pandas as pd
import pytest

from mobman import paper, report

#: The smallest grid of each table (the nine runs at one point): the cache's
#: round trip does not depend on the grid's size.
MAKERS = {
    "robustness": lambda **kw: paper.robustness(q04_values=(0.0,),
                                                x02_values=(0.5,), **kw),
    "euler_table": lambda **kw: report.euler_table(steps=(0.1,),
                                                   q04_values=(np.pi / 4,), **kw),
    "truncation": lambda **kw: paper.truncation(harmonics=(1,), **kw),
}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
    return tmp_path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """For a table's name: (folder, plain, first, second), where `plain` is
    computed without a cache, `first` computed into a fresh `folder` and
    `second` loaded from it. Computed once for the module, since
    test_cached_robustness_is_keyed_by_options starts from the same folder."""
    done = {}

    def get(name):
        if name not in done:
            make, folder = MAKERS[name], tmp_path_factory.mktemp(name)
            with pytest.MonkeyPatch.context() as mp:
                mp.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
                done[name] = (folder, make(), make(cache_dir=folder),
                              make(cache_dir=folder))
        return done[name]
    return get


@pytest.mark.parametrize("name", list(MAKERS))
def test_cached_equals_computed(name, runs):
    folder, plain, first, second = runs(name)
    assert not first.attrs["loaded"] and second.attrs["loaded"]
    assert len(list(folder.glob("*.csv"))) == 1
    for table in (first, second):
        pd.testing.assert_frame_equal(table.reset_index(drop=True), plain,
                                      check_dtype=False)


def test_cached_robustness_is_keyed_by_options(cache, runs):
    grid = dict(q04_values=(0.0,), x02_values=(0.5,))
    folder = shutil.copytree(runs("robustness")[0], cache / "copy")
    assert paper.robustness(cache_dir=folder, **grid).attrs["loaded"]
    other = paper.robustness(cache_dir=folder, tol=0.05, **grid)
    assert not other.attrs["loaded"]
    assert len(list(folder.glob("*.csv"))) == 2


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
