"""The build tooling: offline clean-up, execution cache, browser-check guard, cite page."""

import importlib
import importlib.util
import re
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
    assert page.count("@software{") == 2 and page.count("@misc{") == 2 and ",," not in page


def test_stale_message_names_the_notebook_and_the_command():
    msg = nbconf.stale_message(ROOT / "notebooks" / "04_x.ipynb")
    assert "notebooks/04_x.ipynb" in msg and "make notebooks NB=notebooks/04_x.ipynb" in msg


# --- book/_ext/mobman_book.py: equation anchors, timings, downloadable files ------

ext = load("book/_ext/mobman_book.py")


def sphinx_book(tmp_path, pages, timings=None, extra=None, notebooks=None):
    """Build a small MyST book with the extension; return {page: html}.

    `notebooks` ({name: nbformat notebook}) are pages too, read by myst-nb
    with their stored outputs (not executed)."""
    from sphinx.application import Sphinx

    src = tmp_path / "src"
    src.mkdir(parents=True)
    parser = "'myst_nb'" if notebooks else "'myst_parser'"
    (src / "conf.py").write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(ROOT / 'book' / '_ext')!r})\n"
        f"extensions = [{parser}, 'mobman_book']\n"
        "nb_execution_mode = 'off'\nnb_merge_streams = True\n"
        "myst_enable_extensions = ['amsmath', 'dollarmath']\n"
        "mobman_equations_doc = 'eqs'\n"
        "mobman_timings = 'timings'\n"
        "mobman_extra_dir = 'extra'\n"
        "mobman_docstring_report = 'docstring-warnings.txt'\n")
    for name, text in pages.items():
        (src / f"{name}.md").write_text(text)
    for name, nb in (notebooks or {}).items():
        nbformat.write(nb, src / f"{name}.ipynb")
    if timings is not None:
        (src / "timings").write_text(timings)
    for rel, data in (extra or {}).items():
        (src / "extra" / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / "extra" / rel).write_bytes(data)
    out = tmp_path / "html"
    from sphinx.util.docutils import docutils_namespace

    with docutils_namespace():   # each app registers its nodes and roles afresh
        app = Sphinx(str(src), str(src), str(out), str(tmp_path / "doctrees"), "html",
                     status=None, warningiserror=True, freshenv=True)
        app.build()
    return {p.stem: p.read_text() for p in out.glob("*.html")}


INDEX = """# Home

```{toctree}
a
b
eqs
```

The flow (24), the map (3)--(4); not `(24)`, not $(24)$, not (99), not (2.5), not f(24).

| eq. | n |
|---|---|
| (24) | 3 |
"""
A = """# A

\\begin{equation*}
x = 1 \\tag{24}
\\end{equation*}

Again (24).

```python
y = f(24) + (24)
```
"""
B = """# B

\\begin{equation*}
x = 2 \\tag{24}
\\end{equation*}

Here (24).
"""
EQS = """# Eqs

| eq. | where |
|---|---|
| {eqrow}`24` | {eqwhere}`24` |
| {eqrow}`3` | {eqwhere}`3` |
"""


def test_equation_numbers_become_anchors_and_links(tmp_path):
    html = sphinx_book(tmp_path, {"index": INDEX, "a": A, "b": B, "eqs": EQS})
    # the first block tagged (24) on each page carries the anchor
    assert 'id="eq-24"' in html["a"] and 'id="eq-24"' in html["b"]
    # prose links to the first page that writes it out, or to the same page
    assert html["index"].count('href="a.html#eq-24">(24)</a>') == 2   # paragraph and table
    assert 'href="#eq-24">(24)</a>' in html["a"] and 'href="#eq-24">(24)</a>' in html["b"]
    # an equation written out nowhere links to its row of the equations page
    assert 'href="eqs.html#eqlist-3">(3)</a>' in html["index"]
    assert 'id="eqlist-3"' in html["eqs"] and 'id="eqlist-24"' in html["eqs"]
    # no links from code, math, unknown numbers or decimals
    assert "(99)</a>" not in html["index"] and "(2.5)</a>" not in html["index"]
    assert html["index"].count("#eq-24") == 2
    assert "(24)</a>" not in html["a"].split("highlight-python")[1].split("</pre>")[0]
    # under the book's first writing-out, a link to the equations page's row
    assert 'code and uses: <a class="reference internal" href="eqs.html#eqlist-24">' in html["a"]
    assert "code and uses" not in html["b"]
    # the equations page lists who writes (24) out, then who cites it
    row = html["eqs"].split('id="eqlist-24"')[1].split("</tr>")[0]
    assert row.index('href="a.html#eq-24">A') < row.index('href="b.html#eq-24">B') \
        < row.index("cited in") < row.index('href="index.html">introduction')


