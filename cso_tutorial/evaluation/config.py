"""What one ``evaluate`` call runs: the policies, the scenes and maps, the regime, the episodes
and the executor, in one dataclass whose fields are the command's options.

``evaluate``'s flags are generated from :class:`EvaluationConfig` (:mod:`cso_tutorial.commands.
options`): the help of each is the docstring under its field, and its check is
:meth:`EvaluationConfig.__post_init__`, so a bad option is refused, naming its flag, before any
episode runs. The runner itself (:mod:`.runner`) takes the tasks this config makes.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..exploration.config import DEFAULT_SENSOR, check_sensor
from ..exploration.scenes import SPLIT_COUNTS
from ..parallel import check_backend

#: The policies ``evaluate`` runs when none are named (those whose checkpoints are installed).
DEFAULT_POLICIES = ("cso", "greedy-dist", "greedy-info", "random")
#: The splits ``--split`` takes; ``none``: only the ``--maps``.
SPLITS = (*SPLIT_COUNTS, "none")


@dataclass
class EvaluationConfig:
    """The settings of one evaluation (each field is an ``evaluate`` option)."""

    policies: tuple[str, ...] | None = None
    """registered policy names (None: cso greedy-dist greedy-info random, those installed)"""
    checkpoint: tuple[str, ...] = ()
    """NAME=DIR: also evaluate the CSO checkpoint in DIR, as the policy NAME (repeatable)"""
    replace: tuple[str, ...] = ()
    """drop these policies' earlier episodes from the output folder first, so they run again
    (a retrained checkpoint under the same name)"""
    split: str = "test"
    """the scene split, one of train, val, test, none (none: only the maps)"""
    scenes: int | None = None
    """only the first N scenes of the split (1 to its size; None: all)"""
    maps: tuple[str, ...] = ()
    """extra map files (ROS YAML or image)"""
    sensor: str = DEFAULT_SENSOR
    """the regime: lidar (the CSO paper's real robot, a 360-degree YDLIDAR X2L) or depth (a
    stand-in for the paper's simulated experiments: a 67.9-degree, 3 m depth fan)"""
    episodes: int = 3
    """start poses per policy and scene (>= 1): episode 0 from the plan's start, the others from
    seeded random starts shared by all policies"""
    max_steps: int | None = None
    """local-step budget, >= 1 (None: by regime and size category)"""
    coverage_goal: float | None = None
    """coverage that ends an episode, in (0, 1] (None: the env's 0.98; 1: run to the step budget
    or until no reachable frontier is left, the coverage at the budget)"""
    workers: int = 2
    """episodes at once (>= 1): worker processes, or Ray actors with the ray backend"""
    backend: str = "process"
    """where the episodes run, with the same results: process (a pool on this machine) or ray
    (the optional extra cso_tutorial[ray])"""
    ray_address: str | None = None
    """with the ray backend: the cluster to run on (auto, or HOST:PORT of ``ray start --head``;
    None: a local Ray instance)"""

    def __post_init__(self) -> None:
        """Refuse a setting no evaluation can run, naming the field.

        Raises:
            ValueError: ``EvaluationConfig.<field> ...``, or for the backend the flag's text.
        """
        for name in ("episodes", "workers", "max_steps"):
            value = getattr(self, name)
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int) or value < 1
            ):
                raise ValueError(f"EvaluationConfig.{name} must be an integer >= 1, got {value}")
        if self.split not in SPLITS:
            raise ValueError(
                f"EvaluationConfig.split must be one of {', '.join(SPLITS)}, got {self.split!r}"
            )
        if self.scenes is not None:
            if self.split == "none":
                raise ValueError(
                    "EvaluationConfig.scenes takes the first N scenes of a split; split none "
                    "has no scenes"
                )
            size = sum(SPLIT_COUNTS[self.split].values())
            if not 1 <= self.scenes <= size:
                raise ValueError(
                    f"EvaluationConfig.scenes must be between 1 and {size} (the {self.split} "
                    f"split's size), got {self.scenes}"
                )
        check_sensor(self.sensor, "EvaluationConfig.sensor")
        goal = self.coverage_goal
        if goal is not None and not 0.0 < goal <= 1.0:
            raise ValueError(f"EvaluationConfig.coverage_goal must be in (0, 1], got {goal}")
        check_backend(self.backend, option="EvaluationConfig.backend")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError("EvaluationConfig.ray_address needs the ray backend")
