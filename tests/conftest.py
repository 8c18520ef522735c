from __future__ import annotations

from pathlib import Path

import pytest

from opnav.core.registry import Registry, build_registry

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture(scope="session")
def registry() -> Registry:
    """Built-ins only: installed third-party plugins must not change test outcomes."""
    return build_registry(load_entry_points=False)


@pytest.fixture
def box_world(tmp_path: Path) -> Path:
    """A 4 m x 4 m walled room with nothing inside, start at its centre."""
    path = tmp_path / "box.toml"
    path.write_text('name = "box"\nsize = [4, 4]\nstart = [2, 2]\ngoal = [3.5, 3.5]\nobstacles = []\n')
    return path
