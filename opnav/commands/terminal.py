"""The console of every command, on a terminal and off one.

Off a terminal (a log, a pipe, a CI job) nothing is wrapped: every record is one line and
tables take their natural width (`make_console`), and long commands say how far they are at
least every ten seconds (`Heartbeat`), where a terminal shows a progress bar instead. Only
rich is imported here, so a command imports this when it runs, never at `opnav --help`.
"""

from __future__ import annotations

import errno
import time

from rich.console import Console


class _Console(Console):
    def on_broken_pipe(self) -> None:
        """A closed stdout ends the command as everywhere in opnav (`opnav.cli`): quietly,
        exit status 141; rich's own way exits 1."""
        self.quiet = True
        raise BrokenPipeError(errno.EPIPE, "broken pipe")


def make_console(stderr: bool = False) -> Console:
    """A rich console; off a terminal one that never wraps a line nor cuts a table."""
    console = _Console(stderr=stderr)
    if console.is_terminal:
        return console
    return _Console(stderr=stderr, soft_wrap=True, width=100_000)


class Heartbeat:
    """Off a terminal, one line `WHAT: N/TOTAL (S s)` at most every `every` seconds as work
    advances (and at the end); on a terminal nothing (its progress bar shows the same)."""

    def __init__(self, console: Console, what: str, total: int, every: float = 10.0) -> None:
        self.console, self.what, self.total, self.every = console, what, total, every
        self.done = 0
        self.t0 = self.last = time.monotonic()

    def tick(self, n: int = 1) -> None:
        self.done += n
        now = time.monotonic()
        if not self.console.is_terminal and (now - self.last >= self.every or self.done >= self.total):
            self.last = now
            self.console.print(f"{self.what}: {self.done}/{self.total} ({now - self.t0:.1f} s)")
