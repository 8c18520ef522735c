"""Run records: the run directory, written one whole file at a time, and one line at a time.

Every file is written to a temporary file beside its target and renamed over it, so a
crash or Ctrl-C leaves either the old file or the new one, never half of one. The one
exception is a run's `episodes.jsonl`, which grows by a line per round (`append_line`): a
crash leaves its finished lines whole and at most a last one cut short, without its
newline, which readers recognize (`read_episodes`).
"""

from __future__ import annotations

import functools
import io
import json
import math
import os
import platform
import subprocess
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from pydantic_core import PydanticCustomError

from opnav.core.errors import DamagedFileError, OpnavError, os_reason
from opnav.core.nesting import NestingError, parse_bounded
from opnav.core.temporaries import glob_escape as glob_escape
from opnav.core.temporaries import remove_dead_temporaries as remove_dead_temporaries
from opnav.core.temporaries import write_atomic as write_atomic
from opnav.core.temporaries import writer_tag


def append_line(path: Path, line: str) -> None:
    """Append `line` and a newline to `path` (created if missing), flushed to disk.

    One `write` per line in append mode, then `fsync`: a crash leaves the lines written
    before it whole, and at most the last one cut short, without its newline, which
    `read_episodes` recognizes. A failed write (a full disk) is undone: the file is cut back
    to its length before the call and an `OSError` naming `path` is raised.
    """
    path = Path(path)
    payload = (line + "\n").encode()
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    try:
        size = os.fstat(fd).st_size
        try:
            _write_all(fd, payload)
            os.fsync(fd)
        except BaseException as exc:
            os.ftruncate(fd, size)
            if isinstance(exc, OSError):
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
            raise
    finally:
        os.close(fd)


