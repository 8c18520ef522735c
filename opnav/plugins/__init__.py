"""opnav's own plugins; they register exactly like third-party ones."""

#: the built-ins that add commands; listing the commands (`opnav --help`) loads only these
#: and the third-party plugins, not the components.
COMMAND_PLUGINS: tuple[str, ...] = (
    "opnav.plugins.oracle_command",
    "opnav.plugins.check_command",
    "opnav.plugins.sweep_command",
    "opnav.plugins.report_command",
    "opnav.plugins.eval_command",
    "opnav.plugins.reproduce_command",
)

BUILTIN_PLUGINS: tuple[str, ...] = (
    "opnav.plugins.arena",
    "opnav.plugins.sonar",
    "opnav.plugins.table1",
    "opnav.plugins.entropy",
    "opnav.plugins.evaluation",
    "opnav.plugins.sigmoid_q",
    "opnav.plugins.q_learning",
    "opnav.plugins.boltzmann",
    "opnav.plugins.selectors",
    "opnav.plugins.apf",
    "opnav.plugins.neural_q",
    *COMMAND_PLUGINS,
)
