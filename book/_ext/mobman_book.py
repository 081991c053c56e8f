"""The book's own Sphinx glue: equation anchors, build timings, downloadable files.

Loaded by ``book/_config.yml`` (``sphinx: local_extensions``).  Eight pieces:

1. **The paper's equation numbers.**  Notebooks write the paper's equations as
   ``\\begin{equation*} ... \\tag{24} \\end{equation*}`` (AUTHORING.md).  Each page's
   first math block tagged N gets the HTML id ``eq-N``, and every plain-text
   ``(N)`` in the prose (paragraphs, list items, table cells of markdown tables;
   never code, math, raw HTML, cell outputs, glued values, titles or captions)
   for an N that the book writes out becomes a link: to the same page's block if
   the page writes N out, else to the first page in the book's order that does.
   An N that is written out nowhere links to its row of the Equations page.
   The roles ``{eqrow}`N``` (the row's anchor ``eqlist-N``, showing "(N)" linked
   to its writing-out) and ``{eqwhere}`N``` (links to the pages that write N
   out, then to those that cite it) fill that page.
2. ``{timing}`STEP```: the latest seconds ``make`` recorded for STEP in
   ``book/_build/timings`` (one ``NAME SECONDS`` line per timed step), or "not
   recorded on this machine yet".  Read when Sphinx reads the page, so it is the
   build's own record, never a typed number.
   ``{timing}`STEP | TEXT``` shows TEXT instead when nothing is recorded.
3. ``{extrafile}`GLOB```: a link to the one file of the HTML's extra folder
   (``book/_build/extra``, copied to the root of the HTML) that GLOB matches;
   the build fails if there is none.
4. The ``datafiles`` directive: a table of the extra folder's files matching a
   glob, each with a download link, its size, its SHA-256 (computed when the
   page is read, from the file that is served) and, for PNG files, the pixel
   size and the resolution recorded in the file.  Descriptions come from the
   directive's content (``stem: text`` lines) or from a JSON manifest
   (``:manifest: data/_manifest.json``, ``{"file name": "text"}``).
5. Autosummary rows name modules as modules: ``mobman.robots.rtr`` is both a module
   and the function that module exports to ``mobman.robots``, and autosummary, which
   tries an attribute before a module, would list the function (``rtr([l2, l3])``)
   in the API page's table of modules (:func:`_modules_first`); and a summary does
   not end at "eq." or "Fig." (:data:`ABBREVIATIONS`).
6. Attribute docstrings keep their colons: napoleon reads the text before the first
   colon of a ``#:`` comment or a property's docstring as the attribute's type
   (``#: Default bounds on the work of one run: steps ...`` would show the bounds
   as "Type: Default bounds on the work of one run"); mobman's docstrings never
   write a type that way, so the whole text is the description
   (:func:`_untyped_attribute_docstring`).
7. Bars in docstrings are text: ``|z_j|``, ``||e||`` are absolute values and norms,
   which reST would read as substitution references (none is defined) and show as
   links to an error; :func:`escape_bars` escapes them before napoleon reads the
   docstring, except in literals, math roles, literal and doctest blocks, and
   table or line-block lines.
8. Text outputs that are sentences wrap at the column's edge: every text block of
   a cell's output (its printed text, merged into one block by ``nb_merge_streams``,
   a plain-text result, a traceback) gets the class ``mobman-wrap`` (``white-space:
   pre-wrap`` in ``mobman.css``) unless it lays out columns (a printed DataFrame, a
   padded NumPy array), whose rows keep their alignment and scroll sideways
   (:func:`lays_out_columns`).
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import re
import struct
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from sphinx.util import logging

logger = logging.getLogger(__name__)

TAG = re.compile(r"\\tag\{(\d+)\}")
CITE = re.compile(r"(?<![\w.^])\((\d{1,2})\)")   # not f(3), 1.(3) or k^(3)
#: Nodes whose text is never scanned for "(N)".
SKIP_NODES = (nodes.FixedTextElement, nodes.literal, nodes.math, nodes.math_block,
              nodes.raw, nodes.reference, nodes.title, nodes.caption, nodes.target,
              nodes.citation, nodes.footnote, nodes.comment, nodes.system_message)
#: Classes of containers whose text is never scanned: cell outputs, glued values.
SKIP_CLASSES = {"cell_output", "output", "pasted-text", "pasted-inline", "cell_input"}
NOT_RECORDED = "not recorded on this machine yet"


# --- 1. equations ---------------------------------------------------------------


def tags_of(text: str) -> list[int]:
    """The numbers N of the ``\\tag{N}`` in a math block, in order."""
    return [int(n) for n in TAG.findall(text)]


def _skipped(node) -> bool:
    for anc in _ancestors(node):
        if isinstance(anc, SKIP_NODES):
            return True
        if SKIP_CLASSES.intersection(anc.get("classes", []) if isinstance(anc, nodes.Element) else ()):
            return True
    return False


def _ancestors(node):
    while node is not None:
        yield node
        node = node.parent


def split_citations(text: str, known) -> list:
    """`text` cut into str pieces and int equation numbers, for each "(N)" with N known."""
    out, last = [], 0
    for m in CITE.finditer(text):
        n = int(m.group(1))
        if n not in known:
            continue
        if m.start() > last:
            out.append(text[last:m.start()])
        out.append(n)
        last = m.end()
    if last < len(text):
        out.append(text[last:])
    return out


class eqcite(nodes.Inline, nodes.TextElement):
    """A "(N)" in prose, made a link when the book is written."""


class eqwhere(nodes.Inline, nodes.TextElement):
    """The pages that write equation N out and cite it (``{eqwhere}``)."""


def _env_data(env):
    if not hasattr(env, "mobman_eqs"):
        env.mobman_eqs = {}   # docname -> {"defines": [N...], "cites": [N...]}
    return env.mobman_eqs


def on_doctree_read(app, doctree):
    env = app.env
    data = _env_data(env)
    defines, cites = [], []
    for block in doctree.findall(nodes.math_block):
        for n in tags_of(block.astext()):
            if n not in defines:
                defines.append(n)
                block["ids"].append(f"eq-{n}")
    known = set(range(1, app.config.mobman_equation_count + 1))
    for text in list(doctree.findall(nodes.Text)):
        parent = text.parent
        if parent is None or _skipped(parent) or not CITE.search(text.astext()):
            continue
        if not any(isinstance(a, nodes.paragraph) for a in _ancestors(parent)):
            continue
        pieces = split_citations(text.astext(), known)
        if not any(isinstance(p, int) for p in pieces):
            continue
        new = []
        for p in pieces:
            if isinstance(p, int):
                cites.append(p)
                new.append(eqcite(f"({p})", f"({p})", number=p))
            else:
                new.append(nodes.Text(p))
        parent.replace(text, new[0])
        index = parent.index(new[0])
        for k, node in enumerate(new[1:], start=1):
            parent.insert(index + k, node)
    data[env.docname] = {"defines": defines, "cites": cites}


def on_purge(app, env, docname):
    _env_data(env).pop(docname, None)


def on_merge(app, env, docnames, other):
    _env_data(env).update({d: v for d, v in _env_data(other).items() if d in docnames})


def book_order(env, root) -> list[str]:
    """Docnames in reading order: the toctree from `root`, depth first."""
    seen, order = set(), []

    def visit(doc):
        if doc in seen:
            return
        seen.add(doc)
        order.append(doc)
        for child in env.toctree_includes.get(doc, []):
            visit(child)

    visit(root)
    order += sorted(d for d in _env_data(env) if d not in seen)
    return order


def first_writers(env, root) -> dict[int, str]:
    """Equation number -> the first page (in reading order) that writes it out."""
    data, first = _env_data(env), {}
    for doc in book_order(env, root):
        for n in data.get(doc, {}).get("defines", []):
            first.setdefault(n, doc)
    return first


def _link(app, fromdoc, todoc, anchor, text):
    uri = app.builder.get_relative_uri(fromdoc, todoc) + "#" + anchor
    ref = nodes.reference("", "", internal=True, refuri=uri)
    ref += nodes.Text(text)
    return ref


def on_doctree_resolved(app, doctree, docname):
    mark_wrapping_outputs(doctree)
    env, data = app.env, _env_data(app.env)
    root, eqdoc = app.config.root_doc, app.config.mobman_equations_doc
    first = first_writers(env, root)
    here = set(data.get(docname, {}).get("defines", []))
    for node in list(doctree.findall(eqcite)):
        n = node["number"]
        if n in here:
            new = _link(app, docname, docname, f"eq-{n}", node.astext())
        elif n in first:
            new = _link(app, docname, first[n], f"eq-{n}", node.astext())
        elif eqdoc in env.all_docs:
            new = _link(app, docname, eqdoc, f"eqlist-{n}", node.astext())
        else:
            new = nodes.Text(node.astext())
        node.replace_self(new)
    if eqdoc in env.all_docs and docname != eqdoc:
        _link_first_writings(app, doctree, docname, first, eqdoc)
    order = book_order(env, root)
    for node in list(doctree.findall(eqwhere)):
        n = node["number"]
        writers = [d for d in order if n in data.get(d, {}).get("defines", [])]
        citers = [d for d in order if d not in writers and d != docname
                  and n in data.get(d, {}).get("cites", [])]
        out = nodes.inline()
        if not writers:
            out += nodes.Text("not written out; ")
        for k, doc in enumerate(writers + citers):
            if k == len(writers) and writers:
                out += nodes.Text("; cited in ")
            elif k == 0 and not writers:
                out += nodes.Text("cited in ")
            elif k:
                out += nodes.Text(", ")
            title = _short_title(env, doc)
            anchor = f"eq-{n}" if doc in writers else ""
            uri = app.builder.get_relative_uri(docname, doc) + (f"#{anchor}" if anchor else "")
            ref = nodes.reference("", "", internal=True, refuri=uri)
            ref += nodes.Text(title)
            out += ref
        if not writers and not citers:
            out += nodes.Text("nowhere")
        node.replace_self(out)
    for node in list(doctree.findall(eqrowlink)):
        n = node["number"]
        text = f"({n})"
        new = _link(app, docname, first[n], f"eq-{n}", text) if n in first else nodes.Text(text)
        node.replace_self(new)


def _link_first_writings(app, doctree, docname, first, eqdoc):
    """Under the book's first writing-out of each equation, a link to its row of the
    Equations page (the functions that compute it, the pages that use it)."""
    for block in list(doctree.findall(nodes.math_block)):
        numbers = [n for n in tags_of(block.astext()) if first.get(n) == docname]
        if not numbers or block.parent is None:
            continue
        para = nodes.paragraph(classes=["mobman-eqlink"])
        para += nodes.Text("code and uses: " if len(numbers) == 1 else "code and uses of ")
        for k, n in enumerate(numbers):
            if k:
                para += nodes.Text(", ")
            para += _link(app, docname, eqdoc, f"eqlist-{n}", f"({n})")
        block.parent.insert(block.parent.index(block) + 1, para)


def _short_title(env, doc):
    """"Ch. N" for a numbered chapter, "introduction" for the root, else the page's title."""
    if doc == env.config.root_doc:
        return "introduction"
    number = env.toc_secnumbers.get(doc, {}).get("")
    if number:
        return "Ch. " + ".".join(map(str, number))
    return env.titles[doc].astext() if doc in env.titles else doc


