"""The build tooling: offline clean-up, execution cache, browser-check guard, cite page."""

import importlib.util
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parent.parent


def load(relpath):
    path = ROOT / relpath
    spec = importlib.util.spec_from_file_location(path.stem + "_under_test", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


offline = load("book/offline.py")
execute = load("notebooks/execute.py")
check_book = load("book/check_book.py")
cite = load("book/make_cite_page.py")
nbconf = load("notebooks/conftest.py")

ANIMATION = ('<p>x</p>\n<link rel="stylesheet"\nhref="https://maxcdn.bootstrapcdn.com/'
             'font-awesome/4.4.0/css/font-awesome.min.css">\n<script>var a;</script>')


def test_font_awesome_link_is_removed_and_the_rest_kept():
    out = offline.clean(ANIMATION)
    assert "maxcdn" not in out and "<script>var a;</script>" in out and "<p>x</p>" in out
    assert offline.remote_loads(ANIMATION) and not offline.remote_loads(out)


@pytest.mark.parametrize("html, remote", [
    ('<script src="https://cdn.example/x.js"></script>', True),
    ('<script src="//cdn.example/x.js"></script>', True),
    ('<link rel="stylesheet" href="http://e.org/a.css">', True),
    ('<img src="https://e.org/a.png">', True),
    ('<iframe src="https://e.org/"></iframe>', True),
    ('<style>@import url("https://e.org/f.css");</style>', True),
    ('<a href="https://e.org/">a link a reader follows</a>', False),
    ('<script src="../_static/x.js"></script>', False),
    ('<img src="data:image/png;base64,AAAA">', False),
])
def test_remote_loads(html, remote):
    assert bool(offline.remote_loads(html)) is remote


def test_offline_main_fails_on_a_remote_script(tmp_path):
    (tmp_path / "a.html").write_text('<script src="https://e.org/x.js"></script>')
    assert offline.main(["offline.py", str(tmp_path)]) == 1
    (tmp_path / "a.html").write_text(ANIMATION)
    assert offline.main(["offline.py", str(tmp_path)]) == 0
    assert "maxcdn" not in (tmp_path / "a.html").read_text()
    assert offline.main(["offline.py", str(tmp_path / "none")]) == 1


def tree(tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "mobman").mkdir()
    (tmp_path / "mobman" / "a.py").write_text("x = 1\n")
    (tmp_path / "environment").mkdir()
    (tmp_path / "environment" / "requirements.lock").write_text("numpy==1\n")
    (tmp_path / "notebooks" / "atlas_cache").mkdir(parents=True)
    (tmp_path / "notebooks" / "atlas_cache" / "t.csv").write_text("1\n")
    return tmp_path


@pytest.mark.parametrize("changed", ["mobman/a.py", "environment/requirements.lock",
                                     "notebooks/atlas_cache/t.csv"])
def test_fingerprint_follows_code_lock_and_tables(tmp_path, changed):
    root = tree(tmp_path)
    before = execute.fingerprint(root)
    assert execute.fingerprint(root) == before
    (root / changed).write_text("changed\n")
    assert execute.fingerprint(root) != before


def small_notebook():
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3"}
    nb.cells = [nbformat.v4.new_code_cell("print(2)")]
    return nb


def test_a_cache_made_by_other_code_is_emptied(tmp_path):
    root = tree(tmp_path / "src")
    folder = tmp_path / "cache"
    nb = small_notebook()
    nb.cells[0].outputs = [nbformat.v4.new_output("stream", name="stdout", text="2\n")]
    execute.store(execute.open_cache(folder, root), nb, root / "n.ipynb", 1.0)
    assert execute.is_cached(execute.open_cache(folder, root), small_notebook())
    (root / "mobman" / "a.py").write_text("x = 2\n")
    assert not execute.is_cached(execute.open_cache(folder, root), small_notebook())


def test_a_changed_cell_is_not_a_cache_hit(tmp_path):
    root = tree(tmp_path / "src")
    cache = execute.open_cache(tmp_path / "cache", root)
    execute.store(cache, small_notebook(), root / "n.ipynb", 1.0)
    other = small_notebook()
    other.cells[0].source = "print(3)"
    assert not execute.is_cached(cache, other)


def test_execute_cli_rejects_a_missing_notebook(tmp_path):
    with pytest.raises(SystemExit):
        execute.main([str(tmp_path / "missing.ipynb")])


def test_check_book_without_chromium_fails_with_the_install_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(check_book, "find_chromium", lambda given: None)
    assert check_book.main([str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "apt-get install -y chromium" in err and len(err.strip().splitlines()) == 1


def test_check_book_without_pages_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(check_book, "find_chromium", lambda given: sys.executable)
    assert check_book.main([str(tmp_path)]) == 1


def test_redirect_pages_are_not_checked(tmp_path):
    (tmp_path / "index.html").write_text('<meta http-equiv="Refresh" content="0; url=b.html" />')
    (tmp_path / "b.html").write_text("<html><article>b</article></html>")
    (tmp_path / "_static").mkdir()
    (tmp_path / "_static" / "c.html").write_text("x")
    assert [p.name for p in check_book.pages_of(tmp_path)] == ["b.html"]


def test_cite_page_names_version_date_and_commit():
    import datetime as dt

    import yaml

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    page = cite.render(cff, "0123abc", True, dt.date(2026, 1, 2))
    assert f"version {cff['version']}" in page and "2026-01-02" in page
    assert "git commit 0123abc with uncommitted changes" in page
    assert page.count("@software") == 2 and ",," not in page


def test_stale_message_names_the_notebook_and_the_command():
    msg = nbconf.stale_message(ROOT / "notebooks" / "04_x.ipynb")
    assert "notebooks/04_x.ipynb" in msg and "make notebooks NB=notebooks/04_x.ipynb" in msg
