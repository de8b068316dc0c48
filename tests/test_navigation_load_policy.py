"""``load_policy`` acts on the raw env's observations as the model acted behind its wrappers.

The oracle is stable-baselines3 itself: a tiny PPO trained (a couple of rollouts) behind SB3's
``VecFrameStack`` and ``VecNormalize``, in both orders, saved with :func:`save_policy`. Its own
``predict`` on the wrapped VecEnv's observations must equal ``load_policy(path).act`` on the
observations of a plain env stepped with the same seed and actions, bit for bit. Missing and
malformed files must fail with an error that names the file, and nothing is ever unpickled.
"""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

import cso_tutorial.navigation as nav


def simple_env() -> gym.Env:
    return nav.ShortRangeNavSimpleEnv(max_episode_steps=25)  # short: episodes end in the test


def wrapped(kind: str, make=simple_env):
    """A one-env VecEnv behind the wrappers of ``kind`` and the VecNormalize (or None)."""
    venv = DummyVecEnv([make])
    if kind == "plain":
        return venv, None
    if kind == "stack":
        return VecFrameStack(venv, 2), None
    if kind == "stack_then_norm":
        norm = VecNormalize(VecFrameStack(venv, 2), norm_reward=False)
        return norm, norm
    inner = VecNormalize(venv, norm_reward=False)  # "norm_then_stack"
    return VecFrameStack(inner, 2), inner


def train_and_save(kind: str, path: Path):
    venv, norm = wrapped(kind)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)  # also moves the VecNormalize statistics away from their start
    if norm is not None:
        norm.training = False  # the oracle below must not change them any more
    stack = 1 if kind == "plain" else 2
    nav.save_policy(model, path, normalisation=norm, frame_stack=stack)
    return model, venv


def compare(model, venv, policy, seed: int, steps: int = 60, make=simple_env) -> int:
    """Step the wrapped VecEnv (SB3's predict) and a plain env (``policy.act``) side by side;
    assert equal actions; return the number of episode ends crossed."""
    raw = make()
    venv.seed(seed)
    obs_v = venv.reset()
    obs, _ = raw.reset(seed=seed)
    policy.reset()
    ends = 0
    for _ in range(steps):
        want, _ = model.predict(obs_v, deterministic=True)
        got = policy.act(obs)
        np.testing.assert_array_equal(got, want[0])
        obs_v, _, done, _ = venv.step(want)
        obs, _, term, trunc, _ = raw.step(want[0])
        if term or trunc:
            assert done[0]
            ends += 1
            obs, _ = raw.reset()  # the VecEnv auto-resets (unseeded) in the same way
            policy.reset()
    return ends


@pytest.mark.parametrize("kind", ["plain", "stack", "stack_then_norm", "norm_then_stack"])
def test_load_policy_reproduces_the_models_deterministic_actions(kind, tmp_path):
    path = tmp_path / "model.zip"
    model, venv = train_and_save(kind, path)
    policy = nav.load_policy(path)
    assert policy.frame_stack == (1 if kind == "plain" else 2)
    assert (policy.normalisation is None) == (kind in ("plain", "stack"))
    if policy.normalisation is not None:
        want = 2 if kind == "norm_then_stack" else 4  # per frame, or over the whole stack
        assert policy.normalisation.size == want
        assert not np.allclose(policy.normalisation.var, 1.0)  # trained statistics
    assert compare(model, venv, policy, seed=3) >= 2  # across episode ends (stack emptied)


def test_a_frame_stack_is_read_off_the_observation_without_a_card(tmp_path):
    # the complex env (63 observations), a stack of 2, saved with model.save alone (as the
    # study's checkpoints are): 126 inputs over 63 give the stack
    venv, _ = wrapped("stack", make=nav.ShortRangeNavEnv)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, seed=1, device="cpu")
    model.save(tmp_path / "model.zip")
    policy = nav.load_policy(tmp_path / "model.zip")
    assert policy.frame_stack is None and policy.normalisation is None
    compare(model, venv, policy, seed=0, steps=30, make=nav.ShortRangeNavEnv)
    assert policy.frame_stack == 2


def test_a_json_normalisation_file_is_found_without_a_card(tmp_path):
    model, venv = train_and_save("stack_then_norm", tmp_path / "model.zip")
    (tmp_path / "model.policy.json").unlink()
    policy = nav.load_policy(tmp_path / "model.zip")  # model.vecnormalize.json, stack inferred
    assert policy.normalisation is not None and policy.frame_stack is None
    compare(model, venv, policy, seed=5, steps=30)


