"""Every docstring example of the package runs and shows what it says.

The examples are the documentation a user copies first; running them here
keeps them true (they are collected per module, so a failure names it).
"""

import doctest
import importlib
import pkgutil
import warnings

import pytest

import sklearn_mls


def _modules():
    names = [sklearn_mls.__name__]
    for info in pkgutil.walk_packages(sklearn_mls.__path__, "sklearn_mls."):
        names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tests = [t for t in finder.find(module, name) if t.examples]
    # an example's own warnings (a transfer warning on tiny data) are not
    # failures; its output is
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for test in tests:
            runner.run(test, clear_globs=True)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} failing example(s) in {name}"