class eqrowlink(nodes.Inline, nodes.TextElement):
    """The "(N)" of a row of the Equations page."""


def _number(text, lineno, inliner):
    try:
        n = int(text.strip())
    except ValueError:
        msg = inliner.reporter.error(f"equation number must be an integer, got {text!r}",
                                     line=lineno)
        return None, [inliner.problematic(text, text, msg)], [msg]
    return n, [], []


def eqrow_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    n, problems, msgs = _number(text, lineno, inliner)
    if n is None:
        return problems, msgs
    target = nodes.inline("", "", ids=[f"eqlist-{n}"])
    return [target, eqrowlink(f"({n})", f"({n})", number=n)], []


def eqwhere_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    n, problems, msgs = _number(text, lineno, inliner)
    if n is None:
        return problems, msgs
    return [eqwhere("", "", number=n)], []


# --- 2. timings -----------------------------------------------------------------


def latest_timings(path: Path) -> dict[str, float]:
    """The last recorded seconds of each step of a ``NAME SECONDS`` file (none: {})."""
    steps: dict[str, float] = {}
    if path.is_file():
        for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
            name, _, value = line.strip().partition(" ")
            try:
                steps[name] = float(value)
            except ValueError:
                continue
    return steps


def format_seconds(seconds: float | None) -> str:
    if seconds is None:
        return NOT_RECORDED
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min"


