"""Where a sweep's runs execute: `serial` (this process), `local` (a process pool), `ray`.

Workers only compute: each resolves its run's config with its own registry, calls
`runner.train()` (`fleet.train_fleet()` for a run of many robots) with no run directory and
sends back a `Finished`; a task that groups the
seeds of one sweep cell runs them in lockstep (`opnav.core.lockstep`) and sends back one
`Finished` per seed. The parent writes every
result (see `opnav.experiments.sweep.engine`), so a worker that dies cannot leave half a result behind.
A worker lives for the whole sweep and runs task after task with the registry it built once;
the local pool's workers start (`Backend.start`) while the parent still plans the sweep,
forked from the fork server, which imported what every run needs once (`PRELOAD`), and
each builds its registry then, before its first run.
A config and its seed fix every random draw, so every backend gives the same episodes.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import partial, update_wrapper
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from opnav.core import compiled
from opnav.core.errors import ConfigError, one_line
from opnav.core.registry import BUILTIN_COMPONENTS
from opnav.core.types import EpisodeStats

if TYPE_CHECKING:
    from opnav.core.entries import Registry

MISSING_RAY = "--backend ray needs ray: pip install 'opnav[ray]'"


@dataclass(frozen=True)
class Task:
    """One run to execute: its id and resolved config as plain data; or, with `members`,
    the runs of one configuration over several seeds, run in lockstep (`config` is the
    first member's)."""

    id: str
    config: dict[str, Any]
    load_entry_points: bool = True
    members: tuple[Task, ...] = ()


@dataclass(frozen=True)
class Finished:
    """A run's `Outcome` without its `Resolved`, whose specs may hold unpicklable factories
    (lambdas); the parent pairs it with its own."""

    episodes: list[EpisodeStats]
    trajectories: dict[str, list[tuple[float, float, float]]]
    summary: dict[str, Any]
    checkpoint: dict[str, np.ndarray] | None


TaskFn = Callable[[Task], "Finished | list[Finished]"]

#: per worker process: the registry each `load_entry_points` setting builds, built once.
_REGISTRIES: dict[bool, Registry] = {}


def _registry(load_entry_points: bool) -> Registry:
    """This worker's registry for `load_entry_points`, built on first use."""
    from opnav.core.registry import build_registry

    registry = _REGISTRIES.get(load_entry_points)
    if registry is None:
        registry = _REGISTRIES[load_entry_points] = build_registry(load_entry_points=load_entry_points)
    return registry


def execute_task(task: Task) -> Finished | list[Finished]:
    """Resolve and train one run in this process (the worker side of every backend); a task
    with members trains them in lockstep and returns one Finished per member, in order; a run
    of many robots (`procedure.robots`) trains them feeding its one learner."""
    from opnav.core import config as cfg
    from opnav.core.fleet import train_fleet
    from opnav.core.lockstep import train_lockstep
    from opnav.core.runner import train

    registry = _registry(task.load_entry_points)
    resolved = cfg.resolve(task.config, registry)
    if task.members:
        outcomes = train_lockstep(resolved, registry, [m.config["seed"] for m in task.members])
    elif resolved.run.procedure.robots > 1:
        outcomes = [train_fleet(resolved, registry, say=lambda line: None)]
    else:
        outcomes = [train(resolved, registry)]
    done = [Finished(o.episodes, o.trajectories, o.summary, o.checkpoint) for o in outcomes]
    return done if task.members else done[0]


class Listener(Protocol):
    """What a backend tells the sweep as runs end; called in the parent's main thread."""

    def done(self, task: Task, result: Finished) -> None: ...

    def failed(self, task: Task, message: str) -> None: ...

    def retry(self, task: Task, message: str) -> None: ...


class Backend(ABC):
    """Runs tasks and reports each one's end to a listener.

    An exception raised by a run is final (the same config would raise again); a run lost
    with its worker is retried up to `retries` times. KeyboardInterrupt stops every worker
    and propagates; what was reported before stays reported.
    """

    name: str

    def __init__(self, workers: int = 1, retries: int = 2, fn: TaskFn = execute_task) -> None:
        self.workers = max(1, workers)
        self.retries = retries
        self.fn = fn
        self.load_entry_points = True

    def describe(self) -> str:
        return f"{self.name}, {self.workers} worker(s)"

    def start(self, load_entry_points: bool) -> None:
        """Start the workers now, while the caller still plans (`run` starts them otherwise);
        their registries are built with `load_entry_points`."""
        self.load_entry_points = load_entry_points

    def close(self) -> None:
        """Stop workers that `start` started and no `run` used."""
        return None

    @abstractmethod
    def run(self, tasks: Sequence[Task], listener: Listener) -> None: ...


class SerialBackend(Backend):
    """One run after another in this process: no pool, no retries (nothing to lose)."""

    name = "serial"

    def describe(self) -> str:
        return self.name

    def run(self, tasks: Sequence[Task], listener: Listener) -> None:
        for task in tasks:
            try:
                result = self.fn(task)
            except Exception as exc:
                listener.failed(task, one_line(exc))
                continue
            listener.done(task, result)


#: how often a worker's watchdog checks that its parent is still alive (seconds).
WATCHDOG_PERIOD_S = 0.5


def death_signal() -> None:
    """Linux: have the kernel send this process SIGKILL when its parent dies
    (`prctl(PR_SET_PDEATHSIG)`); elsewhere, nothing."""
    import sys

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # no libc / no prctl: the watchdog alone
            pass


def _die_with(parent: int) -> None:
    """Make this worker end when the sweep's process `parent` ends, however it ends (kill -9 too).

    Its own parent is `parent`, or the fork server, which ends with `parent`
    (`opnav.experiments.sweep.forkserver`). Linux: the kernel sends SIGKILL on its own
    parent's death (`death_signal`). Everywhere: a daemon thread polls `os.getppid()`, which
    changes once that parent is gone (the orphan is re-parented), and whether `parent` still
    runs, and exits the process. Without this, a pool worker whose sweep was killed waits
    forever on its task queue: it holds the queue's write end itself, so it never sees end-of-file.
    """
    import threading
    import time

    from opnav.core.temporaries import pid_alive

    death_signal()
    own = os.getppid()
    if (own != parent and own in (0, 1)) or not pid_alive(parent):  # gone before the signal was set up
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD_S)
            if os.getppid() != own or not pid_alive(parent):
                os._exit(1)

    threading.Thread(target=watch, name="opnav-parent-watchdog", daemon=True).start()


