"""Docstring examples run, and every public function is documented."""

import doctest
import importlib
import inspect
import re
import tomllib
from pathlib import Path

import pytest

MODULES = ["mobman", "mobman.model", "mobman.controls", "mobman.kernel",
           "mobman.kinematics", "mobman.jacobian", "mobman.variational",
           "mobman.algorithms", "mobman.steppers", "mobman.paper",
           "mobman.atlas", "mobman.peers", "mobman.figures",
           "mobman.figures.paper_figures", "mobman.figures.sections",
           "mobman.figures.beyond", "mobman.bench", "mobman.errors",
           "mobman.cli", "mobman.provenance", "mobman.problem", "mobman.status",
           "mobman.robots", "mobman.robots.arm", "mobman.robots.rtr",
           "mobman.robots.mount", "mobman.robots.compose", "mobman.robots.urdf",
           "mobman.tasks", "mobman.differential_drive", "mobman.your_robot",
           "mobman.scene", "mobman.figures.robot", "mobman.figures.scene",
           "mobman.costs", "mobman.obstacles_report", "mobman.peers.scenes",
           "mobman.peers.casadi", "mobman.peers.ompl", "mobman.peers.grids"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    module = importlib.import_module(name)
    failures, _ = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert failures == 0


@pytest.mark.parametrize("name", MODULES)
def test_public_names_have_docstrings(name):
    module = importlib.import_module(name)
    assert module.__doc__
    for attr in getattr(module, "__all__", []):
        obj = getattr(module, attr)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert obj.__doc__, f"{name}.{attr} has no docstring"


ROOT = Path(__file__).resolve().parent.parent


def test_one_version_everywhere():
    """pyproject.toml, CITATION.cff and mobman.__version__ name the same version."""
    import mobman

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    cff = re.search(r"^version:\s*['\"]?([^'\"\s]+)", (ROOT / "CITATION.cff").read_text(), re.M)
    assert cff, "CITATION.cff has no version"
    assert project["version"] == cff.group(1) == mobman.__version__


def test_lock_pins_exactly():
    """Every line of the lock is name==version (no ranges, no URLs)."""
    lines = [ln for ln in (ROOT / "environment" / "requirements.lock").read_text().splitlines()
             if ln and not ln.startswith("#")]
    bad = [ln for ln in lines if not re.fullmatch(r"[A-Za-z0-9_.\-\[\]]+==[A-Za-z0-9_.+\-]+", ln)]
    assert lines and not bad, bad


# --- the cite page, CITATION.cff and references.bib agree ---------------------


def _cite_page(commit="0123abcdef", dirty=False):
    import datetime as dt
    import importlib.util

    import yaml

    spec = importlib.util.spec_from_file_location("make_cite_page_docs",
                                                  ROOT / "book" / "make_cite_page.py")
    cite = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cite)
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    return cff, cite.render(cff, commit, dirty, dt.date(2026, 1, 2))


def _entries(page):
    """The BibTeX entries of the page's ```bibtex blocks, parsed by pybtex."""
    from pybtex.database import parse_string

    blocks = re.findall(r"```bibtex\n(.*?)```", page, flags=re.S)
    entries = []
    for block in blocks:
        for chunk in re.split(r"\n(?=@)", block.strip()):
            entries.append(parse_string(chunk, "bibtex").entries)
    return entries


def _plain(entry):
    return {k.lower(): re.sub(r"[{}]", "", v) for k, v in entry.fields.items()}


def test_cite_page_agrees_with_citation_cff():
    cff, page = _cite_page()
    found = _entries(page)
    software = [(k, e) for d in found for k, e in d.items() if e.type in ("software", "misc")]
    assert {e.type for _, e in software} == {"software", "misc"}
    for key, entry in software:
        fields = _plain(entry)
        assert fields["title"] == cff["title"]
        assert fields["year"] == str(cff["date-released"])[:4]
        assert cff["version"] in (fields.get("version") or fields["howpublished"])
    keys = {e.type: set() for _, e in software}
    for key, entry in software:
        keys[entry.type].add(key)
    # the release and the build have distinct keys, the @misc fallback the same two
    assert len(keys["software"]) == 2 and keys["software"] == keys["misc"]
    (paper,) = [e for d in found for e in d.values() if e.type == "inproceedings"]
    ref = cff["references"][0]
    fields = _plain(paper)
    assert fields["title"] == ref["title"] and fields["booktitle"] == ref["collection-title"]
    assert fields["year"] == str(ref["year"]) and fields["month"] == "July"
    assert [p.last_names[0] for p in paper.persons["author"]] == [
        a["family-names"] for a in ref["authors"]]
    assert "{download}`CITATION.cff <../CITATION.cff>`" in page


def test_cite_page_protects_the_title_case():
    _, page = _cite_page()
    assert "Regular {J}acobian motion planning" in page
    assert "Proceedings of the 15th {IFAC} World Congress" in page


def test_references_bib_holds_the_cite_page_entry():
    """One booktitle, title and month in book/references.bib and on the cite page."""
    from pybtex.database import parse_file

    _, page = _cite_page()
    (paper,) = [e for d in _entries(page) for e in d.values() if e.type == "inproceedings"]
    bib = parse_file(str(ROOT / "book" / "references.bib"), "bibtex").entries
    mine = bib["tchon2002regular"]
    assert dict(mine.fields) == dict(paper.fields)
    assert [str(p) for p in mine.persons["author"]] == [str(p) for p in paper.persons["author"]]


def test_readme_names_the_same_congress():
    import yaml

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    congress = cff["references"][0]["conference"]["name"]
    assert congress in (ROOT / "README.md").read_text(encoding="utf-8")
    assert congress in cff["references"][0]["collection-title"]


def _claim_classes(page):
    """The class letters (R, C, Q) of a page's claims list, in order."""
    text = (ROOT / "book" / page).read_text(encoding="utf-8")
    return re.findall(r'^\s*\("[^"\n]*",\s*([RCQ]),', text, flags=re.M)


def test_landing_table_classes_the_claims_as_the_report_does():
    """book/intro.md's table mirrors the claims of book/reproduction.md, class by class.

    The landing page computes its own results, but the classes are the report's
    judgement: if the report reclasses a claim (or changes its list), the landing
    page must follow.
    """
    report, landing = _claim_classes("reproduction.md"), _claim_classes("intro.md")
    assert report, "no claims list found in book/reproduction.md"
    assert landing == report