def notebook_seconds(cache_dir: Path) -> float | None:
    """Execution seconds summed over the notebooks of a jupyter-cache (None: none timed).

    ``notebooks/execute.py`` stores each execution with its seconds; an execution
    stored by nbval carries none and is left out.
    """
    if not (cache_dir / "global.db").is_file():
        return None
    from jupyter_cache import get_cache

    seconds = [(rec.data or {}).get("execution_seconds")
               for rec in get_cache(str(cache_dir)).list_cache_records()]
    seconds = [s for s in seconds if s is not None]
    return float(sum(seconds)) if seconds else None


def timing_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    """``{timing}`STEP``` or ``STEP+STEP``; the step ``notebooks`` is the execution
    time summed over the notebooks of the book's execution cache."""
    env = inliner.document.settings.env
    path = Path(env.srcdir) / env.config.mobman_timings
    env.note_dependency(str(path))
    text, _, fallback = text.partition("|")
    fallback = fallback.strip()
    steps = [s.strip() for s in text.split("+")]
    found = latest_timings(path)
    if "notebooks" in steps:
        total = notebook_seconds(Path(env.srcdir) / env.config.mobman_nb_cache)
        if total is not None:
            found["notebooks"] = total
    value = (sum(found[s] for s in steps) if all(s in found for s in steps) else None)
    shown = fallback if value is None and fallback else format_seconds(value)
    return [nodes.inline(text, shown, classes=["mobman-timing"])], []


