"""Sweep files: a base run, factors, seeds and a design, expanded into validated runs.

A sweep file (TOML) has three tables::

    [sweep]                 # design = "one-at-a-time" (default) or "grid"; seeds = 10 or [0, 4, 7]
    [base]                  # a run config, the shape of examples/paper.toml
    [factors]               # "selector" = ["boltzmann", "epsilon-greedy"], "selector.t0" = [0.1, 1.0],
                            # control = ["goal-blind"] (the goal-blind control of the base)

A factor named after a slot lists components, each a name or an inline table with `name`, its
options and an optional `label`; it means what `--<slot> NAME` means on `opnav run` (options
of the base's component are dropped when the level names another one). A dotted factor lists
values of one option and means what `-o key=value` means. Every point of the design is
composed from the base exactly like a run and resolved up front, so a bad level fails before
anything runs, in one line naming the point.

Each run's id hashes its resolved config without `out` and `name` (the seed included), so a
rerun or a resume finds the same directory and points that resolve to the same config
(a level equal to the base, an alias) share their runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from opnav.core import config as cfg
from opnav.core import records
from opnav.core.entries import Registry
from opnav.core.errors import ConfigError, OpnavError, os_reason
from opnav.core.kinds import KINDS

Design = Literal["one-at-a-time", "grid"]

#: keys of [base] that the sweep sets itself: the seed per run, the directory per sweep.
SWEEP_OWNED = ("seed", "out", "name")


class SweepTable(BaseModel):
    """The [sweep] table."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str | None = Field(None, description="sweep name (default: the file's stem)")
    _one_folder = field_validator("name")(lambda cls, v: v if v is None else records.folder_name(v))
    design: Design = Field(
        "one-at-a-time", description="one-at-a-time: each factor alone against the base; grid: every combination"
    )
    seeds: int | list[int] = Field(description="a count (seeds 0..N-1) or a list of root seeds")
    out: str | None = Field(None, description="sweep directory (default: runs/<name>)")


class SweepFile(BaseModel):
    """A whole sweep file, before its runs are composed."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    sweep: SweepTable
    base: dict[str, Any] = Field(default_factory=dict)
    factors: dict[str, list[Any]] = Field(default_factory=dict)


@dataclass(frozen=True)
class Level:
    """One value of a factor: its label in tables and figures, and what it sets."""

    label: str
    value: Any


@dataclass(frozen=True)
class Factor:
    key: str
    levels: tuple[Level, ...]


@dataclass(frozen=True)
class RunPlan:
    """One run of the sweep: its id, seed and validated config."""

    id: str
    seed: int
    resolved: cfg.Resolved

    def config(self) -> dict[str, Any]:
        """The resolved config as plain data: what a worker resolves again."""
        return self.resolved.to_dict()


@dataclass(frozen=True)
class Point:
    """A configuration of the design, run once per seed.

    `levels` are the factor levels that define it (empty for the base of a one-at-a-time
    design); `same_as` lists the labels of other design points that resolved to the same
    config and so share these runs.
    """

    label: str
    levels: dict[str, str]
    same_as: tuple[str, ...]
    config_id: str
    runs: tuple[RunPlan, ...]
    inputs: dict[str, str]  # `input_digests`: the files its runs read


@dataclass(frozen=True)
class Plan:
    """A validated sweep: every point and every run, with the directory it writes."""

    name: str
    design: Design
    source: str
    out: Path
    seeds: tuple[int, ...]
    factors: tuple[Factor, ...]
    points: tuple[Point, ...]

    @property
    def runs(self) -> list[RunPlan]:
        return [r for p in self.points for r in p.runs]

    def run_dir(self, run: RunPlan | str) -> Path:
        return self.out / "runs" / (run if isinstance(run, str) else run.id)

    def manifest(self) -> dict[str, Any]:
        """`sweep.json`: what aggregation and `opnav report` read back."""
        return {
            "name": self.name,
            "design": self.design,
            "source": self.source,
            "seeds": list(self.seeds),
            "factors": {f.key: [lv.label for lv in f.levels] for f in self.factors},
            "points": [
                {
                    "label": p.label,
                    "levels": p.levels,
                    "same_as": list(p.same_as),
                    "config_id": p.config_id,
                    "runs": [{"id": r.id, "seed": r.seed} for r in p.runs],
                    **({"inputs": p.inputs} if p.inputs else {}),
                }
                for p in self.points
            ],
        }


# ---------------------------------------------------------------- ids


def _digest(data: dict[str, Any], inputs: dict[str, str]) -> str:
    # a run reading no file keeps the id it had before input files were hashed in
    data = {**data, "inputs": inputs} if inputs else data
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_id(resolved: cfg.Resolved, inputs: dict[str, str] | None = None) -> str:
    """Stable id of a run: its resolved config, seed included, without `out` and `name`, and
    the content of the files it reads (`input_digests`)."""
    return _digest({k: v for k, v in resolved.to_dict().items() if k not in ("out", "name")}, inputs or {})


def config_id(resolved: cfg.Resolved) -> str:
    """Id of a run's configuration across seeds: `run_id` without the seed and the files'
    content (a sweep resumed after its world file was edited is still the same sweep)."""
    return _digest({k: v for k, v in resolved.to_dict().items() if k not in SWEEP_OWNED}, {})


def input_digests(config: dict[str, Any], cache: dict[str, str] | None = None) -> dict[str, str]:
    """SHA-256 of every file a run's config names (a world, map, `.scen` or checkpoint file;
    a ROS map's image with its YAML), by path: an edited file gives its runs new ids, so they
    run again (found: an edited world file reused the old runs, and a resume mixed two worlds
    in one aggregate). `cache` spares rereading a file the sweep's other points name."""
    cache = {} if cache is None else cache
    paths: list[Path] = []
    stack: list[Any] = [config]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
        elif isinstance(node, str) and (Path(node).suffix or "/" in node) and Path(node).is_file():
            paths.extend(_with_companions(Path(node)))
    digests = {}
    for path in paths:
        key = str(path)
        if key not in cache:
            try:
                cache[key] = hashlib.sha256(path.read_bytes()).hexdigest()
            except OSError as exc:
                raise ConfigError(f"{path}: cannot read ({os_reason(exc)})") from None
        digests[key] = cache[key]
    return digests


def _with_companions(path: Path) -> list[Path]:
    """`path` and the files it names that the run reads too (a ROS map YAML's image)."""
    if path.suffix.lower() not in (".yaml", ".yml"):
        return [path]
    from opnav.maps.ros import read_ros_map

    try:
        return [path, read_ros_map(path).image]
    except OpnavError:  # the world refuses it when the run builds it, naming the problem
        return [path]


# ---------------------------------------------------------------- loading


def load_plan(
    path: str | Path,
    registry: Registry,
    *,
    out: str | Path | None = None,
    seeds: int | list[int] | None = None,
    overrides: tuple[str, ...] | list[str] = (),
    episodes: int | None = None,
) -> Plan:
    """Read, expand and validate a sweep file; every problem is a one-line ConfigError.

    `overrides` (`-o key=value`) and `episodes` change the base before the factors apply;
    `seeds` replaces the file's seeds: a count (seeds 0..N-1) or a list of seeds.
    """
    path = Path(path)
    try:
        spec = SweepFile.model_validate(cfg.load_toml(path))
    except ValidationError as exc:
        raise ConfigError(f"sweep file {path}: {cfg.format_error(exc, '', SweepFile)}") from None
    name = spec.sweep.name or path.stem
    with _naming(path):
        seed_list = _seeds(seeds if seeds is not None else spec.sweep.seeds)
        factors = tuple(_factor(key, values) for key, values in spec.factors.items())
    base = {k: v for k, v in spec.base.items() if k not in SWEEP_OWNED}
    base = cfg.compose(base, None, overrides, episodes=episodes)
    sweep_out = Path(out or spec.sweep.out or Path("runs") / name)
    n_points = (
        len(_assignments(spec.sweep.design, factors))
        if spec.sweep.design != "grid"
        else math.prod(len(f.levels) for f in factors)
    )
    if n_points * len(seed_list) > MAX_RUNS:
        raise ConfigError(
            f"sweep.seeds: {len(seed_list)} seeds x {n_points} points = {n_points * len(seed_list)} runs, more than a "
            f"sweep may run (at most {MAX_RUNS})"
        )
    with _naming(path):
        points = _points(spec.sweep.design, base, factors, seed_list, registry, sweep_out)
    return Plan(name, spec.sweep.design, str(path), sweep_out, seed_list, factors, points)


@contextlib.contextmanager
def _naming(path: Path):
    """A ConfigError about the sweep file's contents names the file (found by tests/test_fuzz.py:
    `sweep point base: world.scenario: ...` did not)."""
    try:
        yield
    except ConfigError as exc:
        if str(path) in str(exc):
            raise
        raise ConfigError(f"sweep file {path}: {exc}") from None


#: the most runs one sweep may plan: each is resolved and validated before any runs.
MAX_RUNS = cfg.MAX_RUNS


def _seeds(seeds: int | list[int]) -> tuple[int, ...]:
    if isinstance(seeds, int):
        if seeds < 1:
            raise ConfigError(f"sweep.seeds: a count must be >= 1 (got {seeds})")
        if seeds > MAX_RUNS:
            raise ConfigError(f"sweep.seeds: {seeds} seeds is more than a sweep may run (at most {MAX_RUNS} runs)")
        return tuple(range(seeds))
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ConfigError(f"sweep.seeds: a list must hold distinct seeds >= 0 (got {seeds})")
    return tuple(seeds)


def _factor(key: str, values: list[Any]) -> Factor:
    where = f"factors.{key}"
    slot, _, option = key.partition(".")
    if slot in SWEEP_OWNED:
        raise ConfigError(f"{where}: set seeds with sweep.seeds; the sweep owns seed, out and name")
    if not option and slot not in KINDS and key != "control":
        raise ConfigError(
            f"{where}: not a slot ({', '.join(KINDS)}), 'control' nor a dotted option such as selector.t0"
        )
    if not values:
        raise ConfigError(f"{where}: needs at least one level")
    levels = tuple(_slot_level(where, v) if slot in KINDS and not option else Level(_label(v), v) for v in values)
    labels = [lv.label for lv in levels]
    twice = sorted({lb for lb in labels if labels.count(lb) > 1})
    if twice:
        raise ConfigError(f"{where}: level {twice[0]!r} listed twice (give table levels distinct `label`s)")
    return Factor(key, levels)


def _slot_level(where: str, value: Any) -> Level:
    if isinstance(value, str):
        return Level(value, value)
    if isinstance(value, dict) and isinstance(value.get("name"), str):
        table = dict(value)
        label = str(table.pop("label", table["name"]))
        return Level(label, table)
    raise ConfigError(f"{where}: a level is a component name or a table with a `name` (got {value!r})")


def _label(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


# ---------------------------------------------------------------- expansion


def apply_level(data: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    """`data` with one factor level set, as `--<slot> NAME` or `-o key=value` would set it."""
    if key in KINDS:
        if isinstance(value, str):
            return cfg.compose(data, {key: value})
        options = {k: v for k, v in value.items() if k != "name"}
        data = cfg.compose(data, {key: value["name"]})
        for option, v in options.items():
            data = _with_option(data, f"{key}.{option}", v)
        return data
    return _with_option(data, key, value)


def _with_option(data: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    # compose() owns how a dotted key creates its slot table (a bare name, a default
    # component); let it build the path with a placeholder, then put the real value in,
    # which need not survive a round trip through flag text.
    out = cfg.compose(data, None, [f"{key}=0"])
    *path, leaf = key.split(".")
    node = out
    for part in path:
        node = node[part]
    node[leaf] = value
    return out


def _assignments(design: Design, factors: tuple[Factor, ...]) -> list[dict[str, Level]]:
    if design == "grid":
        return [
            dict(zip((f.key for f in factors), combo, strict=True))
            for combo in itertools.product(*(f.levels for f in factors))
        ]
    return [{}] + [{f.key: lv} for f in factors for lv in f.levels]


def _points(
    design: Design,
    base: dict[str, Any],
    factors: tuple[Factor, ...],
    seeds: tuple[int, ...],
    registry: Registry,
    out: Path,
) -> tuple[Point, ...]:
    by_config: dict[str, dict[str, Any]] = {}
    digests: dict[str, str] = {}
    for assignment in _assignments(design, factors):
        label = ", ".join(f"{k}={lv.label}" for k, lv in assignment.items()) or "base"
        data = base
        for key, level in assignment.items():
            data = apply_level(data, key, level.value)
        runs = []
        inputs: dict[str, str] | None = None
        for seed in seeds:
            try:
                resolved = cfg.resolve({**data, "seed": seed, "out": str(out / "runs")}, registry)
            except ConfigError as exc:
                raise ConfigError(f"sweep point {label}: {exc}") from None
            if inputs is None:  # the seed names no file: one look per point
                inputs = input_digests(resolved.to_dict(), digests)
            runs.append(RunPlan(run_id(resolved, inputs), seed, resolved))
        cid = config_id(runs[0].resolved)
        if cid in by_config:
            by_config[cid]["same_as"].append(label)
            continue
        levels = {k: lv.label for k, lv in assignment.items()}
        by_config[cid] = {"label": label, "levels": levels, "same_as": [], "runs": tuple(runs), "inputs": inputs}
    return tuple(
        Point(p["label"], p["levels"], tuple(p["same_as"]), cid, p["runs"], p["inputs"] or {})
        for cid, p in by_config.items()
    )
