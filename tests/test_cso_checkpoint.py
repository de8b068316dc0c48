"""CSO checkpoints refuse what would load silently wrong: NaN/inf weights, a mismatched pair."""

from __future__ import annotations

import json
import math

import pytest
import torch

from cso_tutorial.cso.agents import CsoAgent, CsoAgentConfig
from cso_tutorial.cso.checkpoint import (
    AGENT_FILE,
    CONFIG_FILE,
    TRAIN_STATE_FILE,
    load_agent,
    load_train_state,
    save_checkpoint,
)
from cso_tutorial.cso.critic import CriticConfig
from cso_tutorial.cso.ppo import PPOConfig, make_optimizer

SMALL = CsoAgentConfig(critic=CriticConfig(widths=(4, 8, 8, 4, 2), hidden=(16, 8)))


def _agent(seed: int = 0) -> CsoAgent:
    torch.manual_seed(seed)
    return CsoAgent(SMALL)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_load_agent_refuses_non_finite_weights(tmp_path, bad):
    agent = _agent()
    with torch.no_grad():
        agent.critic.head[2].bias[0] = bad
    save_checkpoint(tmp_path, agent)
    kind = "NaN" if math.isnan(bad) else "inf"
    with pytest.raises(
        ValueError, match=rf"agent\.pt: tensor 'critic\.head\.2\.bias' .*\({kind}\)"
    ):
        load_agent(tmp_path)


def test_load_train_state_refuses_non_finite_weights_and_optimiser_state(tmp_path):
    agent = _agent()
    optimizer = make_optimizer(agent, PPOConfig())
    first = next(agent.actor.parameters())
    first.grad = torch.ones_like(first)
    optimizer.step()
    state = optimizer.state_dict()
    state["state"][0]["exp_avg_sq"][0] = float("nan")
    save_checkpoint(tmp_path, agent, train_state={"optimizer": state, "update": 1})
    with pytest.raises(
        ValueError, match=r"train_state\.pt: tensor 'optimizer\.state\.0\.exp_avg_sq'"
    ):
        load_train_state(tmp_path)
    with torch.no_grad():
        first.fill_(float("nan"))
    save_checkpoint(tmp_path, agent, train_state={"update": 1})
    with pytest.raises(
        ValueError, match=r"train_state\.pt: tensor 'actor\..*' holds \d+ non-finite"
    ):
        load_train_state(tmp_path)


def test_train_state_alone_restores_the_agent(tmp_path):
    agent = _agent(1)
    save_checkpoint(tmp_path, agent, train_state={"update": 7})
    (tmp_path / AGENT_FILE).unlink()
    (tmp_path / CONFIG_FILE).unlink()
    restored, state = load_train_state(tmp_path)
    assert state == {"update": 7}
    for (name, a), b in zip(
        agent.state_dict().items(), restored.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b), name
    with pytest.raises(ValueError, match="reserved"):
        save_checkpoint(tmp_path, agent, train_state={"agent": 1})


def test_load_agent_refuses_weights_of_another_save(tmp_path):
    """What a save interrupted between agent.pt and config.json leaves: new weights, old JSON."""
    save_checkpoint(tmp_path / "old", _agent(0), {"update": 1})
    save_checkpoint(tmp_path / "new", _agent(1), {"update": 2})
    (tmp_path / "new" / CONFIG_FILE).replace(tmp_path / "old" / CONFIG_FILE)
    with pytest.raises(
        ValueError, match=r"agent\.pt is not the file .*config\.json was saved with"
    ):
        load_agent(tmp_path / "old")


def test_a_checkpoint_without_the_hash_still_loads(tmp_path):
    """Checkpoints written before ``agent_sha256`` existed (the shipped one) load unchecked."""
    agent = _agent()
    save_checkpoint(tmp_path, agent, {"update": 3})
    config = json.loads((tmp_path / CONFIG_FILE).read_text())
    del config["agent_sha256"]
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    loaded, stored = load_agent(tmp_path)
    assert stored["update"] == 3
    assert torch.equal(loaded.critic.head[2].bias, agent.critic.head[2].bias)
    assert not (tmp_path / TRAIN_STATE_FILE).exists()


def test_an_older_train_state_takes_the_weights_from_agent_pt(tmp_path):
    agent = _agent(2)
    save_checkpoint(tmp_path, agent, train_state={"update": 4})
    torch.save({"update": 4}, tmp_path / TRAIN_STATE_FILE)  # as written before the weights moved in
    with pytest.warns(UserWarning, match="older version"):
        restored, state = load_train_state(tmp_path)
    assert state == {"update": 4}
    assert torch.equal(restored.critic.head[2].bias, agent.critic.head[2].bias)


