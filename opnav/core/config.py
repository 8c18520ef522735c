"""Run configuration, validated in two passes.

Pass 1 validates the run envelope (`RunConfig`): seed, episodes, the procedure, and one
`ComponentRef(name, options)` per slot of Fig. 2. Pass 2 looks each name up in the registry
and validates its options with that component's own config model, so a plugin installed
later is validated exactly like a built-in. A run is composed from the defaults, then a TOML
file, then command-line flags; every error is one line naming the dotted field.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, field_validator, model_validator
from pydantic_core import ErrorDetails

from opnav.core import records
from opnav.core.controls import Control, goal_blind
from opnav.core.entries import Entry, Registry
from opnav.core.errors import ConfigError, os_reason
from opnav.core.kinds import KINDS
from opnav.core.nesting import NestingError, parse_bounded
from opnav.core.specs import ComponentConfig, LearnerSpec


class ComponentRef(BaseModel):
    """One slot: a component name and its (not yet validated) options.

    In TOML a slot is a table whose `name` picks the component and whose other keys are its
    options, or a bare string naming the component.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str
    options: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _from_table(cls, data: Any) -> Any:
        if isinstance(data, str):
            return {"name": data}
        if isinstance(data, dict) and "options" not in data:
            rest = {k: v for k, v in data.items() if k != "name"}
            return {"name": data.get("name"), "options": rest} if "name" in data else data
        return data


#: the most robots one learner is fed by (`procedure.robots`): each robot holds its own world,
#: sensor, state editor, evaluator and selector, built before the first step.
MAX_ROBOTS = 4096


class ProcedureConfig(ComponentConfig):
    """The learning procedure of Sec. III-F."""

    episodes: int = Field(
        default=20,
        ge=1,
        le=10_000_000,  # 1e23 rounds never end (found by tests/test_fuzz.py)
        description="training rounds (Sec. IV-B: twenty)",
    )
    robots: int = Field(
        default=1,
        ge=1,
        le=MAX_ROBOTS,
        description="robots stepped in lockstep, each in its own world stream, all feeding the one learning core "
        "and tendency cell (1: the paper's one robot)",
    )
    evaluate: bool = Field(default=True, description="after training, one greedy episode from the start")
    epsilon: float = Field(default=0.01, gt=0, description="Step 8: a round converges when max |dQ| < epsilon")
    stop_at_convergence: bool = Field(default=False, description="end training at the first converged round (Step 9)")
    stuck_window: int = Field(
        default=100,
        ge=0,
        description="episodes without learning end as stuck when the last stuck_window positions ... (0: off)",
    )
    stuck_radius: float = Field(default=0.5, gt=0, description="... all lie within this many metres of their centroid")
    deploy: str = Field(
        default="greedy",
        description="the policy of the episode after training: a registered selector (greedy, greedy-unblocked, "
        "random...) or 'final', the training selector frozen as training ended (eq. 9 at the final temperature)",
    )
    deploy_options: dict[str, Any] = Field(
        default_factory=dict,
        description="the deployed selector's options, as its own table would hold them (none: its defaults)",
    )