# --- 3. and 4. files of the extra folder ----------------------------------------


def extra_dir(env) -> Path:
    return Path(env.srcdir) / env.config.mobman_extra_dir


def _uri(env, rel: str) -> str:
    """Relative URL from the current page to a file at the HTML's root."""
    return "../" * env.docname.count("/") + rel


def extrafile_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    env = inliner.document.settings.env
    root = extra_dir(env)
    hits = sorted(root.glob(text.strip())) if root.is_dir() else []
    if len(hits) != 1:
        msg = inliner.reporter.error(
            f"extrafile: {text!r} matches {len(hits)} files in {root} (expected one; "
            "make book writes them)", line=lineno)
        return [inliner.problematic(rawtext, rawtext, msg)], [msg]
    rel = hits[0].relative_to(root).as_posix()
    ref = nodes.reference(rel, "", refuri=_uri(env, rel))
    ref += nodes.literal(hits[0].name, hits[0].name)
    return [ref], []


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def png_info(path: Path) -> tuple[int, int, float | None] | None:
    """(width, height, dots per inch or None) from a PNG's IHDR and pHYs chunks."""
    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return None
    width, height = struct.unpack(">II", data[16:24])
    dpi, pos = None, 8
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"pHYs":
            px, _py, unit = struct.unpack(">IIB", data[pos + 8:pos + 17])
            dpi = px * 0.0254 if unit == 1 else None
            break
        if kind == b"IDAT":
            break
        pos += 12 + length
    return width, height, dpi


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e6 else f"{n / 1e3:.1f} kB"