def test_split_citations_only_known_numbers():
    assert ext.split_citations("see (3) and (40), (3)", {3}) == ["see ", 3, " and (40), ", 3]
    # a derivative's order is no citation: h^2 |k^(3)|
    assert ext.split_citations("h^2 |k^(3)| and f(3), not (3)", {3}) == ["h^2 |k^(3)| and f(3), not ", 3]
    assert ext.tags_of(r"a \tag{20} \\ b \tag{21}") == [20, 21]


def test_timing_role_reads_the_last_record_or_says_none(tmp_path):
    page = {"index": "# T\n\nbook {timing}`execute`, test {timing}`test`, "
                     "both {timing}`execute+sphinx`.\n"}
    html = sphinx_book(tmp_path / "a", page, timings="execute 100\nsphinx 5\nexecute 30.4\n")
    assert "book <span" in html["index"] and ">30 s</span>" in html["index"]
    assert ">35 s</span>" in html["index"]
    assert f"test <span class=\"mobman-timing\">{ext.NOT_RECORDED}</span>" in html["index"]
    html = sphinx_book(tmp_path / "b", page)
    assert html["index"].count(ext.NOT_RECORDED) == 3


def test_timing_role_shows_its_own_text_when_nothing_is_recorded(tmp_path):
    page = {"index": "# T\n\nSphinx {timing}`sphinx | none, this was the first`; "
                     "test {timing}`test | not run there yet`.\n"}
    html = sphinx_book(tmp_path / "a", page, timings="sphinx 14.2\n")
    assert '<span class="mobman-timing">14 s</span>;' in html["index"]
    assert '<span class="mobman-timing">not run there yet</span>' in html["index"]
    assert ext.NOT_RECORDED not in html["index"] and "|" not in html["index"].split("<h1")[1]
    html = sphinx_book(tmp_path / "b", page)
    assert '<span class="mobman-timing">none, this was the first</span>' in html["index"]


def test_autosummary_lists_a_module_as_the_module_not_its_namesake():
    """mobman.robots.rtr is a module and, on mobman.robots, the function it exports:
    the API page's table of modules must show the module."""
    import importlib
    import sys

    import mobman.robots
    from sphinx.ext import autosummary

    rtr_module = importlib.import_module("mobman.robots.rtr")
    assert sys.modules["mobman.robots.rtr"] is rtr_module

    assert mobman.robots.rtr is not rtr_module          # the namesake the fix is for
    ext._install_autosummary_rules()
    ext._install_autosummary_rules()                        # installing twice wraps once
    wrapped = autosummary._import_by_name
    assert wrapped.mobman_modules_first
    assert wrapped("mobman.robots.rtr") == (rtr_module, None, "mobman.robots.rtr")
    obj, parent, modname = wrapped("mobman.robots.rtr.RTRArm")   # not a module: as before
    assert obj is rtr_module.RTRArm and parent is rtr_module and modname == "mobman.robots.rtr"
    assert wrapped("mobman.paper.run")[0] is importlib.import_module("mobman.paper").run
    with pytest.raises(autosummary.ImportExceptionGroup):   # autosummary's own error
        wrapped("mobman.no_such_module")