class RunEnvelope(BaseModel):
    """What a run is besides its components: the seed, the output, the procedure, the control."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    seed: int = Field(
        0,
        ge=0,
        le=2**64 - 1,  # a 400-digit seed made a run directory name too long for the file system
        description="root seed, split into one stream per slot",
    )
    out: str = Field("runs", description="directory that receives the run directory")
    name: str | None = Field(None, description="run directory name (default: derived, never overwritten)")
    _one_folder = field_validator("name")(lambda cls, v: v if v is None else records.folder_name(v))
    procedure: ProcedureConfig = Field(default_factory=ProcedureConfig)
    control: Control = Field(
        "none", description="a control of the configuration: goal-blind zeroes the evaluator's goal terms"
    )


#: one field per kind: its ComponentRef, the kind's default component unless set.
_SLOTS: dict[str, Any] = {kind: (ComponentRef, ComponentRef(name=row.default)) for kind, row in KINDS.items()}

RunConfig = create_model(
    "RunConfig",
    __base__=RunEnvelope,
    __doc__="The run envelope: everything but the components' own options, and one slot per kind.",
    __module__=__name__,
    **_SLOTS,
)


@dataclass(frozen=True)
class Resolved:
    """A validated run: the envelope and, per slot, the registry entry and its options.

    `run` is a `RunConfig`; its slots, one per row of the table of kinds, are read by name
    (`getattr(run, slot)`), so a type checker is told only of the envelope."""

    run: RunEnvelope
    components: dict[str, tuple[Entry, ComponentConfig]]

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved config, in the TOML shape a user writes."""
        out: dict[str, Any] = {"seed": self.run.seed, "out": self.run.out}
        if self.run.name:
            out["name"] = self.run.name
        if self.run.control != "none":
            out["control"] = self.run.control
        out["procedure"] = self.run.procedure.model_dump(mode="json")
        for slot, (entry, options) in self.components.items():
            out[slot] = {"name": entry.spec.name, **_drop_none(options.model_dump(mode="json"))}
        return out


def _drop_none(d: dict[str, Any]) -> dict[str, Any]:
    """`d` without its None values, and those of the tables in its lists (TOML has no null)."""
    return {
        k: [_drop_none(x) if isinstance(x, dict) else x for x in v] if isinstance(v, list) else v
        for k, v in d.items()
        if v is not None
    }


# ---------------------------------------------------------------- composing


CONFIGS = "opnav.configs"
"""The package holding the named run configurations (`paper`, `oc-nav`)."""


def named_configs() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(CONFIGS).iterdir() if p.name.endswith(".toml"))


def config_path(name_or_path: str | Path) -> Path:
    """A run config file: a path, or the name of a shipped configuration (`paper`, `oc-nav`)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists() or "/" in str(name_or_path):
        return path
    shipped = resources.files(CONFIGS) / f"{name_or_path}.toml"
    if not shipped.is_file():
        raise ConfigError(
            f"config '{name_or_path}': no such file and no such named configuration "
            f"(named: {', '.join(named_configs())}; or give a .toml path)"
        )
    return Path(str(shipped))


def load_config(name_or_path: str | Path) -> dict[str, Any]:
    """A run config file's data, by path or by name (`config_path`)."""
    return load_toml(config_path(name_or_path))


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a config file; a syntax error becomes one line naming the file and position."""
    from opnav.core.records import read_bytes

    try:
        return parse_bounded(tomllib.loads, read_bytes(path).decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"config file {path}: not found") from None
    except (tomllib.TOMLDecodeError, NestingError) as exc:
        raise ConfigError(f"config file {path}: invalid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {path}: not UTF-8 text (byte {exc.start}): is it a TOML file?") from None
    except IsADirectoryError:
        raise ConfigError(f"config file {path}: a directory, not a file") from None
    except OSError as exc:
        raise ConfigError(f"config file {path}: cannot read ({os_reason(exc)})") from None


#: the most runs one command may make: a sweep's seeds x points, a run's `--seeds`.
MAX_RUNS = 100_000


def machine_memory() -> int | None:
    """The memory a new allocation can have on this machine now, in bytes: Linux's
    `MemAvailable` (what the out-of-memory killer measures against), elsewhere the physical
    memory; None where it cannot be told."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def check_allocation(option: str, value: Any, nbytes: float, smaller: str = "") -> None:
    """Refuse, before allocating, an option whose memory need exceeds this machine's memory:
    a one-line `ConfigError` naming the option, and `smaller`, what makes the need smaller."""
    total = machine_memory()
    if total is not None and nbytes > total:
        raise ConfigError(
            f"{option}: {value} needs {nbytes / 2**30:.3g} GiB of memory, more than this machine's "
            f"{total / 2**30:.3g} GiB available" + (f"; {smaller}" if smaller else "")
        )


