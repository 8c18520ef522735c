"""opnav's performance figures and their targets, measured (`python -m opnav.bench` prints them).

Every figure of issues 9 and 16 is measured in one run and printed with its target and PASS /
MISS; `--json FILE` writes them (atomically) for comparison across commits. Outside the test
suite: timings are noisy on a shared machine, so per-step costs are CPU time of this process
(`time.process_time`, one core), repeated and reported as medians, and every ratio is taken
between measurements interleaved in the same run. Nothing is quoted: a comparison whose
package is missing prints "not installed: skipped".

One module per family of measurements, each returning its data and its figures; the targets
are one table (`figures.TARGETS`):

- `pipeline`: the paper's full pipeline built through the registry (arena, sonar-16, table1,
  entropy, paper, sigmoid-q, boltzmann), `runner.run_episode` training rounds, and between
  them the `references`: the least a step can do with public pymunk (its 16 ray casts and a
  plain numpy Q update), a Gymnasium CartPole-v1 step and an IR-SIM step, when installed;
- `modules`: each module's per-step call alone, replayed on inputs recorded from that pipeline
  (`record`: its learning steps one by one, with what each module met);
- `drive`: the pipeline per step with the paper's robot and with the same robot as a
  differential drive (`world.drive = "diff"`, acceleration limits binding), kinematic and
  with pymunk dynamics (`world.dynamics = "pymunk"`), interleaved, and each `world.step` alone;
- `maps`: the pipeline per step on the paper world and on generated 64, 128 and 256-cell
  square occupancy maps (1 m cells, 10 % occupied), interleaved;
- `batched`: `opnav.core.lockstep.train_lockstep` on 1, 4, 8, 64 and 256 seeds of the paper
  config, robot-steps per CPU s (of the fastest of repeated timings; not measured, no
  verdict, when a longer run took no more CPU time than a shorter), against the same seeds
  one by one; 64 seeds in lockstep on examples/generalize.toml's generated world, its ratio
  to the paper world's; and one learning core fed by 64 robots (`opnav.core.fleet.train_fleet`):
  sigmoid-q on the paper world, and neural-q in its named configuration, environment steps
  per CPU s; and the same for oc-nav's sigmoid-q, neural-q and actor-critic on
  examples/generalize-ac-grids.toml's grid worlds (a fresh 32 x 32 m layout per robot and
  round, its evaluator), whose rate counts the layouts drawn each round;
- `processes`: the same small `opnav sweep` with --workers 1 and --workers 2, subprocesses,
  wall time; `opnav --help`, median of 5 subprocesses (with whatever plugins are installed);
  `opnav --help`, `opnav run --help` and `opnav components` with the contrib package and a
  plugin that sleeps 0.5 s at import installed, a plugin cache of their own (the first
  `--help`, which writes it, apart);
  a 20-round paper run by the CLI in a subprocess with OPNAV_LOAD_PLUGINS='', its wall time
  and peak resident memory (ru_maxrss), and whether torch was imported.

The files these run or fill in (an IR-SIM world, a sweep file, the paper run and its
launcher) are shipped beside them in `programs/`.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from opnav.core import records
from opnav.core.registry import build_registry
from opnav.experiments.bench import batched, drive, maps, modules, pipeline, processes
from opnav.experiments.bench.figures import Figure, judge


def measure(quick: bool) -> tuple[list[Figure], dict[str, Any]]:
    """Every family's measurements (`raw`) and the figures judged by their targets."""
    registry = build_registry(load_entry_points=False)
    rounds, max_steps = (3, 400) if quick else (7, 1000)
    raw: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "load_avg": os.getloadavg()},
        "versions": records.versions(registry.distributions),  # the commit, to compare across commits
        "quick": quick,
    }
    folder = Path(tempfile.mkdtemp(prefix="opnav-bench-"))
    try:
        raw["pipeline"] = pipeline.pipeline_and_references(registry, rounds, max_steps, folder)
        raw["modules_us"] = modules.module_costs(registry, max_steps, 3 if quick else 5)
        raw["drive"] = drive.drive_costs(registry, rounds, max_steps)
        raw["maps"] = maps.map_costs(registry, rounds, max_steps, folder)
        raw["batched"] = batched.batched(registry, batched.LOCKSTEP_ROBOTS, 2, 300 if quick else 1000)
        raw["fleet"] = batched.fleet(registry, batched.FLEET_ROBOTS, 1 if quick else 2, 100 if quick else None)
        raw["fleet_grid"] = batched.fleet(
            registry, batched.FLEET_ROBOTS, 1, None, 1 if quick else 2, batched.GRID_CORES, batched.GRID_WORLD
        )
        raw["generated"] = batched.generated(registry, 2, 300 if quick else 1000)
        raw["sweep"] = processes.sweep(2 if quick else 4, 2 if quick else 5, max_steps, 1 if quick else 3, folder)
        raw["startup_plugins"] = processes.with_plugins(folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    raw["startup_s"] = processes.startup()
    raw["paper_run"] = processes.paper_run(20)
    raw["paper_run_no_numba"] = processes.paper_run(20, OPNAV_NO_NUMBA="1")
    raw["machine"]["load_avg_end"] = os.getloadavg()
    figures = [
        *pipeline.figures(raw["pipeline"]),
        *modules.figures(raw["modules_us"], raw["pipeline"]["pipeline_us"]),
        *drive.figures(raw["drive"]),
        *maps.figures(raw["maps"]),
        *batched.figures(raw["batched"]),
        *batched.fleet_figures(raw["fleet"]),
        *batched.fleet_figures(raw["fleet_grid"], key="fleet_grid_per_s", where="grid worlds (generalize-ac-grids)"),
        *batched.generated_figures(raw["generated"], raw["batched"]),
        *processes.figures(
            raw["sweep"], raw["startup_s"], raw["paper_run"], raw["paper_run_no_numba"], raw["startup_plugins"]
        ),
    ]
    judge(figures)
    return figures, raw
