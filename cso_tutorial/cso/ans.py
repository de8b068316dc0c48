"""Active Neural SLAM's global policy (registry name ``ans``).

Active Neural SLAM (ANS) is Chaplot et al., "Learning to Explore using Active Neural SLAM", ICLR
2020 (code: github.com/devendrachaplot/Neural-SLAM). Its global policy is a CNN over the map
that outputs a long-term goal *point*: a diagonal Gaussian over two numbers (a learned mean and a
learned, state-independent log standard deviation), squashed by a sigmoid to ``[0, 1]^2`` of the
map; PPO trains it on the explored-area reward, 0.02 per m^2 of new map. Here:

- **input**: the channels of ``obs["map"]`` that ANS's map has, in ANS's order of meaning:
  obstacle, robot position, trajectory (past positions), explored (:data:`ANS_CHANNELS`; not the
  frontier channel, which ANS does not have, and never the ground-truth ``explorable`` channel,
  which only a critic may read);
- **actor** (:class:`AnsActor`, ANS's ``Global_Policy``): max-pool 2, then 3 x 3 convolutions
  32, 64, 128 with a max-pool 2 after each, 64, 32, flatten, linear 256, 256 (ReLU), and a linear
  mean head; a learned log-std (ANS's ``DiagGaussian``, starting at 0);
- **action**: the Gaussian sample ``z`` (pre-sigmoid, what PPO's log-probability is over, and
  what the rollouts store as the action); the goal point is ``sigmoid(z)`` in ``[0, 1]^2`` of the
  map observation's extent (``goal[0]`` along x, the map's columns; ``goal[1]`` along y, its
  rows: the 480 x 480 canvas of the critic channels, :func:`goal_to_world`); the deterministic
  policy's goal is ``sigmoid(mean)``;
- **execution**: the shared env's action is a frontier row, not a point, and ANS has no frontier
  mask, so the goal point is mapped to the *reachable* frontier row (finite
  ``info["frontier_distance_m"]``, in the valid-distance mask or not) whose goal cell
  ``info["frontier_xy"]`` is nearest to it in straight line; rows within ``tie_tol_m`` (one 5 cm
  cell) of the nearest are tied and the smallest geodesic distance wins, then the lowest row
  (:func:`goal_to_frontier_row`). The row is a deterministic function of the goal point and the
  decision's info, so training and acting agree;
- **critic**: :class:`~.critic.CnnCritic` over all six channels (the CSO runs' critic; ANS's
  critic shares the actor's trunk), trained only, so it may read the ground truth;
- **training** (:func:`train_ans`, :mod:`~.comparators`): ANS's reward, the env's ``"area"``
  reward with no path term (0.02 per m^2), its discount 0.99 per decision, and ANS's PPO
  settings (:func:`default_ppo`).

What differs from ANS besides the frontier mapping: no Neural SLAM module (the map is the env's
occupancy grid, its pose exact), no learned local policy (the env's FMM local policy drives), no
local-map crop beside the global map (ANS stacks both, 8 channels), no orientation embedding
(the heading is not in the observation), the map pooled to 120 x 120 (ANS: 240 x 240) with its
fixed canvas (480 cells of 5 cm, 24 m, or a multiple for maps that need more) and the map at the
canvas' lower-left corner instead of the robot's start at its centre, a CPU-sized critic.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..exploration.observation import MAP_CANVAS, MAP_CHANNELS, MAP_SIDE, UNREACHABLE_M
from ..mapping.channels import canvas_factor
from ..settings import data_dir
from .comparator_config import comparator_ppo
from .comparators import (
    Card,
    CheckpointPolicy,
    ComparatorTrainConfig,
    ComparatorTraining,
    check_int,
    load_comparator,
)
from .critic import CnnCritic, CriticConfig
from .ppo import PPOConfig
from .train_config import EXPLORABLE_CHANNEL

#: Registry name, checkpoint kind, and where the default checkpoint lives (under ``data/``).
NAME, KIND = "ans", "ans-ppo"
SHIPPED_CHECKPOINT = "checkpoints/ans"
#: The map channels ANS's global policy reads: obstacle, robot position, trajectory, explored.
ANS_CHANNELS = tuple(
    MAP_CHANNELS.index(c) for c in ("obstacle", "robot position", "trajectory", "explored")
)
#: Straight-line distances (m) to the goal point within this of the nearest count as tied.
TIE_TOL_M = 0.05
TRAIN_HINT = "train one with `python -m cso_tutorial train-comparator ans` or pass checkpoint=..."


def default_checkpoint() -> Path:
    """The default checkpoint folder, ``data/checkpoints/ans``."""
    return data_dir() / SHIPPED_CHECKPOINT


@dataclass
class AnsActorConfig:
    """Sizes of :class:`AnsActor` (defaults: ANS's global policy)."""

    channels: tuple[int, ...] = ANS_CHANNELS
    """indices of ``obs["map"]``'s channels read (never the ground truth ``explorable``)"""
    widths: tuple[int, int, int, int, int] = (32, 64, 128, 64, 32)
    """output channels of the five 3 x 3 convolutions"""
    hidden: int = 256
    """width of the two linear layers"""
    log_std_init: float = 0.0
    """starting log standard deviation of the goal Gaussian (pre-sigmoid units)"""

    def __post_init__(self) -> None:
        self.channels = tuple(self.channels)
        self.widths = tuple(self.widths)
        n = len(MAP_CHANNELS)
        ok = all(
            isinstance(c, int) and not isinstance(c, bool) and 0 <= c < n for c in self.channels
        )
        if not self.channels or not ok or len(set(self.channels)) != len(self.channels):
            raise ValueError(
                f"AnsActorConfig.channels must be distinct map channel indices in 0..{n - 1}, "
                f"got {self.channels!r}"
            )
        if EXPLORABLE_CHANNEL in self.channels:
            raise ValueError(
                f"AnsActorConfig.channels may not hold {EXPLORABLE_CHANNEL} (the ground-truth "
                "explorable channel: only the critic may read it)"
            )
        if len(self.widths) != 5 or not all(
            isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in self.widths
        ):
            raise ValueError(f"AnsActorConfig.widths must be 5 integers >= 1, got {self.widths!r}")
        check_int("AnsActorConfig.hidden", self.hidden, 1)
        if not (isinstance(self.log_std_init, int | float) and math.isfinite(self.log_std_init)):
            raise ValueError(
                f"AnsActorConfig.log_std_init must be a finite number, got {self.log_std_init!r}"
            )


@dataclass
class AnsAgentConfig:
    """Everything needed to rebuild an :class:`AnsAgent` (stored as the checkpoint's JSON)."""

    actor: AnsActorConfig = field(default_factory=AnsActorConfig)
    critic: CriticConfig = field(default_factory=CriticConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.actor, AnsActorConfig) or not isinstance(self.critic, CriticConfig):
            raise ValueError(
                "agent config needs an AnsActorConfig 'actor' and a CriticConfig 'critic'"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        for part, key in (("actor", "channels"), ("actor", "widths"), ("critic", "widths")):
            d[part][key] = list(d[part][key])
        d["critic"]["hidden"] = list(d["critic"]["hidden"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> AnsAgentConfig:
        """Inverse of :meth:`to_dict`; unknown or missing fields raise ValueError."""
        try:
            actor = AnsActorConfig(**d["actor"])
            c = dict(d["critic"])
            c["widths"], c["hidden"] = tuple(c["widths"]), tuple(c["hidden"])
            critic = CriticConfig(**c)
        except (KeyError, TypeError) as err:
            raise ValueError(f"agent config needs 'actor' and 'critic' sections: {err}") from err
        return cls(actor=actor, critic=critic)


def default_agent() -> AnsAgentConfig:
    """ANS's actor and the CPU-sized critic of the CSO runs (widths 8, 16, 16, 16, 4; linear
    128, 64)."""
    return AnsAgentConfig(critic=CriticConfig(widths=(8, 16, 16, 16, 4), hidden=(128, 64)))


def default_ppo() -> PPOConfig:
    """ANS's PPO (its ``arguments.py``): learning rate 2.5e-5 (constant) for actor and critic,
    value-loss coefficient 0.5, entropy 0.001, 4 epochs, clip 0.2 (also on the value, as the
    PPO code ANS uses), gradient norm 0.5, gamma 0.99, no GAE (``gae_lambda = 1``: Monte Carlo
    returns); 4 minibatches."""
    return comparator_ppo(
        learning_rate=2.5e-5,
        critic_lr_scale=1.0,
        gae_lambda=1.0,
        ent_coef=0.001,
        vf_coef=0.5,
        clip_grad_per_network=False,
    )


class AnsActor(nn.Module):
    """ANS's global-policy CNN: ``(B, 6, 120, 120)`` maps (the configured channels are read) ->
    ``(B, 2)`` pre-sigmoid goal means; :attr:`log_std` ``(2,)`` is the learned log-std."""

    def __init__(self, config: AnsActorConfig | None = None) -> None:
        super().__init__()
        self.config = config or AnsActorConfig()
        c = self.config
        layers: list[nn.Module] = [nn.MaxPool2d(2)]
        n_in, side = len(c.channels), MAP_SIDE // 2
        for k, n_out in enumerate(c.widths):
            layers += [nn.Conv2d(n_in, n_out, 3, stride=1, padding=1), nn.ReLU()]
            if k < 3:
                layers.append(nn.MaxPool2d(2))
                side //= 2
            n_in = n_out
        self.main = nn.Sequential(*layers, nn.Flatten())
        self.linear = nn.Sequential(
            nn.Linear(side * side * n_in, c.hidden),
            nn.ReLU(),
            nn.Linear(c.hidden, c.hidden),
            nn.ReLU(),
        )
        self.mean = nn.Linear(c.hidden, 2)
        nn.init.orthogonal_(self.mean.weight)  # ANS's DiagGaussian: orthogonal, zero bias
        nn.init.zeros_(self.mean.bias)
        self.log_std = nn.Parameter(torch.full((2,), float(c.log_std_init)))
        self.register_buffer("channels", torch.tensor(c.channels, dtype=torch.long), False)

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        if maps.ndim == 3:
            maps = maps[None]
        n = len(MAP_CHANNELS)
        if maps.ndim != 4 or tuple(maps.shape[1:]) != (n, MAP_SIDE, MAP_SIDE):
            raise ValueError(
                f"ANS actor input must be (B, {n}, {MAP_SIDE}, {MAP_SIDE}), got {tuple(maps.shape)}"
            )
        x = maps.float().index_select(1, self.channels)
        return self.mean(self.linear(self.main(x)))


class GoalGaussian:
    """A diagonal Gaussian over pre-sigmoid goal points: ``mean`` ``(B, 2)``, ``log_std``
    ``(2,)``; log-probabilities and entropies sum over the two coordinates."""

    def __init__(self, mean: torch.Tensor, log_std: torch.Tensor) -> None:
        self.mean = mean
        self.log_std = log_std.expand_as(mean)
        self.std = self.log_std.exp()

    def sample(self, generator: torch.Generator | None = None) -> torch.Tensor:
        noise = torch.randn(self.mean.shape, generator=generator, dtype=self.mean.dtype)
        return (self.mean + self.std * noise).detach()

    def mode(self) -> torch.Tensor:
        return self.mean.detach()

    def log_prob(self, actions: torch.Tensor) -> torch.Tensor:
        z = (actions.to(self.mean.dtype) - self.mean) / self.std
        return (-0.5 * z**2 - self.log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    def entropy(self) -> torch.Tensor:
        return (0.5 + 0.5 * math.log(2 * math.pi) + self.log_std).sum(-1)

    @staticmethod
    def goal(actions: torch.Tensor) -> torch.Tensor:
        """The goal points in ``[0, 1]^2`` of the map: ``sigmoid`` of the actions."""
        return torch.sigmoid(actions)


class AnsAgent(nn.Module):
    """ANS's global policy: :class:`AnsActor` + :class:`~.critic.CnnCritic`, both on
    ``obs["map"]`` (the interface :func:`~.ppo.ppo_update` trains)."""

    def __init__(self, config: AnsAgentConfig | None = None) -> None:
        super().__init__()
        self.config = config or default_agent()
        if not isinstance(self.config, AnsAgentConfig):
            raise ValueError(f"config must be an AnsAgentConfig, got {type(self.config).__name__}")
        self.actor = AnsActor(self.config.actor)
        self.critic = CnnCritic(self.config.critic)

    def distribution(self, obs: dict[str, torch.Tensor]) -> GoalGaussian:
        return GoalGaussian(self.actor(torch.as_tensor(obs["map"])), self.actor.log_std)

    def get_value(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """``V(s)``, shape ``(B,)``."""
        return self.critic(torch.as_tensor(obs["map"]).float())

    def get_action_and_value(
        self,
        obs: dict[str, torch.Tensor],
        action: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample (or score the given) pre-sigmoid goal points ``(B, 2)``: ``(action,
        log_prob, entropy, value)``."""
        dist = self.distribution(obs)
        if action is None:
            action = dist.sample(generator)
        return action, dist.log_prob(action), dist.entropy(), self.get_value(obs)

    @torch.no_grad()
    def act_goal(
        self,
        obs: dict[str, np.ndarray],
        deterministic: bool = True,
        generator: torch.Generator | None = None,
    ) -> np.ndarray:
        """The goal point ``(2,)`` in ``[0, 1]^2`` for one (unbatched) observation; the critic
        is not run."""
        dist = self.distribution({"map": torch.as_tensor(np.asarray(obs["map"]))[None]})
        z = dist.mode() if deterministic else dist.sample(generator)
        return GoalGaussian.goal(z)[0].double().numpy()


def goal_to_world(goal, known_map: dict) -> tuple[float, float]:
    """The world point ``(x, y)`` in metres of a goal ``(gx, gy)`` in ``[0, 1]^2`` of the map
    observation: the canvas of :func:`~cso_tutorial.mapping.channels.critic_channels` (its
    lower-left corner is the grid's origin; its side is ``MAP_CANVAS`` cells of the grid, times
    the pooling factor of a grid too big for it)."""
    g = np.asarray(goal, dtype=np.float64)
    if g.shape != (2,) or not np.all(np.isfinite(g)) or g.min() < 0.0 or g.max() > 1.0:
        raise ValueError(f"goal must be 2 numbers in [0, 1], got {goal!r}")
    shape = np.shape(known_map["traversable"])
    side_m = MAP_CANVAS * canvas_factor(shape, MAP_CANVAS) * float(known_map["resolution"])
    ox, oy = known_map["origin"]
    return float(ox + g[0] * side_m), float(oy + g[1] * side_m)


def goal_to_frontier_row(goal, info: dict, tie_tol_m: float = TIE_TOL_M) -> int:
    """The reachable frontier row nearest (straight line) to the goal point; ties within
    ``tie_tol_m`` go to the smallest geodesic distance, then the lowest row.

    Args:
        goal: ``(gx, gy)`` in ``[0, 1]^2`` of the map observation (:func:`goal_to_world`).
        info: the decision's info dict (``frontier_xy``, ``frontier_distance_m``, ``known_map``).
        tie_tol_m: straight-line tie tolerance, metres.

    Raises:
        ValueError: ``goal`` is not in ``[0, 1]^2``, or no frontier is reachable.
    """
    gx, gy = goal_to_world(goal, info["known_map"])
    d = np.asarray(info["frontier_distance_m"], dtype=np.float64)
    xy = np.asarray(info["frontier_xy"], dtype=np.float64)
    reachable = np.isfinite(d) & (d < UNREACHABLE_M)
    if not reachable.any():
        raise ValueError(
            "no reachable frontier in info['frontier_distance_m']: the episode is over"
        )
    straight = np.where(reachable, np.hypot(xy[:, 0] - gx, xy[:, 1] - gy), np.inf)
    tied = np.flatnonzero(straight <= straight.min() + tie_tol_m)
    return int(tied[np.argmin(d[tied])])


def load_ans(folder: str | Path) -> tuple[AnsAgent, dict]:
    """The agent of an ANS checkpoint folder (eval mode) and its ``config.json``."""
    return load_comparator(folder, KIND, AnsAgent, AnsAgentConfig)


class AnsPolicy(CheckpointPolicy):
    """The learned ANS global policy of a checkpoint: a goal point, executed as the nearest
    reachable frontier row (:func:`goal_to_frontier_row`).

    Args:
        checkpoint: checkpoint folder; default ``data/checkpoints/ans``.
        deterministic: the Gaussian's mean as the goal (True) or a sample.
        seed: seeds the sampling when ``deterministic`` is False.

    Attributes:
        last_goal: the last decision's goal point in ``[0, 1]^2`` and in world metres.

    Raises: as :class:`~.checkpoint_policy.CheckpointPolicy`.
    """

    name = NAME
    needs_map = True

    label = "ANS"
    train_hint = TRAIN_HINT

    def default_folder(self) -> Path:
        return default_checkpoint()  # read at call time: tests point it elsewhere

    load = staticmethod(load_ans)

    def reset(self) -> None:
        self.generator = torch.Generator().manual_seed(self.seed or 0)
        self.last_goal = None

    def select(self, obs: dict, info: dict) -> int:
        maps = np.asarray(obs["map"])
        if not maps.any():
            raise ValueError(
                "obs['map'] is all zero: ANS reads the map, build the env with map_channels=True"
            )
        goal = self.agent.act_goal({"map": maps}, self.deterministic, self.generator)
        row = goal_to_frontier_row(goal, info)
        self.last_goal = {"goal": goal, "xy": goal_to_world(goal, info["known_map"])}
        return row


def make_ans_policy(
    seed: int | None = None,
    checkpoint: str | Path | None = None,
    deterministic: bool = True,
) -> AnsPolicy:
    """Registry factory: ``make_policy("ans", seed=..., checkpoint=..., deterministic=...)``."""
    return AnsPolicy(checkpoint=checkpoint, deterministic=deterministic, seed=seed)


# ----------------------------------------------------------------------------------------------
# Training


def _map_obs(obs: dict, privileged: bool) -> dict[str, torch.Tensor]:
    """The stored observation of a decision: the map alone (all the agent reads), as bytes."""
    maps = torch.tensor(np.asarray(obs["map"]))[None]
    if not privileged:
        maps[:, EXPLORABLE_CHANNEL] = 0.0
    return {"map": maps.to(torch.uint8)}


class AnsEpisodeAdapter:
    """ANS's view of a training episode (:mod:`.rollout`): the map channels, the action a goal
    point, executed as :func:`goal_to_frontier_row`."""

    value_keys = ("map",)

    def __init__(self, privileged: bool = True) -> None:
        self.privileged = privileged

    def reset(self, obs: dict, info: dict) -> None:
        pass

    def observe(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        return _map_obs(obs, self.privileged)

    def env_action(self, action: torch.Tensor, info: dict) -> int:
        return goal_to_frontier_row(GoalGaussian.goal(action)[0].double().numpy(), info)

    def final_obs(self, obs: dict, info: dict) -> dict[str, torch.Tensor]:
        return _map_obs(obs, self.privileged)


def _adapter(config: ComparatorTrainConfig, agent: AnsAgent) -> AnsEpisodeAdapter:
    return AnsEpisodeAdapter(privileged=config.critic_input == "privileged")


CARD = Card(
    title="Active Neural SLAM's global policy, trained with PPO",
    paper='Chaplot et al., "Learning to Explore using Active Neural SLAM", ICLR 2020',
    summary=(
        "A CNN over the map (obstacle, robot position, trajectory, explored) whose Gaussian goal "
        "point, squashed to the map's extent by a sigmoid, is executed as the nearest reachable "
        "frontier (straight line, ties by geodesic distance), trained with ANS's explored-area "
        "reward (0.02 per m^2, no path term) and PPO settings. Differences from the paper are "
        "listed in `cso_tutorial/cso/ans.py`."
    ),
    load='`make_policy("ans", checkpoint=<this folder>)` loads it (`data/checkpoints/ans` is the '
    "default); the env must build the map channels (`needs_map`).",
)


#: How :func:`train_ans` trains: this network, adapter and card, and its paper's defaults.
TRAINING = ComparatorTraining(
    module=__name__,
    function="train_ans",
    imports={
        "AnsAgentConfig": __name__,
        "AnsActorConfig": __name__,
        "CriticConfig": "cso_tutorial.cso.critic",
        "PPOConfig": "cso_tutorial.cso.ppo",
    },
    kind=KIND,
    agent_cls=AnsAgent,
    agent_config_cls=AnsAgentConfig,
    default_agent=default_agent,
    default_ppo=default_ppo,
    adapter_fn=_adapter,
    card=CARD,
    defaults={"gamma_per_local_step": None, "path_cost_per_m": 0.0},
)


def train_ans(episodes: int, seed: int, out: str | Path, workers: int = 1, **options) -> Path:
    """Train ANS's global policy with PPO in the decision-level model (:mod:`~.comparators`);
    the arguments are :meth:`~.comparators.ComparatorTraining.train`'s.

    Defaults are ANS's: the explored-area reward with no path term (``path_cost_per_m = 0``:
    0.02 per m^2), the constant discount ``ppo.gamma = 0.99`` per decision
    (``gamma_per_local_step = None``) and :func:`default_ppo`; the network
    :func:`default_agent`; the scenes, curriculum and random starts are those of the CSO runs.
    The checkpoint's default folder is ``data/checkpoints/ans``.
    """
    return TRAINING.train(episodes, seed, out, workers, **options)
