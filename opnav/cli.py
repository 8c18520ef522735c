"""The `opnav` command line (click, rendered with rich).

Errors are one line on stderr: exit status 2 for bad input (`ConfigError`), 1 for other
failures, 130 after Ctrl-C, 143 after SIGTERM (which stops a run as Ctrl-C does: what
finished is kept and the summary says `complete: false`); `--debug` shows the traceback instead.
"""

from __future__ import annotations

import signal
import sys
from typing import Any

import click

_DEBUG = False


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that a run or sweep stops as after Ctrl-C."""


def _on_sigterm(signum: int, frame: Any) -> None:
    # Once: a second SIGTERM during the clean-up ends the process the default way.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    raise Terminated()


def handle_sigterm() -> None:
    """Make SIGTERM behave as Ctrl-C (KeyboardInterrupt) in this process."""
    signal.signal(signal.SIGTERM, _on_sigterm)


class OpnavGroup(click.Group):
    """Adds plugin commands on first use, and turns opnav errors into one-line messages."""

    _plugins_loaded = False

    def _load_plugin_commands(self) -> None:
        if not self._plugins_loaded:
            type(self)._plugins_loaded = True
            from opnav.core.registry import register_commands

            register_commands(self)

    def list_commands(self, ctx: click.Context) -> list[str]:
        self._guarded(self._load_plugin_commands)
        return super().list_commands(ctx)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in self.commands:
            self._guarded(self._load_plugin_commands)
        return super().get_command(ctx, name)

    def invoke(self, ctx: click.Context) -> Any:
        return self._guarded(super().invoke, ctx)

    @staticmethod
    def _guarded(fn, *args):
        from opnav.core.errors import OpnavError

        try:
            return fn(*args)
        except OpnavError as exc:
            if _DEBUG:
                raise
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except OSError as exc:  # a full disk, a read-only directory: what was written stays
            if _DEBUG:
                raise
            where = f" ({exc.filename})" if exc.filename else ""
            click.echo(f"error: {exc.strerror or exc}{where}; files already written are kept", err=True)
            sys.exit(1)
        except Terminated:
            click.echo("terminated", err=True)
            sys.exit(143)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)


@click.group(cls=OpnavGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="opnav")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """opnav: learn robot navigation by operant conditioning, one swappable module at a time."""
    global _DEBUG
    _DEBUG = debug


def main() -> None:
    handle_sigterm()
    cli(prog_name="opnav")


if __name__ == "__main__":
    main()