def test_an_attribute_docstring_with_a_colon_is_not_read_as_a_type():
    """napoleon would show "#: Default bounds on the work of one run: steps." as
    the type "Default bounds on the work of one run"; the book keeps it as text."""
    from sphinx.ext.napoleon import Config, docstring

    importlib.reload(docstring)         # napoleon as shipped (a book build patches it)
    NumpyDocstring = docstring.NumpyDocstring
    config = Config(napoleon_numpy_docstring=True)
    lines = ["Default bounds on the work of one run: accepted steps", "and evaluations."]
    before = str(NumpyDocstring(lines, config, what="data", name="MAX_STEPS"))
    assert ":type: Default bounds on the work of one run" in before   # napoleon's rule
    try:
        ext._install_untyped_attributes()
        after = str(NumpyDocstring(lines, config, what="data", name="MAX_STEPS"))
        prop = str(NumpyDocstring(["The route asked for: auto or forward."], config,
                                  what="property", name="route"))
    finally:
        importlib.reload(docstring)     # napoleon as shipped, for the other tests
    assert ":type:" not in after and ":type:" not in prop
    assert "Default bounds on the work of one run: accepted steps" in after
    assert "and evaluations." in after
    assert "The route asked for: auto or forward." in prop


def test_bars_in_docstrings_are_escaped_outside_literals_math_and_blocks():
    lines = ["accurate to 1e-9 (1 + |k| + |dk|), ||e|| < tol, already \\|x|",
             "``|literal|`` and :math:`|x|` stay; a|b too is text",
             "An example::",
             "",
             "    |kept| in the literal block",
             "back in the text: |z|",
             ">>> abs(-1)  # |doctest|",
             "1",
             "",
             "| a line block |", "+---+", "|q1| <= 10"]
    out = ext.escape_bars(lines)
    assert out[0] == "accurate to 1e-9 (1 + \\|k\\| + \\|dk\\|), \\|\\|e\\|\\| < tol, already \\|x\\|"
    assert out[1] == "``|literal|`` and :math:`|x|` stay; a\\|b too is text"
    assert out[2:7] == lines[2:5] + ["back in the text: \\|z\\|", lines[6]]
    assert out[7:11] == lines[7:11]      # doctest output, blank, line block, table
    assert out[11] == "\\|q1\\| <= 10"       # a bar, not a line block ("| "): escaped


def test_escaped_bars_render_as_text_in_a_docstring(tmp_path):
    from docutils.core import publish_parts

    text = "\n".join(ext.escape_bars(["error 1e-9 (1 + |k|), ||e|| < tol, :math:`|x|`"]))
    html = publish_parts(text, writer_name="html",
                         settings_overrides={"report_level": 2, "halt_level": 2})["body"]
    assert "(1 + |k|), ||e|| &lt; tol" in html and "problematic" not in html


def test_a_module_summary_does_not_end_at_eq():
    from docutils.utils import new_document
    from sphinx.ext import autosummary
    from sphinx.util.docutils import docutils_namespace

    from docutils.frontend import get_default_settings
    from docutils.parsers.rst import Parser

    ext._install_autosummary_rules()
    with docutils_namespace():
        document = new_document("<test>", get_default_settings(Parser))
        summary = autosummary.extract_summary(
            ["Truncated Fourier controls: the coordinates of L2, eq. (2). More here."], document)
        figs = autosummary.extract_summary(["The paths of Figs. 2-4. Then more."], document)
    assert summary == "Truncated Fourier controls: the coordinates of L2, eq. (2)."
    assert figs == "The paths of Figs. 2-4."


def test_format_seconds():
    assert ext.format_seconds(72.4) == "72 s" and ext.format_seconds(200) == "3.3 min"
    assert ext.format_seconds(None) == ext.NOT_RECORDED