class DataFiles(Directive):
    """``datafiles GLOB``: a table of the extra folder's files that GLOB matches."""

    required_arguments = 1
    has_content = True
    option_spec = {"manifest": directives.unchanged}

    def run(self):
        env = self.state.document.settings.env
        root = extra_dir(env)
        pattern = self.arguments[0]
        files = sorted(p for p in root.glob(pattern)
                       if p.is_file() and not p.name.startswith("_")) if root.is_dir() else []
        if not files:
            raise self.error(f"datafiles: no file matches {pattern!r} in {root} "
                             "(make book writes them)")
        described = {}
        for line in self.content:
            stem, _, text = line.partition(":")
            if text.strip():
                described[stem.strip()] = text.strip()
        if "manifest" in self.options:
            manifest = root / self.options["manifest"]
            env.note_dependency(str(manifest))
            described.update(json.loads(manifest.read_text(encoding="utf-8")))
        table = nodes.table(classes=["mobman-datafiles", "colwidths-given"])
        group = nodes.tgroup(cols=4)
        table += group
        for width in (22, 38, 12, 28):
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        group += head
        head += self._row(["file", "what", "size", "SHA-256"])
        body = nodes.tbody()
        group += body
        for path in files:
            env.note_dependency(str(path))
            rel = path.relative_to(root).as_posix()
            link = nodes.reference(rel, "", refuri=_uri(env, rel))
            link += nodes.literal(path.name, path.name)
            what = described.get(path.name) or next(
                (t for s, t in described.items() if fnmatch.fnmatch(path.stem, s)), "")
            size = _size(path.stat().st_size)
            info = png_info(path) if path.suffix == ".png" else None
            if info:
                w, h, dpi = info
                size += f", {w} × {h} px" + (f", {dpi:.0f} dpi" if dpi else "")
            body += self._row([link, what, size, nodes.literal(text=sha256(path))])
        return [table]

    @staticmethod
    def _row(cells):
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            para = nodes.paragraph()
            para += cell if isinstance(cell, nodes.Node) else nodes.Text(str(cell))
            entry += para
            row += entry
        return row


# --- 5. the API reference: links and problems of the docstrings -----------------


def resolve_python(app, env, node, contnode):
    """A Python cross-reference that Sphinx did not find, resolved through the import.

    Docstrings name objects as the user imports them (``mobman.plan``,
    ``mobman.EndogenousKinematics``); the API reference documents each object once,
    under the module that defines it.  Import the name (in the module of the
    docstring if it is not absolute) and link to the documented object of the same
    identity; an attribute that the class does not hold (an instance attribute of its
    ``Attributes`` section, ``mobman.PlanResult.clearance``) or that has no qualified
    name (an enum member, ``mobman.Status.COLLIDES``) links to the entry under the
    class's documented name, and a constant (which has no qualified name: ``ALGORITHMS``
    in :mod:`mobman.algorithms`, which imports it from :mod:`mobman.gains`) or a
    function documented where it is re-exported (``mobman.figures.scene.atlas_maps``,
    documented as ``mobman.figures.atlas_maps``) to the documented entry of the same
    last name that imports as the same object (:func:`_candidates`).  Anything else
    is left for Sphinx to report.
    """
    if node.get("refdomain") != "py":
        return None
    import importlib
    import inspect

    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    bases = [node.get("py:module") or "", ""]
    for base in bases:
        name = f"{base}.{target}" if base else target
        for canonical in _candidates(importlib, inspect, name, domain.objects):
            if canonical in domain.objects:
                entry = domain.objects[canonical]
                from sphinx.util.nodes import make_refnode
                return make_refnode(app.builder, node["refdoc"], entry.docname,
                                    entry.node_id, contnode, canonical)
    return None


def _candidates(importlib, inspect, name, documented):
    """The documented names `name` may stand for: the canonical name of the object it
    imports as; each documented name with the same last part that imports as the same
    object (a constant, which has no qualified name, or a function documented under
    the package that re-exports it); then, for each class on its dotted path, that
    class's canonical name followed by the rest of the path."""
    obj = _import(importlib, name)
    if obj is not None:
        canonical = _canonical(inspect, obj, name)
        if canonical:
            yield canonical
        if not inspect.ismodule(obj):     # documented where it is re-exported
            last = "." + name.rsplit(".", 1)[-1]
            for other in documented:
                if other.endswith(last) and _import(importlib, other) is obj:
                    yield other
    parts = name.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        owner = _import(importlib, ".".join(parts[:cut]))
        if owner is not None and inspect.isclass(owner):
            canonical = _canonical(inspect, owner, ".".join(parts[:cut]))
            if canonical:
                yield ".".join([canonical, *parts[cut:]])


def _import(importlib, name):
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except Exception:  # noqa: BLE001 - not a module: try a shorter prefix
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _canonical(inspect, obj, name):
    if inspect.ismodule(obj):
        return obj.__name__
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if module and qualname:
        return f"{module}.{qualname}"
    return None


