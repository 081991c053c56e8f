"""The kernel cache: keys over everything compiled in, self-healing files.

The user model lives in a module written to a temporary folder; every
test uses its own ``MOBMAN_CACHE_DIR``. The tests that need the car's kernel
already in their cache start from a copy of one compiled once per run
(:func:`prefill`); each still compiles whatever its check is about (a
repair, an in-memory kernel).
"""

import importlib
import os
import shutil
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

from mobman import EndogenousKinematics, kernel, paper
from mobman.errors import CacheWarning

MODEL = '''
"""A one-dimensional user model: q' = scale() u, y = q."""
import numba

from mobman.model import MobileManipulator, Platform, TaskMap

SCALE = 2.0


@numba.njit
def scale():
    return SCALE


def fields(q, u, c, B, A):
    B[0, 0] = scale()
    A[0, 0] = 0.0


def k(q, x, c, out):
    out[0] = q[0]


def k_q(q, x, c, out):
    out[0, 0] = 1.0


def k_x(q, x, c, out):
    out[0, 0] = 0.0


def robot():
    return MobileManipulator(Platform("line", ("q",), ("u",), fields),
                             TaskMap("point", ("x",), ("y",), k, k_q, k_x))
'''
#: Prints y(T) for the control u = 1 (its constant coefficient is 1).
RUN = """
import sys, warnings
import numpy as np
import {module}
from mobman import EndogenousKinematics
from mobman.errors import CacheWarning
warnings.simplefilter("always", CacheWarning)
kin = EndogenousKinematics({module}.robot(), [0.0], harmonics=1)
p = np.zeros(kin.size); p[0] = 1.0
print(repr(float(kin.output(p)[0])))
"""


def write_model(folder, name, scale="SCALE = 2.0", helper="return SCALE"):
    text = MODEL.replace("SCALE = 2.0", scale).replace("return SCALE", helper)
    (folder / f"{name}.py").write_text(textwrap.dedent(text))


