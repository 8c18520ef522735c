"""A test-only plugin: holds runs at the end of an episode (or of a run) until the test opens the gate.

A signal test then acts at a known point of a run, never by racing a clock: the runs are
past their start-up (imports, compiled kernels, the first episode) and stay busy however
fast or loaded the machine is. It is found through the `opnav_gate-0.1.dist-info` beside
this file once this folder is on PYTHONPATH, and does nothing unless OPNAV_GATE names a
folder; there, after each episode of a held seed, the worker writes `held-PID` (holding the
seed) and waits until the file `open` exists. OPNAV_GATE_SEEDS=1,2 holds only those seeds
(the others run through), otherwise every seed is held. OPNAV_GATE_AT=run-end holds at the
end of a held seed's run instead (`opnav_run_end`: its rounds done, its files about to be
written).

Seeds in lockstep end each round together, one after another in the order of the seeds:
holding the last seed holds the run once every seed has finished the round, and holding a
seed's run end holds it while the seeds before it are written and those after it are not.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from opnav.plugin import hookimpl

#: A test that dies without opening the gate must not leave runs waiting forever.
LONGEST_HOLD_S = 600.0


def _hold(run, at: str) -> None:
    folder = os.environ.get("OPNAV_GATE")
    seeds = os.environ.get("OPNAV_GATE_SEEDS")
    seed = run.resolved.run.seed
    if not folder or os.environ.get("OPNAV_GATE_AT", "episode") != at or (seeds and str(seed) not in seeds.split(",")):
        return
    gate = Path(folder)
    if (gate / "open").exists():
        return
    (gate / f"held-{os.getpid()}").write_text(str(seed))
    deadline = time.monotonic() + LONGEST_HOLD_S
    while not (gate / "open").exists():
        if time.monotonic() > deadline:
            raise RuntimeError(f"the gate {gate} was never opened")
        time.sleep(0.02)


@hookimpl
def opnav_episode_end(run) -> None:
    _hold(run, "episode")


@hookimpl
def opnav_run_end(run) -> None:
    _hold(run, "run-end")