class DocstringProblems:
    """Warnings about the library's docstrings, kept out of the build's -W.

    The docstrings are written for ``help()`` and doctest first; some name objects
    the reference does not document (private helpers, other libraries' names), and
    a few members are documented twice. Those two kinds of warning
    (:data:`TOLERATED`) about a docstring (its location says "docstring of", or
    "<autosummary>" for a docstring's first line in a summary table) are collected
    and written to ``book/_build/docstring-warnings.txt``, with one line in the
    build log: the text still reads right, a name is only not a link. Every other
    warning fails the build, a docstring's markup errors among them (a malformed
    table, an undefined substitution, stray emphasis): those change what the page
    shows.
    """

    #: The docstring warnings that do not fail the build.
    TOLERATED = ("reference target not found", "duplicate object description")

    def __init__(self):
        self.lines: list[str] = []

    def filter(self, record) -> bool:
        import logging as _logging

        if record.levelno < _logging.WARNING:
            return True
        loc = record.__dict__.get("location")
        if isinstance(loc, nodes.Node):
            from sphinx.util.logging import get_node_location
            loc = get_node_location(loc)
        where = f"{loc or ''} {record.getMessage()}"
        # "<autosummary>": the first line of a docstring, in an autosummary table
        if "docstring of" not in where and "<autosummary>" not in where:
            return True
        if not any(kind in record.getMessage() for kind in self.TOLERATED):
            return True
        line = f"{loc}: {record.getMessage()}" if loc else record.getMessage()
        if line not in self.lines:
            self.lines.append(line)
        return False

    def install(self):
        import logging as _logging

        for handler in _logging.getLogger("sphinx").handlers:
            handler.filters.insert(0, self)

    def write(self, app, exception):
        path = Path(app.srcdir) / app.config.mobman_docstring_report
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("".join(f"{line}\n" for line in self.lines), encoding="utf-8")
        logger.info(f"mobman_book: {len(self.lines)} docstring warnings, not fatal, "
                    f"listed in {app.config.mobman_docstring_report}")


# --- 5. autosummary: a module is listed as the module ---------------------------


def _modules_first(import_by_name):
    """Wrap autosummary's ``_import_by_name`` so that a NAME which is a module is
    returned as that module, before autosummary's own rule (``getattr`` on the
    parent first) finds an attribute of the parent with the same name."""
    import importlib

    def wrapped(name, grouped_exception=True):
        try:
            return importlib.import_module(name), None, name
        except Exception:  # noqa: BLE001 - not a module: autosummary's own rule
            return import_by_name(name, grouped_exception)

    wrapped.mobman_modules_first = True
    return wrapped


#: Abbreviations after which autosummary does not end a summary's first sentence, on
#: top of its own ("et al.", "e.g.", "i.e."): the docstrings cite "eq. (2)", "Fig. 4".
ABBREVIATIONS = ("eq.", "eqs.", "Eq.", "Eqs.", "Fig.", "Figs.", "cf.")


def _install_autosummary_rules():
    """Piece 5: modules listed as modules, and :data:`ABBREVIATIONS`."""
    from sphinx.ext import autosummary

    if not getattr(autosummary._import_by_name, "mobman_modules_first", False):
        autosummary._import_by_name = _modules_first(autosummary._import_by_name)
    known = autosummary.WELL_KNOWN_ABBREVIATIONS
    autosummary.WELL_KNOWN_ABBREVIATIONS = known + tuple(a for a in ABBREVIATIONS if a not in known)


# --- 6. napoleon: an attribute's docstring is all description ---------------------


def _untyped_attribute_docstring(self):
    """napoleon's ``_parse_attribute_docstring`` without the inline type: the first
    line is not split at its first colon (``GoogleDocstring._consume_inline_attribute``
    would make the text before it the type)."""
    first = self._lines.next()
    lines = [first, *self._dedent(self._consume_to_end())]
    return self._format_field("", "", self.__class__(lines, self._config).lines())


def _install_untyped_attributes():
    import sphinx.ext.napoleon as napoleon
    from sphinx.ext.napoleon import docstring

    # the class napoleon's hook uses, and the module's (the same unless reloaded)
    for cls in {napoleon.GoogleDocstring, docstring.GoogleDocstring}:
        cls._parse_attribute_docstring = _untyped_attribute_docstring


