"""`python -m opnav.bench [--json FILE] [--quick] [--against FILE]`: opnav's performance figures and their targets.

The measurements are `opnav.experiments.bench`'s; docs/performance.md reads them.
`--against FILE` (a `--json` file of an earlier run, read before anything is measured) then
prints each figure beside its value there and their ratio, now / then.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from opnav.core import records
from opnav.core.errors import OpnavError, describe_os_error
from opnav.experiments.bench import measure
from opnav.experiments.bench.figures import against
from opnav.experiments.finite import finite


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m opnav.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--quick", action="store_true", help="shorter measurements (noisier)")
    parser.add_argument("--against", type=Path, help="a --json FILE of an earlier run: print each figure's ratio to it")
    args = parser.parse_args(argv)
    try:
        saved = None if args.against is None else saved_figures(args.against)
    except (OpnavError, OSError) as exc:
        what = describe_os_error(exc) if isinstance(exc, OSError) else str(exc)
        print(f"error: --against: {what}", file=sys.stderr)
        return 2
    figures, raw = measure(args.quick)
    m = raw["machine"]
    print(
        f"opnav benchmark ({'quick' if args.quick else 'full'}): {m['cpus']} CPUs, load average "
        f"{m['load_avg'][0]:.2f} -> {m['load_avg_end'][0]:.2f}"
    )
    for f in figures:
        print(f.line())
    missed = [f.key for f in figures if f.ok is False]
    print(
        f"{sum(f.ok is True for f in figures)} targets met, {len(missed)} missed"
        + (f": {', '.join(missed)}" if missed else "")
    )
    if args.json:
        records.write_json(args.json, {"figures": [asdict(f) for f in figures], "raw": finite(raw)})
    if saved is not None:
        print(f"against {args.against} ({'now':>4} {'then':>10}, ratio now / then):")
        for line in against(figures, saved):
            print(line)
    return 0


def saved_figures(path: Path) -> dict[str, float | None]:
    """Figure key -> value of a `--json` file; an OpnavError naming the file when it is not one."""
    data: Any = records.read_json(path)
    figures = data.get("figures") if isinstance(data, dict) else None
    if not isinstance(figures, list) or not all(
        isinstance(f, dict) and isinstance(f.get("key"), str) and _number(f.get("value")) for f in figures
    ):
        raise OpnavError(f"{path}: not a benchmark file: expected the figures `--json` writes")
    return {f["key"]: f["value"] for f in figures}


def _number(value: Any) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))


if __name__ == "__main__":
    sys.exit(main())
