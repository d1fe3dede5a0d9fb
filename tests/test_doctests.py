"""The Examples sections of core's docstrings run as written and show what they say."""

import doctest
import importlib
import io

import pytest

# modules whose public docstrings carry Examples sections; add a module here when its
# docstrings gain examples
MODULES = ["core.analysis", "core.animation", "core.carry_style", "core.inference",
           "core.sequence", "core.session", "core.shotfiles", "core.stroke", "core.synthesis"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    tests = [t for t in doctest.DocTestFinder().find(module, name) if t.examples]
    assert tests, f"{name} is listed but none of its docstrings has an example"
    out = io.StringIO()
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    for test in tests:
        runner.run(test, out=out.write)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, out.getvalue()
