"""Training loop of the CSO policy: CSV logs, checkpoints and bit-exact resume (tiny budgets).

Interruptions are simulated by making a function raise KeyboardInterrupt (what Ctrl-C raises)
at a chosen moment; every resumed run must end bit for bit where the uninterrupted run ends.
"""

from __future__ import annotations

import csv
import os
import shutil
import warnings
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
import torch

import cso_tutorial.cso.ppo_stage as ppo_stage
import cso_tutorial.cso.train as train_module
from cso_tutorial import files
from cso_tutorial.cli import main
from cso_tutorial.cso.agents import CsoAgentConfig
from cso_tutorial.cso.checkpoint import load_agent
from cso_tutorial.cso.critic import CriticConfig
from cso_tutorial.cso.rollout import tensor_obs
from cso_tutorial.cso.train import TrainConfig, env_config, scene_for_episode, train
from cso_tutorial.exploration.factory import make_env


def _tiny(episodes: int, **overrides) -> TrainConfig:
    settings = dict(
        episodes=episodes,
        episodes_per_update=1,
        max_local_steps=60,
        curriculum_fraction=1.0,
        checkpoint_every=1,
        val_every=0,
        val_scenes=1,
        val_max_local_steps=30,
        agent=CsoAgentConfig(critic=CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8))),
    )
    settings.update(overrides)
    return TrainConfig(**settings)


def _rows(path: Path) -> list[dict]:
    """A log's rows without the wall-time column."""
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]


def _assert_same_run(a: Path, b: Path) -> None:
    """Two run folders hold the same weights (newest and best) and the same logs."""
    for sub in ("latest", "."):
        wa, _ = load_agent(a / sub)
        wb, _ = load_agent(b / sub)
        for (name, pa), pb in zip(wa.state_dict().items(), wb.state_dict().values(), strict=True):
            assert torch.equal(pa, pb), f"{sub}: {name}"
    for log in ("train_log.csv", "episodes.csv"):
        assert _rows(a / log) == _rows(b / log), log


def _interrupt(monkeypatch, name: str, when) -> None:
    """Make ``<name>`` raise KeyboardInterrupt, where the PPO stage calls it, on the first call
    ``when`` accepts."""
    real = getattr(ppo_stage, name)

    def fake(*args, **kwargs):
        if when(*args, **kwargs):
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(ppo_stage, name, fake)


def test_curriculum_starts_with_small_and_middle_scenes():
    config = TrainConfig(episodes=100, curriculum_fraction=0.3)
    early = {scene_for_episode(config, k).category for k in range(30)}
    assert early <= {"small", "middle"}
    late = {scene_for_episode(config, k).category for k in range(30, 100)}
    assert {"large", "super-large"} <= late


def test_scene_of_an_episode_depends_only_on_the_seed_and_its_index():
    config = TrainConfig(episodes=100, curriculum_fraction=0.3)
    forward = [scene_for_episode(config, k).name for k in range(100)]
    # Drawn in another order, or from an equal but separate config: the same scenes (no state
    # carried from one call to the next, as a shared generator would).
    backward = [scene_for_episode(config, k).name for k in reversed(range(100))][::-1]
    assert backward == forward
    again = TrainConfig(episodes=100, curriculum_fraction=0.3)
    assert [scene_for_episode(again, k).name for k in (99, 42, 0)] == [
        forward[99],
        forward[42],
        forward[0],
    ]
    # ... and the seed matters: another seed draws another sequence.
    other = TrainConfig(episodes=100, curriculum_fraction=0.3, seed=1)
    assert [scene_for_episode(other, k).name for k in range(100)] != forward
    assert len(set(forward)) > 10  # not one scene over and over


def test_training_writes_logs_and_resume_is_bit_exact(tmp_path):
    straight = train(_tiny(2), tmp_path / "a", progress=False)
    with (straight / "train_log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["update"]) for r in rows] == [1, 2]
    for column in (
        "mean_return",
        "mean_coverage",
        "policy_loss",
        "value_loss",
        "approx_kl",
        "explained_variance",
    ):
        assert rows[0][column] != ""

    train(_tiny(1), tmp_path / "b", progress=False)
    with pytest.warns(UserWarning, match="extends the run from 1 to 2 episodes"):
        resumed = train(_tiny(2), tmp_path / "b", resume=True, progress=False)
    _assert_same_run(straight, resumed)
    with (resumed / "episodes.csv").open() as f:
        assert [int(r["episode"]) for r in csv.DictReader(f)] == [0, 1]

    with pytest.raises(ValueError, match="already holds a run"):
        train(_tiny(1), tmp_path / "a", progress=False)
    with pytest.raises(FileNotFoundError):
        train(_tiny(1), tmp_path / "nothing", resume=True, progress=False)


# --------------------------------------------------------------------------- interruptions


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory) -> Path:
    """A tiny run with validation, never interrupted."""
    return train(_tiny(3, val_every=1), tmp_path_factory.mktemp("straight") / "run", progress=False)


