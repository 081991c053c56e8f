"""Regression tests of issue 19's caches, tables, provenance and files.

Each test names its item; the probe's own case is the test where it is
cheap. Kernel tests use their own ``MOBMAN_CACHE_DIR``.
"""

import concurrent.futures as cf
import hashlib
import importlib
import json
import math
import multiprocessing
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mobman import tables
from mobman.io import write_bytes
from mobman.errors import CacheWarning

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def no_write_dir(monkeypatch):
    monkeypatch.delenv(tables.WRITE_DIR_VARIABLE, raising=False)


def run(worker, tasks, folder, columns=("i", "y"), dtypes=None, settings=None):
    return tables.run_cached(worker, tasks, settings or {}, list(columns),
                             dtypes or {"i": int, "y": float},
                             executor=cf.ThreadPoolExecutor(1), progress=False,
                             cache_dir=folder)


# --- item 3: the fingerprint follows the modules a worker imports ----------

WORKER = '''
import pc_helper_a
from pc_helper_b import offset


def work(batch, settings):
    return [(i, pc_helper_a.scale() * i + offset()) for (i,) in batch]
'''


def write_modules(folder, scale="2.0", offset="0.5", deep="1.0"):
    (folder / "pc_worker.py").write_text(WORKER)
    (folder / "pc_helper_a.py").write_text(
        f"import pc_helper_deep\n\n\ndef scale():\n"
        f"    return {scale} * pc_helper_deep.unit()\n")
    (folder / "pc_helper_b.py").write_text(
        f"def offset():\n    return {offset}\n")
    (folder / "pc_helper_deep.py").write_text(
        f"def unit():\n    return {deep}\n")


def import_modules():
    for name in ("pc_helper_deep", "pc_helper_a", "pc_helper_b", "pc_worker"):
        if name in sys.modules:
            importlib.reload(sys.modules[name])
        else:
            importlib.import_module(name)
    return sys.modules["pc_worker"]


def test_item3_fingerprint_follows_helpers_a_worker_imports(tmp_path, monkeypatch):
    src = tmp_path / "src"
    src.mkdir()
    monkeypatch.syspath_prepend(str(src))
    write_modules(src)
    worker = import_modules()
    assert tables.worker_modules(worker.work) == [
        "pc_helper_a", "pc_helper_b", "pc_helper_deep", "pc_worker"]
    tasks = [(i,) for i in range(5)]
    first = run(worker.work, tasks, tmp_path / "cache")
    assert not first.attrs["loaded"] and first.y.tolist() == [0.5, 2.5, 4.5, 6.5, 8.5]
    assert run(worker.work, tasks, tmp_path / "cache").attrs["loaded"]
    keys = {tables.fingerprint(worker.work)}
    for edit in (dict(scale="3.0"), dict(scale="3.0", offset="0.25"),
                 dict(scale="3.0", offset="0.25", deep="-1.0")):
        write_modules(src, **edit)
        worker = import_modules()
        keys.add(tables.fingerprint(worker.work))
        table = run(worker.work, tasks, tmp_path / "cache")
        assert not table.attrs["loaded"]       # the probe: loaded=True before
        s, o, d = (float(edit.get(k, v)) for k, v in
                   (("scale", 2.0), ("offset", 0.5), ("deep", 1.0)))
        assert table.y.tolist() == [s * d * i + o for i in range(5)]
    assert len(keys) == 4
    assert tables.fingerprint(worker.work) == tables.fingerprint(worker.work)


def test_item3_installed_and_standard_modules_are_not_walked():
    """This module imports numpy, pandas, pytest, json and mobman: none is
    user code (their versions, or the package fingerprint, key them)."""
    assert tables.worker_modules(echo) == [echo.__module__]


# --- item 4: every cell round-trips ------------------------------------------

SPECIAL_STRINGS = ["", "NA", "None", "nan", "null", "N/A", "NaN", "-nan", "#N/A",
                   "n/a", "NULL", "<NA>", "True", "1", "-0", "1e5", " ", " x ",
                   "a,b", 'q"x', "line\nbreak", "cr\rx", "tab\tx", "é中", "#"]
SPECIAL_FLOATS = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -5e-324,
                  1e-310, 2.2250738585072014e-308, 1.7976931348623157e308,
                  0.1, 1 / 3, -2.5, 1e16 + 2]
