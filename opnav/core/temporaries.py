"""Temporary files beside a result file: whose they are, and which a killed writer left.

`write_atomic` writes `.NAME.HOST-PID.XXXX.tmp` beside its target and renames it over
the target (here, not in `records`, so that the plugin cache writes without numpy); a
writer killed with -9 leaves it behind. These tell a dead writer's file
from a live one's, and lock a folder against a second writer of the same results.
"""

from __future__ import annotations

import contextlib
import os
import re
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

from opnav.core.errors import OpnavError, os_reason


def remove_stale_temporaries(path: Path, keep: str) -> None:
    """Remove `.NAME.*.tmp` files beside `path` that a writer killed mid-write left: untagged
    ones, and those of this host whose process is gone. A live writer's temporary (another
    thread or process writing the same path) is its own, and stays (found: two writers of one
    path removed each other's, 21 FileNotFoundErrors in 200 writes)."""
    for stale in path.parent.glob(f".{glob_escape(path.name)}.*.tmp"):
        if str(stale) != keep and _dead_writer(stale.name, tagged_only=False):
            with contextlib.suppress(OSError):
                stale.unlink()


def _dead_writer(name: str, tagged_only: bool) -> bool:
    """Whether the temporary file `name` was left by a writer that is gone: one of this host
    whose pid is not alive; an untagged one counts as gone unless `tagged_only`."""
    m = _TAGGED.match(name)
    if m is None:
        return not tagged_only and _ANY_TAG.match(name) is None
    return not pid_alive(int(m["pid"]))


_TAGGED = re.compile(rf"^\..+\.{re.escape(socket.gethostname())}-(?P<pid>\d+)\.[^.]+\.tmp$")
_ANY_TAG = re.compile(r"^\..+\.[^.]+-\d+\.[^.]+\.tmp$")


def writer_tag() -> str:
    """`HOST-PID` of this writer, in its temporary files' names: a later run can tell a file
    a killed writer left (same host, no such process) from one a live writer is filling."""
    return f"{socket.gethostname()}-{os.getpid()}"


def pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: a process of another user
        return True
    return True


def remove_dead_temporaries(out: str | Path) -> list[Path]:
    """Remove the temporary files that writers killed with -9 left in `out` and in the run
    directories right under it: `.NAME.HOST-PID.*.tmp` of this host whose process is gone.
    A live writer's file (another `opnav run` into the same folder), another host's (a shared
    file system) and any untagged file are left alone. Returns what was removed."""
    root = Path(out)
    removed: list[Path] = []
    try:
        folders = [root, *(p for p in root.iterdir() if p.is_dir())]
    except OSError:
        return removed
    for folder in folders:
        try:
            candidates = list(folder.glob(".*.tmp"))
        except OSError:
            continue
        for stale in candidates:
            if _dead_writer(stale.name, tagged_only=True):
                try:
                    stale.unlink()
                    removed.append(stale)
                except OSError:
                    pass
    return removed


def glob_escape(name: str) -> str:
    """`name` with the glob characters quoted."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


@contextlib.contextmanager
def folder_lock(folder: Path, what: str) -> Iterator[None]:
    """Hold `folder`'s lock (`fcntl.flock` of FOLDER/.opnav.lock) while the block runs: a second
    `what` into the same folder is refused at once, naming it, instead of both redoing every
    run (found: two identical sweeps on one --out). The kernel drops the lock of a killed
    process; where `fcntl` is missing (Windows) nothing is locked."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - POSIX only
        yield
        return
    path = Path(folder) / ".opnav.lock"
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise OpnavError(f"{folder}: cannot write ({os_reason(exc)})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OpnavError(
                f"{folder}: another opnav {what} is writing here; wait for it to end, or use another --out"
            ) from None
        yield
    finally:
        os.close(fd)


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
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{writer_tag()}.", suffix=".tmp")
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
    remove_stale_temporaries(path, keep=tmp)
