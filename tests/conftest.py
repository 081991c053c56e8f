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
