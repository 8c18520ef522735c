"""Learning core `neural-q`: Q-learning with a neural network instead of the Q table.

Not the paper's learning core (an ablation of it). The target of eq. 7 is kept,
V + eta Q'(s', a'), but Q is a multilayer perceptron trained as a double DQN (V. Mnih et
al., "Human-level control through deep reinforcement learning", Nature 518, 2015; H. van
Hasselt et al., "Deep reinforcement learning with double Q-learning", AAAI 2016):

- input (`input`): the continuous percept of the Gymnasium env's observation (`opnav.gym`)
  over fixed scales -- every sonar range over the sensor's maximum range, the target
  distance over `distance_scale` (default: the arena's diagonal), sin and cos of the target
  bearing, so every feature lies in [0, 1] or [-1, 1] -- or the one-hot Table I state, which
  makes the network a (smoothed) Q table. Fixed scales rather than running statistics: the
  ranges are bounded by the sensor and the distance by the arena, and a saved network's
  input then means the same whatever its run happened to visit;
- experience replay: transitions go to a ring buffer of `buffer_size` (numpy arrays);
  every `update_every` steps, once `warmup` transitions are stored, one minibatch of
  `batch_size` is drawn uniformly;
- a target network, updated every `target_sync` gradient steps: a hard copy of the online
  network (`target_tau = 1`) or Polyak averaging (`target_tau < 1`);
- double Q (`double`, on by default): a' = argmax_a Q_online(s', a), valued by the target
  network (`td_target`); off, a' = argmax_a Q_target(s', a), as DQN; no future at the goal;
- Huber loss between Q(s, a) and the target, minimised by Adam at a constant
  `learning_rate`, the gradient clipped to the global norm `max_grad_norm`.

Exploration is the selector's (`epsilon-greedy` with its per-step geometric decay to a
floor), the reward the evaluator's V: the named configuration `neural-q`
(opnav/configs/neural-q.toml) picks them. n-step returns are not implemented: with the
`progress` signal every step is paid, and one-step targets already reach the goal below.

`update` returns |Q_{t+1}(s, a) - Q_t(s, a)| of the transition's own pair across the
gradient step, the quantity of Step 8's test; steps without a gradient step change nothing
and return 0. A network cannot forget a single state, so Step 4's deletion (`forget`)
leaves it unchanged.

`eta` defaults to 0.9, not the tabular cores' 0.14 (set `learner.eta = 0.14` to match them);
why, and what the named configuration reaches against its goal-blind control, is measured in
docs/paper-mapping.md ("neural-q").

torch is imported only when the core is built: listing components never imports it, and
without torch building fails with one line. Runs are deterministic on CPU for a seed: the
weights are initialised and the minibatches drawn from the core's own numpy stream (torch's
global generator is never used), and torch runs on `threads` threads (a process-wide
setting), with no operation whose CPU result depends on scheduling.
"""

from __future__ import annotations

import math
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import Field

from opnav.core.config import check_allocation
from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, LearnerContext, LearningCore
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Percept, Transition

if TYPE_CHECKING:
    import torch

MISSING_TORCH = "learner neural-q needs torch: pip install 'opnav[torch]'"


#: the widest hidden layer accepted: wider is no longer a Q network for 16 sonar beams, and
#: drawing its weights alone would take minutes.
MAX_WIDTH = 65_536


class NeuralQConfig(ComponentConfig):
    input: Literal["percept", "state"] = Field(
        "percept", description="network input: the normalised continuous percept, or the one-hot Table I state"
    )
    hidden: tuple[Annotated[int, Field(ge=1, le=MAX_WIDTH)], ...] = Field(
        (64, 64), description=f"widths of the hidden layers (ReLU), each at most {MAX_WIDTH}; () is a linear Q"
    )
    eta: float = Field(0.9, ge=0, lt=1, description="discount factor, as eq. 7's eta")
    learning_rate: float = Field(1e-3, gt=0, description="Adam step size")
    batch_size: int = Field(32, ge=1, description="transitions per minibatch")
    buffer_size: int = Field(20_000, ge=1, description="replay buffer capacity in transitions (oldest overwritten)")
    warmup: int = Field(500, ge=1, description="transitions stored before the first gradient step")
    update_every: int = Field(1, ge=1, description="environment steps per gradient step")
    target_sync: int = Field(250, ge=1, description="gradient steps between updates of the target network")
    target_tau: float = Field(
        1.0, gt=0, le=1, description="each target update moves it this far to the online network (1: a hard copy)"
    )
    double: bool = Field(True, description="double Q: the online network picks a', the target network values it")
    max_grad_norm: float = Field(
        10.0, ge=0, description="the gradient is scaled down to this global L2 norm before each step (0: no clip)"
    )
    huber_delta: float = Field(1.0, gt=0, description="Huber loss: quadratic below this |TD error|, linear above")
    distance_scale: float | None = Field(
        None, gt=0, description="m; the target distance is divided by it (default: the arena's diagonal)"
    )
    threads: int = Field(1, ge=1, description="torch CPU threads (process-wide; 1 is deterministic and fastest here)")


