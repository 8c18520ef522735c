"""Learning core `actor-critic`: a policy and a value network trained by proximal policy optimisation.

Not the paper's learning core (an ablation of it). Eq. 7's V is the reward; `values(s,
percept)` are the policy's logits, so the `sample` selector (eq. 9 at T = 1, not annealed)
or `boltzmann` with t0 = 1 draws the policy's own action, and `greedy` deploys its mode.
Trained as PPO (J. Schulman et al., "Proximal policy optimization algorithms",
arXiv:1707.06347, 2017):

- generalized advantage estimation (J. Schulman et al., "High-dimensional continuous control
  using generalized advantage estimation", ICLR 2016, eq. 16):
  delta_t = V_t + eta v(s_t+1) - v(s_t), A_t = delta_t + eta lambda A_t+1 along each robot's
  trajectory, with no future at the goal and none carried across a new episode or the
  rollout's end (where v(s_t+1) bootstraps);
- the clipped surrogate objective (PPO eq. 7), a squared value loss and an entropy bonus,
  `epochs` passes of `minibatches` each over every rollout, Adam, the gradient clipped to
  a global norm;
- options: advantages normalised per minibatch, observations normalised by their running mean
  and variance, rewards divided by the running standard deviation of the discounted return;
  `mirror`, a policy and value that are left-right symmetric by construction: each output the
  mean of the network's for the percept and of its mirror image's (`opnav.plugins.mirror`);
- input: the percept as `neural-q` reads it (sonar ranges over the sensor's range, target
  distance over `distance_scale`, sin and cos of the bearing), and as memory the last
  `frames` of them side by side (oldest first, the episode's first repeated before it).

Rollouts are per robot: each robot (`Lane`) keeps its own trajectory and its own frames, so
the batched form serves the robots of one learner (`procedure.robots`, always in lockstep)
and the seeds of lockstep alike; a rollout trains once the robots hold `rollout_steps`
transitions each on average.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
from collections import deque
from collections.abc import Sequence
from itertools import pairwise
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import Field

from opnav.core.batched import BatchedLearner, BatchedSelector, Percepts, Transitions
from opnav.core.config import check_allocation
from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, LearnerContext, LearningCore
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Percept, Transition
from opnav.plugins.drive import moves_of
from opnav.plugins.mirror import action_image, beam_image
from opnav.plugins.neural_q import MAX_WIDTH, PerceptInput

if TYPE_CHECKING:
    import torch

MISSING_TORCH = "learner actor-critic needs torch: pip install 'opnav[torch]'"

#: the lane of the scalar methods; the batched form's lanes are the robots' ids (>= 0).
SCALAR = -1


class ActorCriticConfig(ComponentConfig):
    hidden: tuple[Annotated[int, Field(ge=1, le=MAX_WIDTH)], ...] = Field(
        (64, 64),
        description=f"widths of the hidden layers (tanh) of the policy and of the value network, each <= {MAX_WIDTH}",
    )
    eta: float = Field(0.99, ge=0, lt=1, description="discount factor, as eq. 7's eta")
    gae_lambda: float = Field(0.95, ge=0, le=1, description="GAE's lambda: 0 is one-step TD, 1 the Monte Carlo return")
    rollout_steps: int = Field(256, ge=1, description="transitions per robot collected before each training phase")
    epochs: int = Field(4, ge=1, description="passes over each rollout")
    minibatches: int = Field(4, ge=1, description="minibatches per pass (the rollout split evenly)")
    learning_rate: float = Field(3e-4, gt=0, description="Adam step size")
    clip: float = Field(0.2, gt=0, lt=1, description="the surrogate's ratio is clipped to [1 - clip, 1 + clip]")
    value_coef: float = Field(0.5, ge=0, description="weight of the squared value loss")
    entropy_coef: float = Field(0.01, ge=0, description="weight of the entropy bonus")
    max_grad_norm: float = Field(0.5, ge=0, description="global L2 norm the gradient is clipped to (0: no clip)")
    normalize_advantages: bool = Field(True, description="advantages to zero mean and unit variance per minibatch")
    normalize_observations: bool = Field(False, description="inputs over their running mean and standard deviation")
    scale_rewards: bool = Field(
        False, description="rewards over the running standard deviation of the discounted return"
    )
    frames: int = Field(1, ge=1, le=64, description="memory: the last `frames` percepts side by side (1: reactive)")
    distance_scale: float | None = Field(
        None, gt=0, description="m; the target distance is divided by it (default: the arena's diagonal)"
    )
    threads: int = Field(1, ge=1, description="torch CPU threads (process-wide; 1 is deterministic and fastest here)")
    mirror: bool = Field(
        False,
        description="a left-right symmetric policy and value: each the mean over the percept and its mirror "
        "image (opnav.plugins.mirror); needs a symmetric ring and action set",
    )


def require_torch() -> Any:
    """The torch module, imported on first use; a one-line ConfigError where it is missing."""
    if importlib.util.find_spec("torch") is None:
        raise ConfigError(MISSING_TORCH)
    return importlib.import_module("torch")


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    done: np.ndarray,
    cut: np.ndarray,
    eta: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalized advantages and their returns A + v (GAE eq. 16), backwards along a trajectory.

    `done`: the goal, no future; `cut`: the trajectory ends after this transition (a new
    episode or the rollout's end), so its advantage stops there but v(s_t+1) still counts.
    """
    n = len(rewards)
    advantages = np.zeros(n, dtype=np.float64)
    carry = 0.0
    for i in range(n - 1, -1, -1):
        alive = 0.0 if done[i] else 1.0
        delta = rewards[i] + eta * alive * next_values[i] - values[i]
        carry = delta + (0.0 if cut[i] else eta * lam * alive * carry)
        advantages[i] = carry
    return advantages, advantages + values