@pytest.fixture(scope="module")
def straight_run_without_validation(tmp_path_factory) -> Path:
    """The same without validation (its best weights are the last)."""
    return train(_tiny(3), tmp_path_factory.mktemp("straight") / "run", progress=False)


def _first_call(*args, **kwargs) -> bool:
    return True


def _episode(k: int):
    """Accepts the call of ``run_training_episode`` for episode ``k`` (its reset seed is ``k``)."""
    return lambda env, agent, plan, reset_seed, *rest, **kw: reset_seed == k


@pytest.mark.parametrize(
    "name, when, checkpoint_every",
    [
        ("evaluate_policy", _first_call, 1),  # the initial validation: before any checkpoint
        ("run_training_episode", _episode(0), 1),  # the first update
        ("run_training_episode", _episode(1), 5),  # update 2, before a checkpoint_every save
    ],
    ids=["initial-validation", "update-1", "update-2"],
)
def test_a_run_interrupted_anywhere_resumes_bit_exact(
    straight_run, tmp_path, monkeypatch, name, when, checkpoint_every
):
    config = _tiny(3, val_every=1, checkpoint_every=checkpoint_every)
    with monkeypatch.context() as patch:
        _interrupt(patch, name, when)
        with pytest.raises(KeyboardInterrupt):
            train(config, tmp_path / "run", progress=False)
    if name == "evaluate_policy":
        # Stopped before its first checkpoint: a new run in the folder works, and so does
        # --resume, which starts from the beginning.
        shutil.copytree(tmp_path / "run", tmp_path / "fresh")
        _assert_same_run(straight_run, train(config, tmp_path / "fresh", progress=False))
        with pytest.warns(UserWarning, match="starting the run from the beginning"):
            resumed = train(config, tmp_path / "run", resume=True, progress=False)
    else:
        with pytest.raises(ValueError, match="already holds a run"):
            train(config, tmp_path / "run", progress=False)
        resumed = train(config, tmp_path / "run", resume=True, progress=False)
    _assert_same_run(straight_run, resumed)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_a_checkpoint_save_interrupted_at_any_file_resumes_bit_exact(
    straight_run_without_validation, tmp_path, monkeypatch, k
):
    """Ctrl-C while ``latest/`` is rewritten after update 2, just before its k-th file lands."""
    run = tmp_path / "b"
    real_replace, landed = os.replace, []

    def replace(src, dst):
        log = run / "train_log.csv"
        if Path(dst).parent == run / "latest" and log.exists() and len(_rows(log)) == 2:
            landed.append(Path(dst).name)
            if len(landed) == k:
                raise KeyboardInterrupt
        return real_replace(src, dst)

    with monkeypatch.context() as patch:
        patch.setattr(os, "replace", replace)
        with pytest.raises(KeyboardInterrupt):
            train(_tiny(3), run, progress=False)
    if k > 1:  # agent.pt is new, config.json is not: refused, not paired with the wrong config
        with pytest.raises(ValueError, match="SHA-256"):
            load_agent(run / "latest")
    resumed = train(_tiny(3), run, resume=True, progress=False)
    _assert_same_run(straight_run_without_validation, resumed)


def test_resume_drops_log_lines_cut_short(tmp_path):
    straight = train(_tiny(2), tmp_path / "a", progress=False)
    run = tmp_path / "b"
    train(_tiny(1), run, progress=False)
    with (run / "train_log.csv").open("a") as f:
        f.write("1")  # an update-1x row cut short: it must not count as update 1
    with (run / "episodes.csv").open("a") as f:
        f.write("1,")  # cut in the middle of its first fields
    with pytest.warns(UserWarning, match="extends"):
        train(_tiny(2), run, resume=True, progress=False)
    _assert_same_run(straight, run)


def test_truncating_a_log_that_is_not_the_runs_fails_clearly(tmp_path):
    path = tmp_path / "train_log.csv"
    path.write_text("update,other\n1,2\n")
    with pytest.raises(ValueError, match="header must be"):
        train_module.truncate_csv(path, ["update", "x"], "update", 0)
    path.write_text("update,x\n1,2\n2\n3,4\n")
    with pytest.raises(ValueError, match="line 3 does not have"):
        train_module.truncate_csv(path, ["update", "x"], "update", 5)
    assert path.read_text() == "update,x\n1,2\n2\n3,4\n"  # left as it was