SPECIAL_INTS = [0, -1, 1, 2 ** 63 - 1, -2 ** 63, 10 ** 15]


def random_value(rng, kind):
    if kind == "float":
        if rng.random() < 0.5:
            return SPECIAL_FLOATS[rng.integers(len(SPECIAL_FLOATS))]
        return float(rng.normal() * 10.0 ** rng.integers(-300, 300))
    if kind == "int":
        if rng.random() < 0.3:
            return SPECIAL_INTS[rng.integers(len(SPECIAL_INTS))]
        return int(rng.integers(-10 ** 9, 10 ** 9))
    if kind == "bool":
        return bool(rng.random() < 0.5)
    if rng.random() < 0.05:
        return None if rng.random() < 0.5 else math.nan   # stored as ""
    if rng.random() < 0.6:
        return SPECIAL_STRINGS[rng.integers(len(SPECIAL_STRINGS))]
    alphabet = list("ab ,\"'\n\r\t;:#-.0123456789eNAé")
    return "".join(rng.choice(alphabet, size=rng.integers(0, 6)))


def same_cell(a, b, kind):
    if kind == "float":
        a, b = float(a), float(b)
        return (math.isnan(a) and math.isnan(b)) or (
            a == b and math.copysign(1, a) == math.copysign(1, b))
    if kind == "str":
        return type(a) is str and type(b) is str and a == b
    if kind == "bool":
        return isinstance(b, (bool, np.bool_)) and bool(a) == bool(b)
    return (isinstance(b, np.integer) and not isinstance(b, np.bool_)
            and int(a) == int(b))


def test_item4_random_tables_of_every_dtype_round_trip(tmp_path):
    """Property test (seeded numpy generator; hypothesis is not in the venv)."""
    rng = np.random.default_rng(19)
    kinds = ["float", "int", "bool", "str"]
    for case in range(300):
        ncol = int(rng.integers(1, 5))
        types = {f"c{j}": kinds[rng.integers(4)] for j in range(ncol)}
        if case < 4:                      # one column of each kind alone
            types = {"c0": kinds[case]}
        rows = [tuple(random_value(rng, t) for t in types.values())
                for _ in range(int(rng.integers(1, 9)))]
        table = tables._typed(pd.DataFrame(rows, columns=list(types)), types)
        meta = {"worker": "w", "parameters": {}, "tasks": str(case),
                "rows": len(rows), "columns": list(types), "dtypes": types}
        assert tables._save(tmp_path, f"t{case}", meta, table)
        with warnings.catch_warnings():
            warnings.simplefilter("error", CacheWarning)
            back = tables._load(tmp_path, f"t{case}", meta)
        assert list(back.columns) == list(table.columns)
        for j, (c, kind) in enumerate(types.items()):
            for i in range(len(rows)):
                a, b = table[c].iloc[i], back[c].iloc[i]
                assert same_cell(a, b, kind), (case, c, i, a, b)
                given = rows[i][j]
                if kind == "str" and not isinstance(given, str):
                    given = ""                   # a missing string
                assert same_cell(given, b, kind), (case, c, i, rows[i][j], b)


def echo(batch, settings):
    """A module-level worker returning its tasks as rows."""
    return [tuple(t) for t in batch]


def test_item4_the_probes_strings_come_back_as_strings(tmp_path):
    tasks = [(i, s) for i, s in enumerate(["", "NA", "None", "nan", "null", "N/A"])]
    dtypes = {"i": int, "s": str}
    first = run(echo, tasks, tmp_path, columns=("i", "s"), dtypes=dtypes)
    again = run(echo, tasks, tmp_path, columns=("i", "s"), dtypes=dtypes)
    assert again.attrs["loaded"]
    assert again.s.tolist() == first.s.tolist() == [s for _, s in tasks]


# --- item 23: cache_dir="" -----------------------------------------------------


def test_item23_an_empty_cache_dir_is_refused_and_nothing_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="cache_dir must be a folder path or None"):
        run(echo, [(1, 2.0)], "")
    assert list(tmp_path.iterdir()) == []


# --- item 24: two concurrent writers ----------------------------------------

PAIR_ROWS = 3000


def pair_table(value):
    return pd.DataFrame({"i": np.arange(PAIR_ROWS), "y": np.full(PAIR_ROWS, value)})


PAIR_META = {"worker": "w", "parameters": {}, "tasks": "t", "rows": PAIR_ROWS,
             "columns": ["i", "y"], "dtypes": {"i": "int", "y": "float"}}


