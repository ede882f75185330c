"""The Examples sections of the pure core's docstrings run and print what they say."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import ipmc_fin_ros

PURE = sorted(m.name for m in pkgutil.walk_packages(ipmc_fin_ros.__path__, "ipmc_fin_ros.")
              if not m.name.startswith(("ipmc_fin_ros.nodes", "ipmc_fin_ros.cli")))
WITH_EXAMPLES = [name for name in PURE
                 if any(t.examples for t in
                        doctest.DocTestFinder().find(importlib.import_module(name)))]


def test_the_examples_are_found() -> None:
    # the collection below must not be empty by accident
    assert {"ipmc_fin_ros.sim.lockstep", "ipmc_fin_ros.sim.plant_logic"} <= set(WITH_EXAMPLES)


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