def require_torch() -> Any:
    """The torch module, or a one-line ConfigError when it is not installed."""
    try:
        import torch
    except ImportError:
        raise ConfigError(MISSING_TORCH) from None
    return torch


class PerceptInput:
    """Percept -> (ranges / max_range, d_tar / distance_scale, sin theta, cos theta)."""

    def __init__(self, n_ranges: int, max_range: float, distance_scale: float) -> None:
        self.width = self.row_width = n_ranges + 3
        self.max_range, self.distance_scale = max_range, distance_scale

    def row(self, state: int, percept: Percept) -> np.ndarray:
        out = np.empty(self.width, dtype=np.float32)
        out[:-3] = np.asarray(percept.ranges) / self.max_range
        theta = percept.target_bearing
        out[-3:] = (percept.target_distance / self.distance_scale, math.sin(theta), math.cos(theta))
        return out

    def tensor(self, torch: Any, rows: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(rows)

    def image(self, beams: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The row of the mirrored percept (`opnav.plugins.mirror`) is `row[index] * sign`: each
        range read from its mirror beam (`beams`, `beam_image`), the bearing's sine negated."""
        index = np.concatenate([beams, np.arange(len(beams), self.width)])
        sign = np.ones(self.width, dtype=np.float32)
        sign[-2] = -1.0
        return index, sign


class StateInput:
    """State index -> one-hot vector; the buffer keeps the index, not the vector."""

    row_width = 1

    def __init__(self, n_states: int) -> None:
        # The buffer is float32, which holds every integer below 2^24 exactly.
        if n_states > 2**24:
            raise ConfigError(
                f"learner neural-q with input = 'state': {n_states} states is more than one-hot input supports (2^24)"
            )
        self.width = n_states

    def row(self, state: int, percept: Percept) -> np.ndarray:
        return np.array([state], dtype=np.float32)

    def tensor(self, torch: Any, rows: np.ndarray) -> torch.Tensor:
        index = torch.from_numpy(rows[:, 0].astype(np.int64))
        return torch.nn.functional.one_hot(index, self.width).to(torch.float32)


def check_sizes(config: NeuralQConfig, width: int, row_width: int, n_actions: int) -> None:
    """Refuse a buffer or a network larger than this machine's memory, naming the option,
    before anything is allocated."""
    check_allocation("learner.buffer_size", config.buffer_size, config.buffer_size * (8 * row_width + 16))
    widths = (width, *config.hidden, n_actions)
    params = sum(a * b + b for a, b in pairwise(widths))
    # online + target + gradients + Adam's two moments, float32; and one batch of activations.
    need = 4 * (5 * params + config.batch_size * sum(widths))
    check_allocation("learner.hidden", list(config.hidden), need)


def td_target(
    torch: Any,
    value: np.ndarray,
    done: np.ndarray,
    eta: float,
    q_next_target: torch.Tensor,
    q_next_online: torch.Tensor | None = None,
) -> torch.Tensor:
    """Eq. 7's target V + eta Q'(s', a'), with no future at the goal (`done`).

    With the online network's values of s' (double Q: H. van Hasselt, A. Guez and D. Silver,
    "Deep reinforcement learning with double Q-learning", AAAI 2016) a' = argmax_a
    Q_online(s', a), valued by the target network; without them a' = argmax_a Q_target(s', a),
    as DQN, whose max over its own noisy estimates biases the target upwards.
    """
    if q_next_online is None:
        best = q_next_target.amax(dim=1)
    else:
        best = q_next_target.gather(1, q_next_online.argmax(dim=1, keepdim=True))[:, 0]
    discount = torch.from_numpy(eta * (1.0 - done))
    return torch.addcmul(torch.from_numpy(value), discount, best)


class ReplayBuffer:
    """A ring buffer of transitions in preallocated numpy arrays."""

    def __init__(self, capacity: int, row_width: int) -> None:
        self.obs = np.zeros((capacity, row_width), dtype=np.float32)
        self.next_obs = np.zeros((capacity, row_width), dtype=np.float32)
        self.action = np.zeros(capacity, dtype=np.int64)
        self.value = np.zeros(capacity, dtype=np.float32)
        self.done = np.zeros(capacity, dtype=np.float32)
        self.capacity, self.size, self.head = capacity, 0, 0

    def add(self, obs: np.ndarray, action: int, value: float, next_obs: np.ndarray, done: bool) -> None:
        i = self.head
        self.obs[i], self.action[i], self.value[i], self.next_obs[i], self.done[i] = obs, action, value, next_obs, done
        self.head = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
        i = rng.integers(self.size, size=n)
        return self.obs[i], self.action[i], self.value[i], self.next_obs[i], self.done[i]


class NeuralQ(LearningCore):
    """An MLP Q(s, .) with replay, a target network, Huber loss and Adam (module doc)."""

    def __init__(
        self, config: NeuralQConfig, encoder: PerceptInput | StateInput, n_actions: int, rng: np.random.Generator
    ) -> None:
        check_sizes(config, encoder.width, encoder.row_width, n_actions)
        torch = self.torch = require_torch()
        torch.set_num_threads(config.threads)
        self.c, self.encoder, self.rng = config, encoder, rng
        # Plain (weight, bias) tensors rather than nn.Modules: at this size the modules' call
        # overhead is a sizeable part of an update.
        self.online = self._init_layers((encoder.width, *config.hidden, n_actions))
        self.target = [(w.detach().clone(), b.detach().clone()) for w, b in self.online]
        # fused: one kernel for every parameter, the cheapest Adam step on CPU for a network this small.
        self.parameters = [p for layer in self.online for p in layer]
        self.optimizer = torch.optim.Adam(self.parameters, lr=config.learning_rate, fused=True)
        self.buffer = ReplayBuffer(config.buffer_size, encoder.row_width)
        self.steps = self.updates = 0

    def _init_layers(self, widths: tuple[int, ...]) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """torch's default Linear initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights
        and biases, drawn from the core's own numpy stream."""
        layers = []
        for fan_in, fan_out in pairwise(widths):
            bound = 1.0 / math.sqrt(fan_in)
            w, b = (
                self.torch.from_numpy(self.rng.uniform(-bound, bound, size=shape).astype(np.float32)).requires_grad_()
                for shape in ((fan_out, fan_in), (fan_out,))
            )
            layers.append((w, b))
        return layers

    def _q(self, layers: list[tuple[torch.Tensor, torch.Tensor]], rows: np.ndarray) -> torch.Tensor:
        """Q(rows, .): ReLU between the layers, linear output."""
        linear = self.torch.nn.functional.linear
        x = self.encoder.tensor(self.torch, rows)
        for w, b in layers[:-1]:
            x = linear(x, w, b).relu()
        return linear(x, *layers[-1])

    def _tensors(self) -> dict[str, torch.Tensor]:
        """Every weight by its checkpoint name: `online.0.weight`, ..., `target.2.bias`."""
        return {
            f"{name}.{i}.{kind}": tensor
            for name, layers in (("online", self.online), ("target", self.target))
            for i, layer in enumerate(layers)
            for kind, tensor in zip(("weight", "bias"), layer, strict=True)
        }

    def values(self, state: int, percept: Percept) -> np.ndarray:
        with self.torch.no_grad():
            q = self._q(self.online, self.encoder.row(state, percept)[None])
        return q[0].numpy().astype(float)

    def sync_target(self) -> None:
        """theta' <- tau theta + (1 - tau) theta' (Polyak averaging; tau = 1 copies)."""
        tau = self.c.target_tau
        with self.torch.no_grad():
            for (tw, tb), (w, b) in zip(self.target, self.online, strict=True):
                for target, online in ((tw, w), (tb, b)):
                    if tau == 1.0:
                        target.copy_(online)
                    else:
                        target.lerp_(online, tau)

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        t, c, torch = transition, self.c, self.torch
        row = self.encoder.row(t.state, t.percept)[None]
        self.buffer.add(row[0], t.action, t.value, self.encoder.row(t.next_state, t.next_percept), t.done)
        self.steps += 1
        if self.buffer.size < max(c.warmup, c.batch_size) or self.steps % c.update_every:
            return 0.0
        obs, action, value, next_obs, done = self.buffer.sample(self.rng, c.batch_size)
        # One forward pass of the online network gives Q(s, .) of the minibatch, then of the
        # transition's own row (Q_t(s, a), for the return value, left out of the loss so the
        # minibatch stays uniform), then, for double Q, Q_online(s', .).
        n = c.batch_size
        q = self._q(self.online, np.concatenate([obs, row, next_obs] if c.double else [obs, row]))
        with torch.no_grad():
            online_next = q[n + 1 :].detach() if c.double else None
            target = td_target(torch, value, done, c.eta, self._q(self.target, next_obs), online_next)
        actions = torch.from_numpy(np.append(action, t.action))[:, None]
        chosen = q[: n + 1].gather(1, actions)[:, 0]
        before = float(chosen[-1].detach())
        loss = torch.nn.functional.huber_loss(chosen[:-1], target, delta=c.huber_delta)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if c.max_grad_norm:
            torch.nn.utils.clip_grad_norm_(self.parameters, c.max_grad_norm, foreach=True)
        self.optimizer.step()
        self.updates += 1
        if self.updates % c.target_sync == 0:
            self.sync_target()
        with torch.no_grad():
            after = float(self._q(self.online, row)[0, t.action])
        return abs(after - before)

    def state_dict(self) -> dict[str, np.ndarray]:
        """The online and target weights as plain float32 arrays (`online.0.weight`, `target.0.bias`, ...)."""
        return {key: tensor.detach().numpy().copy() for key, tensor in self._tensors().items()}

    def save_torch(self, path: str | Path) -> None:
        """The same weights as a torch state dict file, for torch tools outside opnav."""
        self.torch.save({key: t.detach().clone() for key, t in self._tensors().items()}, str(path))

    def load_torch(self, path: str | Path) -> None:
        """Load a `save_torch` file with `weights_only=True`: tensors only, nothing unpickled."""
        state = self.torch.load(str(path), weights_only=True)
        self.load_state_dict({key: t.numpy() for key, t in state.items()})

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        tensors = self._tensors()
        if set(state) != set(tensors):
            missing, extra = sorted(set(tensors) - set(state)), sorted(set(state) - set(tensors))
            raise ValueError(f"neural-q checkpoint: missing {missing or 'nothing'}, unexpected {extra or 'nothing'}")
        for key, value in state.items():
            if np.asarray(value).dtype.kind != "f" or not np.isfinite(value).all():
                raise ValueError(f"neural-q checkpoint: {key} must hold finite floating-point values")
            if np.shape(value) != tuple(tensors[key].shape):
                raise ValueError(
                    f"neural-q checkpoint: {key} has shape {np.shape(value)}, expected {tuple(tensors[key].shape)}"
                )
        with self.torch.no_grad():
            for key, tensor in tensors.items():
                tensor.copy_(self.torch.from_numpy(np.asarray(state[key], dtype=np.float32)))


def build_neural_q(config: NeuralQConfig, context: LearnerContext) -> NeuralQ:
    """Build the core; the percept input is sized by the sensor's beams and the world's bounds."""
    require_torch()
    if config.input == "state":
        encoder: PerceptInput | StateInput = StateInput(context.n_states)
    else:
        world, sensor = context.world, context.sensor
        n_ranges = len(sensor.angles)
        x0, y0, x1, y1 = world.bounds
        scale = config.distance_scale or math.hypot(x1 - x0, y1 - y0)
        encoder = PerceptInput(n_ranges, sensor.max_range, scale)
    return NeuralQ(config, encoder, context.n_actions, context.rng)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="neural-q",
            factory=build_neural_q,
            config=NeuralQConfig,
            summary="eq. 7's target with an MLP Q (torch): replay buffer, target network, Huber loss, Adam",
        )
    ]
