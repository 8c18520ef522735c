"""`neural-q`: torch only when built, the one-line error without it, determinism per seed,
the checkpoint round trip, both selectors, and learning better than random."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.core import config as cfg
from opnav.core import records
from opnav.core.errors import ConfigError
from opnav.core.runner import Components, build, execute, run_episode
from opnav.core.types import Transition
from opnav.plugins.neural_q import MISSING_TORCH

needs_torch = pytest.mark.skipif(
    importlib.util.find_spec("torch") is None, reason="neural-q needs torch: pip install 'opnav[torch]'"
)

# A near goal in the empty arena: 3.5 m from the start, 200 steps per round. The random
# selector reaches it in about 1 round in 10 (measured over 120 rounds, 3 seeds).
NEAR_GOAL = ("world.scenario=open", "world.goal=[4.5, 4.5]", "world.max_steps=200")


def make(registry, *overrides: str, selector: str = "epsilon-greedy", seed: int = 0) -> Components:
    data = cfg.compose(None, {"learner": "neural-q", "selector": selector}, [*NEAR_GOAL, *overrides], seed=seed)
    return build(cfg.resolve(data, registry), registry)


def train(comp: Components, episodes: int) -> list:
    return [run_episode(comp, i, learn=True) for i in range(1, episodes + 1)]


def test_listing_components_does_not_import_torch():
    code = (
        "import sys\n"
        "from click.testing import CliRunner\n"
        "from opnav.cli import cli\n"
        "result = CliRunner().invoke(cli, ['components', 'learner'])\n"
        "assert result.exit_code == 0, result.output\n"
        "assert 'neural-q' in result.output\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "False"


def test_without_torch_building_fails_in_one_line(registry, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now raises ImportError
    data = cfg.compose(None, {"learner": "neural-q"}, list(NEAR_GOAL))
    with pytest.raises(ConfigError) as err:
        build(cfg.resolve(data, registry), registry)
    assert str(err.value) == MISSING_TORCH == "learner neural-q needs torch: pip install 'opnav[torch]'"
    result = CliRunner().invoke(cli, ["run", "--learner", "neural-q", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert result.output == f"error: {MISSING_TORCH}\n"


@needs_torch
def test_deterministic_per_seed(registry):
    runs = []
    for seed in (0, 0, 1):
        comp = make(registry, "learner.warmup=64", "world.max_steps=120", seed=seed)
        trajectories = [ep.trajectory for ep in train(comp, 3)]
        assert comp.learner.updates > 0
        runs.append((trajectories, comp.learner.state_dict()))
    (traj_a, weights_a), (traj_b, weights_b), (traj_c, weights_c) = runs
    assert traj_a == traj_b
    assert all(np.array_equal(weights_a[k], weights_b[k]) for k in weights_a)
    assert traj_a != traj_c and not np.array_equal(weights_a["online.0.weight"], weights_c["online.0.weight"])


@needs_torch
def test_update_reports_the_change_of_its_own_pair(registry):
    comp = make(registry, "learner.warmup=50", "learner.update_every=5", "world.max_steps=60")
    learner = comp.learner
    comp.world.reset()
    dqs = []
    for t in range(60):
        # Drive the core directly so each update's |dQ| can be checked against the values.
        p = comp.sensor.sense(comp.world)
        before = learner.values(0, p)
        a = int(np.argmax(before))
        result = comp.world.step(a)
        dq = learner.update(Transition(0, p, a, -0.1, 0, comp.sensor.sense(comp.world), result.reached), comp.selector)
        dqs.append(dq)
        if dq:
            assert dq == pytest.approx(abs(learner.values(0, p)[a] - before[a]), rel=1e-5, abs=1e-7)
    assert dqs[:49] == [0.0] * 49  # nothing is trained before warmup transitions are stored
    trained = [i for i, dq in enumerate(dqs) if dq > 0]
    assert trained and all((i + 1) % 5 == 0 for i in trained)  # only every update_every-th step


@needs_torch
def test_checkpoint_round_trip(registry, tmp_path):
    comp = make(registry, "learner.warmup=64", "world.max_steps=100")
    train(comp, 2)
    saved = comp.learner.state_dict()
    assert {k.split(".")[0] for k in saved} == {"online", "target"}
    assert all(isinstance(v, np.ndarray) and v.dtype == np.float32 for v in saved.values())
    path = tmp_path / "checkpoint.npz"
    records.save_checkpoint(path, saved)
    restored = make(registry, seed=7).learner
    restored.load_state_dict(records.load_checkpoint(path))  # np.load(allow_pickle=False)
    comp.world.reset()
    p = comp.sensor.sense(comp.world)
    np.testing.assert_array_equal(restored.values(0, p), comp.learner.values(0, p))
    with pytest.raises(ValueError, match="online.0.weight has shape"):
        restored.load_state_dict({**saved, "online.0.weight": np.zeros((2, 2), np.float32)})
    with pytest.raises(ValueError, match="missing"):
        restored.load_state_dict({k: v for k, v in saved.items() if k != "target.0.bias"})


@needs_torch
def test_torch_state_dict_file_loads_with_weights_only(registry, tmp_path):
    comp = make(registry, "learner.warmup=64", "world.max_steps=100")
    train(comp, 1)
    comp.learner.save_torch(tmp_path / "policy.pt")
    restored = make(registry, seed=7).learner
    restored.load_torch(tmp_path / "policy.pt")
    comp.world.reset()
    p = comp.sensor.sense(comp.world)
    np.testing.assert_array_equal(restored.values(0, p), comp.learner.values(0, p))
    import pickle

    import torch

    (tmp_path / "evil.pt").write_bytes(pickle.dumps({"online.0.weight": object()}, protocol=2))
    with pytest.raises(pickle.UnpicklingError):  # weights_only refuses arbitrary objects
        restored.load_torch(tmp_path / "evil.pt")
    assert torch.load(tmp_path / "policy.pt", weights_only=True).keys() == comp.learner.state_dict().keys()


@needs_torch
def test_state_input_is_a_one_hot_table(registry):
    comp = make(registry, "learner.input=state", "learner.hidden=[]", "learner.warmup=32", "world.max_steps=50")
    train(comp, 1)
    weights = comp.learner.state_dict()
    assert weights["online.0.weight"].shape == (comp.world.n_actions, comp.state_editor.n_states)
    assert comp.learner.updates > 0


@needs_torch
def test_a_run_with_boltzmann_writes_a_loadable_checkpoint(registry, tmp_path):
    data = cfg.compose(
        None,
        {"learner": "neural-q", "selector": "boltzmann"},
        [*NEAR_GOAL, "world.max_steps=100", "learner.warmup=50"],
        episodes=2,
        out=str(tmp_path),
    )
    resolved = cfg.resolve(data, registry)
    result = execute(resolved, registry)
    assert result.summary["complete"] and "spl" in result.summary["evaluation"]
    checkpoint = records.load_checkpoint(result.run_dir / "checkpoint.npz")
    build(resolved, registry).learner.load_state_dict(checkpoint)


@needs_torch
@pytest.mark.slow
def test_learns_better_than_random(registry):
    comp = make(registry)
    rounds = train(comp, 20)
    assert sum(ep.stats.steps for ep in rounds) < 5000
    greedy = run_episode(comp, 21, learn=False, selector=comp.evaluation_selector)
    baseline = make(registry, selector="random")
    random_rounds = [run_episode(baseline, i, learn=False).stats for i in range(1, 21)]
    learned = sum(ep.stats.reached for ep in rounds[-10:]) / 10
    chance = sum(s.reached for s in random_rounds) / 20
    assert greedy.stats.reached
    assert learned >= chance + 0.5, (learned, chance)
    assert greedy.stats.steps < min(s.steps for s in random_rounds if not s.reached)
