"""opnav's own plugins; they register exactly like third-party ones."""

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
    "opnav.plugins.oracle_command",
    "opnav.plugins.check_command",
    "opnav.plugins.sweep_command",
    "opnav.plugins.report_command",
    "opnav.plugins.eval_command",
    "opnav.plugins.reproduce_command",
)