# ------------------------------------------------------------------------ damaged or huge files
def _resumable_run(out, **leave_out):
    """A run folder whose ``latest/`` holds a resumable checkpoint of a tiny config, with the
    ``train_state`` keys named in ``leave_out`` left out."""
    from cso_tutorial.cso.train import TrainConfig

    config = TrainConfig(episodes=2, episodes_per_update=1, val_every=0, agent=SMALL)
    agent = CsoAgent(SMALL)
    state = {
        "optimizer": make_optimizer(agent, config.ppo).state_dict(),
        "generator": torch.Generator().manual_seed(0).get_state(),
        "update": 0,
        "best_val": -1.0,
        "seconds": 0.0,
        "train": config.to_dict(),
    }
    state = {k: v for k, v in state.items() if k not in leave_out}
    save_checkpoint(out / "latest", agent, {"train": config.to_dict()}, train_state=state)
    return out / "latest" / TRAIN_STATE_FILE


def test_load_train_state_names_every_missing_required_key(tmp_path):
    from cso_tutorial.cso.train import RESUME_KEYS

    path = _resumable_run(tmp_path, optimizer=1, seconds=1)
    with pytest.raises(ValueError) as err:
        load_train_state(tmp_path / "latest", required=RESUME_KEYS)
    assert str(err.value).startswith(
        f"{path}: missing required key(s) 'optimizer', 'seconds'; a resumable training state "
        "holds 'optimizer', 'generator', 'update', 'best_val', 'seconds'"
    )
    _, state = load_train_state(tmp_path / "latest")  # nothing required: loads
    assert "optimizer" not in state


def test_resume_without_the_optimizer_state_is_one_line_before_any_work(tmp_path, capsys):
    from cso_tutorial.cli import main

    path = _resumable_run(tmp_path / "run", optimizer=1)
    before = sorted(p.name for p in (tmp_path / "run").rglob("*"))
    assert main(["train-cso", "--out", str(tmp_path / "run"), "--resume", "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"error: {path}: missing required key(s) 'optimizer'; " + (
        "a resumable training state holds 'optimizer', 'generator', 'update', 'best_val', "
        "'seconds' (the file is damaged or was not written by this training)\n"
    )
    assert captured.out == ""
    assert sorted(p.name for p in (tmp_path / "run").rglob("*")) == before  # nothing written


def test_resume_refuses_a_state_of_the_wrong_kind_naming_the_key(tmp_path):
    from cso_tutorial.cso.train import TrainConfig, train

    config = TrainConfig(episodes=2, episodes_per_update=1, val_every=0, agent=SMALL)
    path = _resumable_run(tmp_path / "run")
    state = torch.load(path, weights_only=True)
    state["generator"] = torch.zeros(3, dtype=torch.uint8)
    torch.save(state, path)
    with pytest.raises(ValueError, match=rf"{path}: key 'generator' does not restore this run"):
        train(config, tmp_path / "run", resume=True, progress=False)
    state["generator"], state["update"] = torch.Generator().get_state(), "7"
    torch.save(state, path)
    with pytest.raises(ValueError, match=rf"{path}: key 'update' must be an int >= 0, got '7'"):
        train(config, tmp_path / "run", resume=True, progress=False)


def test_a_pickle_payload_in_agent_pt_is_refused_without_unsafe_advice(tmp_path):
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    save_checkpoint(tmp_path, _agent())
    torch.save({"x": Payload()}, tmp_path / AGENT_FILE)
    with pytest.raises(ValueError) as err:
        load_agent(tmp_path)
    message = str(err.value)
    assert message.startswith(f"{tmp_path / AGENT_FILE}: not a readable torch state dict")
    assert "UnpicklingError: Unsupported global: GLOBAL io.open" in message  # the reason
    assert "\n" not in message and "Re-running" not in message  # no advice to load it unsafely
    assert not marker.exists()


def test_a_torch_file_in_the_old_format_is_refused(tmp_path):
    save_checkpoint(tmp_path, _agent())
    state = torch.load(tmp_path / AGENT_FILE, weights_only=True)
    torch.save(state, tmp_path / AGENT_FILE, _use_new_zipfile_serialization=False)
    with pytest.raises(ValueError, match=r"agent\.pt: not a readable torch state dict \(not in"):
        load_agent(tmp_path)


def test_files_above_the_limits_are_refused_unread(tmp_path, monkeypatch):
    import cso_tutorial.cso.checkpoint as checkpoint

    save_checkpoint(tmp_path, _agent())
    monkeypatch.setattr(checkpoint, "MAX_TORCH_BYTES", 1000)
    with pytest.raises(ValueError, match=r"agent\.pt: the torch file is [\d,]+ bytes, above the "):
        load_agent(tmp_path)
    monkeypatch.undo()
    (tmp_path / CONFIG_FILE).write_bytes(b" " * checkpoint.MAX_CONFIG_BYTES + b"{}")
    with pytest.raises(ValueError, match=r"config\.json: the checkpoint config is 1,048,578 "):
        load_agent(tmp_path)
    (tmp_path / CONFIG_FILE).write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match=r"config\.json: JSON nested too deeply"):
        load_agent(tmp_path)
