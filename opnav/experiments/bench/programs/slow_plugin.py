"""A plugin that takes half a second to import, as a tutorial-style plugin importing numpy,
pydantic or torch at its top does: the benchmark installs it beside the contrib package to
measure what `opnav --help` pays for the plugins installed (nothing, with the plugin cache)."""

import time

time.sleep(0.5)

from opnav.plugin import hookimpl  # noqa: E402  (after the deliberate wait)


@hookimpl
def opnav_register_selectors():
    from opnav.plugin import NoOptions, SelectorSpec

    return [SelectorSpec(name="slow-greedy", factory="opnav.plugins.selectors:build_greedy", config=NoOptions)]