def warm_worker(load_entry_points: bool) -> None:
    """What every run of this process needs, done before the first: the registry, the runner
    and numba (whose import is most of a short run's start). A failure here is left to the
    run, which meets it again and reports it as its own."""
    try:
        _registry(load_entry_points)
        from opnav.core import lockstep, runner  # noqa: F401  (imported for every run)

        compiled.numba()
    except Exception:
        return


def _init_worker(parent: int, environ: dict[str, str], load_entry_points: bool) -> None:
    """A pool worker's set-up: the parent's environment now (a worker forked from the fork
    server has the server's), die with the parent and leave Ctrl-C to it, then warm up
    (`warm_worker`)."""
    os.environ.clear()
    os.environ.update(environ)
    _die_with(parent)
    # A Ctrl-C in the terminal reaches the whole process group; the parent alone decides
    # what stops, so the workers do not each print a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_worker(load_entry_points)


#: what the fork server imports for every worker it forks: first what makes it end with the
#: sweep, then the registry and opnav's own plugins, the runner and lockstep (numba too,
#: unless OPNAV_NO_NUMBA turns it off).
PRELOAD = (
    "opnav.experiments.sweep.forkserver",
    "opnav.core.registry",
    *BUILTIN_COMPONENTS,
    "opnav.core.config",
    "opnav.core.runner",
    "opnav.core.lockstep",
)


