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
           "mobman.cli", "mobman.provenance"]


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
