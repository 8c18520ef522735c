"""The one exception family of opnav: every user-facing failure derives from `OpnavError`;
and the words for an `OSError` (`os_reason`), so that no message shows the raw `[Errno N]`."""

from __future__ import annotations

import errno
import os
from pathlib import Path


class OpnavError(Exception):
    """A failure the user can act on; the CLI prints it as one line (exit status 1)."""

    exit_code = 1


class ConfigError(OpnavError, ValueError):
    """Bad input: a config value, file or flag. The CLI exits with status 2."""

    exit_code = 2


class UnknownComponentError(ConfigError, LookupError):
    """A component name no plugin registered; the message suggests the closest one."""


class PluginError(OpnavError):
    """A plugin that failed to load or registered something invalid."""


class WorldError(ConfigError):
    """A world file or scenario that cannot be used (bad polygon, start inside an obstacle...)."""


class InterfaceError(Exception):
    """A component that broke its interface (a learning core's values of the wrong length):
    a plugin's bug, not the user's, which `registry.plugin_failure` names by the package of
    `component`, as a plugin failing in its own code is named."""

    def __init__(self, message: str, component: object) -> None:
        super().__init__(message)
        self.component = component


class DamagedFileError(OpnavError):
    """A file opnav wrote (summary.json, sweep.json, episodes.jsonl...) that exists but cannot
    be read back as what it should be: truncated, overwritten, of the wrong shape."""


_OS_REASONS = {
    errno.ENOENT: "not found",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EISDIR: "is a directory, not a file",
    errno.ENOTDIR: "a part of the path is not a directory",
    errno.EEXIST: "exists and is not a directory",  # opnav meets it from mkdir(exist_ok=True) only
    errno.ENOSPC: "disk full (no space left on device)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large",
    errno.EROFS: "read-only file system",
    errno.ENAMETOOLONG: "file name too long",
}


def os_reason(exc: OSError) -> str:
    """What is wrong, in a few words ("not found", "permission denied", "disk full ..."),
    never the raw ``[Errno N] ...`` form; the system's own words for the rarer errors."""
    if exc.errno in _OS_REASONS:
        return _OS_REASONS[exc.errno]
    return exc.strerror.lower() if exc.strerror else str(exc) or type(exc).__name__


def describe_os_error(exc: OSError) -> str:
    """`FILE: what is wrong` for an `OSError` (the file first, as in every opnav error)."""
    reason = os_reason(exc)
    return f"{exc.filename}: {reason}" if exc.filename else reason


def one_line(exc: BaseException) -> str:
    """`Type: first line of the message` (a plugin's failure, a sweep's failed run); an
    `OSError` as `Type: FILE: what is wrong`, never `[Errno N]`."""
    if isinstance(exc, OSError):
        return f"{type(exc).__name__}: {describe_os_error(exc)}"
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0] if text else ''}".rstrip(": ")


def not_a_file(path: str | os.PathLike[str]) -> str | None:
    """Why `path` cannot be read as a file ("not found", "is a directory, not a file"), or
    None when it is a file."""
    path = Path(path)
    if path.is_file():
        return None
    return _OS_REASONS[errno.EISDIR] if path.is_dir() else _OS_REASONS[errno.ENOENT]
