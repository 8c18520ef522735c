"""What each installed ``opnav`` entry point registers, kept between commands, so that a
command imports a third-party plugin only when it uses one of its components or commands
(docs/plugins/troubleshooting.md, "The plugin cache").

One JSON file, `plugins.json`, in ``$OPNAV_CACHE_DIR`` (empty: no cache), else
``$XDG_CACHE_HOME/opnav``, else ``~/.cache/opnav``. It holds the key of the installed
distributions it was written for (`installed_key`), their ``opnav`` entry points, and per
entry point a `Record`: the hooks it implements, its commands and its components as
`opnav components` shows them. Another key (a distribution installed, removed, upgraded,
its entry points edited), a damaged or unreadable file: the cache is ignored and rewritten,
never an error. A plugin that failed to load, or whose hook raised, gets no record: it is
imported, and reported, by every command, as without the cache.

Reading it costs neither `importlib.metadata` nor numpy: the key is the dist-info folders on
`sys.path` and the times their entry points were written.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: the layout of the file (and of the descriptions it keeps): another value is another key.
FORMAT = 1


@dataclass(frozen=True)
class EntryPoint:
    """An ``opnav`` entry point, as `importlib.metadata` gives it: its name, its module (``value``)
    and its distribution's name and version."""

    name: str
    value: str
    dist: str
    version: str

    @property
    def distribution(self) -> str:
        return f"{self.dist}=={self.version}"


@dataclass
class Record:
    """What one entry point registers; `commands` and `components` are None until learnt
    (importing the plugin to list its commands does not collect its components)."""

    hooks: list[str]
    import_s: float
    commands: list[dict[str, Any]] | None = None  # name, help, short_help, hidden of each command
    components: list[dict[str, Any]] | None = None  # `opnav.core.specs.describe` of each, with its kind


def folder() -> Path | None:
    """Where the cache lives, or None when ``OPNAV_CACHE_DIR`` is set empty."""
    chosen = os.environ.get("OPNAV_CACHE_DIR")
    if chosen is not None:
        return Path(chosen) if chosen else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "opnav"


def installed_key() -> str:
    """A digest of what `importlib.metadata` would find: `sys.path`, and on it every
    distribution's dist-info folder (its name holds the name and version) with the time its
    entry points were written."""
    h = hashlib.sha256(f"{FORMAT} {sys.version}\n".encode())
    for entry in sys.path:
        h.update(f"{entry}\n".encode())
        try:
            names = sorted(n for n in os.listdir(entry or ".") if n.endswith((".dist-info", ".egg-info")))
        except OSError:  # not a folder (a zip, a missing path)
            continue
        for name in names:
            try:
                stamp = os.stat(os.path.join(entry or ".", name, "entry_points.txt")).st_mtime_ns
            except OSError:
                stamp = -1
            h.update(f"{name} {stamp}\n".encode())
    return h.hexdigest()


@dataclass
class Cache:
    """The cache file's content for the installed distributions (`key`)."""

    key: str
    entry_points: list[EntryPoint]
    records: dict[str, Record]


def read(group: str) -> Cache:
    """The cache for what is installed now: the file's, or a fresh one (entry points from
    `importlib.metadata`, no records) when it is missing, damaged or of other distributions."""
    key = installed_key()
    path = _path()
    if path is not None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data["key"] == key:
                return Cache(
                    key,
                    [EntryPoint(**e) for e in data["entry_points"]],
                    {name: Record(**r) for name, r in data["records"].items()},
                )
        except (OSError, ValueError, KeyError, TypeError):  # damaged or unreadable: rewritten
            pass
    import importlib.metadata as md

    points = [
        EntryPoint(ep.name, ep.value, ep.dist.name if ep.dist else "?", ep.dist.version if ep.dist else "?")
        for ep in md.entry_points(group=group)
    ]
    return Cache(key, points, {})


def write(cache: Cache) -> None:
    """Write `cache` atomically; a cache that cannot be written is simply not kept."""
    from opnav.core.temporaries import write_atomic

    path = _path()
    if path is None:
        return
    data = {
        "key": cache.key,
        "entry_points": [asdict(e) for e in cache.entry_points],
        "records": {name: asdict(r) for name, r in cache.records.items()},
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, json.dumps(data, indent=1))  # in order: the options are listed as declared
    except (OSError, ValueError):
        pass


def _path() -> Path | None:
    where = folder()
    return None if where is None else where / "plugins.json"
