"""The `opnav plugins` command: the loaded plugins and the hooks each implements."""

from __future__ import annotations

import json

import click

from opnav.commands.options import json_option
from opnav.core.hookspecs import hookimpl


@click.command("plugins")
@json_option
def plugins(as_json: bool) -> None:
    """List the plugins, each imported: distribution, version, import time and the hooks each implements.

    An installed plugin whose import is slow is named below the table with its time: every
    opnav command that uses one of its components or commands pays it.
    """
    from opnav.commands.console import plugins_data, print_plugins
    from opnav.core.registry import get_registry

    registry = get_registry()
    registry.load()  # the plugin cache's, whose components were only listed
    if as_json:
        click.echo(json.dumps(plugins_data(registry), indent=1))
    else:
        print_plugins(registry)


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    cli.add_command(plugins)
