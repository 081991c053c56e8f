"""Docstring examples run, and every public function is documented."""

import doctest
import importlib
import inspect

import pytest

MODULES = ["mobman", "mobman.model", "mobman.controls", "mobman.kernel",
           "mobman.kinematics", "mobman.jacobian", "mobman.variational",
           "mobman.algorithms", "mobman.steppers", "mobman.paper",
           "mobman.atlas", "mobman.peers", "mobman.figures",
           "mobman.figures.paper_figures", "mobman.figures.sections",
           "mobman.figures.beyond", "mobman.bench", "mobman.errors",
           "mobman.cli"]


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