def pair_writer(folder, value, barrier, trials):
    table = pair_table(value)
    for _ in range(trials):
        barrier.wait()
        tables._save(Path(folder), "pair", PAIR_META, table)
        barrier.wait()


def check_pair(folder, values):
    record = json.loads((folder / "pair.json").read_text())
    data = (folder / "pair.csv").read_bytes()
    assert record["sha256"] == hashlib.sha256(data).hexdigest(), "mixed pair"
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        table = tables._load(folder, "pair", PAIR_META)
    assert table is not None and table.y.iloc[0] in values
    assert (table.y == table.y.iloc[0]).all()


def test_item24_concurrent_writers_leave_one_writers_pair(tmp_path):
    """Two processes write the same table with different contents, many
    times at once (started by a barrier); a third reads meanwhile. Every
    pair on disk is one writer's, and every read is one writer's table."""
    ctx = multiprocessing.get_context("fork")
    trials = 150
    barrier = ctx.Barrier(3)
    tables._save(tmp_path, "pair", PAIR_META, pair_table(1.0))
    writers = [ctx.Process(target=pair_writer, args=(str(tmp_path), v, barrier, trials))
               for v in (1.0, 2.0)]
    for w in writers:
        w.start()
    try:
        for _ in range(trials):
            barrier.wait(timeout=60)
            with warnings.catch_warnings():     # reads during the writes
                warnings.simplefilter("error", CacheWarning)
                for _ in range(3):
                    table = tables._load(tmp_path, "pair", PAIR_META)
                    assert table is not None and table.y.iloc[0] in (1.0, 2.0)
                    assert (table.y == table.y.iloc[0]).all()
            barrier.wait(timeout=60)
            check_pair(tmp_path, (1.0, 2.0))
    finally:
        for w in writers:
            w.join(timeout=60)
            if w.is_alive():
                w.kill()
    assert [w.exitcode for w in writers] == [0, 0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pair.csv", "pair.json"]


def test_item24_a_mixed_pair_is_never_accepted(tmp_path):
    tables._save(tmp_path, "pair", PAIR_META, pair_table(1.0))
    csv_one = (tmp_path / "pair.csv").read_bytes()
    tables._save(tmp_path, "pair", PAIR_META, pair_table(2.0))
    (tmp_path / "pair.csv").write_bytes(csv_one)      # CSV of 1, JSON of 2
    with pytest.warns(CacheWarning, match="content hash differs"):
        assert tables._load(tmp_path, "pair", PAIR_META) is None


# --- items 5, 13, 16 (git), 21 and issue 15 item 8: provenance --------------

from mobman import provenance  # noqa: E402


def git(cwd, *args):
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@example.org",
                    *args], cwd=cwd, check=True, capture_output=True)


def git_repo(folder, project_name):
    folder.mkdir(parents=True)
    (folder / "pyproject.toml").write_text(
        f'[project]\nname = "{project_name}"\nversion = "1"\n')
    (folder / "mobman").mkdir()
    (folder / "mobman" / "__init__.py").write_text("X = 1\n")
    git(folder, "init", "-q")
    git(folder, "add", "-A")
    git(folder, "commit", "-qm", "first")
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=folder, check=True,
                          capture_output=True, text=True).stdout.strip()


def site_packages(project):
    """A virtual environment's copy of the package inside `project`."""
    site = project / ".venv" / "lib" / "python3.11" / "site-packages"
    shutil.copytree(project / "mobman", site / "mobman")
    return site


def test_item5_mobman_in_another_projects_venv_has_no_git_commit(tmp_path, monkeypatch):
    git_repo(tmp_path / "project", "someone-elses-project")
    site = site_packages(tmp_path / "project")
    commit, dirty, source = provenance._commit(site)
    assert commit is None and dirty is None
    assert "another project's" in source and str(tmp_path / "project") in source
    monkeypatch.setattr(provenance, "_ROOT", site)       # the probe's case
    record = provenance.build_record()
    assert record["commit"] is None and record["commit_source"] == source


def test_item5_an_installed_copy_inside_mobmans_own_repo_is_not_its_tree(tmp_path):
    git_repo(tmp_path / "mobman-src", "mobman")
    commit, _, source = provenance._commit(site_packages(tmp_path / "mobman-src"))
    assert commit is None and "installed copy" in source