def run_process(folder, module, cache):
    env = {**os.environ, "MOBMAN_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join([str(folder)] + sys.path)}
    res = subprocess.run([sys.executable, "-c", RUN.format(module=module)],
                         capture_output=True, text=True, env=env, cwd=folder)
    assert res.returncode == 0, res.stderr
    return float(res.stdout.strip().splitlines()[-1]), res.stderr


def kernel_files(cache):
    return sorted(p.name for p in (cache / "kernels").glob("rk4_*.py"))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("MOBMAN_CACHE_DIR", str(folder))
    return folder


@pytest.mark.slow
def test_editing_a_helper_between_processes_gives_a_new_kernel(tmp_path, cache):
    write_model(tmp_path, "usermodel")
    y1, _ = run_process(tmp_path, "usermodel", cache)
    assert y1 == pytest.approx(2.0, rel=1e-12)     # q(T) = 2 * 1 * T
    assert len(kernel_files(cache)) == 1
    again, _ = run_process(tmp_path, "usermodel", cache)
    assert again == y1 and len(kernel_files(cache)) == 1   # loaded, not rebuilt
    write_model(tmp_path, "usermodel", helper="return 3.0 * SCALE")
    y2, _ = run_process(tmp_path, "usermodel", cache)
    assert y2 == pytest.approx(6.0, rel=1e-12)
    write_model(tmp_path, "usermodel", scale="SCALE = 5.0",
                helper="return 3.0 * SCALE")
    y3, _ = run_process(tmp_path, "usermodel", cache)
    assert y3 == pytest.approx(15.0, rel=1e-12)
    assert len(kernel_files(cache)) == 3


def test_key_covers_helpers_globals_and_the_generated_source(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    write_model(tmp_path, "keymodel")
    mod = importlib.import_module("keymodel")
    keys = [kernel.kernel_key(mod.fields, 1, 1)]
    assert kernel.kernel_key(mod.fields, 1, 1) == keys[0]       # deterministic
    assert kernel.kernel_key(mod.fields, 1, 2) != keys[0]       # the header
    mod.SCALE = 7.0     # a global changed at run time, source unchanged
    keys.append(kernel.kernel_key(mod.fields, 1, 1))
    write_model(tmp_path, "keymodel", helper="return -SCALE")
    mod = importlib.reload(mod)
    keys.append(kernel.kernel_key(mod.fields, 1, 1))
    monkeypatch.setattr(kernel, "_body", lambda: "# another template\n")
    keys.append(kernel.kernel_key(mod.fields, 1, 1))
    monkeypatch.undo()
    import numba
    monkeypatch.setattr(numba, "__version__", "0.0.0")
    keys.append(kernel.kernel_key(mod.fields, 1, 1))
    assert len(set(keys)) == len(keys)


@pytest.mark.slow
@pytest.mark.parametrize("specialise", [False, True])
def test_kernels_per_model_and_number_of_harmonics(cache, prebuilt, monkeypatch,
                                                   specialise):
    """One kernel per model, or one per model and basis size (SPECIALISE_NB)."""
    for nb in ((3, 5, 7) if specialise else (3,)):    # compiled once per run
        prebuilt(cache, nb, specialise)
    monkeypatch.setattr(kernel, "SPECIALISE_NB", specialise)
    kernels = {kernel.rk4_for(paper.robot().platform, nb) for nb in (3, 5, 7, 3)}
    assert len(kernels) == (3 if specialise else 1)
    for h in (1, 3):
        kin = EndogenousKinematics(paper.robot(), [3.0, 0.0, 0.0, 0.0], harmonics=h)
        p = paper.initial_configuration(harmonics=h)
        assert kin.jacobian(p).shape == (3, 2 * (2 * h + 1) + 3)
    dispatcher = next(iter(kernels)).rk4_sensitivities
    assert len(dispatcher.signatures) == 1


def fresh_kernel(platform, nb=5):
    """rk4_for as in a new process: no kernel kept in memory."""
    kernel._KERNELS.clear()
    for name in [n for n in sys.modules if n.startswith("mobman_kernel_rk4_")]:
        del sys.modules[name]
    return kernel.rk4_for(platform, nb)


def hits_misses(kern):
    """numba's cache hits and misses of the kernel's two RK4 functions."""
    stats = [kern.rk4_states.stats, kern.rk4_sensitivities.stats]
    return (sum(sum(s.cache_hits.values()) for s in stats),
            sum(sum(s.cache_misses.values()) for s in stats))


@pytest.fixture(scope="session")
def prebuilt(shared_folder):
    """``prefill(cache, nb, specialise=True)``: put the car's kernel for `nb`
    (NB_ = nb, or NB_ = 0 if not `specialise`) into `cache`, compiled once
    per run (in a folder of its own, shared by xdist's workers: a fresh
    compile there, with no CacheWarning); returns ``integrate`` of the
    freshly compiled kernel when nb = 5, else None."""
    def build(folder, nb, specialise):
        with pytest.MonkeyPatch.context() as mp:
            mp.setenv("MOBMAN_CACHE_DIR", str(folder))
            mp.setattr(kernel, "SPECIALISE_NB", specialise)
            platform = paper.robot().platform
            with warnings.catch_warnings():
                warnings.simplefilter("error", CacheWarning)
                kern = fresh_kernel(platform, nb)
            assert hits_misses(kern) == (0, 2)        # a fresh compile
            if nb == 5:
                np.save(folder / "reference.npy", integrate(kern, platform))
            kernel._KERNELS.clear()                   # no kernel kept in memory
            for name in [n for n in sys.modules if n.startswith("mobman_kernel_rk4_")]:
                del sys.modules[name]

    def prefill(cache, nb, specialise=True):
        folder = shared_folder(f"car-kernel-nb{nb}-{int(specialise)}",
                               lambda f: build(f, nb, specialise))
        shutil.copytree(folder / "kernels", cache / "kernels", dirs_exist_ok=True)
        ref = folder / "reference.npy"
        return np.load(ref) if ref.exists() else None
    return prefill


def kernel_arguments(platform):
    """(c, q0, lam, phi, h) of the car from one start, the paper's p0."""
    kin = EndogenousKinematics(paper.robot(), [3.0, 1.0, 0.5, 0.0])
    lam = paper.initial_configuration()[:10].reshape(2, 5)
    return platform.params, kin.q0, lam, kin._phi, kin.T / kin.steps


def integrate(kern, platform):
    q, S = kern.rk4_sensitivities(*kernel_arguments(platform))
    return np.concatenate([q.ravel(), S.ravel()])


def cut(path):
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])


def tape_of(kern, platform):
    q, As, Bts = kern.rk4_tape(*kernel_arguments(platform))
    return np.concatenate([q.ravel(), As.ravel(), Bts.ravel()])