def reserve(path: Path, size: int) -> Path:
    """Hold `size` bytes of disk for `path` in a temporary file beside it (tagged as
    `write_atomic`'s are, so a killed writer's is removed by the next run); delete it just
    before writing `path`, which then has room even on a disk the run has filled."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{writer_tag()}.", suffix=".tmp")
    try:
        _write_all(fd, bytes(size))
        os.fsync(fd)
    except BaseException as exc:
        os.close(fd)
        os.unlink(tmp)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
    os.close(fd)
    return Path(tmp)


def _write_all(fd: int, data: bytes) -> None:
    """Write all of `data` to `fd`: a nearly full disk takes part of a write and refuses the
    rest only at the next (found: a summary's held-back space left as 12 KB of its 16)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def check_writable(path: Path) -> None:
    """Raise the `OSError` that writing `path` with `write_atomic` would meet, without
    touching `path`: its folder must exist and take a new file, and `path` must not be a folder."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(21, "is a directory", str(path))
    # tagged as write_atomic's: a writer of `path` meanwhile leaves it alone
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{writer_tag()}.", suffix=".tmp")
    os.close(fd)
    os.unlink(tmp)


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def save_checkpoint(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Save named arrays as `.npz` (no pickled objects)."""
    buf = io.BytesIO()
    named: dict[str, Any] = {
        k: np.asarray(v) for k, v in arrays.items()
    }  # Any: numpy's stub would match an array to its allow_pickle flag
    np.savez(buf, **named)
    write_atomic(path, buf.getvalue())


def load_checkpoint(path: Path) -> dict[str, np.ndarray]:
    """Load a checkpoint written by `save_checkpoint`; refuses pickles and corrupt files."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except OSError as exc:  # a directory, no permission (a corrupt file is the ValueError below)
        raise OpnavError(f"checkpoint {path}: cannot read ({os_reason(exc)}); it was not loaded") from None
    except (ValueError, EOFError) as exc:
        raise OpnavError(f"checkpoint {path}: unreadable ({type(exc).__name__}: {exc}); it was not loaded") from None
    except Exception as exc:  # zipfile.BadZipFile and friends
        raise OpnavError(f"checkpoint {path}: corrupt ({type(exc).__name__}); it was not loaded") from None


# ---------------------------------------------------------------- reading back


#: the largest file opnav reads as text: /dev/zero is refused at this size, not read until memory runs out.
TEXT_LIMIT = 2**30


def read_bytes(path: str | os.PathLike[str]) -> bytes:
    """A file opnav reads as text, as bytes; one over `TEXT_LIMIT` is an `OSError` naming it and the limit."""
    with open(path, "rb") as fh:
        data = fh.read(TEXT_LIMIT + 1)
    if len(data) > TEXT_LIMIT:
        raise OSError(None, f"over {TEXT_LIMIT:,} bytes, more than any file opnav reads as text", str(path))
    return data


def read_text(path: Path) -> str:
    """A text file opnav wrote, as UTF-8 (`read_bytes`); binary garbage is a `DamagedFileError`
    naming it. A missing file raises `FileNotFoundError` (the caller knows what its absence means)."""
    path = Path(path)
    try:
        return read_bytes(path).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DamagedFileError(f"{path}: damaged: not UTF-8 text (byte {exc.start})") from None
    except IsADirectoryError:
        raise DamagedFileError(f"{path}: damaged: a directory, not a file") from None
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise OpnavError(f"{path}: cannot read ({os_reason(exc)})") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"non-finite number {name}")


def parse_json(text: str, path: Path) -> Any:
    """Strict JSON (no NaN or Infinity; numbers must fit a float); a `DamagedFileError` naming `path`."""
    try:
        value = parse_bounded(functools.partial(json.loads, parse_constant=_no_constant), text)
    except json.JSONDecodeError as exc:
        raise DamagedFileError(f"{path}: damaged: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except ValueError as exc:  # a NestingError too
        raise DamagedFileError(f"{path}: damaged: {_first(exc)}") from None
    bad = _non_finite(value)
    if bad is not None:
        raise DamagedFileError(f"{path}: damaged: non-finite number at {bad}")
    return value


def _first(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _non_finite(value: Any) -> str | None:
    """Where in a parsed JSON or TOML value the first float is not finite (JSON's 1e999
    parses to inf), as a dotted key (`a.b[2]`; `top level` for the value itself), or None.
    Iterative, so a deeply nested document cannot exhaust the stack."""
    stack: list[tuple[Any, str]] = [(value, "")]
    while stack:
        node, at = stack.pop()
        if isinstance(node, float) and not math.isfinite(node):
            return at or "top level"
        if isinstance(node, dict):
            stack.extend((v, f"{at}.{k}" if at else str(k)) for k, v in reversed(node.items()))
        elif isinstance(node, list):
            stack.extend((v, f"{at}[{i}]") for i, v in reversed(list(enumerate(node))))
    return None


def read_json(path: Path) -> Any:
    """A JSON file opnav wrote, strictly parsed (see `parse_json`)."""
    return parse_json(read_text(path), Path(path))


def _number(value: Any, nullable: bool = True, flag: bool = False) -> bool:
    if value is None:
        return nullable
    if isinstance(value, bool):
        return flag
    return isinstance(value, float) or (isinstance(value, int) and abs(value) < 1e300)


#: the summary's typed fields: path -> (nullable, a bool allowed). `complete` and `training`
#: are required; the rest are checked where present.
SUMMARY_FIELDS: dict[tuple[str, ...], tuple[bool, bool]] = {
    ("wall_s",): (False, False),
    ("episodes",): (False, False),
    ("steps_total",): (False, False),
    ("steps_per_s",): (True, False),
    ("training", "success_rate"): (True, False),
    ("training", "collisions"): (True, False),
    ("training", "steps_first"): (True, False),
    ("training", "steps_last"): (True, False),
    ("training", "first_success"): (True, False),
    ("training", "rounds_to_converge"): (True, False),
    ("training", "rounds_to_converge_success"): (True, False),
    ("evaluation", "success"): (True, True),
    ("evaluation", "length_ratio"): (True, False),
    ("evaluation", "spl"): (True, False),
    ("evaluation", "time_s"): (True, False),
    ("evaluation", "barn"): (True, False),
    ("evaluation", "path_length"): (True, False),
    ("evaluation", "collisions"): (True, False),
}


def check_summary(summary: Any, path: Path) -> dict[str, Any]:
    """`summary` if it has the shape `summarize` gives; else a `DamagedFileError` naming the field."""

    def damaged(what: str) -> DamagedFileError:
        return DamagedFileError(f"{path}: damaged: {what}")

    if not isinstance(summary, dict):
        raise damaged(f"expected a JSON object, found {type(summary).__name__}")
    if not isinstance(summary.get("complete"), bool):
        raise damaged("'complete' must be true or false")
    if not isinstance(summary.get("training"), dict):
        raise damaged("'training' must be an object")
    if not isinstance(summary.get("evaluation", {}), (dict, type(None))):
        raise damaged("'evaluation' must be an object or null")
    for key in ("wall_s", "episodes"):  # found by tests/test_fuzz.py: no "episodes" was a KeyError
        if key not in summary:
            raise damaged(f"'{key}' is missing")
    for keys, (nullable, flag) in SUMMARY_FIELDS.items():
        node: Any = summary
        for key in keys:
            node = node.get(key, _ABSENT) if isinstance(node, dict) else _ABSENT
        if node is not _ABSENT and not _number(node, nullable, flag):
            raise damaged(f"'{'.'.join(keys)}' must be a number, found {type(node).__name__} {json.dumps(node)[:40]}")
    return summary


_ABSENT = object()


def read_summary(run_dir: Path) -> dict[str, Any] | None:
    """A run's schema-checked `summary.json`; None when there is none (the run is unfinished).
    A damaged one raises `DamagedFileError` naming it."""
    path = Path(run_dir) / "summary.json"
    try:
        return check_summary(read_json(path), path)
    except FileNotFoundError:
        return None


#: the typed fields of an episode record (a plugin's extras are not checked): found by
#: tests/test_fuzz.py, `"entropy": "x"` gave ValueError from `opnav report`.
_EPISODE_NUMBERS = frozenset(
    [
        "episode",
        "steps",
        "collisions",
        "path_length",
        "return",
        "wall_s",
        "entropy",
        "entropy_visited",
        "active_states",
        "states_at_max",
        "states_visited",
        "max_dq",
        "smoothness",
        "epsilon",
    ]
)
_EPISODE_FLAGS = frozenset({"reached", "stuck"})


_EPISODE_REQUIRED = ("episode", "phase", "steps", "collisions", "reached")
"""Fields every round's record has (`EpisodeStats.as_record`) and its readers index: found by
tests/test_fuzz.py, a flipped byte (`"Jeached"`) gave KeyError from `opnav report`."""


def _episode_problem(record: dict[str, Any]) -> str | None:
    missing = next((key for key in _EPISODE_REQUIRED if key not in record), None)
    if missing is not None:
        return f"'{missing}' is missing"
    for key, value in record.items():
        if key in _EPISODE_NUMBERS and not _number(value):
            return f"'{key}' must be a number (got {json.dumps(value)[:40]})"
        if key in _EPISODE_FLAGS and not isinstance(value, bool):
            return f"'{key}' must be true or false (got {json.dumps(value)[:40]})"
        if key == "phase" and not isinstance(value, str):
            return f"'phase' must be a string (got {json.dumps(value)[:40]})"
    return None


def read_episodes(path: Path, torn: list[str] | None = None) -> list[dict[str, Any]]:
    """`episodes.jsonl`: one JSON object per line; a damaged line names the file and the line.

    Every line opnav writes ends with a newline (`append_line`), so a last line without one
    is a write cut short (a writer killed with -9 mid-line). With `torn` (a list: the file of
    an unfinished run) that line is dropped and a sentence saying so appended to `torn`;
    without it, it is damage like any other."""
    path = Path(path)
    episodes = []
    text = read_text(path)
    lines = text.splitlines()
    if text and not text.endswith("\n"):
        where = f"{path}:{len(lines)}"
        if torn is None:
            raise DamagedFileError(f"{where}: damaged: its last line is cut short (no newline)")
        torn.append(
            f"{where}: the last line was cut short (a write interrupted), {len(lines[-1].encode())} bytes dropped."
        )
        lines.pop()
    for number, line in enumerate(lines, 1):
        if line.strip():
            record = parse_json(line, Path(f"{path}:{number}"))
            if not isinstance(record, dict):
                raise DamagedFileError(f"{path}:{number}: damaged: expected a JSON object per line")
            problem = _episode_problem(record)
            if problem:
                raise DamagedFileError(f"{path}:{number}: damaged: {problem}")
            episodes.append(record)
    return episodes


def read_trajectories(path: Path) -> dict[str, list[list[float]]]:
    """`trajectory.json`: name -> list of [x, y, heading]; a damaged one names the file."""
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or not all(
        isinstance(v, list)
        and all(isinstance(p, list) and len(p) == 3 and all(_number(x, False) for x in p) for p in v)
        for v in data.values()
    ):
        raise DamagedFileError(f"{path}: damaged: expected name -> list of [x, y, heading]")
    return data


def read_toml(path: Path) -> tuple[str, dict[str, Any]]:
    """A TOML file opnav wrote (a run's config.toml): its text and its table."""
    import tomllib

    path = Path(path)
    text = read_text(path)
    try:
        table = parse_bounded(tomllib.loads, text)
    except (tomllib.TOMLDecodeError, NestingError) as exc:
        raise DamagedFileError(f"{path}: damaged: invalid TOML ({_first(exc)})") from None
    where = _non_finite(table)
    if where is not None:  # every config refuses NaN and inf, so opnav never writes one
        raise DamagedFileError(f"{path}: damaged: {where} is not a finite number")
    return text, table


def run_problem(run_dir: Path) -> str | None:
    """Why a run directory does not count as finished, or None when it does: a complete,
    schema-checked summary.json and readable config.toml, episodes.jsonl, trajectory.json."""
    run_dir = Path(run_dir)
    try:
        summary = read_summary(run_dir)
        if summary is None:
            return "no summary.json"
        if not summary["complete"]:
            return f"{run_dir / 'summary.json'} says complete: false"
        read_toml(run_dir / "config.toml")
        episodes = read_episodes(run_dir / "episodes.jsonl")
        read_trajectories(run_dir / "trajectory.json")
    except FileNotFoundError as exc:
        return f"{exc.filename}: missing"
    except OpnavError as exc:
        return str(exc)
    return episode_count_problem(run_dir, summary, episodes)


def episode_count_problem(run_dir: Path, summary: dict[str, Any], episodes: list[dict[str, Any]]) -> str | None:
    """Whether `episodes.jsonl` holds the rounds `summary.json` counts (found: a file cut by
    whole lines, or emptied, passed every other check)."""
    trained = sum(1 for e in episodes if e.get("phase", "train") == "train")
    steps = sum(e.get("steps") or 0 for e in episodes)
    if trained != summary["episodes"] or steps != summary.get("steps_total", steps):
        return (
            f"{run_dir / 'episodes.jsonl'}: damaged: {trained} training rounds and {steps} steps, but "
            f"summary.json counts {summary['episodes']} and {summary.get('steps_total')}"
        )
    return None


def folder_name(name: str) -> str:
    """`name` if it names one folder inside the output folder (a run's `name`, a sweep's
    `sweep.name`); else the ValueError (pydantic's, for the field's one line) saying why
    (found: `--name ../../x` wrote outside `--out`)."""
    if name in ("", ".", "..") or "/" in name or "\\" in name or "\0" in name or Path(name).is_absolute():
        raise PydanticCustomError("folder_name", "must name one folder inside the output folder: no '/', '\\' nor '..'")
    return name


def make_run_dir(out: str | Path, name: str) -> Path:
    """Create a fresh run directory under `out`; an existing name gets a numeric suffix."""
    root = Path(out)
    try:
        root.mkdir(parents=True, exist_ok=True)
        for i in range(10_000):
            candidate = root / (name if i == 0 else f"{name}-{i}")
            try:
                candidate.mkdir()
                return candidate
            except FileExistsError:
                continue
    except OSError as exc:
        raise OpnavError(f"output directory {root}: cannot write ({os_reason(exc)})") from None
    raise OpnavError(f"output directory {root}: too many runs named {name}")


def versions(plugin_dists: Mapping[str, str]) -> dict[str, Any]:
    """Versions of everything that shaped a run's numbers, and the source commit if any."""
    import pluggy
    import pydantic
    import pymunk

    import opnav

    info: dict[str, Any] = {
        "opnav": opnav.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pymunk": pymunk.version,
        "pydantic": pydantic.VERSION,
        "pluggy": pluggy.__version__,
        "plugins": dict(sorted(plugin_dists.items())),
    }
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(opnav.__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
        if commit.returncode == 0:
            info["git_commit"] = commit.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def to_toml(data: Mapping[str, Any]) -> str:
    return tomli_w.dumps(dict(data))