def clipped_surrogate(
    torch: Any, logp: torch.Tensor, logp_old: torch.Tensor, advantages: torch.Tensor, clip: float
) -> torch.Tensor:
    """PPO's eq. 7 as a loss: -E[min(r A, clip(r, 1 - eps, 1 + eps) A)], r = pi / pi_old."""
    ratio = (logp - logp_old).exp()
    return torch.max(-advantages * ratio, -advantages * ratio.clamp(1.0 - clip, 1.0 + clip)).mean()


class RunningMoments:
    """Mean and variance of everything seen, merged batch by batch (Chan et al.'s parallel update)."""

    def __init__(self, width: int) -> None:
        self.mean, self.var, self.count = np.zeros(width), np.ones(width), np.array([1e-4])

    def update(self, x: np.ndarray) -> None:
        n = len(x)
        mean, var = x.mean(axis=0), x.var(axis=0)
        total = self.count[0] + n
        delta = mean - self.mean
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count[0] + var * n + delta**2 * self.count[0] * n / total) / total
        self.count = np.array([total])

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}.mean": self.mean, f"{prefix}.var": self.var, f"{prefix}.count": self.count}


class Lane:
    """One robot: its frames (memory) and its part of the rollout."""

    def __init__(self, frames: int) -> None:
        self.frames: deque[np.ndarray] = deque(maxlen=frames - 1)
        self.current: np.ndarray | None = None  # the percept now seen
        self.expect: np.ndarray | None = None  # the next percept of the last stored transition
        self.rollout: list[tuple[np.ndarray, int, float, np.ndarray, bool]] = []
        self.cut: list[bool] = []
        self.ret = 0.0  # the discounted return so far, for reward scaling

    def see(self, row: np.ndarray) -> None:
        """The robot's percept now: a new one pushes the last into the frames; one that does
        not continue the stored transition starts a new episode."""
        if self.current is None or np.array_equal(row, self.current):
            self.current = row
            return
        if self.expect is not None and not np.array_equal(row, self.expect):
            self.begin()
        else:
            self.frames.append(self.current)
        # a transition tells only the percept right after it: without learning nothing is expected
        self.current, self.expect = row, None

    def begin(self) -> None:
        """A new episode: no frames, and the stored trajectory ends."""
        self.frames.clear()
        self.current = self.expect = None
        if self.cut:
            self.cut[-1] = True

    def stack(self, row: np.ndarray, after: np.ndarray | None = None) -> np.ndarray:
        """The input for `row` seen now (or for `after`, the percept that follows it)."""
        history = [*self.frames, row] if after is None else [*self.frames, row, after]
        history = history[-(self.frames.maxlen or 0) - 1 :]
        pad = [history[0]] * (self.frames.maxlen - len(history) + 1) if self.frames.maxlen else []
        return np.concatenate([*pad, *history])