@pytest.mark.slow
def test_the_adjoint_sweep_compiles_on_its_first_call_and_heals(cache, prebuilt):
    """rk4_tape is not compiled on import (a forward-route model never pays
    for it); its first call compiles it once, later processes load it, and
    a damaged cache file of it is a miss on that first call."""
    platform = paper.robot().platform
    prebuilt(cache, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        kern = fresh_kernel(platform)
        assert not kern.rk4_tape.compiled        # the wrapper: nothing yet
        assert kern.rk4_tape.dispatcher.signatures == []
        first = tape_of(kern, platform)
        tape = kern.rk4_tape                     # the dispatcher took its place
        assert tape.signatures and not tape._can_compile
        assert sum(tape.stats.cache_misses.values()) == 1
        assert np.array_equal(tape_of(kern, platform), first)
        kern = fresh_kernel(platform)            # a new process: loaded
        assert np.array_equal(tape_of(kern, platform), first)
        assert sum(kern.rk4_tape.stats.cache_hits.values()) == 1
    files = list((cache / "kernels").glob("__pycache__/rk4_*.rk4_tape-*.nbi"))
    assert len(files) == 1
    files[0].write_bytes(os.urandom(64))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kern = fresh_kernel(platform)
        assert caught == []                      # the import does not read it
        healed = tape_of(kern, platform)
    assert np.array_equal(healed, first)
    messages = [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]
    assert len(messages) == 1 and "unusable" in messages[0] and "rk4_tape" in messages[0]


@pytest.mark.slow
@pytest.mark.parametrize("damage", [
    "truncated .py", "truncated .nbi", "truncated .nbc", "garbage .nbi",
    "empty .py"])
def test_a_corrupt_kernel_cache_is_a_miss_and_is_repaired(cache, prebuilt, damage):
    platform = paper.robot().platform
    compiled = prebuilt(cache, 5)       # the cache a first process leaves
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        kern = fresh_kernel(platform)
        reference = integrate(kern, platform)
    assert hits_misses(kern) == (2, 0)          # loaded from that cache
    assert np.array_equal(reference, compiled)
    folder = cache / "kernels"
    kind = damage.split()[-1]
    if kind == ".py":
        targets = list(folder.glob("rk4_*.py"))
    else:
        targets = list(folder.glob(f"__pycache__/rk4_*{kind}"))
    assert targets
    for path in targets:
        if damage.startswith("truncated"):
            cut(path)
        elif damage.startswith("empty"):
            path.write_text("")
        else:
            path.write_bytes(os.urandom(64))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kern = fresh_kernel(platform)
        healed = integrate(kern, platform)
    # a .py rewritten as it was leaves numba's files valid: loaded again;
    # a damaged numba file is a miss: compiled again
    assert hits_misses(kern) == ((2, 0) if kind == ".py" else (0, 2))
    assert np.array_equal(healed, reference)
    cache_warnings = [w for w in caught if issubclass(w.category, CacheWarning)]
    assert len(cache_warnings) == 1
    message = str(cache_warnings[0].message)
    assert "\n" not in message
    assert ("is damaged; rewriting" if kind == ".py" else "unusable") in message
    with warnings.catch_warnings():     # repaired: the next load is clean
        warnings.simplefilter("error", CacheWarning)
        assert np.array_equal(integrate(fresh_kernel(platform), platform), reference)


@pytest.mark.slow
def test_no_usable_cache_location_compiles_in_memory(cache, prebuilt, monkeypatch):
    """A read-only kernel folder with an unwritable HOME: numba finds no
    cache locator and raises RuntimeError; that is a miss too."""
    from numba.core import caching

    def unwritable(self):
        raise PermissionError("read-only file system")

    platform = paper.robot().platform
    compiled = prebuilt(cache, 5)
    reference = integrate(fresh_kernel(platform), platform)
    assert np.array_equal(reference, compiled)
    monkeypatch.setattr(caching._CacheLocator, "ensure_cache_path", unwritable)
    with pytest.warns(CacheWarning, match="unusable") as record:
        kern = fresh_kernel(platform)
    assert "compiling in memory" in str(record[-1].message)
    assert np.array_equal(integrate(kern, platform), reference)


@pytest.mark.slow
def test_a_cache_folder_that_cannot_exist_compiles_in_memory(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("MOBMAN_CACHE_DIR", str(tmp_path / "file"))
    platform = paper.robot().platform
    with pytest.warns(CacheWarning, match="unusable"):
        kern = fresh_kernel(platform)
    assert kern.__name__ == "mobman_kernel_in_memory"
    assert np.all(np.isfinite(integrate(kern, platform)))


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write read-only folders")
def test_read_only_kernel_folder_and_home(tmp_path, cache):
    write_model(tmp_path, "romodel")
    y, _ = run_process(tmp_path, "romodel", cache)
    for root, dirs, files in os.walk(cache):
        for name in dirs + files:
            os.chmod(os.path.join(root, name), 0o555)
    os.chmod(cache, 0o555)
    env_home = tmp_path / "home"
    env_home.mkdir(mode=0o555)
    os.environ["HOME"] = str(env_home)
    try:
        again, _ = run_process(tmp_path, "romodel", cache)
    finally:
        for root, dirs, files in os.walk(cache):
            for name in dirs + files:
                os.chmod(os.path.join(root, name), 0o755)
    assert again == y


@pytest.mark.slow
def test_kernels_specialised_to_nb_give_identical_results(cache, prebuilt,
                                                          monkeypatch):
    platform = paper.robot().platform
    kin = EndogenousKinematics(paper.robot(), [3.0, 1.0, 0.5, 0.0], harmonics=1)
    p = paper.initial_configuration(harmonics=1)
    results, names = [], []
    for flag in (False, True):
        prebuilt(cache, 3, flag)        # compiled once per run
        monkeypatch.setattr(kernel, "SPECIALISE_NB", flag)
        kern = fresh_kernel(platform, 3)
        assert hits_misses(kern) == (2, 0)      # the kernel of this flag's file
        names.append(kern.__name__)
        results.append(kern.rk4_sensitivities(platform.params, kin.q0,
                                              p[:6].reshape(2, 3), kin._phi,
                                              kin.T / kin.steps))
    assert all(np.array_equal(a, b) for a, b in zip(*results))
    assert len(kernel_files(cache)) == 2      # NB_ = 0 and NB_ = 3
    assert sorted(f"mobman_kernel_{f[:-3]}" for f in kernel_files(cache)) \
        == sorted(names)                      # one kernel, one file, per flag
