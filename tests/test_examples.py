"""Every run configuration in examples/ resolves as it stands (its components, options and
procedure validated), so `opnav run --config FILE` starts."""

from __future__ import annotations

from pathlib import Path

import pytest

import opnav

EXAMPLES = sorted((Path(__file__).parents[1] / "examples").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_config_resolves(path: Path) -> None:
    data = opnav.load_config(path)
    if "sweep" in data or "grid" in data:
        pytest.skip("a sweep design, checked by the sweep tests")
    assert opnav.resolve(data).run.seed == data.get("seed", 0)
