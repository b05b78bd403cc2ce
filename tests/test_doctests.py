"""The examples in the docstrings run and print what they show.

Every module of the installed package is imported by its ``rwsteer.*`` name (the
``package-dir`` layout means ``pytest --doctest-modules`` on the source folders would
import them under the wrong names) and its docstring examples are run with
:func:`doctest.testmod`. Outputs are compared exactly as written, with
``NORMALIZE_WHITESPACE`` and ``ELLIPSIS`` so an example may elide long output.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from collections.abc import Iterable

import pytest

import rwsteer

SKIP = {"rwsteer.__main__", "rwsteer.cli.__main__"}  # importing them runs the CLI
"""Modules not imported here: ``__main__`` runs the command line when imported."""


SUBPACKAGES = ("rwsteer.models", "rwsteer.design", "rwsteer.studies")
"""Installed from other folders (``package-dir``), so walked from their own ``__path__``."""


def _modules() -> list[str]:
    names = {"rwsteer", *SUBPACKAGES}
    roots: list[tuple[Iterable[str], str]] = [(rwsteer.__path__, "rwsteer.")]
    roots += [(importlib.import_module(p).__path__, p + ".") for p in SUBPACKAGES]
    for path, prefix in roots:
        names |= {info.name for info in pkgutil.walk_packages(path, prefix=prefix)}
    return sorted(names - SKIP)


MODULES = _modules()


def test_the_mapped_subpackages_are_walked() -> None:
    assert {"rwsteer.models.linear", "rwsteer.design.certificates", "rwsteer.studies.sweep"} <= set(
        MODULES
    )


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    flags = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS
    result = doctest.testmod(module, optionflags=flags, report=True, verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


@pytest.mark.parametrize(
    "name", ["rwsteer.models.linear", "rwsteer.design.certificates", "rwsteer.testing"]
)
def test_documented_modules_have_examples(name: str) -> None:
    # Guards against a walk or finder change that silently runs zero examples.
    finder = doctest.DocTestFinder()
    tests = finder.find(importlib.import_module(name))
    assert sum(len(t.examples) for t in tests) > 0, name