def test_datafiles_lists_each_file_with_its_sha256(tmp_path):
    import hashlib
    import json

    data = b"a,b\n1,2\n"
    pages = {"index": "# D\n\n```{datafiles} data/*.csv\n:manifest: data/_manifest.json\n```\n\n"
                      "Archive: {extrafile}`x-*.tar.gz`.\n"}
    extra = {"data/t.csv": data, "data/_manifest.json": json.dumps({"t.csv": "a table (24)"}).encode(),
             "x-1.tar.gz": b"z"}
    html = sphinx_book(tmp_path, pages, extra=extra)["index"]
    assert hashlib.sha256(data).hexdigest() in html
    assert 'href="data/t.csv"' in html and "a table" in html and "_manifest" not in html
    assert 'href="x-1.tar.gz"' in html


def test_datafiles_without_files_fails_the_build(tmp_path):
    from sphinx.errors import SphinxWarning

    with pytest.raises(SphinxWarning):
        sphinx_book(tmp_path, {"index": "# D\n\n```{datafiles} data/*.csv\n```\n"})


def test_saved_figures_are_at_least_300_dpi(tmp_path):
    from matplotlib.figure import Figure

    from mobman import figures

    fig = Figure(figsize=(5.5, 4), dpi=figures._base.DPI)
    fig.add_subplot().plot([0, 1], [0, 1])
    png, pdf = figures.save(fig, "f", tmp_path)
    width, height, dpi = ext.png_info(png)
    assert round(dpi) >= 300 and width >= 5.5 * 300 and pdf.read_bytes()[:4] == b"%PDF"
    assert fig.dpi == figures._base.DPI   # the inline image keeps its resolution


def test_notebook_seconds_sums_the_execution_cache(tmp_path):
    root = tree(tmp_path / "src")
    folder = tmp_path / "cache"
    assert ext.notebook_seconds(folder) is None
    cache = execute.open_cache(folder, root)
    execute.store(cache, small_notebook(), root / "n.ipynb", 2.5)
    other = small_notebook()
    other.cells[0].source = "print(3)"
    execute.store(cache, other, root / "m.ipynb", 1.5)
    assert ext.notebook_seconds(folder) == 4.0


def test_check_book_finds_equation_links_without_anchor(tmp_path):
    (tmp_path / "a.html").write_text('<div id="eq-24"></div><a href="#eq-24">(24)</a>'
                                     '<a href="b.html#eq-3">(3)</a>')
    (tmp_path / "b.html").write_text('<a href="a.html#eq-24">(24)</a><a href="a.html#eq-5">(5)</a>')
    found = check_book.broken_equation_links(tmp_path)
    assert len(found) == 2 and "b.html#eq-3" in found[0] and "a.html#eq-5" in found[1]


UNRESOLVED = "py:func reference target not found: mobman.guard.check_points"


@pytest.mark.parametrize("location, message, kept_out", [
    ("mobman/paper.py:docstring of mobman.paper:27", UNRESOLVED, True),
    ("mobman/flows.py:docstring of mobman.flows.ThetaFlow.njev:1",
     "duplicate object description of mobman.flows.ThetaFlow.njev", True),
    ("book/api.md:40:<autosummary>:1", UNRESOLVED, True),
    ("book/intro.md:12", UNRESOLVED, False),
    (None, UNRESOLVED, False),
    # a docstring's markup errors change what the page shows: they fail the build
    ("mobman/costs.py:docstring of mobman.costs:23", "Malformed table.", False),
    ("mobman/scene.py:docstring of mobman.scene.X:1",
     'Undefined substitution referenced: "k".', False),
    ("mobman/problem.py:docstring of mobman.problem.polar_start:1",
     "Inline emphasis start-string without end-string.", False),
])
def test_docstring_warnings_are_listed_not_fatal(location, message, kept_out):
    import logging

    problems = ext.DocstringProblems()
    record = logging.LogRecord("sphinx.x", logging.WARNING, "", 0, message, (), None)
    record.location = location
    assert problems.filter(record) is (not kept_out)
    assert len(problems.lines) == int(kept_out)
    info = logging.LogRecord("sphinx.x", logging.INFO, "", 0, "docstring of x", (), None)
    assert problems.filter(info) is True


