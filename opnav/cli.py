"""The `opnav` command line (click, rendered with rich).

Every way a command can fail ends as one line on stderr, `error: WHAT` (`--debug` shows the
traceback instead), and an exit status:

- 2: bad input or usage: a `ConfigError`, and click's usage errors (an unknown option, a
  value of the wrong type, a missing argument, a path that does not exist), which name the
  option first and end `; see 'opnav CMD --help'`;
- 1: a failure at run time (any other `OpnavError`; an `OSError`, named by its file and
  what is wrong: `FILE: disk full (no space left on device)`);
- 130 after Ctrl-C, 143 after SIGTERM (which stops a run as Ctrl-C does: what finished is
  kept and the summary says `complete: false`);
- 141 when the reader of stdout went away (`opnav components | head -1`): no message, the
  status of a process that SIGPIPE ended, as `yes | head -1` gives.
"""

from __future__ import annotations

import difflib
import io
import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any, ClassVar, NoReturn

import click

_DEBUG = False


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that a run or sweep stops as after Ctrl-C."""


def _in_finalizer(frame: Any) -> bool:
    """Whether `frame` runs inside a `__del__`, where Python prints an exception raised
    (`Exception ignored in ...`, a traceback) and drops it."""
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def _again_later(signum: int) -> None:
    """The signal sent to this process again in 10 ms, from a thread (sent from the handler
    itself, it would run the handler again at once, inside the same finalizer)."""
    timer = threading.Timer(0.01, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()


def _on_sigterm(signum: int, frame: Any) -> None:
    if _in_finalizer(frame):  # found: a SIGTERM dropped in llvmlite's __del__, the run went on
        _again_later(signum)
        return
    # Once: a second SIGTERM during the clean-up ends the process the default way.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    raise Terminated()


def _on_sigint(signum: int, frame: Any) -> None:
    if _in_finalizer(frame):
        _again_later(signum)
        return
    raise KeyboardInterrupt


def handle_signals() -> None:
    """Make SIGTERM behave as Ctrl-C (KeyboardInterrupt) in this process, and neither be
    lost in a finalizer: each waits until the finalizer it interrupted has ended."""
    signal.signal(signal.SIGTERM, _on_sigterm)
    signal.signal(signal.SIGINT, _on_sigint)


class OpnavGroup(click.Group):
    """Adds plugin commands on first use, and ends every error in one line (the module docstring).

    A command of a plugin the plugin cache describes is a placeholder with its help until it
    is invoked, which imports the plugin (`opnav.core.registry.register_commands`)."""

    _plugins_loaded = False
    _deferred: ClassVar[dict[str, Callable[[], None]]] = {}  # placeholder's name -> what adds the real command

    def _load_plugin_commands(self) -> None:
        if not self._plugins_loaded:
            type(self)._plugins_loaded = True
            from opnav.core.registry import register_commands

            type(self)._deferred = register_commands(self)

    def list_commands(self, ctx: click.Context) -> list[str]:
        self._guarded(self._load_plugin_commands)
        return super().list_commands(ctx)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in self.commands:
            self._guarded(self._load_plugin_commands)
        return super().get_command(ctx, name)

    def resolve_command(self, ctx: click.Context, args: list[str]) -> tuple:
        name = args[0]
        if not name.startswith("-") and not ctx.resilient_parsing and self.get_command(ctx, name) is None:
            close = difflib.get_close_matches(name, self.list_commands(ctx), n=1)
            ctx.fail(f"no such command '{name}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
        load = self._deferred.pop(name, None)
        if load is not None:
            self._guarded(load)
        return super().resolve_command(ctx, args)

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return self._guarded(super().invoke, ctx)
        except click.UsageError as exc:  # click's parser raises some (`--seed` without a value) without their command
            if exc.ctx is None and ctx.invoked_subcommand:
                name = ctx.invoked_subcommand
                exc.ctx = click.Context(self.get_command(ctx, name), parent=ctx, info_name=name)
            raise

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra) -> Any:
        """Run the command line; in standalone mode (the `opnav` script, click's CliRunner)
        every ending is one line and an exit status, as the module docstring lists."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        for stream in (sys.stdout, sys.stderr):  # a path the terminal's encoding lacks is escaped, not fatal
            if isinstance(stream, io.TextIOWrapper):
                stream.reconfigure(errors="backslashreplace")
        bad = next((a for a in (sys.argv[1:] if args is None else args) if not _utf8(a)), None)
        if bad is not None:
            shown = bad.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
            _fail(
                f"{shown}: not UTF-8 text, and opnav records its arguments in UTF-8 files (config.toml): rename it", 2
            )
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            sys.stdout.flush()  # what is still buffered meets a closed pipe here, not at exit
        except click.ClickException as exc:
            _fail(usage_line(exc), exc.exit_code)
        except click.Abort as exc:  # Ctrl-C while the arguments were parsed
            _interrupted(exc.__cause__)
        except BrokenPipeError:
            _closed_pipe()
        # `ctx.exit(N)` and `--help` return their status; a command itself returns None.
        sys.exit(code if isinstance(code, int) else 0)

    @staticmethod
    def _guarded(fn, *args):
        from opnav.core.errors import OpnavError, describe_os_error

        try:
            return fn(*args)
        except OpnavError as exc:
            if _DEBUG:
                raise
            _fail(str(exc), exc.exit_code)
        except BrokenPipeError:
            _closed_pipe()
        except OSError as exc:  # a full disk, a read-only directory: what was written stays
            if _DEBUG:
                raise
            _fail(f"{describe_os_error(exc)}; files already written are kept", 1)
        except KeyboardInterrupt as exc:
            _interrupted(exc)


def usage_line(exc: click.ClickException) -> str:
    """Click's error as one line: the option or argument first (`--episodes: 'abc' is not a
    valid integer`), click's did-you-mean kept, then `; see 'opnav CMD --help'`."""
    if isinstance(exc, click.NoSuchOption):
        what = f"no such option {exc.option_name}"
        if exc.possibilities:
            *most, last = exc.possibilities
            what += f" (did you mean {', '.join(most) + ' or ' if most else ''}{last}?)"
    elif isinstance(exc, click.BadParameter) and not isinstance(exc, click.MissingParameter) and exc.param:
        param = exc.param
        name = max(param.opts, key=len) if isinstance(param, click.Option) else param.human_readable_name
        what = f"{name}: {_clause(exc.message)}"
    else:
        what = _clause(exc.format_message())
    ctx = getattr(exc, "ctx", None)
    if ctx is not None:
        what += f"; see '{ctx.command_path} --help'"
    return what


def _clause(message: str) -> str:
    """Click's sentence as a clause of the line: no final stop, a capitalised word lowered."""
    message = message.strip().rstrip(".")
    if message[:1].isupper() and message[1:2].islower():
        message = message[0].lower() + message[1:]
    return message


def _utf8(arg: str) -> bool:
    """Whether `arg` is UTF-8 text: Python keeps an argument of other bytes (a Latin-1 path)
    as lone surrogates, which no UTF-8 file can record."""
    try:
        arg.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _fail(message: str, code: int) -> NoReturn:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def _interrupted(exc: BaseException | None) -> NoReturn:
    if isinstance(exc, Terminated):
        click.echo("terminated", err=True)
        sys.exit(143)
    click.echo("interrupted", err=True)
    sys.exit(130)


def _closed_pipe() -> NoReturn:
    """stdout's reader went away: end quietly (Python's advice for SIGPIPE: point stdout at
    devnull, so that the flush at exit does not fail again), with the status 128 + SIGPIPE."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor (click's CliRunner)
        pass
    sys.exit(128 + signal.SIGPIPE)


@click.group("opnav", cls=OpnavGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="opnav")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """opnav: learn robot navigation by operant conditioning, one swappable module at a time."""
    global _DEBUG
    _DEBUG = debug


def main() -> None:
    handle_signals()
    cli(prog_name="opnav")


if __name__ == "__main__":
    main()
