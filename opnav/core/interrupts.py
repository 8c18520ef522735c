"""Ctrl-C and SIGTERM held back while a round is recorded: its line written and counted together.

A round is finished once its line of episodes.jsonl is written (`records.append_line`) and
the run counts it (the summary's rounds). An interruption between the two lost the round
(found: SIGTERM during the line's `fsync` cut the whole line away again) or left a line the
summary did not count. Within `held()`, SIGINT and SIGTERM are noted, not acted on; when
the block ends the handlers are back and a noted signal is raised again, so that it stops
the run as it would have (`KeyboardInterrupt`, or the CLI's `Terminated`) between rounds.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Run the block with SIGINT and SIGTERM held back, then raise the first that came.

    Only the main thread receives Python's signal handlers: elsewhere (a worker thread) the
    block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []

    def note(signum: int, frame: Any) -> None:
        came.append(signum)

    before = {sig: signal.signal(sig, note) for sig in HELD}
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)  # None: not set from Python
        if came:
            signal.raise_signal(came[0])
