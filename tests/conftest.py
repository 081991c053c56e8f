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


@pytest.fixture(scope="session")
def shared_folder(tmp_path_factory):
    """``shared_folder(name, build)``: a folder `build(folder)` fills once per
    test run, shared by xdist's workers.

    The first worker to ask builds it under a file lock (``fcntl.flock``);
    the others wait for the lock, then find it built (a ``.built`` marker
    written last). Used for kernels that several slow tests need compiled:
    one compile serves them all instead of one per test.
    """
    import fcntl
    import os
    import shutil
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent            # the run's folder, above popen-gw0, gw1

    def get(name, build):
        folder = root / f"shared-{name}"
        with open(root / f"shared-{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (folder / ".built").exists():
                shutil.rmtree(folder, ignore_errors=True)     # a build that failed
                folder.mkdir()
                build(folder)
                (folder / ".built").write_text("")
        return folder
    return get