@pytest.mark.slow
@pytest.mark.skipif(check_book.find_chromium(None) is None, reason="no Chromium here")
def test_check_book_reports_each_page_s_problems_with_two_browsers(tmp_path, capsys):
    """Pages shared out to two browsers: each problem is still reported
    under its page, and a clean page is not blamed."""
    menu = ('<div class="dropdown-download-buttons">'
            '<a href="book/rerun.html">rerun</a></div>')
    (tmp_path / "book").mkdir()
    (tmp_path / "book" / "intro.html").write_text(
        '<html><body><p><strong>mobman</strong> subtitle</p>'
        '<table class="mobman-claims"><tr><td>claim</td></tr></table>'
        '<p><a href="x.tar.gz">rerun</a></p></body></html>')
    for i in range(4):
        (tmp_path / f"clean{i}.html").write_text(f"<html><body>{menu}<p>page {i}</p></body></html>")
    (tmp_path / "broken.html").write_text(
        f'<html><body>{menu}<img src="missing.png">'
        '<script src="https://cdn.example.org/x.js"></script></body></html>')
    # two display equations as MathJax lays them out, the second wider than
    # the column and centred over both its edges
    eq = ('<div class="math" id="eq-{0}" style="width: 600px">'
          '<mjx-container display="true" style="display: block">'
          '<mjx-math style="display: block; width: {1}px; margin-left: {2}px">'
          'x</mjx-math></mjx-container></div>')
    # and one numbered by Sphinx, whose number takes the right of its row:
    # it fits the box, not the room left of the number
    numbered = ('<div class="math" id="eq-3" style="width: 600px; display: flex">'
                '<mjx-container display="true" style="display: block; width: 500px">'
                '<mjx-math style="display: block; width: 560px">x</mjx-math>'
                '</mjx-container><span class="eqno" style="width: 100px">(3)</span></div>')
    (tmp_path / "wide.html").write_text(
        f'<html><body style="margin: 0 400px">{menu}{eq.format(1, 500, 50)}'
        f'{eq.format(2, 900, -150)}{numbered}</body></html>')
    assert check_book.main([str(tmp_path), "--jobs", "2"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert [line.strip() for line in err if "px wider" in line] == [
        "wide.html: equation eq-2 is 300 px wider than its 600 px box (cut off at the "
        "sides): break it into lines",
        "wide.html: equation eq-3 is 60 px wider than its 500 px box (cut off at the "
        "sides): break it into lines"]
    assert any(line.strip().startswith("broken.html: image did not load: missing.png") for line in err)
    assert any("broken.html: request left the machine: https://cdn.example.org/x.js" in line
               for line in err)
    assert not any("clean" in line for line in err)


@pytest.mark.parametrize("text, columns", [
    ("P: converged at theta = 5.963; 453 Jacobian evaluations", False),
    ("a long sentence,\nand a second one: {0.0: 1, 14.4: 1}", False),
    ("   RK4 steps  max error\n0         10   1.27e-03", True),
    ("[ 0.01    0.      0.    ]", True),
    ("start algorithm  converged", True),
    ("", False),
])
def test_lays_out_columns(text, columns):
    assert ext.lays_out_columns(text) is columns


def test_sentences_in_outputs_wrap_and_tables_keep_their_columns(tmp_path):
    from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output
    sentence = "fewer evaluations than each of " + ", ".join(["least_squares"] * 12) + ": True\n"
    table = "start algorithm  converged\n    P      pinv       True\n"
    nb = new_notebook(cells=[
        new_markdown_cell("# Outputs"),
        new_code_cell("print(s)", outputs=[new_output("stream", name="stdout", text=sentence)]),
        new_code_cell("print(t)", outputs=[new_output("stream", name="stdout", text=table)]),
        new_code_cell("s", outputs=[new_output("execute_result", execution_count=1,
                                               data={"text/plain": repr(sentence)})]),
        # the book merges a cell's prints into one block: a table among them keeps it whole
        new_code_cell("print(s); print(t)", outputs=[new_output("stream", name="stdout", text=sentence),
                                                     new_output("stream", name="stdout", text=table)]),
        new_code_cell("print(s); print(s)", outputs=[new_output("stream", name="stdout", text=sentence),
                                                     new_output("stream", name="stdout", text=sentence)]),
    ], metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}})
    html = sphinx_book(tmp_path, {}, notebooks={"index": nb})["index"]
    blocks = re.findall(r'<div class="([^"]*)"><div class="highlight"><pre>(.*?)</pre>', html, re.S)
    outputs = [(cls, text) for cls, text in blocks if "output" in cls.split()]
    assert len(outputs) == 5
    wraps = ["mobman-wrap" in cls.split() for cls, _ in outputs]
    assert wraps == [True, False, True, False, True], outputs
    assert outputs[3][1].count("fewer evaluations") == 1 and "start algorithm" in outputs[3][1]
    css = (ROOT / "book" / "_static" / "mobman.css").read_text()
    assert re.search(r"div\.mobman-wrap pre \{ white-space: pre-wrap;", css)


