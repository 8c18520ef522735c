"""The one exception family of opnav: every user-facing failure derives from `OpnavError`."""

from __future__ import annotations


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


class DamagedFileError(OpnavError):
    """A file opnav wrote (summary.json, sweep.json, episodes.jsonl...) that exists but cannot
    be read back as what it should be: truncated, overwritten, of the wrong shape."""
