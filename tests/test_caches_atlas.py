"""atlas.run_cached: checked tables, misses on any bad file, nothing lost."""

import concurrent.futures as cf
import hashlib
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mobman import atlas
from mobman.errors import CacheWarning

COLUMNS = ["i", "x", "even", "label"]
DTYPES = {"i": int, "x": float, "even": bool, "label": str}
TASKS = [(i,) for i in range(100)]
SETTINGS = {"scale": 0.1}
CALLS = []


def square(batch, settings):
    """A module-level worker: one row per task."""
    CALLS.append(len(batch))
    return [(i, settings["scale"] * i * i, i % 2 == 0, f"n{i}") for (i,) in batch]


def short_worker(batch, settings):
    return square(batch, settings)[:-1]


def run(folder, **kwargs):
    args = dict(executor=cf.ThreadPoolExecutor(2), progress=False,
                cache_dir=folder)
    args.update(kwargs)
    return atlas.run_cached(square, TASKS, SETTINGS, COLUMNS, DTYPES, **args)


@pytest.fixture(autouse=True)
def no_write_dir(monkeypatch):
    monkeypatch.delenv(atlas.WRITE_DIR_VARIABLE, raising=False)


def files(folder):
    return sorted(Path(folder).glob("atlas-*"))


def test_run_cached_computes_saves_and_reloads(tmp_path):
    CALLS.clear()
    table = run(tmp_path)
    assert list(table.columns) == COLUMNS and len(table) == 100
    assert table.i.tolist() == list(range(100))            # task order
    assert table.x.iloc[7] == pytest.approx(4.9) and table.even.iloc[4]
    assert not table.attrs["loaded"] and sum(CALLS) == 100
    assert len(CALLS) == 2                                  # BATCH = 50
    assert table.attrs["parameters"] == {"scale": 0.1,
                                         "code": atlas.fingerprint(square)}
    csv, meta = files(tmp_path)
    record = json.loads(meta.read_text())
    assert record["rows"] == 100 and record["columns"] == COLUMNS
    assert record["sha256"] == hashlib.sha256(csv.read_bytes()).hexdigest()
    CALLS.clear()
    again = run(tmp_path)
    assert again.attrs["loaded"] and not CALLS and again.equals(table)
    other = atlas.run_cached(square, TASKS[:10], SETTINGS, COLUMNS, DTYPES,
                             executor=cf.ThreadPoolExecutor(1), progress=False,
                             cache_dir=tmp_path)
    assert not other.attrs["loaded"] and len(other) == 10
    assert len(files(tmp_path)) == 4


def lines(csv):
    return csv.read_text().splitlines(keepends=True)


DAMAGE = {
    "cut at a line boundary": lambda csv, meta: csv.write_text(
        "".join(lines(csv)[:71])),
    "header only": lambda csv, meta: csv.write_text(lines(csv)[0]),
    "duplicated rows": lambda csv, meta: csv.write_text(
        "".join(lines(csv) + lines(csv)[1:11])),
    "a NaN cell": lambda csv, meta: csv.write_text(
        csv.read_text().replace("\n3,0.9", "\n3,nan", 1)),
    "flipped bool": lambda csv, meta: csv.write_text(
        csv.read_text().replace("True", "False", 1)),
    "cut mid-line": lambda csv, meta: csv.write_bytes(csv.read_bytes()[:777]),
    "truncated JSON": lambda csv, meta: meta.write_bytes(meta.read_bytes()[:50]),
    "missing JSON": lambda csv, meta: meta.unlink(),
    "missing CSV": lambda csv, meta: csv.unlink(),
    "binary garbage": lambda csv, meta: csv.write_bytes(bytes(range(256))),
    "hash of the edit recomputed": lambda csv, meta: refresh_hash(
        csv, meta, "".join(lines(csv)[:71])),
    "other parameters": lambda csv, meta: meta.write_text(meta.read_text().replace(
        '"scale": 0.1', '"scale": 0.2')),
}


