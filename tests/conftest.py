"""Shared fixtures: the bundled paper robot and a small explicit-stiffness cantilever."""

from __future__ import annotations

import pytest

import rdsr

#: Paper configuration S1 (docs/method.md section 7): rod readings, m.
S1_RODS = (0.15, 0.16, 0.16, 0.29, 0.32, 0.29)


def cantilever_toml(
    length: float = 0.5, ei: float = 2.0, strain: str = "bend_z = 3", intervals: int = 8
) -> str:
    """A straight weightless cantilever along global x with explicit stiffness (SI units)."""
    return f"""
name = "cantilever"
[discretization]
intervals = {intervals}
[[links]]
name = "beam"
type = "soft"
length = {length}
strain = {{ {strain} }}
stiffness = {{ GJ = {ei / 1.3}, EIy = {ei}, EIz = {ei}, EA = 1e4, GAy = 50.0, GAz = 50.0 }}
"""


@pytest.fixture(scope="session")
def paper() -> rdsr.Model:
    return rdsr.Model.paper()


@pytest.fixture(scope="session")
def cantilever() -> rdsr.Model:
    return rdsr.Model.from_toml_str(cantilever_toml())