class LocalBackend(Backend):
    """A process pool on this machine that survives a dead worker.

    A worker killed (-9, out of memory, a crash in native code) breaks a
    `ProcessPoolExecutor` for good: every run in flight fails with `BrokenProcessPool`.
    The pool is then rebuilt and the lost runs resubmitted. At most `workers` runs are in
    flight, so every run lost in a break was really executing, and is charged one retry.
    """

    name = "local"
    _started: ProcessPoolExecutor | None = None

    def _pool(self) -> ProcessPoolExecutor:
        # Not a fork of this process, whose threads (rich's refresh, the pool's manager) may
        # hold locks: a fork of the fork server, a clean interpreter that imported what every
        # run needs once (`PRELOAD`), so a worker does not pay it again; spawn where there is none.
        if "forkserver" in multiprocessing.get_all_start_methods():
            context: Any = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload([*PRELOAD, *(["numba"] if compiled.wanted() else [])])
        else:
            context = multiprocessing.get_context("spawn")
        initargs = (os.getpid(), dict(os.environ), self.load_entry_points)
        return ProcessPoolExecutor(self.workers, mp_context=context, initializer=_init_worker, initargs=initargs)

    def start(self, load_entry_points: bool) -> None:
        super().start(load_entry_points)
        self._started = self._pool()
        for _ in range(self.workers):  # the pool starts a worker per task waiting, up to `workers`
            self._started.submit(os.getpid)

    def close(self) -> None:
        if self._started is not None:
            _stop(self._started)
            self._started = None

    def run(self, tasks: Sequence[Task], listener: Listener) -> None:
        queue = deque(tasks)
        losses: dict[str, int] = {}
        if not tasks:
            self.close()
            return
        self.load_entry_points = tasks[0].load_entry_points
        pool, self._started = self._started or self._pool(), None
        inflight: dict[Future, Task] = {}
        try:
            while queue or inflight:
                while queue and len(inflight) < self.workers:
                    task = queue.popleft()
                    inflight[pool.submit(self.fn, task)] = task
                finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
                if any(isinstance(f.exception(), BrokenProcessPool) for f in finished):
                    # The break fails every future still in flight, within moments.
                    finished, _ = wait(inflight)
                lost = [t for t in (self._report(f, inflight.pop(f), listener) for f in finished) if t]
                if lost:
                    pool.shutdown(wait=True, cancel_futures=True)
                    pool = self._pool()
                    for task in reversed(lost):
                        losses[task.id] = losses.get(task.id, 0) + 1
                        why = f"its worker died (attempt {losses[task.id]} of {self.retries + 1})"
                        if losses[task.id] > self.retries:
                            listener.failed(task, why)
                        else:
                            listener.retry(task, why)
                            queue.appendleft(task)
        except BaseException:
            _stop(pool)
            raise
        pool.shutdown(wait=True)

    @staticmethod
    def _report(future: Future, task: Task, listener: Listener) -> Task | None:
        """Report a finished future; returns the task when its worker was lost."""
        exc = future.exception()
        if isinstance(exc, BrokenProcessPool):
            return task
        if exc is not None:
            listener.failed(task, one_line(exc))
        else:
            listener.done(task, future.result())
        return None


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now, running tasks included (shutdown alone waits for them)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
    else:
        # Before 3.14 there is no public way to stop a running task of the pool.
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


class RayBackend(Backend):
    """Runs on a Ray cluster: the one at `address`, or a local one started for the sweep.

    Ray keeps a worker process for task after task, so each builds its registry once (and
    warms up as it starts, when this backend starts Ray: `start`). Ray retries a task whose
    worker died (`max_retries`); an exception raised by the run itself is not retried.
    Remote workers need opnav (and the same plugins) installed.
    """

    name = "ray"

    def __init__(
        self, workers: int = 1, retries: int = 2, fn: TaskFn = execute_task, address: str | None = None
    ) -> None:
        super().__init__(workers, retries, fn)
        self.address = address

    def describe(self) -> str:
        return f"ray at {self.address}" if self.address else super().describe()

    _started = False  # whether this backend started (or joined) Ray, and so shuts it down

    def start(self, load_entry_points: bool) -> None:
        super().start(load_entry_points)
        self._connect()

    def _connect(self) -> None:
        """Start or join Ray unless it runs in this process already; each worker it starts
        warms up as it starts (`warm_worker`, Ray's worker process setup hook)."""
        ray = require_ray()
        if ray.is_initialized():
            return
        self._started = True
        warm = update_wrapper(partial(warm_worker, self.load_entry_points), warm_worker)  # Ray needs a __name__
        env = {"worker_process_setup_hook": warm}
        if self.address:
            ray.init(address=self.address, log_to_driver=False, runtime_env=env)
        else:
            ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False, runtime_env=env)

    def close(self) -> None:
        if self._started:
            self._started = False
            require_ray().shutdown()

    def run(self, tasks: Sequence[Task], listener: Listener) -> None:
        ray = require_ray()
        if tasks and not self._started:
            self.load_entry_points = tasks[0].load_entry_points
        self._connect()
        remote = ray.remote(num_cpus=1, max_retries=self.retries)(self.fn)
        pending = {remote.remote(task): task for task in tasks}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    task = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        listener.failed(task, one_line(exc.cause or exc))
                    except ray.exceptions.RayError as exc:
                        listener.failed(task, f"lost after {self.retries} retries: {one_line(exc)}")
                    else:
                        listener.done(task, result)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            self.close()


def require_ray() -> Any:
    """The ray module, or a one-line ConfigError naming the extra."""
    try:
        import ray
    except ImportError:
        raise ConfigError(MISSING_RAY) from None
    return ray


BACKENDS: dict[str, type[Backend]] = {b.name: b for b in (LocalBackend, SerialBackend, RayBackend)}


def make_backend(name: str, workers: int | None = None, retries: int = 2, address: str | None = None) -> Backend:
    """A backend by name; `address` is only for `ray`."""
    if name not in BACKENDS:
        raise ConfigError(f"--backend: unknown backend '{name}' (known: {', '.join(BACKENDS)})")
    if address and name != "ray":
        raise ConfigError("--address: only for --backend ray")
    workers = workers or os.cpu_count() or 1
    if name == "ray":
        require_ray()
        return RayBackend(workers, retries, address=address)
    return BACKENDS[name](workers, retries)