def refresh_hash(csv, meta, text):
    """An edit whose hash is updated too: the row count still catches it."""
    csv.write_text(text)
    record = json.loads(meta.read_text())
    record["sha256"] = hashlib.sha256(csv.read_bytes()).hexdigest()
    meta.write_text(json.dumps(record))


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_bad_table_file_is_a_miss_and_is_repaired(tmp_path, damage):
    fresh = run(tmp_path)
    csv, meta = files(tmp_path)
    before = csv.read_bytes()
    DAMAGE[damage](csv, meta)
    with pytest.warns(CacheWarning, match="recomputing") as record:
        table = run(tmp_path)
    assert all("\n" not in str(w.message) for w in record)
    assert not table.attrs["loaded"] and table.equals(fresh)
    assert csv.read_bytes() == before          # overwritten with the good table
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        assert run(tmp_path).attrs["loaded"]


@pytest.mark.parametrize("where", ["a file", "under a file", "/proc"])
def test_an_unwritable_cache_dir_warns_and_returns_the_table(tmp_path, where):
    (tmp_path / "file").write_text("x")
    folder = {"a file": tmp_path / "file", "under a file": tmp_path / "file" / "sub",
              "/proc": Path("/proc/mobman-no-such-folder")}[where]
    with pytest.warns(CacheWarning, match="cannot save"):
        table = run(folder)
    assert len(table) == 100 and not table.attrs["loaded"]
    assert (tmp_path / "file").read_text() == "x"


def test_the_write_dir_takes_every_new_table(tmp_path, monkeypatch):
    tracked, build = tmp_path / "tracked", tmp_path / "build"
    run(tracked)                               # the committed table
    snapshot = {p.name: p.read_bytes() for p in files(tracked)}
    monkeypatch.setenv(atlas.WRITE_DIR_VARIABLE, str(build))
    assert run(tracked).attrs["loaded"]        # read from cache_dir
    assert not build.exists()
    new = atlas.run_cached(square, TASKS[:20], SETTINGS, COLUMNS, DTYPES,
                           executor=cf.ThreadPoolExecutor(1), progress=False,
                           cache_dir=tracked)
    assert not new.attrs["loaded"] and len(files(build)) == 2
    again = atlas.run_cached(square, TASKS[:20], SETTINGS, COLUMNS, DTYPES,
                             executor=cf.ThreadPoolExecutor(1), progress=False,
                             cache_dir=tracked)
    assert again.attrs["loaded"] and again.equals(new)   # read from the write dir
    # a broken tracked table is recomputed into the write dir, not repaired
    DAMAGE["cut mid-line"](*files(tracked))
    broken = {p.name: p.read_bytes() for p in files(tracked)}
    with pytest.warns(CacheWarning):
        assert not run(tracked).attrs["loaded"]
    assert {p.name: p.read_bytes() for p in files(tracked)} == broken
    assert len(files(build)) == 4 and snapshot.keys() == broken.keys()


def test_without_cache_dir_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.setenv(atlas.WRITE_DIR_VARIABLE, str(tmp_path / "build"))
    monkeypatch.chdir(tmp_path)
    assert not run(None).attrs["loaded"]
    assert list(tmp_path.iterdir()) == []


def test_a_worker_returning_too_few_rows_is_an_error(tmp_path):
    with pytest.raises(RuntimeError, match="49 rows for 50 tasks"):
        atlas.run_cached(short_worker, TASKS, SETTINGS, COLUMNS, DTYPES,
                         executor=cf.ThreadPoolExecutor(1), progress=False,
                         cache_dir=tmp_path)
    assert files(tmp_path) == []


