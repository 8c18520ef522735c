"""The Ray backend on a local Ray instance gives the serial backend's runs byte for byte."""

from __future__ import annotations

import sys

import pytest
from test_sweep import run_files, write_sweep

from opnav.experiments.sweep.backends import RayBackend, SerialBackend
from opnav.experiments.sweep.design import load_plan
from opnav.experiments.sweep.engine import run_sweep


@pytest.mark.slow
def test_ray_backend_writes_the_serial_backends_runs(tmp_path, registry):
    ray = pytest.importorskip("ray", reason="ray is not installed (the `ray` extra)")
    path = write_sweep(tmp_path, 'selector = ["boltzmann", "epsilon-greedy"]\n')
    serial = load_plan(path, registry, out=tmp_path / "serial")
    on_ray = load_plan(path, registry, out=tmp_path / "ray")
    run_sweep(serial, SerialBackend(), registry, load_entry_points=False)
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        outcome = run_sweep(on_ray, RayBackend(workers=2), registry, load_entry_points=False)
    finally:
        ray.shutdown()
    assert (outcome.written, outcome.failures) == (4, {})
    assert run_files(serial.out, "episodes.jsonl") == run_files(on_ray.out, "episodes.jsonl")


def _where(task):
    """A fake run saying which Ray worker ran it and whether it had its registry before it."""
    import os

    from opnav.experiments.sweep import backends

    return backends.Finished([], {}, {"pid": os.getpid(), "registries": sorted(backends._REGISTRIES)}, None)


@pytest.mark.slow
def test_a_ray_worker_is_warm_before_its_first_run_and_runs_run_after_run():
    ray = pytest.importorskip("ray", reason="ray is not installed (the `ray` extra)")
    from opnav.experiments.sweep.backends import Task

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # Ray's workers cannot import this file

    results = []

    class Listener:
        def done(self, task, result):
            results.append(result.summary)

        def failed(self, task, message):
            raise AssertionError(message)

        retry = failed

    backend = RayBackend(workers=1, fn=_where)
    backend.start(load_entry_points=False)  # starts Ray, whose workers warm up as they start
    backend.run([Task(str(i), {}, load_entry_points=False) for i in range(4)], Listener())
    assert len(results) == 4 and len({r["pid"] for r in results}) == 1
    assert all(r["registries"] == [False] for r in results)
