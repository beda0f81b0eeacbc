"""Every docstring example of the package runs and shows what it says.

The examples are the documentation a user copies first; running them here
keeps them true (they are collected per module, so a failure names it).
"""

import doctest
import importlib
import importlib.util
import pkgutil
import re
import warnings

import pytest

import sklearn_mls


def _modules():
    names = [sklearn_mls.__name__]
    for info in pkgutil.walk_packages(sklearn_mls.__path__, "sklearn_mls."):
        names.append(info.name)
    return sorted(names)


_IMPORT = re.compile(r"^\s*(?:import|from)\s+([A-Za-z_]\w*)")


def _missing_packages(test):
    """Top-level packages an example imports that are not installed (an
    optional extra, such as pyarrow for the Argoverse 2 reader)."""
    names = {m.group(1) for ex in test.examples if (m := _IMPORT.match(ex.source))}
    return sorted(n for n in names if importlib.util.find_spec(n) is None)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tests = [t for t in finder.find(module, name) if t.examples]
    missing = {t.name: _missing_packages(t) for t in tests}
    tests = [t for t in tests if not missing[t.name]]
    if not tests and any(missing.values()):
        needed = sorted({n for names in missing.values() for n in names})
        pytest.skip(f"the examples need {', '.join(needed)} (not installed)")
    # an example's own warnings (a transfer warning on tiny data) are not
    # failures; its output is
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for test in tests:
            runner.run(test, clear_globs=True)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} failing example(s) in {name}"