@pytest.mark.parametrize("kwargs, match", [
    (dict(worker=lambda b, s: []), "worker must be a module-level function"),
    (dict(settings={"f": print}), "setting 'f' must be JSON-able"),
    (dict(settings={"x": float("nan")}), "setting 'x' must be JSON-able"),
    (dict(settings=[1]), "settings must be a dict"),
    (dict(tasks=[(object(),)]), "tasks must be JSON-able"),
    (dict(tasks=[]), "tasks must not be empty"),
    (dict(columns=["i", "i"]), "columns must be distinct"),
    (dict(dtypes={"i": int}), "dtypes must give a type for each"),
    (dict(dtypes={**DTYPES, "x": complex}), "dtypes must be float, int, bool or str"),
    (dict(name="../up"), "name must be letters"),
])
def test_run_cached_bad_arguments(tmp_path, kwargs, match):
    args = dict(worker=square, tasks=TASKS, settings=SETTINGS, columns=COLUMNS,
                dtypes=DTYPES, progress=False, cache_dir=tmp_path,
                executor=cf.ThreadPoolExecutor(1))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        atlas.run_cached(**args)
    assert list(tmp_path.iterdir()) == []


def copy_package(tmp_path):
    root = tmp_path / "pkg"
    shutil.copytree(Path(atlas.__file__).parent, root,
                    ignore=shutil.ignore_patterns("__pycache__"))
    return root


def test_fingerprint_covers_every_module_but_the_presentational(tmp_path):
    names = atlas.source_files()
    assert "kernel.py" in names and "kernel_template.py" in names
    assert "io.py" in names and "atlas.py" in names
    assert not any(n.startswith("figures/") for n in names)
    assert "cli.py" not in names and "bench.py" not in names
    root = copy_package(tmp_path)
    base = atlas.fingerprint(root=root)
    assert base == atlas.fingerprint()
    (root / "newmodule.py").write_text("X = 1\n")
    assert atlas.fingerprint(root=root) != base
    (root / "newmodule.py").unlink()
    (root / "figures" / "_base.py").write_text("# restyled\n")
    (root / "cli.py").write_text("# reworded\n")
    assert atlas.fingerprint(root=root) == base
    (root / "kernel.py").write_text((root / "kernel.py").read_text() + "\n")
    assert atlas.fingerprint(root=root) != base


def test_fingerprint_covers_an_outside_worker():
    assert atlas.fingerprint(square) != atlas.fingerprint()
    assert atlas.fingerprint(atlas.run_batch) == atlas.fingerprint()


class NoWork(cf.Executor):
    """An executor that fails the test if anything is submitted."""

    def submit(self, *args, **kwargs):
        raise AssertionError("work was sent before the options were checked")