def parse_value(raw: str, flag: str = "-o") -> Any:
    """A flag value as TOML (`2`, `true`, `[1, 2]`, `"x"`), or the raw text when it is not TOML;
    one nested too deep is a `ConfigError` naming `flag`."""
    try:
        return parse_bounded(tomllib.loads, f"v = {raw}")["v"]
    except NestingError as exc:
        raise ConfigError(f"{flag}: {exc}") from None
    except tomllib.TOMLDecodeError:
        return raw


def compose(
    file_data: dict[str, Any] | None = None,
    components: dict[str, str | None] | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    **top: Any,
) -> dict[str, Any]:
    """Defaults <- file <- slot flags <- `-o key=value` <- top-level flags, as plain data.

    A slot flag naming a different component than the file drops the file's options for
    that slot: they belonged to the other component.
    """
    data: dict[str, Any] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in (file_data or {}).items()}
    for slot, name in (components or {}).items():
        if name is None:
            continue
        current = data.get(slot)
        current_name = current.get("name") if isinstance(current, dict) else current
        data[slot] = dict(current) if isinstance(current, dict) and current_name == name else {}
        data[slot]["name"] = name
    for item in overrides:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"-o {item}: expected KEY=VALUE, e.g. -o selector.t0=2")
        *path, leaf = key.split(".")
        node = data
        for part in path:
            child = node.get(part)
            if isinstance(child, str):
                child = {"name": child}
            if child is None:
                child = {"name": KINDS[part].default} if part in KINDS else {}
            if not isinstance(child, dict):
                raise ConfigError(f"-o {item}: '{part}' is set to {child!r}, which has no options")
            node[part] = child = dict(child)
            node = child
        node[leaf] = parse_value(raw, f"-o {key}")
    if top.get("episodes") is not None:
        data.setdefault("procedure", {})
        data["procedure"] = {**data["procedure"], "episodes": top.pop("episodes")}
    data.update({k: v for k, v in top.items() if v is not None})
    return data


def resolve(data: dict[str, Any], registry: Registry) -> Resolved:
    """Validate composed data (both passes); raises ConfigError with one line.

    With no selector chosen, a learner that names its own (APF wants `greedy`) gets it.
    """
    if "selector" not in data:
        data = {**data, "selector": _preferred_selector(data, registry)}
    try:
        run = RunConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_error(exc, "", RunConfig)) from None
    components: dict[str, tuple[Entry, ComponentConfig]] = {}
    for slot in KINDS:
        ref: ComponentRef = getattr(run, slot)
        try:
            entry = registry.get(slot, ref.name)
        except ConfigError as exc:
            raise ConfigError(f"{slot}: {exc}") from None
        try:
            options = entry.spec.config.model_validate(ref.options)
        except ValidationError as exc:
            raise ConfigError(format_error(exc, slot, entry.spec.config, entry.spec.name)) from None
        if slot == "evaluator" and run.control == "goal-blind":
            options = goal_blind(entry, options)
        components[slot] = (entry, options)
    deploy, deploy_options = run.procedure.deploy, run.procedure.deploy_options
    if deploy == "final" and deploy_options:
        raise ConfigError(
            "procedure.deploy_options: 'final' deploys the training selector as it ended, with its own options; "
            "set them in [selector], or deploy a registered selector"
        )
    if deploy != "final":
        try:
            spec = registry.get("selector", deploy).spec
        except ConfigError as exc:
            raise ConfigError(f"procedure.deploy: {exc}; or 'final'") from None
        try:
            spec.config.model_validate(deploy_options)
        except ValidationError as exc:
            raise ConfigError(format_error(exc, "procedure.deploy_options", spec.config, deploy)) from None
    return Resolved(run, components)


