"""Every docstring example of paratrace runs (doctest over every module of the package)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

#: The sub-packages (installed from the repository's core/, app/, sample_surfaces/).
PACKAGES = ("paratrace.core", "paratrace.app", "paratrace.sample_surfaces")


def _modules() -> list[str]:
    names = ["paratrace", *PACKAGES]
    for package in PACKAGES:
        path = importlib.import_module(package).__path__
        names += [info.name for info in pkgutil.walk_packages(path, package + ".")]
    return sorted(n for n in names if not n.endswith("__main__"))


MODULES = _modules()


def test_every_part_of_the_package_is_searched():
    assert {"paratrace.app.api", "paratrace.core.mesh", "paratrace.core.scene"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)                  # examples that write files write them here
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, name) if t.examples]
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
