"""The command that installs one of opnav's optional extras (pyproject.toml's
`[project.optional-dependencies]`), for the hints that name it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: the folder holding opnav's pyproject.toml when opnav runs from a checkout (`make paper`)
CHECKOUT = Path(__file__).resolve().parents[2]


def install_hint(extra: str) -> str:
    """From a checkout, the editable install of the extra with the checkout's own pip (the
    README's line: `.venv/bin/pip install -e '.[report]'`); otherwise `pip install 'opnav[report]'`.
    The text holds brackets: print it through rich escaped (`rich.markup.escape`)."""
    if not (CHECKOUT / "pyproject.toml").is_file():
        return f"pip install 'opnav[{extra}]'"
    here = Path.cwd().resolve()
    pip = Path(sys.executable or "pip").with_name("pip")  # sys.executable may be empty (an embedded Python)
    shown_pip = os.path.relpath(pip) if pip.is_relative_to(here) else str(pip)
    where = "." if here == CHECKOUT else str(CHECKOUT)
    return f"{shown_pip} install -e '{where}[{extra}]'"
