"""One entry point for every world file: a shipped scenario name, a polygon TOML / JSON file,
or an occupancy map by its suffix (`.yaml`/`.yml` for ROS map_server, `.map` for MovingAI);
and the oracle of any scenario (`oracle_path`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from opnav.core.errors import WorldError
from opnav.geometry.paths import PathResult, polygon_shortest_path
from opnav.maps.grid import shortest_path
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


def oracle_path(scenario: Scenario, robot_radius: float) -> PathResult:
    """Shortest collision-free path of the robot disc from the scenario's start to its goal point.

    A scenario built from an occupancy grid is searched on its grid inflated by the robot
    radius (`opnav.maps.grid.shortest_path`, 0-3 % above the exact length): the visibility
    graph grows too fast with the map's rectangles (67 s for the 729 of a 96 x 96 map).
    Polygon scenarios use the exact `polygon_shortest_path`.
    """
    if scenario.grid is not None:
        return shortest_path(scenario.grid, robot_radius, scenario.start, scenario.goal)
    bounds = (0.0, 0.0, *scenario.size)
    return polygon_shortest_path(scenario.obstacles, bounds, robot_radius, scenario.start, scenario.goal)