def test_resume_refuses_changed_settings_and_may_grow_the_budget(tmp_path):
    def two(episodes: int = 2, **overrides) -> TrainConfig:  # two episodes in one update
        return _tiny(episodes, episodes_per_update=2, **overrides)

    run = train(two(), tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match=r"seed: stored 0, given 1; max_local_steps: stored 60"):
        train(two(seed=1, max_local_steps=50), run, resume=True, progress=False)
    with pytest.raises(ValueError, match=r"ppo.learning_rate: stored 0.001, given 0.5"):
        config = two()
        config.ppo.learning_rate = 0.5
        train(config, run, resume=True, progress=False)
    with pytest.raises(ValueError, match="episodes: stored 2, given 1"):
        train(two(1), run, resume=True, progress=False)
    with pytest.raises(ValueError, match="already holds a run"):
        train(two(), run, progress=False)
    # A changed checkpoint_every is harmless; the same settings resume without a word.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        train(two(checkpoint_every=3), run, resume=True, progress=False)
    assert len(_rows(run / "train_log.csv")) == 1


# --------------------------------------------------------------------------- the command


def _no_training(*args, **kwargs):
    raise AssertionError("train() must not be reached")


def test_train_cso_checks_out_before_any_training(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("cso_tutorial.commands.train_cso.train", _no_training)
    a_file = tmp_path / "taken"
    a_file.write_text("keep me")
    assert main(["train-cso", "--out", str(a_file), "--no-progress"]) == 2
    assert "is a file" in capsys.readouterr().err
    assert a_file.read_text() == "keep me"
    assert main(["train-cso", "--out", str(a_file / "sub"), "--no-progress"]) == 2
    assert "cannot create" in capsys.readouterr().err
    assert main(["train-cso", "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(files.shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    assert main(["train-cso", "--out", str(tmp_path / "full"), "--no-progress"]) == 2
    assert "MiB free" in capsys.readouterr().err


def test_train_cso_resume_keeps_the_stored_settings(tmp_path, monkeypatch):
    run = train(_tiny(1, seed=3), tmp_path / "run", progress=False)
    seen = {}
    monkeypatch.setattr(
        "cso_tutorial.commands.train_cso.train",
        lambda config, out, **kw: seen.update(config=config, **kw) or Path(out),
    )
    assert main(["train-cso", "--out", str(run), "--resume", "--episodes", "4"]) == 0
    assert seen["resume"] and seen["config"].seed == 3 and seen["config"].episodes == 4
    assert seen["config"].max_local_steps == 60  # stored, not the default 1000


def test_behaviour_cloning_fits_the_teacher(tmp_path):
    from cso_tutorial.cso.agents import CsoAgent
    from cso_tutorial.cso.imitation import behaviour_cloning, collect_demonstrations
    from cso_tutorial.exploration import ExplorationEnv, make_config, make_policy
    from cso_tutorial.exploration.scenes import scenes

    torch.manual_seed(0)
    env = ExplorationEnv(config=make_config(sensor="lidar", max_steps=200, map_channels=False))
    plans = [(s.floorplan(), k) for k, s in enumerate(scenes("train", ("middle",))[:2])]
    demos = collect_demonstrations(env, make_policy("greedy-info"), plans)
    assert demos["nodes"].shape[1:] == (96, 5) and len(demos["actions"]) >= 4
    assert demos["action_mask"][torch.arange(len(demos["actions"])), demos["actions"]].all()
    agent = CsoAgent(CsoAgentConfig(critic=CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8))))
    stats = behaviour_cloning(agent, demos, epochs=60, generator=torch.Generator().manual_seed(0))
    assert stats["bc_accuracy"] >= 0.8, stats


def test_train_cso_takes_the_regime(tmp_path, monkeypatch):
    seen = {}

    def record(config, out, **kwargs):
        seen["sensor"], seen["reward"] = config.sensor, config.reward
        seen["prior"] = config.agent.actor.prior
        raise SystemExit(0)

    monkeypatch.setattr("cso_tutorial.commands.train_cso.train", record)
    with pytest.raises(SystemExit):
        main(["train-cso", "--sensor", "depth", "--reward", "time", "--prior", "greedy-info",
              "--no-progress", "--out", str(tmp_path / "run")])  # fmt: skip
    assert seen == {"sensor": "depth", "reward": "time", "prior": "greedy-info"}
    assert make_env(env_config(50, False, False, "depth")).config.sensor == "depth"
    stored = TrainConfig().to_dict()
    del stored["sensor"], stored["reward"]  # a config written before either existed
    old = TrainConfig.from_dict(stored)
    assert (old.sensor, old.reward) == ("lidar", "area")
    env = make_env(env_config(50, False, False, "lidar", "time"))
    assert env.config.reward == "time"
    with pytest.raises(SystemExit):
        main(["train-cso", "--sensor", "sonar"])


def test_training_episodes_can_run_in_the_decision_model(tmp_path):
    from cso_tutorial.exploration.decision_model import DecisionModel, ModelRolloutEnv

    env = ModelRolloutEnv(make_env(env_config(60, False, False, "depth")))
    plan = scene_for_episode(TrainConfig(), 0).floorplan()
    obs, _ = env.reset(seed=3, options={"plan": plan})
    assert isinstance(env.model, DecisionModel) and set(obs) >= {"nodes", "edges", "action_mask"}
    obs, _, _, _, info = env.step(int(obs["action_mask"].argmax()))
    assert obs["nodes"].shape == env.env.observation_space["nodes"].shape
    assert info["global_steps"] == 1 and env.env.global_steps == 0  # the pymunk env is left alone
    with pytest.raises(ValueError, match="TrainConfig.rollouts must be one of env, model"):
        TrainConfig(rollouts="gpu")
    with pytest.raises(ValueError, match="TrainConfig.reward must be one of area, time"):
        TrainConfig(reward="speed")
    with pytest.raises(ValueError, match="ModelRolloutEnv needs an ExplorationEnv"):
        ModelRolloutEnv(object())


def test_rollouts_in_two_workers_give_the_run_of_one(tmp_path):
    from cso_tutorial.cso.actor import ActorConfig

    def config(workers: int) -> TrainConfig:
        cfg = _tiny(
            8,
            episodes_per_update=2,
            checkpoint_every=10,  # updates 2 and 3 run their critic beside the next episodes
            rollouts="model",
            reward="time",
            sensor="depth",
            workers=workers,
            agent=CsoAgentConfig(
                actor=ActorConfig(prior="greedy-mix"),
                critic=CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8)),
            ),
        )
        cfg.ppo.kl_ref_coef = 0.5
        return cfg

    one = train(config(1), tmp_path / "one", progress=False)
    two = train(config(2), tmp_path / "two", progress=False)
    _assert_same_run(one, two)
    rows = _rows(two / "train_log.csv")
    assert [int(r["samples"]) > 0 for r in rows] == [True] * 4
    assert all(float(r["kl_ref"]) >= 0.0 and r["value_loss"] != "" for r in rows)
    ref, _ = load_agent(two / "reference")  # the penalty's reference: the starting weights
    assert ref.actor.prior_weights.tolist() == [2.0, 0.0]


