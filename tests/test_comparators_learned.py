"""The learned comparators NeuralCoMapping and ANS: valid decisions, checkpoints, training, seeds.

Tiny networks and budgets throughout (a training run is 2 episodes of 60 local steps); no test
needs a trained policy: validity and reproducibility hold for any weights.
"""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
import torch

from cso_tutorial.cso.actor import ActorConfig
from cso_tutorial.cso.ans import (
    AnsActorConfig,
    AnsAgent,
    AnsAgentConfig,
    AnsPolicy,
    goal_to_frontier_row,
    goal_to_world,
    load_ans,
    make_ans_policy,
    train_ans,
)
from cso_tutorial.cso.comparators import load_comparator, save_comparator
from cso_tutorial.cso.critic import CriticConfig
from cso_tutorial.cso.graph import synthetic_observation
from cso_tutorial.cso.neural_comapping import (
    KIND as NCM_KIND,
)
from cso_tutorial.cso.neural_comapping import (
    NcmAgentConfig,
    NeuralCoMappingAgent,
    NeuralCoMappingPolicy,
    load_neural_comapping,
    make_neural_comapping_policy,
    ncm_graph,
    reachable_mask,
    train_neural_comapping,
)
from cso_tutorial.cso.policy import default_checkpoint as cso_checkpoint
from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy
from cso_tutorial.exploration.observation import F_MAX, UNREACHABLE_M
from cso_tutorial.exploration.policies import POLICIES
from cso_tutorial.exploration.scenes import scenes

TINY_CRITIC = CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8))
TINY_NCM = NcmAgentConfig(actor=ActorConfig(hidden=16, layers=2, heads=2), critic=TINY_CRITIC)
TINY_ANS = AnsAgentConfig(
    actor=AnsActorConfig(widths=(4, 8, 8, 4, 4), hidden=16), critic=TINY_CRITIC
)
TRAIN = dict(episodes_per_update=1, max_local_steps=60)