class ActorCritic(LearningCore):
    """A policy network (logits) and a value network, trained by PPO per rollout (module doc)."""

    robot_memory = True  # each robot its lane (`BatchedActorCritic.begin_episode`)

    def __init__(
        self,
        config: ActorCriticConfig,
        encoder: PerceptInput,
        n_actions: int,
        rng: np.random.Generator,
        image: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """`image` (with `mirror`): the mirror beam of each beam and the mirror action of each
        action (`opnav.plugins.mirror`)."""
        torch = self.torch = require_torch()
        torch.set_num_threads(config.threads)
        self.c, self.encoder, self.rng, self.n_actions = config, encoder, rng, n_actions
        self.width = encoder.width * config.frames
        widths = (self.width, *config.hidden)
        params = sum(a * b + b for a, b in pairwise((*widths, n_actions + 1)))
        # both networks, their gradients and Adam's two moments, float32
        check_allocation("learner.hidden", list(config.hidden), 4 * 4 * 2 * params)
        # CleanRL's initialisation: orthogonal weights, gain sqrt 2 inside, 0.01 on the logits, 1 on v.
        self.actor = self._init_layers((*widths, n_actions), 0.01)
        self.critic = self._init_layers((*widths, 1), 1.0)
        self.parameters = [p for layer in (*self.actor, *self.critic) for p in layer]
        self.optimizer = torch.optim.Adam(self.parameters, lr=config.learning_rate, eps=1e-5)
        self.obs_moments, self.return_moments = RunningMoments(encoder.width), RunningMoments(1)
        self.lanes: dict[int, Lane] = {}
        self.updates = 0
        self.mirror: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # input index, sign; action index
        if image is not None:
            index, sign = encoder.image(image[0])
            frames = range(config.frames)
            self.mirror = (
                np.concatenate([index + f * encoder.width for f in frames]),
                np.tile(sign, config.frames),
                image[1],
            )

    def _init_layers(self, widths: tuple[int, ...], last_gain: float) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Orthogonal weights (A. Saxe et al., ICLR 2014) from the core's numpy stream, zero biases."""
        layers = []
        for i, (fan_in, fan_out) in enumerate(pairwise(widths)):
            gain = last_gain if i == len(widths) - 2 else math.sqrt(2.0)
            q, r = np.linalg.qr(self.rng.normal(size=(max(fan_in, fan_out), min(fan_in, fan_out))))
            q = q * np.sign(np.diag(r))
            w = (q if fan_out >= fan_in else q.T)[:fan_out, :fan_in] * gain
            layers.append(
                (
                    self.torch.from_numpy(w.astype(np.float32)).requires_grad_(),
                    self.torch.zeros(fan_out, requires_grad=True),
                )
            )
        return layers

    def _forward(self, layers: list[tuple[torch.Tensor, torch.Tensor]], obs: np.ndarray) -> torch.Tensor:
        """The network's outputs for `obs`; with `mirror`, the mean of them and of the mirrored
        outputs (the logits of each action's mirror action) for the mirrored inputs."""
        if self.mirror is None:
            return self._mlp(layers, self._normalised(obs))
        index, sign, actions = self.mirror
        both = self._mlp(layers, self._normalised(np.concatenate([obs, obs[:, index] * sign])))
        own, image = both[: len(obs)], both[len(obs) :]
        return 0.5 * (own + (image[:, actions] if image.shape[1] > 1 else image))

    def _mlp(self, layers: list[tuple[torch.Tensor, torch.Tensor]], x: np.ndarray) -> torch.Tensor:
        linear = self.torch.nn.functional.linear
        out = self.torch.from_numpy(x)
        for w, b in layers[:-1]:
            out = linear(out, w, b).tanh()
        return linear(out, *layers[-1])

    def _normalised(self, obs: np.ndarray) -> np.ndarray:
        if not self.c.normalize_observations:
            return obs
        m = self.obs_moments
        mean, std = np.tile(m.mean, self.c.frames), np.tile(np.sqrt(m.var + 1e-8), self.c.frames)
        return np.clip((obs - mean) / std, -10.0, 10.0).astype(np.float32)

    def lane(self, key: int) -> Lane:
        if key not in self.lanes:
            self.lanes[key] = Lane(self.c.frames)
        return self.lanes[key]

    def begin_episode(self) -> None:
        self.lane(SCALAR).begin()

    def act(self, keys: Sequence[int], rows: Sequence[np.ndarray]) -> np.ndarray:
        """The logits of each lane's input for its percept row now."""
        obs = []
        for key, row in zip(keys, rows, strict=True):
            lane = self.lane(key)
            lane.see(row)
            obs.append(lane.stack(row))
        with self.torch.no_grad():
            return self._forward(self.actor, np.stack(obs)).numpy().astype(float)

    def values(self, state: int, percept: Percept) -> np.ndarray:
        return self.act([SCALAR], [self.encoder.row(state, percept)])[0]

    def values_of(self, states: Sequence[int], percepts: Sequence[Percept | None]) -> np.ndarray:
        """The tendency cell's view, leaving every robot's frames as they are: the logits of each
        percept alone (its frames all that percept); a state without its percept (lockstep
        keeps none) has none to give, so its row is 0, the uniform policy."""
        out = np.zeros((len(states), self.n_actions))
        known = [i for i, p in enumerate(percepts) if p is not None]
        if known:
            rows = [np.tile(self.encoder.row(states[i], percepts[i]), self.c.frames) for i in known]
            with self.torch.no_grad():
                out[known] = self._forward(self.actor, np.stack(rows)).numpy()
        return out

    def store(
        self,
        keys: Sequence[int],
        rows: Sequence[np.ndarray],
        actions: Sequence[int],
        rewards: Sequence[float],
        next_rows: Sequence[np.ndarray],
        done: Sequence[bool],
    ) -> np.ndarray:
        """Each lane's transition stored; a full rollout trains. Each |d logit| of the action taken."""
        for key, row, a, r, after, d in zip(keys, rows, actions, rewards, next_rows, done, strict=True):
            lane = self.lane(key)
            lane.see(row)
            lane.rollout.append((lane.stack(row), int(a), float(r), lane.stack(row, after), bool(d)))
            lane.cut.append(bool(d))
            lane.expect = after
        stored = [lane for lane in self.lanes.values() if lane.rollout]
        if sum(len(lane.rollout) for lane in stored) < self.c.rollout_steps * len(stored):
            return np.zeros(len(keys))
        obs = np.stack([self.lane(k).rollout[-1][0] for k in keys])
        taken = self.torch.from_numpy(np.asarray(actions, dtype=np.int64))[:, None]
        with self.torch.no_grad():
            before = self._forward(self.actor, obs).gather(1, taken)[:, 0]
        self.train(stored)
        with self.torch.no_grad():
            after_ = self._forward(self.actor, obs).gather(1, taken)[:, 0]
        return (after_ - before).abs().numpy().astype(float)

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        t, row = transition, self.encoder.row
        return float(
            self.store(
                [SCALAR],
                [row(t.state, t.percept)],
                [t.action],
                [t.value],
                [row(t.next_state, t.next_percept)],
                [t.done],
            )[0]
        )

    def _scaled(self, lanes: list[Lane]) -> np.ndarray:
        """The rollout's rewards, over the running deviation of the discounted return when asked."""
        rewards = np.array([tr[2] for lane in lanes for tr in lane.rollout])
        if not self.c.scale_rewards:
            return rewards
        returns = []
        for lane in lanes:
            for (_, _, r, _, done), cut in zip(lane.rollout, lane.cut, strict=True):
                lane.ret = lane.ret * self.c.eta + r
                returns.append(lane.ret)
                if done or cut:
                    lane.ret = 0.0
        self.return_moments.update(np.array(returns)[:, None])
        return rewards / math.sqrt(self.return_moments.var[0] + 1e-8)

    def train(self, lanes: list[Lane]) -> None:
        """PPO on the rollout of `lanes`: advantages per lane, then epochs of minibatches."""
        torch, c = self.torch, self.c
        rewards = self._scaled(lanes)  # before the rollout's end is cut: the return runs on across it
        for lane in lanes:
            lane.cut[-1] = True  # the rollout's end: later transitions bootstrap from v
        obs = np.stack([tr[0] for lane in lanes for tr in lane.rollout])
        next_obs = np.stack([tr[3] for lane in lanes for tr in lane.rollout])
        actions = torch.from_numpy(np.array([tr[1] for lane in lanes for tr in lane.rollout], dtype=np.int64))
        done = np.array([tr[4] for lane in lanes for tr in lane.rollout])
        cut = np.array([x for lane in lanes for x in lane.cut])
        with torch.no_grad():
            v = self._forward(self.critic, obs)[:, 0].numpy().astype(float)
            v_next = self._forward(self.critic, next_obs)[:, 0].numpy().astype(float)
            logp_old = self._forward(self.actor, obs).log_softmax(1).gather(1, actions[:, None])[:, 0]
        adv, ret = gae(rewards, v, v_next, done, cut, c.eta, c.gae_lambda)
        adv_t, ret_t = torch.from_numpy(adv.astype(np.float32)), torch.from_numpy(ret.astype(np.float32))
        for _ in range(c.epochs):
            for idx in np.array_split(self.rng.permutation(len(obs)), min(c.minibatches, len(obs))):
                self._step(obs[idx], actions[idx], logp_old[idx], adv_t[idx], ret_t[idx])
        if c.normalize_observations:
            self.obs_moments.update(obs[:, -self.encoder.width :].astype(float))
        for lane in lanes:
            lane.rollout, lane.cut = [], []

    def _step(
        self, obs: np.ndarray, actions: torch.Tensor, logp_old: torch.Tensor, adv: torch.Tensor, ret: torch.Tensor
    ) -> None:
        """One Adam step on a minibatch of PPO's eq. 9 as a loss: the clipped surrogate, plus
        `value_coef` times the squared error of v against the GAE return, less `entropy_coef`
        times the policy's entropy."""
        c, torch = self.c, self.torch
        logp_all = self._forward(self.actor, obs).log_softmax(1)
        logp = logp_all.gather(1, actions[:, None])[:, 0]
        entropy = -(logp_all.exp() * logp_all).sum(1).mean()
        if c.normalize_advantages and len(adv) > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        value_loss = 0.5 * (self._forward(self.critic, obs)[:, 0] - ret).pow(2).mean()
        loss = (
            clipped_surrogate(torch, logp, logp_old, adv, c.clip) - c.entropy_coef * entropy + c.value_coef * value_loss
        )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if c.max_grad_norm:
            torch.nn.utils.clip_grad_norm_(self.parameters, c.max_grad_norm)
        self.optimizer.step()
        self.updates += 1

    def _tensors(self) -> dict[str, torch.Tensor]:
        """Every weight by its checkpoint name: `actor.0.weight`, ..., `critic.2.bias`."""
        out = {}
        for name, layers in (("actor", self.actor), ("critic", self.critic)):
            for i, (w, b) in enumerate(layers):
                out[f"{name}.{i}.weight"], out[f"{name}.{i}.bias"] = w, b
        return out

    def state_dict(self) -> dict[str, np.ndarray]:
        """Both networks' weights (`actor.0.weight`, ...) and the running moments (`obs.mean`, ...)."""
        weights = {key: t.detach().numpy().copy() for key, t in self._tensors().items()}
        return {**weights, **self.obs_moments.arrays("obs"), **self.return_moments.arrays("return")}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        want = self.state_dict()
        if set(state) != set(want):
            missing, extra = sorted(set(want) - set(state)), sorted(set(state) - set(want))
            raise ValueError(
                f"actor-critic checkpoint: missing {missing or 'nothing'}, unexpected {extra or 'nothing'}"
            )
        for key, value in state.items():
            if np.asarray(value).dtype.kind != "f" or not np.isfinite(value).all():
                raise ValueError(f"actor-critic checkpoint: {key} must hold finite floating-point values")
            if np.shape(value) != want[key].shape:
                raise ValueError(
                    f"actor-critic checkpoint: {key} has shape {np.shape(value)}, expected {want[key].shape}"
                )
        with self.torch.no_grad():
            for key, tensor in self._tensors().items():
                tensor.copy_(self.torch.from_numpy(np.asarray(state[key], dtype=np.float32)))
        for prefix, moments in (("obs", self.obs_moments), ("return", self.return_moments)):
            moments.mean, moments.var, moments.count = (
                np.array(state[f"{prefix}.{k}"], dtype=float) for k in ("mean", "var", "count")
            )

    @classmethod
    def batched(cls, members: Sequence[ActorCritic]) -> BatchedActorCritic:
        return BatchedActorCritic(members)


class BatchedActorCritic(BatchedLearner):
    """`ActorCritic` for many robots: each robot is its own lane (its id) of its member, and
    the robots that share one member are passed through its networks together."""

    exact = True

    def begin_episode(self, ids: np.ndarray) -> None:
        """Each robot's lane begins: its frames forgotten, its trajectory cut."""
        for k in ids.tolist():
            self.members[k].lane(k).begin()

    def _groups(self, ids: np.ndarray) -> dict[int, list[int]]:
        """Row indices of `ids` by member (one group per learner)."""
        groups: dict[int, list[int]] = {}
        for i, k in enumerate(ids.tolist()):
            groups.setdefault(id(self.members[k]), []).append(i)
        return groups

    def _rows(self, ids: np.ndarray, states: np.ndarray, percepts: Percepts) -> list[np.ndarray]:
        # each robot's row by the scalar encoder itself: one formula for both paths.
        encoder = self.members[0].encoder
        p = percepts
        fields = (p.left, p.front, p.right, p.target_distance, p.target_bearing, p.ranges)
        columns = zip(*(f.tolist() for f in fields), strict=True)
        return [
            encoder.row(int(s), Percept(*c[:5], tuple(c[5]))) for s, c in zip(states.tolist(), columns, strict=True)
        ]

    def values(self, ids: np.ndarray, states: np.ndarray, percepts: Percepts) -> np.ndarray:
        rows = self._rows(ids, states, percepts)
        out = np.empty((len(ids), self.members[0].n_actions))
        for group in self._groups(ids).values():
            member = self.members[ids[group[0]]]
            out[group] = member.act([int(ids[i]) for i in group], [rows[i] for i in group])
        return out

    def update(self, ids: np.ndarray, t: Transitions, selector: BatchedSelector) -> np.ndarray:
        rows, next_rows = self._rows(ids, t.state, t.percept), self._rows(ids, t.next_state, t.next_percept)
        out = np.empty(len(ids))
        for group in self._groups(ids).values():
            member = self.members[ids[group[0]]]
            out[group] = member.store(
                [int(ids[i]) for i in group],
                [rows[i] for i in group],
                t.action[group].tolist(),
                t.value[group].tolist(),
                [next_rows[i] for i in group],
                t.done[group].tolist(),
            )
        return out


def build_actor_critic(config: ActorCriticConfig, context: LearnerContext) -> ActorCritic:
    """Build the core on neural-q's percept input: the sensor's beams, distances over the
    arena's diagonal unless `distance_scale` is given."""
    require_torch()
    x0, y0, x1, y1 = context.world.bounds
    diagonal = math.hypot(x1 - x0, y1 - y0)
    ranges = (len(context.sensor.angles), context.sensor.max_range)
    image = None
    if config.mirror:
        option = "learner.mirror"
        image = beam_image(context.sensor.angles, option), action_image(moves_of(context.world), option)
    encoder = PerceptInput(*ranges, config.distance_scale or diagonal)
    return ActorCritic(config, encoder, context.n_actions, context.rng, image)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="actor-critic",
            factory=build_actor_critic,
            config=ActorCriticConfig,
            selector="sample",
            summary="not the paper's: PPO (torch), values are the policy's logits; GAE, clipped objective, memory",
        )
    ]