def test_the_kl_penalty_is_zero_at_the_reference_and_pulls_back_towards_it():
    from cso_tutorial.cso.actor import ActorConfig
    from cso_tutorial.cso.agents import CsoAgent
    from cso_tutorial.cso.ppo import ppo_update

    torch.manual_seed(0)
    cfg = CsoAgentConfig(
        actor=ActorConfig(prior="greedy-mix"),
        critic=CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8)),
    )
    agent, reference = CsoAgent(cfg), CsoAgent(cfg)
    reference.load_state_dict(agent.state_dict())
    env = make_env(env_config(60, False, True, "depth"))
    obs, _ = env.reset(seed=0, options={"plan": scene_for_episode(TrainConfig(), 0).floorplan()})
    while obs["action_mask"].sum() < 3:  # a state where the two greedy orders can differ
        obs, *_ = env.step(int(obs["action_mask"].argmax()))
    tobs = tensor_obs(obs)
    with torch.no_grad():
        agent.actor.prior_weights[1] = 3.0  # moved away from the reference
        action, logprob, _, value = agent.get_action_and_value(tobs)
    rollout = {
        "obs": {k: v[None] for k, v in tobs.items()},
        "actions": action[None],
        "logprobs": logprob[None],
        "rewards": value[None].clone(),  # advantage 0: only the penalty moves the policy
        "dones": torch.ones(1, 1),
        "values": value[None],
    }
    ppo = train_module.default_ppo()
    ppo.kl_ref_coef, ppo.norm_adv, ppo.update_epochs, ppo.target_kl = 10.0, False, 20, None
    opt = torch.optim.Adam(agent.actor.parameters(), lr=0.05)
    first = ppo_update(agent, opt, rollout, torch.zeros(1), ppo, reference=reference)
    later = ppo_update(agent, opt, rollout, torch.zeros(1), ppo, reference=reference)
    assert first["kl_ref"] > later["kl_ref"] >= 0.0
    assert agent.actor.prior_weights[1] < 3.0
    same = ppo_update(reference, opt, rollout, torch.zeros(1), ppo, reference=reference)
    assert same["kl_ref"] == pytest.approx(0.0, abs=1e-6)