def _weights_equal(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A 2-episode training run of each comparator (also the checkpoints the policies load)."""
    root = tmp_path_factory.mktemp("comparators")
    torch.set_num_threads(1)
    ncm = train_neural_comapping(2, 0, root / "ncm", agent=TINY_NCM, **TRAIN)
    ans = train_ans(2, 0, root / "ans", agent=TINY_ANS, **TRAIN)
    return {"root": root, "ncm": ncm, "ans": ans}


def _states(sensor: str, scene_names: tuple[str, ...], decisions: int):
    """Seeded ``(obs, info)`` decision states of small val scenes, Greedy-Info driving."""
    out = []
    for scene in scenes("val", ("small",)):
        if scene.name not in scene_names:
            continue
        env = ExplorationEnv(
            plan=scene.floorplan(), config=make_config(max_steps=200, sensor=sensor)
        )
        obs, info = env.reset(seed=1)
        teacher = make_policy("greedy-info")
        for _ in range(decisions):
            if not obs["action_mask"].any():
                break
            out.append((obs, info))
            obs, _, terminated, truncated, info = env.step(teacher.act(obs, info)[0])
            if terminated or truncated:
                break
    return out


@pytest.fixture(scope="module")
def states():
    return _states("depth", ("small-200", "small-203"), 6) + _states("lidar", ("small-201",), 3)


@pytest.fixture(scope="module")
def outside_mask_state():
    """A lidar decision state of a middle scene with reachable frontiers outside the CSO mask."""
    scene = [s for s in scenes("val", ("middle",)) if s.name == "middle-200"][0]
    env = ExplorationEnv(plan=scene.floorplan(), config=make_config(sensor="lidar", max_steps=400))
    obs, info = env.reset(seed=0)
    obs, *_, info = env.step(make_policy("greedy-info").act(obs, info)[0])
    reachable = np.isfinite(info["frontier_distance_m"])
    outside = np.flatnonzero(reachable & ~obs["action_mask"].astype(bool))
    assert outside.size, "the fixture state must have a reachable frontier outside the mask"
    return env, obs, info, outside


# ------------------------------------------------------------------------------------------
# Registry and observation-derived masks


def test_registry_names_both_policies_through_entry_points(runs):
    assert POLICIES["neural-comapping"].endswith("neural_comapping:make_neural_comapping_policy")
    assert POLICIES["ans"].endswith("ans:make_ans_policy")
    ncm = make_policy("neural-comapping", seed=0, checkpoint=runs["ncm"])
    ans = make_policy("ans", seed=0, checkpoint=runs["ans"])
    assert isinstance(ncm, NeuralCoMappingPolicy) and not ncm.needs_map
    assert isinstance(ans, AnsPolicy) and ans.needs_map


def test_reachable_mask_is_the_finite_distance_rows(states, outside_mask_state):
    _, obs, info, _ = outside_mask_state
    for o, i in [*states, (obs, info)]:
        assert np.array_equal(reachable_mask(o).numpy(), np.isfinite(i["frontier_distance_m"]))
    # Batched, and an unreachable frontier (edge to the robot node at the sentinel) is out.
    syn = synthetic_observation(5, 3, np.random.default_rng(0))
    robot = F_MAX + 3 - 1
    syn["edges"][robot, 2] = syn["edges"][2, robot] = UNREACHABLE_M
    batch = {
        k: torch.as_tensor(np.stack([syn[k], obs[k]])) for k in ("nodes", "node_mask", "edges")
    }
    mask = reachable_mask(batch)
    assert mask.shape == (2, F_MAX)
    assert mask[0].tolist() == [True, True, False, True, True] + [False] * (F_MAX - 5)
    assert np.array_equal(mask[1].numpy(), np.isfinite(info["frontier_distance_m"]))


def test_ncm_ignores_the_entropy_feature_and_the_cso_mask(outside_mask_state):
    _, obs, _, outside = outside_mask_state
    torch.manual_seed(0)
    agent = NeuralCoMappingAgent(TINY_NCM).eval()
    base = agent.distribution({k: torch.as_tensor(v)[None] for k, v in obs.items()}).probs
    other = dict(obs)
    other["nodes"] = obs["nodes"].copy()
    other["nodes"][:, 4] = np.random.default_rng(0).uniform(0, 1, len(obs["nodes"]))
    other["action_mask"] = np.zeros_like(obs["action_mask"])
    other["action_mask"][0] = 1
    again = agent.distribution({k: torch.as_tensor(v)[None] for k, v in other.items()}).probs
    assert torch.equal(base, again)
    assert bool((base[0, outside] > 0).all())  # legal although outside the CSO mask
    assert float(ncm_graph(obs).nodes[..., 4].abs().max()) == 0.0


# ------------------------------------------------------------------------------------------
# Every decision is a valid action for the env


@pytest.mark.parametrize("deterministic", [True, False])
def test_every_decision_is_a_reachable_frontier_row(runs, states, deterministic):
    policies = [
        make_neural_comapping_policy(seed=1, checkpoint=runs["ncm"], deterministic=deterministic),
        make_ans_policy(seed=1, checkpoint=runs["ans"], deterministic=deterministic),
    ]
    for policy in policies:
        for obs, info in states:
            row, ms = policy.act(obs, info)
            assert 0 <= row < info["n_frontiers"], (policy.name, row)
            assert np.isfinite(info["frontier_distance_m"][row]), (policy.name, row)
            assert ms >= 0


@pytest.mark.parametrize("name", ["ncm", "ans"])
def test_policy_drives_a_small_scene_without_invalid_actions(runs, name):
    scene = scenes("val", ("small",))[1]
    env = ExplorationEnv(plan=scene.floorplan(), config=make_config(max_steps=150, sensor="depth"))
    make = make_neural_comapping_policy if name == "ncm" else make_ans_policy
    policy = make(seed=2, checkpoint=runs[name], deterministic=False)
    obs, info = env.reset(seed=2)
    for _ in range(8):
        if not obs["action_mask"].any():
            break
        row, _ = policy.act(obs, info)
        target = tuple(float(v) for v in info["frontier_xy"][row])
        obs, _, terminated, truncated, info = env.step(row)
        assert not info["invalid_action"] and info["goal_xy"] == target
        if terminated or truncated:
            break
    if name == "ans":
        assert set(policy.last_goal) == {"goal", "xy"}


def test_env_drives_to_a_reachable_row_outside_the_valid_distance_mask(outside_mask_state):
    """What NeuralCoMapping (and ANS) rely on: the env takes a reachable row the mask excludes."""
    env, _, info, outside = outside_mask_state
    row = int(outside[-1])
    target = tuple(float(v) for v in info["frontier_xy"][row])
    _, _, _, _, after = env.step(row)
    assert after["invalid_action"] is False
    assert after["goal_xy"] == target


def test_ans_goal_point_maps_to_the_nearest_reachable_frontier():
    known = {"traversable": np.zeros((100, 120), bool), "origin": (1.0, 2.0), "resolution": 0.05}
    assert goal_to_world((0.0, 0.0), known) == (1.0, 2.0)
    assert goal_to_world((1.0, 0.5), known) == pytest.approx((1.0 + 24.0, 2.0 + 12.0))
    d = np.full(F_MAX, np.inf)
    xy = np.zeros((F_MAX, 2))
    d[:4] = [3.0, 9.0, 2.0, np.inf]
    xy[:4] = [(5.0, 5.0), (11.0, 8.0), (11.0, 7.98), (13.0, 14.0)]
    info = {"known_map": known, "frontier_distance_m": d, "frontier_xy": xy}
    goal = ((13.0 - 1.0) / 24.0, (14.0 - 2.0) / 24.0)  # on row 3, which is unreachable
    assert goal_to_frontier_row(goal, info) == 2  # rows 1 and 2 tie (2 cm): smaller geodesic
    assert goal_to_frontier_row(goal, info, tie_tol_m=0.0) == 1
    assert goal_to_frontier_row((4.0 / 24.0, 3.0 / 24.0), info) == 0
    with pytest.raises(ValueError, match="goal"):
        goal_to_frontier_row((1.5, 0.2), info)
    with pytest.raises(ValueError, match="no reachable frontier"):
        goal_to_frontier_row(goal, {**info, "frontier_distance_m": np.full(F_MAX, np.inf)})


def test_ans_goal_coordinates_are_those_of_the_map_observation(states):
    """The robot-position channel's cells, read as a goal point, land on the robot."""
    for obs, info in states[:3]:
        rows, cols = np.nonzero(obs["map"][2])
        side = obs["map"].shape[-1]
        goal = ((cols.mean() + 0.5) / side, (rows.mean() + 0.5) / side)
        x, y = goal_to_world(goal, info["known_map"])
        px, py, _ = info["known_map"]["pose"]
        assert np.hypot(x - px, y - py) < 0.3


# ------------------------------------------------------------------------------------------
# Checkpoints


def test_checkpoint_round_trip_gives_identical_decisions(states, tmp_path):
    torch.manual_seed(3)
    ncm = NeuralCoMappingAgent(TINY_NCM).eval()
    torch.manual_seed(3)
    ans = AnsAgent(TINY_ANS).eval()
    save_comparator(tmp_path / "ncm", ncm, NCM_KIND)
    save_comparator(tmp_path / "ans", ans, "ans-ppo")
    ncm2, cfg = load_neural_comapping(tmp_path / "ncm")
    ans2, _ = load_ans(tmp_path / "ans")
    assert cfg["kind"] == NCM_KIND and _weights_equal(ncm, ncm2) and _weights_equal(ans, ans2)
    policies = [
        make_neural_comapping_policy(checkpoint=tmp_path / "ncm"),
        make_ans_policy(checkpoint=tmp_path / "ans"),
    ]
    for obs, info in states:
        graph = {k: obs[k] for k in ("nodes", "node_mask", "edges", "action_mask")}
        assert policies[0].act(obs, info)[0] == ncm.act(graph)
        goal = ans.act_goal(obs)
        assert policies[1].act(obs, info)[0] == goal_to_frontier_row(goal, info)
        assert np.array_equal(ans2.act_goal(obs), goal)


def test_checkpoints_of_another_kind_or_altered_are_refused(runs, tmp_path):
    with pytest.raises(ValueError, match="'kind'"):
        load_ans(runs["ncm"])
    with pytest.raises(ValueError, match="'kind'"):
        load_neural_comapping(cso_checkpoint())
    bad = tmp_path / "bad"
    shutil.copytree(runs["ncm"], bad)
    state = torch.load(bad / "agent.pt", weights_only=True)
    torch.save({k: v + 1 for k, v in state.items()}, bad / "agent.pt")
    with pytest.raises(ValueError, match="SHA-256"):
        load_neural_comapping(bad)
    config = json.loads((bad / "config.json").read_text())
    del config["agent_sha256"]
    (bad / "config.json").write_text(json.dumps(config))
    state["actor.score.2.bias"] = torch.tensor([float("nan")])
    torch.save(state, bad / "agent.pt")
    with pytest.raises(ValueError, match="non-finite"):
        load_comparator(bad, NCM_KIND, NeuralCoMappingAgent, NcmAgentConfig)


# ------------------------------------------------------------------------------------------
# Training end to end, and seeds


@pytest.mark.parametrize("name", ["ncm", "ans"])
def test_two_episode_training_run_writes_checkpoint_logs_and_card(runs, name):
    out = runs[name]
    with (out / "train_log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["update"]) for r in rows] == [1, 2]
    for column in ("mean_return", "mean_coverage", "policy_loss", "value_loss", "approx_kl"):
        assert all(np.isfinite(float(r[column])) for r in rows), column
    with (out / "episodes.csv").open() as f:
        assert [int(r["episode"]) for r in csv.DictReader(f)] == [0, 1]
    config = json.loads((out / "config.json").read_text())
    assert config["kind"] == ("neural-comapping-ppo" if name == "ncm" else "ans-ppo")
    assert config["command"] in (out / "README.md").read_text()
    assert config["train"]["sensor"] == "depth" and config["train"]["episodes"] == 2
    if name == "ncm":
        assert config["train"]["ppo"]["learning_rate"] == 5e-4
        assert config["train"]["ppo"]["critic_lr_scale"] == 0.05
        assert config["train"]["ppo"]["vf_coef"] == 3.0
    else:
        assert config["train"]["path_cost_per_m"] == 0.0


@pytest.mark.parametrize("name", ["ncm", "ans"])
def test_the_recorded_command_reproduces_the_weights(runs, name):
    """Seeded training is deterministic: the card's command, rerun elsewhere, gives the same
    weights bit for bit."""
    out = runs[name]
    command = json.loads((out / "config.json").read_text())["command"]
    assert command.startswith('python -c "') and command.endswith('"')
    again = runs["root"] / f"{name}-again"
    code = command[len('python -c "') : -1].replace(repr(str(out)), repr(str(again)))
    torch.set_num_threads(1)
    exec(code, {})
    load = load_neural_comapping if name == "ncm" else load_ans
    assert _weights_equal(load(out)[0], load(again)[0])


def test_sampling_policies_repeat_with_their_seed(runs, states):
    for make, folder in ((make_neural_comapping_policy, "ncm"), (make_ans_policy, "ans")):
        first = make(seed=5, checkpoint=runs[folder], deterministic=False)
        second = make(seed=5, checkpoint=runs[folder], deterministic=False)
        a = [first.act(o, i)[0] for o, i in states]
        b = [second.act(o, i)[0] for o, i in states]
        first.reset()
        assert a == b == [first.act(o, i)[0] for o, i in states]


# ------------------------------------------------------------------------------------------
# Bad arguments


@pytest.mark.parametrize("make", [make_neural_comapping_policy, make_ans_policy])
def test_bad_policy_arguments_raise(runs, make, tmp_path):
    folder = runs["ncm"] if make is make_neural_comapping_policy else runs["ans"]
    hint = (
        "train-comparator neural-comapping"
        if make is make_neural_comapping_policy
        else "train-comparator ans"
    )
    with pytest.raises(FileNotFoundError, match=hint):
        make(checkpoint=tmp_path / "missing")
    with pytest.raises(ValueError, match="deterministic"):
        make(checkpoint=folder, deterministic="yes")
    with pytest.raises(ValueError, match="seed"):
        make(seed=-1, checkpoint=folder)
    with pytest.raises(ValueError, match="checkpoint"):
        make(checkpoint=3)


@pytest.mark.parametrize(
    ("module_name", "hint"),
    [
        ("neural_comapping", "train-comparator neural-comapping"),
        ("ans", "train-comparator ans"),
    ],
)
def test_missing_default_checkpoint_names_the_training_command(
    module_name, hint, tmp_path, monkeypatch
):
    """Both checkpoints ship in data/, so the default folder is pointed at an empty one: the
    error must name the command that trains the missing checkpoint."""
    import importlib

    module = importlib.import_module(f"cso_tutorial.cso.{module_name}")
    monkeypatch.setattr(module, "default_checkpoint", lambda: tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match=hint):
        make_policy(module.NAME)


def test_ans_refuses_an_env_without_map_channels(runs, states):
    obs, info = states[0]
    policy = make_ans_policy(checkpoint=runs["ans"])
    with pytest.raises(ValueError, match="map_channels"):
        policy.act({**obs, "map": np.zeros_like(obs["map"])}, info)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(episodes=0), "episodes"),
        (dict(seed=-1), "seed"),
        (dict(workers=0), "workers"),
        (dict(episodes_per_update=0), "episodes_per_update"),
        (dict(max_local_steps=0), "max_local_steps"),
        (dict(curriculum_fraction=1.5), "curriculum_fraction"),
        (dict(sensor="sonar"), "sensor"),
        (dict(gamma_per_local_step=1.5), "gamma_per_local_step"),
        (dict(path_cost_per_m=-1.0), "path_cost_per_m"),
        (dict(reward_scale=0.0), "reward_scale"),
        (dict(ppo="fast"), "ppo"),
        (dict(agent=AnsAgentConfig()), "agent"),
        (dict(out=None), "out"),
        (dict(progress="no"), "progress"),
    ],
)
@pytest.mark.parametrize("train", [train_neural_comapping, train_ans])
def test_bad_training_arguments_raise_naming_the_argument(train, kwargs, name, tmp_path):
    if train is train_ans and name == "agent":
        kwargs = dict(agent=TINY_NCM)
    args = dict(episodes=1, seed=0, out=tmp_path / "run")
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        train(**args)
    assert not (tmp_path / "run" / "train_log.csv").exists()


def test_training_into_a_folder_with_a_run_is_refused(runs):
    with pytest.raises(ValueError, match="already holds a run"):
        train_neural_comapping(1, 0, runs["ncm"])


def test_bad_agent_configs_raise():
    with pytest.raises(ValueError, match="prior"):
        NcmAgentConfig(actor=ActorConfig(prior="greedy-info"))
    with pytest.raises(ValueError, match="channels"):
        AnsActorConfig(channels=(0, 5))
    with pytest.raises(ValueError, match="channels"):
        AnsActorConfig(channels=(0, 0))
    with pytest.raises(ValueError, match="widths"):
        AnsActorConfig(widths=(4, 4, 4))
    with pytest.raises(ValueError, match="config"):
        NeuralCoMappingAgent(AnsAgentConfig())
    with pytest.raises(ValueError, match="config"):
        AnsAgent(TINY_NCM)
