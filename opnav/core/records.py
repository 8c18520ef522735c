"""Run records: the run directory, written one whole file at a time.

Every file is written to a temporary file beside its target and renamed over it, so a
crash or Ctrl-C leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import io
import json
import os
import platform
import subprocess
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from opnav.core.errors import OpnavError

_UMASK = os.umask(0)
os.umask(_UMASK)


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write `data` to `path` via a temporary file and `os.replace`.

    A failure (a full disk, a file-size limit) raises an `OSError` whose `filename` is
    `path`, so the one-line message names the file; the old file, if any, stands. Temporary
    files a killed writer left beside `path` are removed once the new file is in place.
    """
    path = Path(path)
    payload = data.encode() if isinstance(data, str) else data
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; a result file is as readable as any other
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (None, tmp):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
    _remove_stale_temporaries(path, keep=tmp)


def _remove_stale_temporaries(path: Path, keep: str) -> None:
    """Remove `.NAME.*.tmp` files beside `path`: what a writer killed mid-write left."""
    for stale in path.parent.glob(f".{glob_escape(path.name)}.*.tmp"):
        if str(stale) != keep:
            try:
                stale.unlink()
            except OSError:
                pass


def glob_escape(name: str) -> str:
    """`name` with the glob characters quoted."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def save_checkpoint(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Save named arrays as `.npz` (no pickled objects)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    write_atomic(path, buf.getvalue())


def load_checkpoint(path: Path) -> dict[str, np.ndarray]:
    """Load a checkpoint written by `save_checkpoint`; refuses pickles and corrupt files."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError) as exc:
        raise OpnavError(f"checkpoint {path}: unreadable ({type(exc).__name__}: {exc}); it was not loaded") from None
    except Exception as exc:  # zipfile.BadZipFile and friends
        raise OpnavError(f"checkpoint {path}: corrupt ({type(exc).__name__}); it was not loaded") from None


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
        raise OpnavError(f"output directory {root}: cannot write ({exc.strerror or exc})") from None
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
