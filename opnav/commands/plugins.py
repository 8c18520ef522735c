"""The `opnav plugins` command: the loaded plugins and the hooks each implements."""

from __future__ import annotations

import json

import click

from opnav.commands.options import json_option
from opnav.core.hookspecs import hookimpl


@click.command("plugins")
@json_option
def plugins(as_json: bool) -> None:
    """List loaded plugins: distribution, version, import time and the hooks each implements.

    An installed plugin whose import is slow is named below the table with its time: every
    opnav command imports every plugin, so every command pays it.
    """
    from opnav.commands.console import plugins_data, print_plugins
    from opnav.core.registry import get_registry

    if as_json:
        click.echo(json.dumps(plugins_data(get_registry()), indent=1))
    else:
        print_plugins(get_registry())


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    cli.add_command(plugins)
