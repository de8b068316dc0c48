"""How one learned comparator is trained (:class:`ComparatorTraining`): what its ``train_<name>``
function declares (network, adapter, card, its paper's defaults) and the shared call that checks
the settings, records the command and runs :func:`~.comparator_run.train_comparator`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .checks import check_bool
from .comparator_card import Card, python_command
from .comparator_config import ComparatorTrainConfig
from .comparator_episodes import AdapterFn
from .comparator_run import train_comparator
from .ppo import PPOConfig

#: The settings a ``train_<name>`` call records in its command, in this order (each with its
#: value, given or default), before any other :class:`ComparatorTrainConfig` field it is given.
RECORDED_SETTINGS = (
    "episodes_per_update",
    "max_local_steps",
    "curriculum_fraction",
    "sensor",
    "gamma_per_local_step",
    "path_cost_per_m",
    "reward_scale",
)


@dataclass(frozen=True)
class ComparatorTraining:
    """What one learned comparator's ``train_<name>`` needs besides the shared settings: its
    network, adapter, card and defaults (each module declares one, :meth:`train` does the rest).

    Attributes:
        module: The module of the ``train_<name>`` function (recorded in the command).
        function: Its name.
        imports: The class names the recorded command's reprs use, and their modules.
        kind: The checkpoint's ``"kind"``.
        agent_cls: The network, built from an ``agent_config_cls``.
        agent_config_cls: The network's config class.
        default_agent: The network's default config.
        default_ppo: The PPO settings of the comparator's paper.
        adapter_fn: The episode adapter of a network.
        card: What the run's ``README.md`` says.
        defaults: :class:`ComparatorTrainConfig` fields whose default differs for this one.
    """

    module: str
    function: str
    imports: dict[str, str]
    kind: str
    agent_cls: type
    agent_config_cls: type
    default_agent: Callable[[], object]
    default_ppo: Callable[[], PPOConfig]
    adapter_fn: AdapterFn
    card: Card
    defaults: dict = field(default_factory=dict)

    def recorded_settings(self, settings: dict) -> dict:
        """``settings`` as the command records them: every one of :data:`RECORDED_SETTINGS`
        first, in that order (given, else :attr:`defaults`, else the config's default), then
        the others given."""
        defaults = ComparatorTrainConfig(episodes=1)
        recorded = {k: self.defaults.get(k, getattr(defaults, k)) for k in RECORDED_SETTINGS}
        return recorded | settings

    def train(
        self,
        episodes: int,
        seed: int,
        out: str | Path,
        workers: int = 1,
        *,
        agent=None,
        ppo: PPOConfig | None = None,
        progress: bool = False,
        command: str | None = None,
        **settings,
    ) -> Path:
        """Train the comparator with PPO in the decision-level model into ``out``.

        Args:
            episodes: training episodes.
            seed: seeds the weights, scenes, resets, sampling and minibatches.
            out: output folder (must not hold a run).
            workers: processes running the episodes of an update (the same result for any
                number).
            agent: the network's config (default ``default_agent()``).
            ppo: PPO settings (default ``default_ppo()``, the comparator's paper's).
            progress: show a progress bar.
            command: the command line to record (default: the ``python -c`` line of this call).
            **settings: further :class:`ComparatorTrainConfig` fields (``episodes_per_update``,
                ``max_local_steps``, ``sensor``, ...; their defaults are the config's, with
                :attr:`defaults` over them).

        Returns:
            ``out``, holding ``config.json`` + ``agent.pt``, ``train_log.csv``,
            ``episodes.csv`` and ``README.md``.

        Raises:
            ValueError: a bad argument (naming it), or ``out`` already holds a run.
        """
        agent = self.default_agent() if agent is None else agent
        if not isinstance(agent, self.agent_config_cls):
            name = self.agent_config_cls.__name__
            raise ValueError(f"agent must be an {name} or None, got {type(agent).__name__}")
        ppo = self.default_ppo() if ppo is None else ppo
        settings = self.recorded_settings(settings)
        config = ComparatorTrainConfig(episodes, seed, workers, **settings, ppo=ppo)
        check_bool("progress", progress)
        if command is None:
            kwargs = {"episodes": episodes, "seed": seed, "out": str(out), "workers": workers}
            kwargs.update(**settings, agent=agent, ppo=ppo)
            command = python_command(self.module, self.function, kwargs, self.imports)
        return train_comparator(
            kind=self.kind,
            agent_cls=self.agent_cls,
            agent_config=agent,
            config=config,
            out=out,
            adapter_fn=self.adapter_fn,
            card=self.card,
            command=command,
            progress=progress,
        )
