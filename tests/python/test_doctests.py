"""The examples in the public docstrings run and print what they say."""

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["neurospike", "neurospike.plant", "neurospike.signals", "neurospike.simulation",
                                  "neurospike.theory.rate", "neurospike.budget.search", "neurospike.budget.dispatch",
                                  "neurospike.budget.curve"])
def test_docstring_examples(name):
    module = importlib.import_module(name)
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0