def test_item5_untracked_files_in_the_package_are_dirty(tmp_path):
    repo = tmp_path / "mobman-src"
    head = git_repo(repo, "mobman")
    assert provenance._commit(repo) == (head, False, "git")
    (repo / "notes.txt").write_text("untracked, outside the package\n")
    assert provenance._commit(repo) == (head, False, "git")
    (repo / "mobman" / "sub").mkdir()
    (repo / "mobman" / "sub" / "newmodule.py").write_text("Y = 2\n")  # the probe
    assert provenance._commit(repo) == (head, True, "git")
    shutil.rmtree(repo / "mobman" / "sub")
    (repo / "mobman" / "__init__.py").write_text("X = 2\n")
    assert provenance._commit(repo) == (head, True, "git")


def test_item16_git_missing_from_the_path_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    commit, dirty, source = provenance._commit(ROOT)
    assert commit is None and dirty is None
    assert source == "unknown (git is not on the PATH; no SOURCE_COMMIT file)"


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to give a repository "
                    "to another user")
def test_item16_a_repository_git_refuses_says_dubious_ownership(tmp_path, monkeypatch):
    repo = tmp_path / "mobman-src"
    git_repo(repo, "mobman")
    for path in [repo, *repo.rglob("*")]:
        os.lchown(path, 65534, 65534)            # nobody
    monkeypatch.setenv("GIT_CONFIG_GLOBAL", os.devnull)   # no safe.directory
    monkeypatch.setenv("GIT_CONFIG_NOSYSTEM", "1")
    commit, _, source = provenance._commit(repo)
    assert commit is None
    assert "dubious ownership" in source and str(repo) in source
    assert "neither a git checkout" not in source


def test_item16_no_repository_at_all_keeps_its_message(tmp_path):
    assert provenance._commit(tmp_path)[2] == (
        "unknown (neither a git checkout nor a source archive)")


@pytest.mark.parametrize("args, message", [
    (["--json", "/etc/passwd/x"], "--json must be a file path in a folder"),
    (["--json", "{tmp}"], "--json must be a file path, got the folder"),
    (["--markdown", "{tmp}/file/p.md"], "--markdown must be a file path in a folder"),
    (["--lock", "/missing"], "--lock must be an existing file"),
    (["--lock", "{tmp}"], "--lock must be an existing file"),
    (["--frobnicate"], "unrecognized arguments"),
])
def test_item13_provenance_cli_bad_paths_are_one_line_exit_2(tmp_path, capsys,
                                                             args, message):
    (tmp_path / "file").write_text("x")
    args = [a.format(tmp=tmp_path) for a in args]
    try:
        status = provenance.main(args)
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("python -m mobman.provenance: error: ")
    assert message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_item13_provenance_module_exits_2_in_a_process(tmp_path):
    res = subprocess.run([sys.executable, "-m", "mobman.provenance", "--json",
                          str(tmp_path)], capture_output=True, text=True)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr


def test_item21_provenance_json_has_the_mode_of_other_outputs(tmp_path):
    old = os.umask(0o022)
    try:
        path = provenance.write_provenance(tmp_path, {"commit": None})
        other = write_bytes(tmp_path / "results.csv", "a\n")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644 == other.stat().st_mode & 0o777


def test_issue15_item8_build_record_lists_casadi_and_ompl(monkeypatch):
    from importlib import metadata

    record = provenance.build_record()
    for name in ("casadi", "ompl"):
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed = None
        assert record["packages"][name] == installed
        assert f"| {name} | {installed or 'not installed'} |" in \
            provenance.to_markdown(record)
    missing = {**record, "packages": {**record["packages"], "ompl": None}}
    assert "| ompl | not installed |" in provenance.to_markdown(missing)


# --- item 2: the kernel key follows helpers reached as module attributes ----

from mobman import kernel  # noqa: E402

