"""`opnav report`: figures and one self-contained HTML page for a run or a sweep directory.

- `figures`: matplotlib figures (Agg, no pyplot state) as PNG / GIF bytes;
- `page`: the HTML page, figures as data: URIs and the data as embedded JSON;
- `build`: reads a run or sweep directory and writes `report/` beside its files.

matplotlib is an optional extra; `require_matplotlib()` turns its absence into one line.
"""

from __future__ import annotations

from opnav.core.errors import ConfigError

MISSING_MATPLOTLIB = "opnav report needs matplotlib: pip install 'opnav[report]'"


def require_matplotlib() -> None:
    """Raise a one-line ConfigError naming the extra when matplotlib cannot be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ConfigError(MISSING_MATPLOTLIB) from None
