"""The examples in core's docstrings run and print what they show (doctest), on both numpy versions.

Every module of ``core`` is imported and searched (``doctest.DocTestFinder``); each docstring with
examples is one test. An example that cannot run standalone must set itself up in a line or two
(``core.synthetic`` gives the meshes); ``# doctest: +SKIP`` is for examples that need data the
repository does not hold.
"""

import doctest
import importlib
import importlib.util
import pkgutil

import pytest

import core
from core.common.accel import OPTIONAL_MODULES

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _docstrings():
    finder = doctest.DocTestFinder(exclude_empty=True)
    found = []
    for info in pkgutil.walk_packages(core.__path__, "core."):
        if info.name.endswith(".__main__"):
            continue
        needs = OPTIONAL_MODULES.get(info.name)
        if needs is not None and importlib.util.find_spec(needs) is None:
            continue
        found += [t for t in finder.find(importlib.import_module(info.name)) if t.examples]
    return sorted(found, key=lambda t: t.name)


DOCSTRINGS = _docstrings()


@pytest.mark.parametrize("test", DOCSTRINGS, ids=[t.name for t in DOCSTRINGS])
def test_docstring_examples(test):
    out = []
    result = doctest.DocTestRunner(optionflags=FLAGS).run(test, out=out.append)
    assert result.failed == 0, "".join(out)


def test_the_examples_are_found_and_run():
    """The finder sees core's examples (83 in 13 docstrings when this test was written), and
    none is skipped."""
    examples = [e for t in DOCSTRINGS for e in t.examples]
    assert len(DOCSTRINGS) >= 13 and len(examples) >= 83
    skipped = [f"{t.name}: {e.source.strip()}" for t in DOCSTRINGS for e in t.examples
               if e.options.get(doctest.SKIP)]
    assert not skipped, "examples marked +SKIP (make them runnable):\n" + "\n".join(skipped)
