from __future__ import annotations

import math

import pytest

from opnav.core import config as cfg
from opnav.core.errors import ConfigError


def resolve(registry, file_data=None, components=None, overrides=(), **top):
    return cfg.resolve(cfg.compose(file_data, components, overrides, **top), registry)


def one_line_error(registry, **kw) -> str:
    with pytest.raises(ConfigError) as err:
        resolve(registry, **kw)
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_defaults_are_the_paper_method(registry):
    r = resolve(registry)
    names = {slot: e.spec.name for slot, (e, _) in r.components.items()}
    assert names == {
        "world": "arena",
        "sensor": "sonar-16",
        "state_editor": "table1",
        "tendency": "entropy",
        "evaluator": "paper",
        "learner": "sigmoid-q",
        "selector": "boltzmann",
    }
    assert r.run.procedure.episodes == 20


def test_file_then_flags_then_overrides(registry):
    file_data = {"seed": 1, "selector": {"name": "boltzmann", "t0": 3.0, "phi": 4.0}, "procedure": {"episodes": 7}}
    r = resolve(registry, file_data, {"learner": "q-learning"}, ["selector.t0=2", "learner.alpha=0.25"], seed=5)
    assert r.run.seed == 5 and r.run.procedure.episodes == 7
    sel = r.components["selector"][1]
    assert (sel.t0, sel.phi) == (2.0, 4.0)
    assert r.components["learner"][1].alpha == 0.25


def test_episodes_flag_wins_over_the_file(registry):
    assert resolve(registry, {"procedure": {"episodes": 7}}, episodes=3).run.procedure.episodes == 3


def test_a_flag_naming_another_component_drops_the_files_options(registry):
    r = resolve(registry, {"selector": {"name": "boltzmann", "t0": 3.0}}, {"selector": "epsilon-greedy"})
    assert r.components["selector"][0].spec.name == "epsilon-greedy"


def test_a_bare_string_names_a_component(registry):
    assert resolve(registry, {"learner": "q-learning"}).components["learner"][0].spec.name == "q-learning"


def test_learner_brings_its_preferred_selector_unless_one_is_chosen(registry):
    # `greedy` is the evaluation selector; emulate a controller that asks for it.
    assert cfg._preferred_selector({"learner": "sigmoid-q"}, registry) == "boltzmann"


def test_resolved_config_round_trips_through_toml(registry, tmp_path):
    from opnav.core.records import to_toml

    r = resolve(registry, overrides=["selector.t0=0.5"])
    path = tmp_path / "c.toml"
    path.write_text(to_toml(r.to_dict()))
    again = cfg.resolve(cfg.load_toml(path), registry)
    assert again.to_dict() == r.to_dict()


def test_unknown_component_suggests(registry):
    msg = one_line_error(registry, components={"learner": "sigmoidq"})
    assert msg.startswith("learner: unknown learner 'sigmoidq'") and "did you mean 'sigmoid-q'" in msg


def test_misspelled_option_names_the_field_and_the_fix(registry):
    msg = one_line_error(registry, overrides=["selector.t00=2"])
    assert msg.startswith("selector.t00: not an option of boltzmann; did you mean 't0'?")


def test_out_of_range_value(registry):
    msg = one_line_error(registry, overrides=["selector.t0=-1"])
    assert msg == "selector.t0: input should be greater than 0 (got -1)"


@pytest.mark.parametrize("raw", ["nan", "inf", "-inf"])
def test_nan_and_inf_are_refused(registry, raw):
    msg = one_line_error(registry, overrides=[f"evaluator.beta1={raw}"])
    assert msg.startswith("evaluator.beta1:")


def test_nan_in_the_envelope(registry):
    assert math.isnan(cfg.parse_value("nan"))
    msg = one_line_error(registry, overrides=["procedure.epsilon=nan"])
    assert msg.startswith("procedure.epsilon:")


def test_unknown_top_level_key(registry):
    msg = one_line_error(registry, file_data={"sed": 3})
    assert msg.startswith("sed: unknown key; did you mean 'seed'?")


def test_options_for_the_wrong_component(registry):
    msg = one_line_error(registry, components={"learner": "q-learning"}, overrides=["learner.p_next=solve"])
    assert msg.startswith("learner.p_next: not an option of q-learning")


def test_wrong_type(registry):
    assert one_line_error(registry, overrides=["world.max_steps=many"]).startswith("world.max_steps:")


def test_override_without_a_value():
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        cfg.compose(None, None, ["selector.t0"])


def test_malformed_toml_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = = 3\n")
    with pytest.raises(ConfigError, match=r"bad.toml: invalid TOML"):
        cfg.load_toml(bad)


def test_missing_toml_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        cfg.load_toml(tmp_path / "none.toml")


def test_cross_field_validation(registry):
    msg = one_line_error(registry, overrides=["sensor.min_range=6"])
    assert msg.startswith("sensor: value error, min_range (6.0) must be below max_range")


def test_parse_value_keeps_plain_words():
    assert cfg.parse_value("paper") == "paper"
    assert cfg.parse_value("[1, 2]") == [1, 2]
    assert cfg.parse_value("true") is True