@pytest.mark.parametrize("kwargs, match", [
    (dict(gamma=-1), "gamma must be > 0"),
    (dict(tol=-1), "tol must be > 0"),
    (dict(harmonics=2.5), "harmonics must be an integer"),
    (dict(harmonics=-1), "harmonics must be >= 0"),
    (dict(radii=[]), "radii must not be empty"),
    (dict(angles=[]), "angles must not be empty"),
    (dict(headings=[]), "headings must not be empty"),
    (dict(radii=[np.nan]), "radii must be finite"),
    (dict(algorithms=()), "algorithms must be a non-empty"),
    (dict(algorithms="pinv"), "algorithms must be a non-empty"),
    (dict(method="rk4"), "unknown method 'rk4'"),
    (dict(frobnicate=1), "unknown option .*'frobnicate'"),
    (dict(nullspace=print), "option 'nullspace' must be JSON-able"),
    (dict(algorithms=("adjoint",), nullspace="dexterity"), "nullspace applies"),
    (dict(algorithms=("damped",), damping=-0.1), "damping must be >= 0"),
    (dict(damping=0.1), "damping applies"),
    (dict(q04=np.nan), "q04 must be finite"),
    (dict(x02="a"), "x02 must be a number"),
])
def test_sweep_checks_every_option_before_any_work(kwargs, match):
    args = dict(radii=[2.0], angles=[0.0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        atlas.sweep(**args, executor=NoWork(), progress=False)


@pytest.mark.slow
def test_sweep_table_keeps_its_parameters(tmp_path):
    table = atlas.sweep([2.0], [0.0, np.pi], algorithms=("pinv",),
                        executor=cf.ThreadPoolExecutor(1), progress=False,
                        cache_dir=tmp_path)
    assert list(table.attrs["parameters"]) == [
        "radii", "angles", "headings", "algorithms", "q04", "x02", "x03",
        "harmonics", "options", "code"]
    assert table.dtypes.converged == bool and len(table) == 2
    assert pd.api.types.is_integer_dtype(table.njev)


def test_rerun_runs_rows_of_a_sweep_again_with_other_options(tmp_path):
    from mobman import paper, plan
    table = atlas.sweep([2.0, 6.0], [0.5, 2.5], algorithms=("pinv", "adjoint"),
                        executor=cf.ThreadPoolExecutor(1), progress=False)
    rows = table[table.algorithm == "adjoint"].iloc[::-1]     # any order
    assert rows.attrs["parameters"] == table.attrs["parameters"]
    again = atlas.rerun(rows, executor=cf.ThreadPoolExecutor(1), cache_dir=tmp_path,
                        method="RK45")
    assert list(again.columns) == atlas.COLUMNS and len(again) == len(rows)
    for r, a in zip(rows.itertuples(), again.itertuples()):
        ref = plan(paper.polar_problem(r.radius, r.angle, r.heading),
                   algorithm=r.algorithm, method="RK45")
        assert (a.radius, a.angle, a.heading, a.algorithm) == (r.radius, r.angle,
                                                              r.heading, r.algorithm)
        assert (a.theta, a.status, a.njev) == (ref.theta, int(ref.status), ref.njev)
    # cached like a sweep: the same call reloads it; other options are another table
    assert not again.attrs["loaded"]
    assert atlas.rerun(rows, executor=NoWork(), cache_dir=tmp_path,
                       method="RK45").attrs["loaded"]
    assert len(list(tmp_path.glob("atlas-rerun-*.csv"))) == 1
    atlas.rerun(rows, executor=cf.ThreadPoolExecutor(1), cache_dir=tmp_path,
                method="RK23")
    assert len(list(tmp_path.glob("atlas-rerun-*.csv"))) == 2


def test_table_columns_add_the_clearance_in_a_scene():
    from mobman import paper
    from mobman.scene import paper_scene
    plain = paper.problem("P")
    assert atlas.table_columns(plain) == (atlas.COLUMNS, atlas.DTYPES)
    columns, dtypes = atlas.table_columns(plain.replace(scene=paper_scene()))
    assert columns == atlas.COLUMNS + ["clearance"] and dtypes["clearance"] is float
    assert atlas.COLUMNS[-1] == "njev" and "clearance" not in atlas.DTYPES  # untouched


def _with_attrs(table, parameters):
    table = table.copy()
    table.attrs = {"parameters": parameters}
    return table


@pytest.mark.parametrize("rows, options, match", [
    (lambda t: pd.DataFrame(t), {}, r"attrs\['parameters'\]"),
    (lambda t: t.iloc[:0], {}, "at least one row"),
    (lambda t: t.assign(status=atlas.NOT_RUN), {}, "NOT_RUN"),
    (lambda t: t, {"method": "rk4"}, "unknown method 'rk4'"),
    (lambda t: t, {"frobnicate": 1}, "unknown option .*'frobnicate'"),
    (lambda t: [1, 2], {}, "must be rows of an atlas table"),
    (lambda t: t.drop(columns="status"), {}, "has no status"),
    (lambda t: _with_attrs(t, {"options": {}, "scale": 1}), {}, "another table's"),
    (lambda t: t, {"algorithm": "pinv"}, "algorithm is each row's"),
])
def test_rerun_refuses_what_it_cannot_run(rows, options, match):
    table = atlas.sweep([2.0], [0.5], algorithms=("pinv",),
                        executor=cf.ThreadPoolExecutor(1), progress=False)
    with pytest.raises(ValueError, match=match):
        atlas.rerun(rows(table), executor=NoWork(), **options)
