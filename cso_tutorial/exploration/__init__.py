"""The exploration env (global/local split), baseline global policies and metrics.

``import cso_tutorial`` registers the env as ``cso_tutorial/Exploration-v0``::

    import gymnasium as gym
    import cso_tutorial
    env = gym.make("cso_tutorial/Exploration-v0", category="small", map_seed=1)

Two regimes (:data:`REGIMES`, ``make_config(sensor=...)``): ``"lidar"`` (the CSO paper's real
robot, a 360-degree YDLIDAR X2L) and ``"depth"`` (the default, :data:`DEFAULT_SENSOR`; the
paper's simulated experiments: the LIMO's depth camera as a 67.9-degree, 0.3 to 3.0 m fan).
"""

from .config import (
    DEFAULT_SENSOR,
    REGIMES,
    STEP_BUDGET,
    STEP_BUDGETS,
    ExplorationConfig,
    check_sensor,
    make_config,
)
from .env import ExplorationEnv
from .metrics import EpisodeResult, run_episode
from .observation import F_MAX, N_MAX, P_MAX, XY_SCALE_M
from .policies import (
    POLICIES,
    GlobalPolicy,
    GreedyDistPolicy,
    GreedyInfoPolicy,
    NearestFrontierCostPolicy,
    RandomPolicy,
    make_policy,
    policy_names,
    register_policy,
)
from .starts import start_pose

#: The gymnasium id (registered by ``import cso_tutorial``).
ENV_ID = "cso_tutorial/Exploration-v0"

__all__ = [
    "check_sensor",
    "ENV_ID",
    "F_MAX",
    "N_MAX",
    "P_MAX",
    "POLICIES",
    "DEFAULT_SENSOR",
    "REGIMES",
    "STEP_BUDGET",
    "STEP_BUDGETS",
    "XY_SCALE_M",
    "EpisodeResult",
    "ExplorationConfig",
    "ExplorationEnv",
    "GlobalPolicy",
    "GreedyDistPolicy",
    "GreedyInfoPolicy",
    "NearestFrontierCostPolicy",
    "RandomPolicy",
    "make_config",
    "make_policy",
    "policy_names",
    "register_policy",
    "run_episode",
    "start_pose",
]