def resolve_file(data: dict[str, Any], registry: Registry, source: str | Path | None, file_data: Any) -> Resolved:
    """`resolve`, with an error about a key whose value came from the config file `source`
    (no flag replaced it) prefixed `config file SOURCE: `, so that the line names the file."""
    with blamed(source, file_data, data):
        return resolve(data, registry)


@contextlib.contextmanager
def blamed(source: str | Path | None, file_data: Any, data: dict[str, Any]) -> Iterator[None]:
    """Run the block; a ConfigError about a key the config file `source` set (a world file
    it names that is not there, met as the run starts) names the file too (`blame_file`)."""
    try:
        yield
    except ConfigError as exc:
        raise ConfigError(blame_file(str(exc), source, file_data, data)) from None


_MISSING = object()


def _at(node: Any, path: list[str]) -> Any:
    for part in path:
        if isinstance(node, str) and part == "name":
            return node  # `selector = "boltzmann"` is `selector.name`
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]  # `sensor.angles_deg.0`
            continue
        if not isinstance(node, dict) or part not in node:
            return _MISSING
        node = node[part]
    return node


def blame_file(message: str, source: str | Path | None, file_data: Any, data: dict[str, Any]) -> str:
    """`message` (`KEY: what is wrong`) prefixed with the config file when KEY's value is the file's."""
    if source is None or not isinstance(file_data, dict) or message.startswith("config file "):
        return message
    for part in message.split("; "):  # pydantic's errors, joined: any key of the file's
        key, _, what = part.partition(": ")
        path = key.split(".")
        if what.startswith("field required") and len(path) > 1:
            path = path[:-1]  # `[world]` without its `name`: the table is the file's
        value = _at(file_data, path)
        composed = _at(data, path)
        same = composed is value or composed == value or repr(composed) == repr(value)  # repr: NaN != NaN
        if value is not _MISSING and same:
            return f"config file {source}: {message}"
    return message


def _preferred_selector(data: dict[str, Any], registry: Registry) -> str:
    learner = data.get("learner", KINDS["learner"].default)
    name = learner.get("name") if isinstance(learner, dict) else learner
    try:
        spec = registry.get("learner", str(name)).spec
    except ConfigError:
        spec = None  # pass 2 reports the unknown learner
    preferred = spec.selector if isinstance(spec, LearnerSpec) else None
    return preferred or KINDS["selector"].default


def format_error(exc: ValidationError, prefix: str, model: type[BaseModel], component: str = "") -> str:
    """One line per pydantic error, joined: `selector.t0: must be > 0 (got -1)`."""
    parts = []
    for err in exc.errors():
        loc = [str(p) for p in err["loc"]]
        if prefix:
            loc = [prefix, *(p for p in loc if p != "options")]
        field = ".".join(loc) or prefix or "config"
        parts.append(f"{field}: {_message(err, model, component)}")
    return "; ".join(parts)


def _message(err: ErrorDetails, model: type[BaseModel], component: str) -> str:
    if err["type"] == "extra_forbidden":
        leaf = str(err["loc"][-1])
        owner = _model_at(model, err["loc"][:-1])
        known = sorted(owner.model_fields) if owner else []
        close = difflib.get_close_matches(leaf, known, n=1)
        what = f"not an option of {component}" if component else "unknown key"
        hint = f"; did you mean '{close[0]}'?" if close else ""
        return f"{what}{hint} (valid: {', '.join(known) or 'none'})"
    value = err.get("input")
    got = ""
    if not isinstance(value, dict):
        got = " (got nan)" if isinstance(value, float) and math.isnan(value) else f" (got {value!r})"
    return f"{err['msg'].lower()}{got}"


def _model_at(model: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    for part in loc:
        if part == "options":
            continue
        field = model.model_fields.get(str(part))
        ann = field.annotation if field else None
        if not (isinstance(ann, type) and issubclass(ann, BaseModel)):
            return None
        model = ann
    return model