ATTR_MODEL = '''
"""A one-dimensional user model: q' = scale() u, y = q (helpers as attributes)."""
import pc_helpers_mod
import pc_pkg

from mobman.model import MobileManipulator, Platform, TaskMap


def fields(q, u, c, B, A):
    B[0, 0] = pc_helpers_mod.scale() * pc_pkg.sub.factor() + pc_helpers_mod.GAIN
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
ATTR_RUN = """
import numpy as np
import pc_attr_model
from mobman import EndogenousKinematics
kin = EndogenousKinematics(pc_attr_model.robot(), [0.0], harmonics=1)
p = np.zeros(kin.size); p[0] = 1.0
print(repr(float(kin.output(p)[0])))
"""


def write_attr_model(folder, scale="2.0", factor="1.0", gain="0.0"):
    (folder / "pc_attr_model.py").write_text(ATTR_MODEL)
    (folder / "pc_helpers_mod.py").write_text(
        f"import numba\n\nGAIN = {gain}\n\n\n@numba.njit\ndef scale():\n"
        f"    return {scale}\n")
    (folder / "pc_pkg").mkdir(exist_ok=True)
    (folder / "pc_pkg" / "__init__.py").write_text("from . import sub\n")
    (folder / "pc_pkg" / "sub.py").write_text(
        f"import numba\n\n\n@numba.njit\ndef factor():\n    return {factor}\n")


def test_item2_kernel_key_follows_module_attributes(tmp_path, monkeypatch):
    """In-process: the key changes with a helper reached as ``mod.f()``, a
    function of a subpackage reached as ``pkg.sub.f()``, and a module
    attribute read as ``mod.GAIN`` changed at run time."""
    monkeypatch.syspath_prepend(str(tmp_path))
    write_attr_model(tmp_path)
    names = ("pc_helpers_mod", "pc_pkg.sub", "pc_pkg", "pc_attr_model")
    for name in names:
        sys.modules.pop(name, None)
    try:
        model = importlib.import_module("pc_attr_model")
        keys = [kernel.kernel_key(model.fields, 1, 1)]
        assert kernel.kernel_key(model.fields, 1, 1) == keys[0]
        sys.modules["pc_helpers_mod"].GAIN = 0.5          # run-time change
        keys.append(kernel.kernel_key(model.fields, 1, 1))
        for edit in (dict(scale="3.0"), dict(scale="3.0", factor="2.0")):
            write_attr_model(tmp_path, **edit)
            for name in names:
                importlib.reload(sys.modules[name])
            keys.append(kernel.kernel_key(model.fields, 1, 1))
        assert len(set(keys)) == len(keys) == 4
    finally:
        for name in names:
            sys.modules.pop(name, None)


def test_item2_attribute_chains_read_from_the_bytecode():
    def f():
        return a.b.c() + d.e + g()    # noqa: F821 - names are only read

    assert kernel._attribute_chains(f.__code__) == {"a": {("b", "c")}, "d": {("e",)}}


def run_attr_model(folder, cache):
    env = {**os.environ, "MOBMAN_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join([str(folder)] + sys.path)}
    res = subprocess.run([sys.executable, "-c", ATTR_RUN], capture_output=True,
                         text=True, env=env, cwd=folder)
    assert res.returncode == 0, res.stderr
    return float(res.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def attr_cache(shared_folder):
    """``fill(cache)``: copy into `cache` the kernel cache a first process
    running the attribute model (as written by ``write_attr_model()``)
    leaves, compiled once per run; returns the y it printed."""
    def build(folder):
        (folder / "model").mkdir()
        write_attr_model(folder / "model")
        y = run_attr_model(folder / "model", folder / "cache")
        (folder / "y").write_text(repr(y))

    def fill(cache):
        folder = shared_folder("attr-model-kernel", build)
        shutil.copytree(folder / "cache", cache)
        return float((folder / "y").read_text())
    return fill


@pytest.mark.slow
def test_item2_editing_an_attribute_helper_between_processes(tmp_path, attr_cache):
    """The probe's case: ``helpers_mod.scale()`` edited between two
    processes; the second must not load the old kernel."""
    cache = tmp_path / "cache"
    write_attr_model(tmp_path)
    assert attr_cache(cache) == pytest.approx(2.0, rel=1e-12)   # a first process
    assert run_attr_model(tmp_path, cache) == pytest.approx(2.0, rel=1e-12)
    write_attr_model(tmp_path, scale="3.0")
    assert run_attr_model(tmp_path, cache) == pytest.approx(3.0, rel=1e-12)
    write_attr_model(tmp_path, scale="3.0", factor="2.0")
    assert run_attr_model(tmp_path, cache) == pytest.approx(6.0, rel=1e-12)
    assert len(list((cache / "kernels").glob("rk4_*.py"))) == 3


# --- item 12: corrupt numba cache files of the package's own functions ------

TINY = '''
import numba
from mobman.kernel import guarded_cache