def test_the_evaluator_drives_a_loaded_policy(tmp_path):
    train_and_save("norm_then_stack", tmp_path / "m.zip")
    policy = nav.load_policy(tmp_path / "m.zip")
    results = nav.evaluate(simple_env(), policy, range(2))
    assert len(results) == 2 and all(r.steps <= 25 for r in results)
    again = nav.evaluate(simple_env(), policy, range(2))
    assert results == again  # reset per episode: nothing carried over


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("policy")
    train_and_save("stack_then_norm", folder / "model.zip")
    return folder


def copy_of(saved: Path, dest: Path) -> Path:
    for f in saved.iterdir():
        (dest / f.name).write_bytes(f.read_bytes())
    return dest / "model.zip"


def test_a_missing_model_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.zip"):
        nav.load_policy(tmp_path / "nothing.zip")


def test_a_malformed_model_names_the_file(tmp_path):
    bad = tmp_path / "broken.zip"
    bad.write_text("not a zip")
    with pytest.raises(ValueError, match="broken.zip"):
        nav.load_policy(bad)


def test_a_missing_normalisation_file_names_it(saved, tmp_path):
    path = copy_of(saved, tmp_path)
    (tmp_path / "model.vecnormalize.json").unlink()
    with pytest.raises(FileNotFoundError, match="model.vecnormalize.json"):
        nav.load_policy(path)


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: "{not json",
        lambda d: json.dumps(d | {"format": "sb3-pickle"}),
        lambda d: json.dumps(d | {"mean": d["mean"][:3]}),  # 3 means, 4 variances
        lambda d: json.dumps(d | {"mean": [0.0] * 3, "var": [1.0] * 3}),  # fits nothing
        lambda d: json.dumps(d | {"var": ["1"] * 4}),
        lambda d: json.dumps(d | {"clip_obs": None}),
        lambda d: json.dumps([1, 2]),
    ],
)
def test_a_malformed_normalisation_file_names_it(saved, tmp_path, edit):
    path = copy_of(saved, tmp_path)
    norm = tmp_path / "model.vecnormalize.json"
    norm.write_text(edit(json.loads(norm.read_text())))
    with pytest.raises(ValueError, match="model.vecnormalize.json"):
        nav.load_policy(path)


@pytest.mark.parametrize(
    "card",
    [
        "[]",
        '{"format": "cso_tutorial/policy-card-v1", "frame_stack": "two", "normalisation": null}',
        '{"format": "cso_tutorial/policy-card-v1", "frame_stack": 3, "normalisation": null}',
        '{"format": "cso_tutorial/policy-card-v1", "frame_stack": 1, "normalisation": "../x"}',
        '{"format": "other", "frame_stack": 1, "normalisation": null}',
    ],
)
def test_a_malformed_card_names_it(saved, tmp_path, card):
    path = copy_of(saved, tmp_path)
    (tmp_path / "model.policy.json").write_text(card)
    with pytest.raises(ValueError, match="model.policy.json"):
        nav.load_policy(path)


def test_an_observation_of_the_wrong_size_names_the_model(saved, tmp_path):
    policy = nav.load_policy(copy_of(saved, tmp_path))
    policy.reset()
    with pytest.raises(ValueError, match="model.zip"):
        policy.act(np.zeros(63, dtype=np.float32))
    policy.reset()
    policy.act(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match="model.zip"):  # a size change mid-episode, too
        policy.act(np.zeros(3, dtype=np.float32))


class _Payload:
    """Unpickling this object creates ``path``: arbitrary code, in effect."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_pickled_vecnormalize_is_refused_and_never_unpickled(saved, tmp_path):
    path = copy_of(saved, tmp_path)
    (tmp_path / "model.policy.json").unlink()
    (tmp_path / "model.vecnormalize.json").unlink()
    marker = tmp_path / "pwned"
    (tmp_path / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ValueError, match="vecnormalize.pkl"):
        nav.load_policy(path)
    assert not marker.exists()


def test_a_pickled_entry_in_the_zip_is_refused_and_never_unpickled(saved, tmp_path):
    path = copy_of(saved, tmp_path)
    marker = tmp_path / "pwned"
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            raw = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(raw)
                data["surprise"] = {":type:": "<class 'object'>", ":serialized:": blob}
                raw = json.dumps(data).encode()
            zout.writestr(item, raw)
    with pytest.raises(ValueError, match="bad.zip"):
        nav.load_policy(bad)
    assert not marker.exists()


def test_save_policy_rejects_a_bad_frame_stack(tmp_path):
    with pytest.raises(ValueError, match="frame_stack"):
        nav.save_policy(object(), tmp_path / "m.zip", frame_stack=0)
