"""The `opnav check` command: the conformance kit (`opnav.testing`) on one installed component,
without pytest.

Prints one line per check (pass, FAIL with its message, or skip with its reason) and ends
with ``N passed, N failed`` (``, N skipped`` when some were). Exit status 0 when nothing
failed, 1 otherwise, 2 for an unknown kind or name or bad options.
"""

from __future__ import annotations

import json
import sys

import click

from opnav.commands.options import json_option
from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.kinds import kind_named

_MARK = {"passed": ("pass", "green"), "failed": ("FAIL", "red"), "skipped": ("skip", "yellow")}


def parse_options(items: tuple[str, ...], flag: str, kind: str, name: str) -> dict:
    """`KEY=VALUE` items (values read as TOML, dotted keys nest) as the options of a component
    of `kind` (its slot)."""
    from opnav.core.config import compose

    for item in items:
        key, sep, _ = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} {item}: expected KEY=VALUE, e.g. {flag} t0=2")
    options = compose(None, {kind: name}, [f"{kind}.{item.strip()}" for item in items])[kind]
    options.pop("name")
    return options


def parse_skips(items: tuple[str, ...]) -> dict[str, str]:
    """`CHECK=REASON` items; a skip without a reason is refused."""
    skips = {}
    for item in items:
        name, _, reason = item.partition("=")
        if not reason.strip():
            raise ConfigError(f"--skip {item}: expected CHECK=REASON; a skipped check needs a reason")
        skips[name.strip()] = reason.strip()
    return skips


@click.command("check")
@click.argument("kind")
@click.argument("name")
@click.option(
    "-o", "--option", "options", multiple=True, metavar="KEY=VALUE", help="An option of the component, e.g. -o t0=2."
)
@click.option(
    "--greedy-limit",
    "limit",
    multiple=True,
    metavar="KEY=VALUE",
    help="Options putting a selector at its greedy limit, e.g. --greedy-limit t0=1e-6.",
)
# its first spelling, kept (KEY=VALUE is never eval's --limit count) but no longer shown
@click.option("--limit", "old_limit", multiple=True, hidden=True)
@click.option("--skip", "skips", multiple=True, metavar="CHECK=REASON", help="Skip a check, giving the reason.")
@click.option("--slow", is_flag=True, help="Include the slow checks (learning better than random).")
@json_option
def check(
    kind: str,
    name: str,
    options: tuple[str, ...],
    limit: tuple[str, ...],
    old_limit: tuple[str, ...],
    skips: tuple[str, ...],
    slow: bool,
    as_json: bool,
) -> None:
    """Run the conformance checks on the installed component NAME of KIND.

    KIND is a kind of component, as `opnav components` lists them (world, sensor,
    state-editor, ... selector).
    """
    from pydantic import ValidationError

    from opnav.core.config import format_error
    from opnav.core.registry import get_registry
    from opnav.testing import Subject, run_checks
    from opnav.testing.checks.framework import validate_skips

    kind = kind_named(kind).name
    registry = get_registry()
    entry = registry.get(kind, name)
    spec = entry.spec
    chosen = parse_options(options, "-o", kind, spec.name)
    limit = (*limit, *old_limit)
    limit_options = parse_options(limit, "--greedy-limit", kind, spec.name) if limit else None
    try:
        spec.config.model_validate({**chosen, **(limit_options or {})})
    except ValidationError as exc:
        raise ConfigError(format_error(exc, kind, spec.config, spec.name)) from None
    skip_checks = parse_skips(skips)
    try:
        validate_skips(kind, skip_checks)
    except ValueError as exc:
        raise ConfigError(f"--skip: {exc}") from None
    subject = Subject(spec, registry, chosen, limit_options=limit_options)
    if not as_json:
        click.echo(f"opnav check {kind} '{spec.name}' from plugin {entry.plugin} ({entry.distribution})")
    report = run_checks(subject, slow=slow, skip_checks=skip_checks)
    if as_json:
        results = [{"name": r.name, "status": r.status, "message": r.message} for r in report.results]
        data = {"kind": kind, "name": spec.name, "plugin": entry.plugin, "ok": report.ok, "results": results}
        click.echo(json.dumps(data, indent=1))
        sys.exit(0 if report.ok else 1)
    for result in report.results:
        mark, colour = _MARK[result.status]
        detail = f": {result.message}" if result.message else ""
        click.echo(f"  {click.style(mark, fg=colour)}  {result.name}{detail}")
    click.echo(report.summary())
    if not report.ok:
        sys.exit(1)


@hookimpl
def opnav_register_commands(cli):
    cli.add_command(check)