def _twice(x):
    return 2.0 * x


twice = guarded_cache(numba.njit(cache=True)(_twice))
'''


def fresh_tiny(folder):
    (folder / "pc_tiny.py").write_text(TINY)
    sys.modules.pop("pc_tiny", None)
    return importlib.import_module("pc_tiny").twice


@pytest.mark.parametrize("damage", ["truncated .nbi", "garbage .nbi", "garbage .nbc",
                                    "empty .nbc"])
def test_item12_a_corrupt_numba_cache_file_is_a_miss(tmp_path, monkeypatch, damage):
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert fresh_tiny(tmp_path)(1.5) == 3.0
    kind = damage.split()[-1]
    targets = list((tmp_path / "__pycache__").glob(f"pc_tiny._twice-*{kind}"))
    assert targets
    for path in targets:
        data = path.read_bytes()
        path.write_bytes({"truncated": data[:len(data) // 2], "garbage": os.urandom(64),
                          "empty": b""}[damage.split()[0]])
    with pytest.warns(CacheWarning, match="unusable") as record:
        assert fresh_tiny(tmp_path)(1.5) == 3.0        # UnpicklingError before
    assert len(record) == 1 and "\n" not in str(record[0].message)
    with warnings.catch_warnings():                   # repaired: a clean hit
        warnings.simplefilter("error", CacheWarning)
        twice = fresh_tiny(tmp_path)
        assert twice(1.5) == 3.0
    assert sum(twice.stats.cache_hits.values()) == 1
    sys.modules.pop("pc_tiny", None)


def test_item12_a_cache_that_cannot_be_saved_warns_and_runs(tmp_path, monkeypatch):
    from numba.core import caching

    def full(self, key, data):
        raise OSError(28, "No space left on device")

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(caching.IndexDataCacheFile, "save", full)
    with pytest.warns(CacheWarning, match="cannot be saved"):
        assert fresh_tiny(tmp_path)(2.0) == 4.0
    sys.modules.pop("pc_tiny", None)


FROZEN_RUN = """
import warnings
import numpy as np
from mobman import frozen
from mobman.errors import CacheWarning
warnings.simplefilter("always", CacheWarning)
J = np.array([[1.0, 0.5, 0.0, 0.2], [0.0, 1.0, 0.3, 0.0], [0.1, 0.0, 1.0, 0.4]])
E = np.vstack([J, [[0.0, 0.0, 0.0, 1.0]]])
out = [frozen._pinv_frozen(J), frozen._extended_frozen(J, E),
       frozen._adjoint_frozen(J), frozen.dexterity(J), frozen.all_finite(J),
       frozen.equal(J, J)]
print(repr([np.asarray(x).tolist() for x in frozen._pinv_frozen(J)]
           + [float(frozen.dexterity(J)), bool(frozen.all_finite(J))]))
print(frozen.__file__)
"""


@pytest.mark.slow
def test_item12_corrupt_frozen_cache_in_the_package_pycache(tmp_path):
    """The probe's case: frozen.*.nbi/.nbc of the package's own __pycache__
    damaged (those of the three quickest functions, to keep the test short:
    the others compile for half a minute); the next process recompiles
    them with warnings."""
    shutil.copytree(ROOT / "mobman", tmp_path / "mobman",
                    ignore=shutil.ignore_patterns("*.pyc"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)

    def run_frozen():
        res = subprocess.run([sys.executable, "-c", FROZEN_RUN], capture_output=True,
                             text=True, env=env, cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        values, where = res.stdout.strip().splitlines()[-2:]
        assert where == str(tmp_path / "mobman" / "frozen.py")
        return values, res.stderr

    reference, _ = run_frozen()
    damaged = sorted(p for p in (tmp_path / "mobman" / "__pycache__").glob(
        "frozen.*.nb[ic]") if p.name.split(".")[1].split("-")[0] in (
            "all_finite", "equal", "dexterity"))
    assert {p.suffix for p in damaged} == {".nbi", ".nbc"}
    for i, path in enumerate(damaged):
        data = path.read_bytes()
        path.write_bytes(data[:len(data) // 2] if i % 2 else os.urandom(64))
    values, stderr = run_frozen()
    assert values == reference
    assert "UnpicklingError" in stderr and "unusable" in stderr
    assert "Traceback" not in stderr
    values, stderr = run_frozen()
    assert values == reference and "CacheWarning" not in stderr


# --- item 22: a read-only, already filled MOBMAN_CACHE_DIR ------------------

RO_RUN = ATTR_RUN + """
from mobman import kernel
hits = misses = 0
for mod in kernel._KERNELS.values():
    for name in ("rk4_states", "rk4_sensitivities"):
        stats = getattr(mod, name).stats
        hits += sum(stats.cache_hits.values())
        misses += sum(stats.cache_misses.values())
print(hits, misses, kernel._KERNELS and next(iter(kernel._KERNELS.values())).__name__)
"""


def read_only_mount_works(folder):
    """Whether ``unshare -m`` and a read-only bind mount work here (root)."""
    probe = folder / "probe"
    probe.mkdir()
    try:
        res = subprocess.run(
            ["unshare", "-m", "sh", "-c",
             'mount --bind -o ro "$0" "$0" && ! touch "$0/f" 2>/dev/null', str(probe)],
            capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        shutil.rmtree(probe)
    return res.returncode == 0


def run_read_only(folder, cache, home):
    """RO_RUN in a mount namespace where `cache` is a read-only bind mount."""
    env = {**os.environ, "MOBMAN_CACHE_DIR": str(cache), "HOME": str(home),
           "PYTHONPATH": os.pathsep.join([str(folder)] + sys.path)}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("XDG_CACHE_HOME", None)
    res = subprocess.run(
        ["unshare", "-m", "sh", "-c", 'mount --bind -o ro "$0" "$0" && shift && exec "$@"',
         str(cache), "--", sys.executable, "-W", "always::mobman.errors.CacheWarning",
         "-c", RO_RUN], capture_output=True, text=True, env=env, cwd=folder)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    hits, misses, name = lines[-1].split()
    return float(lines[-2]), int(hits), int(misses), name, res.stderr


def tree(folder):
    return sorted((str(p.relative_to(folder)), p.stat().st_mtime_ns)
                  for p in Path(folder).rglob("*"))


@pytest.mark.slow
def test_item22_a_read_only_filled_cache_dir_is_used(tmp_path, attr_cache):
    if not read_only_mount_works(tmp_path):
        pytest.skip("no read-only bind mount here (needs root and unshare -m)")
    cache, home = tmp_path / "cache", tmp_path / "home"
    home.mkdir()
    write_attr_model(tmp_path)
    reference = attr_cache(cache)       # the cache a first process fills
    before = tree(cache)
    y, hits, misses, name, stderr = run_read_only(tmp_path, cache, home)
    assert y == reference
    assert (hits, misses) == (2, 0), stderr           # loaded, not recompiled
    assert name.startswith("mobman_kernel_rk4_")
    assert "CacheWarning" not in stderr, stderr
    assert tree(cache) == before and list(home.iterdir()) == []
    # an empty read-only folder: one warning, an in-memory kernel, no litter
    empty = tmp_path / "empty"
    (empty / "kernels").mkdir(parents=True)
    y, hits, misses, name, stderr = run_read_only(tmp_path, empty, home)
    assert y == reference and name == "mobman_kernel_in_memory"
    warned = [line for line in stderr.splitlines() if "CacheWarning" in line]
    assert len(warned) == 1 and "not writable" in warned[0]
    assert "compiling in memory" in warned[0]
    assert tree(empty) == [("kernels", (empty / "kernels").stat().st_mtime_ns)]
    assert list(home.iterdir()) == []


def test_item12_every_cached_numba_function_of_the_package_is_guarded():
    """Every ``cache=True`` numba function in mobman's modules has the cache of
    :func:`mobman.kernel.guarded_cache` (an unreadable file is a miss), not
    numba's own, which raises on a damaged index."""
    import importlib
    import pkgutil

    import numba

    import mobman
    from mobman import kernel

    guarded = type(kernel.guarded_cache(numba.njit(cache=True)(lambda v: v))._cache)
    unguarded = []
    for info in pkgutil.walk_packages(mobman.__path__, "mobman."):
        if info.name.endswith(("kernel_template", "loop_template", "__main__")):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if (isinstance(obj, numba.core.registry.CPUDispatcher)
                    and obj.py_func.__module__ == info.name
                    and type(obj._cache).__name__ != "NullCache"
                    and type(obj._cache) is not guarded):
                unguarded.append(f"{info.name}.{name}")
    assert not unguarded, unguarded
