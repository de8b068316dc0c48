"""Short-range navigation (the short-range paper): gymnasium envs, a scripted baseline, the study.

``import cso_tutorial`` registers ``cso_tutorial/ShortRangeNav-v0`` (hospital layouts, goal +
lidar) and ``cso_tutorial/ShortRangeNavSimple-v0`` (empty room, goal only) with gymnasium.

Opt-in: procedural layout splits that cannot be memorised (:mod:`.layouts`,
``ShortRangeNavEnv(layout_split="train")``), potential-based shaping with the geodesic distance
(:mod:`.shaping`, ``shaping_weight=``), a global planner on the robot's own lidar map whose
waypoint the observation shows in the goal's place (:mod:`.guide`, ``guide="map"`` or
``"map_route"``), and
:func:`load_policy` (:mod:`.policy`), a trained model with its frame stack and normalisation that
acts on the raw env's observations.

The study (:mod:`.study`, ``python -m cso_tutorial study``) wires them in as options, with the
observation options of :mod:`.observations` (previous action, goal bearing as cos/sin, log
lidar ranges), a behaviour-cloning warm start from the gap follower or the privileged
:class:`GeodesicExpert` with DAgger rounds (:mod:`.warmstart`), a success-rate curriculum
(:mod:`.callbacks`) and SAC beside PPO and A2C.
"""

from .actions import check_action, denormalise_action, normalise_command
from .base import ShortRangeNavBase
from .baseline import GapFollower, GeodesicExpert
from .complex_env import ShortRangeNavEnv, reset_cost_ms
from .episode import COLLISION_RANGE, GOAL_RADIUS, Outcome
from .evaluate import EpisodeResult, evaluate, run_episode, summarise
from .guide import GUIDE_SETTINGS, GUIDES, MapGuide
from .hospital import generate_hospital, nav_masks
from .layouts import LAYOUT_SPLITS, split_layout_seed, split_of_seed
from .policy import LoadedPolicy, ObsNormalisation, load_policy, save_normalisation, save_policy
from .shaping import GeodesicPotential, PotentialShaping
from .simple_env import ShortRangeNavSimpleEnv

ENV_IDS = {
    "complex": "cso_tutorial/ShortRangeNav-v0",
    "simple": "cso_tutorial/ShortRangeNavSimple-v0",
}

__all__ = [
    "COLLISION_RANGE",
    "ENV_IDS",
    "GOAL_RADIUS",
    "GUIDES",
    "GUIDE_SETTINGS",
    "LAYOUT_SPLITS",
    "EpisodeResult",
    "GapFollower",
    "GeodesicExpert",
    "GeodesicPotential",
    "LoadedPolicy",
    "MapGuide",
    "ObsNormalisation",
    "Outcome",
    "PotentialShaping",
    "ShortRangeNavBase",
    "ShortRangeNavEnv",
    "ShortRangeNavSimpleEnv",
    "check_action",
    "denormalise_action",
    "evaluate",
    "generate_hospital",
    "load_policy",
    "nav_masks",
    "normalise_command",
    "reset_cost_ms",
    "run_episode",
    "save_normalisation",
    "save_policy",
    "split_layout_seed",
    "split_of_seed",
    "summarise",
]