# --- 7. bars in docstrings -------------------------------------------------------

#: Inline literals and interpreted text (roles such as :math:), kept as they are;
#: any other bar is escaped.
_BAR = re.compile(r"(``.+?``|`[^`]*`)|\\?\|")


def _escape_line(line: str) -> str:
    return _BAR.sub(lambda m: m.group(1) or "\\|", line)


def escape_bars(lines: list[str]) -> list[str]:
    """The docstring `lines` with every bar of the text escaped (``\\|``).

    Kept as they are: inline literals and roles (``:math:`|x|```), literal blocks
    (after a line ending in ``::``, while indented deeper), doctest blocks (from
    ``>>>`` to the next blank line), and line-block and grid-table lines (starting
    with ``| ``, ``+-`` or ``+=``).
    """
    out, literal_at, doctest = [], None, False
    for line in lines:
        stripped, indent = line.strip(), len(line) - len(line.lstrip())
        if literal_at is not None and stripped and indent <= literal_at:
            literal_at = None
        if doctest and not stripped:
            doctest = False
        if stripped.startswith(">>>"):
            doctest = True
        keep = (literal_at is not None or doctest or not stripped
                or stripped == "|" or stripped.startswith(("| ", "+-", "+=")))
        out.append(line if keep else _escape_line(line))
        if literal_at is None and stripped.endswith("::"):
            literal_at = indent
    return out


# --- 8. text outputs wrap unless they lay out columns ---------------------------

#: Two or more spaces between two characters of a line: columns laid out in text.
ALIGNED = re.compile(r"\S {2,}\S")


def lays_out_columns(text):
    """Whether the text output `text` lays out columns: one of its lines has two or
    more spaces between two characters, as a printed DataFrame and a padded NumPy
    array have. Sentences (``print(f"...")``) have one space between words, and so
    has an array whose entries are all as wide (``[1.0e+00 2.8e-03]``): it wraps."""
    return any(ALIGNED.search(line) for line in text.splitlines())


def mark_wrapping_outputs(doctree):
    """Give every cell output's text block that does not lay out columns the
    class ``mobman-wrap``."""
    for block in doctree.findall(nodes.literal_block):
        if "output" in block["classes"] and not lays_out_columns(block.astext()):
            block["classes"].append("mobman-wrap")


def _on_docstring(app, what, name, obj, options, lines):
    lines[:] = escape_bars(lines)


# --- set-up ---------------------------------------------------------------------


def _visit_skip(self, node):
    raise nodes.SkipNode


def setup(app):
    app.add_config_value("mobman_timings", "book/_build/timings", "env")
    app.add_config_value("mobman_extra_dir", "book/_build/extra", "env")
    app.add_config_value("mobman_nb_cache", "book/_build/.jupyter_cache", "env")
    app.add_config_value("mobman_equations_doc", "book/equations", "env")
    app.add_config_value("mobman_equation_count", 31, "env")
    app.add_config_value("mobman_docstring_report", "book/_build/docstring-warnings.txt", "")
    for node in (eqcite, eqwhere, eqrowlink):
        # replaced in doctree-resolved; a writer never meets one
        app.add_node(node, html=(_visit_skip, None), latex=(_visit_skip, None),
                     text=(_visit_skip, None))
    app.add_role("eqrow", eqrow_role)
    app.add_role("eqwhere", eqwhere_role)
    app.add_role("timing", timing_role)
    app.add_role("extrafile", extrafile_role)
    app.add_directive("datafiles", DataFiles)
    app.connect("doctree-read", on_doctree_read)
    app.connect("doctree-resolved", on_doctree_resolved)
    app.connect("env-purge-doc", on_purge)
    app.connect("env-merge-info", on_merge)
    app.connect("missing-reference", resolve_python)
    _install_autosummary_rules()
    _install_untyped_attributes()
    app.setup_extension("sphinx.ext.autodoc")   # the book's API page loads it anyway
    app.connect("autodoc-process-docstring", _on_docstring, priority=400)  # before napoleon
    problems = DocstringProblems()
    problems.install()
    app.connect("build-finished", problems.write)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True,
            "env_version": 1}
