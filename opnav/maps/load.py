"""One entry point for every world file: a shipped scenario name, a polygon TOML / JSON file,
or an occupancy map by its suffix (`.yaml`/`.yml` for ROS map_server, `.map` for MovingAI)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from opnav.core.errors import WorldError
from opnav.maps.occupancy import MAP_SUFFIXES, load_grid_scenario
from opnav.maps.scenario import Scenario, read_polygon_file


def load_scenario(
    name_or_path: str,
    *,
    map_resolution: float | None = None,
    scen: str | None = None,
    scen_index: int = 0,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
) -> Scenario:
    """Read and validate a world file.

    The keyword options are those of map worlds (the arena's `world.map_resolution`,
    `world.scen`, `world.scen_index`; `start` / `goal` take precedence over the map's own);
    see `opnav.maps.occupancy.load_grid_scenario`. A polygon world refuses the map options.
    """
    path = Path(name_or_path)
    if path.suffix.lower() in MAP_SUFFIXES:
        return load_grid_scenario(
            path, resolution=map_resolution, scen=scen, scen_index=scen_index, start=start, goal=goal
        )
    if map_resolution is not None or scen is not None:
        raise WorldError(
            f"world.map_resolution and world.scen are for map files (.yaml, .yml, .map), not for '{name_or_path}'"
        )
    return read_polygon_file(name_or_path)
