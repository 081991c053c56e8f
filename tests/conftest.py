import numpy as np
import pytest

from mobman import paper


@pytest.fixture(scope="session")
def kin():
    """The paper's kinematics from start point P."""
    return paper.kinematics("P")


@pytest.fixture(scope="session")
def configurations(kin):
    """Random configurations with controls of order one, and the paper's."""
    rng = np.random.default_rng(2002)
    ps = [paper.initial_configuration()]
    ps += [rng.normal(scale=0.8, size=kin.size) for _ in range(4)]
    return ps


@pytest.fixture(scope="session")
def paper_runs():
    """The nine runs of the paper: (table, results)."""
    return paper.run_all()


@pytest.fixture(autouse=True)
def _atlas_tables_where_the_test_says(monkeypatch):
    """`make` exports MOBMAN_ATLAS_WRITE_DIR for the notebooks; a unit test's
    sweeps read and write only the cache_dir it names."""
    monkeypatch.delenv("MOBMAN_ATLAS_WRITE_DIR", raising=False)
