"""The project's FMU tests open FMUs through the pytest plugin's harness (cosim/testing)."""
from __future__ import annotations

from cosim.testing.harness import FmuError, Harness  # noqa: F401  (re-exported for tests)

TestFmu = Harness   # the name older tests use


def open_fmu(path, instance_name: str = "instance") -> Harness:
    return Harness(path, instance_name)
