"""Registers the kit's `slow` marker in every pytest run where opnav is installed."""

from __future__ import annotations


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", "slow: a conformance check that trains (run with the rest; deselect with -m 'not slow')"
    )
