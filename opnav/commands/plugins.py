"""The `opnav plugins` command: the loaded plugins and the hooks each implements."""

from __future__ import annotations

import click

from opnav.core.hookspecs import hookimpl


@click.command("plugins")
def plugins() -> None:
    """List loaded plugins: distribution, version and the hooks each implements."""
    from opnav.commands.console import print_plugins
    from opnav.core.registry import get_registry

    print_plugins(get_registry())


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    cli.add_command(plugins)