def test_references_through_reexports_reach_the_documented_entries(tmp_path, monkeypatch):
    """``pkg.Thing.size`` (an instance attribute, listed in the class's docstring) and
    ``pkg.Colour.RED`` (an enum member) link to the entries under ``pkg.core``, and
    ``pkg.NAMES`` (a constant, re-exported) to its entry under ``pkg.names``, and
    ``pkg.core.helper`` to where it is documented, as ``pkg.helper``."""
    lib = tmp_path / "lib" / "pkg"
    lib.mkdir(parents=True)
    (lib / "__init__.py").write_text('"""The package."""\nfrom .core import Colour, Thing, helper\n'
                                     "from .names import NAMES\n")
    (lib / "names.py").write_text('"""Names."""\n\n#: The names.\nNAMES = {"a": 1}\n')
    (lib / "copy.py").write_text('"""A copy."""\n\n#: Equal to the names, another object.\nNAMES = {"a": 1}\n')
    (lib / "core.py").write_text(
        '"""The core."""\nimport enum\n\n\n'
        'class Thing:\n    """A thing.\n\n    .. attribute:: size\n\n       Its size.\n    """\n\n'
        '    def __init__(self):\n        self.size = 1\n\n\n'
        'class Colour(enum.IntEnum):\n    """Colours.\n\n    .. attribute:: RED\n\n       Red.\n    """\n\n'
        '    RED = 1\n\n\ndef helper():\n    """Help."""\n')
    monkeypatch.syspath_prepend(str(tmp_path / "lib"))
    page = ("# Index\n\n```{eval-rst}\n.. automodule:: pkg.core\n   :members: Thing, Colour\n\n"
            ".. automodule:: pkg.copy\n   :members: NAMES\n\n"
            ".. automodule:: pkg.names\n   :members: NAMES\n\n"
            ".. automodule:: pkg\n   :members: helper\n```\n\n"
            "See {py:attr}`pkg.Thing.size` and {py:attr}`pkg.Colour.RED`.\n\n"
            "Also {py:data}`pkg.NAMES` and {py:func}`pkg.core.helper`.\n")
    html = sphinx_book(tmp_path, {"index": page})["index"]
    see = html[html.index("<p>See"):].split("</p>")[0]
    assert 'class="reference internal" href="#pkg.core.Thing.size"' in see
    assert 'class="reference internal" href="#pkg.core.Colour.RED"' in see
    also = html[html.index("<p>Also"):].split("</p>")[0]
    assert 'class="reference internal" href="#pkg.names.NAMES"' in also   # not the equal copy
    assert 'class="reference internal" href="#pkg.helper"' in also        # where it is documented