def test_bucketed_minibatches_cover_every_sample_once_per_epoch_grouped_by_size():
    from cso_tutorial.cso import ppo as ppo_module

    seen: list[torch.Tensor] = []

    class Probe(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.actor = torch.nn.Linear(1, 1)
            self.critic = torch.nn.Linear(1, 1)

        def get_action_and_value(self, obs, action=None, generator=None):
            seen.append(obs[:, 0].clone())
            logit = self.actor(obs).squeeze(-1)
            return action, logit * 0, logit * 0, self.critic(obs).squeeze(-1)

    t = 12
    obs = torch.arange(t, dtype=torch.float32).reshape(t, 1, 1)
    sizes = torch.tensor([5, 1, 3, 1, 5, 3, 2, 2, 4, 4, 6, 6]).reshape(t, 1)
    rollout = {
        "obs": obs,
        "actions": torch.zeros(t, 1),
        "logprobs": torch.zeros(t, 1),
        "rewards": torch.randn(t, 1, generator=torch.Generator().manual_seed(0)),
        "dones": torch.zeros(t, 1),
        "values": torch.zeros(t, 1),
        "sizes": sizes,
    }
    config = ppo_module.PPOConfig(num_minibatches=6, update_epochs=2, bucket_minibatches=True)
    agent = Probe()
    opt = ppo_module.make_optimizer(agent, config)
    ppo_module.ppo_update(agent, opt, rollout, torch.zeros(1), config, generator=torch.Generator())
    assert len(seen) == 12  # 6 minibatches of 2, two epochs
    flat = sizes.reshape(-1)
    for epoch in (seen[:6], seen[6:]):
        assert sorted(torch.cat(epoch).long().tolist()) == list(range(t))
        for mb in epoch:  # the two samples of each size share a minibatch
            a, b = (int(i) for i in mb)
            assert flat[a] == flat[b]


def test_a_training_episode_values_its_states_in_one_batch_and_can_hide_the_ground_truth():
    from cso_tutorial.cso.agents import CsoAgent
    from cso_tutorial.cso.ppo import RolloutBuffer

    torch.manual_seed(0)
    agent = CsoAgent(CsoAgentConfig(critic=CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8))))
    env = make_env(env_config(60, False, True, "depth"))
    plan = scene_for_episode(TrainConfig(), 0).floorplan()
    stored = {}
    for privileged in (True, False):
        buffer = RolloutBuffer()
        train_module.run_training_episode(
            env, agent, plan, 0, buffer, torch.Generator().manual_seed(1), 0.99, 1.0,
            privileged=privileged,
        )  # fmt: skip
        maps = torch.cat([o["map"] for o in buffer.obs])
        assert maps.dtype == torch.uint8 and len(buffer) > 1
        with torch.no_grad():  # the batched values are the per-state values
            one_by_one = torch.cat([agent.get_value({"map": m[None]}) for m in maps])
        torch.testing.assert_close(torch.cat(buffer.values), one_by_one, atol=1e-5, rtol=1e-5)
        stored[privileged] = maps
    explorable = train_module.EXPLORABLE_CHANNEL
    assert stored[True][:, explorable].any() and not stored[False][:, explorable].any()
    others = [c for c in range(stored[True].shape[1]) if c != explorable]
    assert torch.equal(stored[True][:, others], stored[False][:, others])  # same episode


def test_augmented_training_draws_one_of_eight_symmetries_per_episode(tmp_path):
    run = train(_tiny(3, augment=True, critic_input="observed"), tmp_path / "aug", progress=False)
    rows = list(csv.DictReader((run / "episodes.csv").open()))
    picks = [int(r["symmetry"]) for r in rows]
    cfg = _tiny(3, augment=True)
    expected = [int(np.random.default_rng([cfg.seed, e, 8]).integers(8)) for e in range(3)]
    assert picks == expected
    plain = train(_tiny(3), tmp_path / "plain", progress=False)
    assert {r["symmetry"] for r in csv.DictReader((plain / "episodes.csv").open())} == {"0"}
    with pytest.raises(
        ValueError, match="TrainConfig.critic_input must be one of privileged, observed"
    ):
        TrainConfig(critic_input="oracle")
    with pytest.raises(ValueError, match="TrainConfig.update_threads must be an integer >= 1"):
        TrainConfig(update_threads=0)
