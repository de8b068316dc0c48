"""``study.load_model`` never unpickles a zip's contents: a crafted model zip cannot run code.

The attack: stable-baselines3 stores settings of a model as cloudpickle blobs inside the zip's
``data`` JSON and unpickles them in ``load``. The test puts a blob there that creates a file when
unpickled (checked first with ``pickle.loads``, the oracle that the payload is live) and asserts
that ``load_model`` either loads the model without creating the file or refuses the zip.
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

import cso_tutorial.navigation as nav
from cso_tutorial.navigation.study import load_model


class _Payload:
    """Unpickling this object opens (creates) ``path`` for writing: arbitrary code, in effect."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _blob(marker: Path) -> str:
    return base64.b64encode(pickle.dumps(_Payload(marker))).decode()


def _rewrite_data(src: Path, dest: Path, edit) -> Path:
    """Copy the zip ``src`` to ``dest`` with its ``data`` JSON passed through ``edit``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            raw = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(raw)
                edit(data)
                raw = json.dumps(data).encode()
            zout.writestr(item, raw)
    return dest


@pytest.fixture(scope="module")
def clean_zip(tmp_path_factory) -> Path:
    """A small PPO model of the simple env, trained one rollout (every pickled entry present)."""
    from stable_baselines3 import PPO

    path = tmp_path_factory.mktemp("zips") / "clean.zip"
    env = gym.make(nav.ENV_IDS["simple"])
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(32)
    model.save(path)
    return path


def _actions(model, n: int = 20) -> np.ndarray:
    env = gym.make(nav.ENV_IDS["simple"])
    obs, _ = env.reset(seed=3)
    out = []
    for _ in range(n):
        a, _ = model.predict(obs, deterministic=True)
        out.append(a)
        obs, *_ = env.step(a)
    return np.array(out)


def test_the_payload_is_live(tmp_path):
    marker = tmp_path / "live"
    pickle.loads(base64.b64decode(_blob(marker)))
    assert marker.exists()  # so a missing marker below means "not unpickled"


@pytest.mark.parametrize(
    "key", ["policy_class", "learning_rate", "observation_space", "ep_info_buffer", "_last_obs"]
)
def test_a_payload_in_a_known_entry_is_never_unpickled(clean_zip, tmp_path, key):
    marker = tmp_path / "pwned"

    def inject(data):
        if isinstance(data[key], dict):
            data[key][":serialized:"] = _blob(marker)
        else:  # a plain value (e.g. a constant learning rate): make it a pickled "function"
            data[key] = {":type:": "<class 'function'>", ":serialized:": _blob(marker)}

    bad = _rewrite_data(clean_zip, tmp_path / "bad.zip", inject)
    model = load_model(bad)  # every field it needs is rebuilt from readable JSON
    assert not marker.exists()
    np.testing.assert_array_equal(_actions(model), _actions(load_model(clean_zip)))


def test_a_payload_in_an_unknown_entry_is_refused(clean_zip, tmp_path):
    marker = tmp_path / "pwned"

    def inject(data):
        data["surprise"] = {":type:": "<class 'object'>", ":serialized:": _blob(marker)}

    bad = _rewrite_data(clean_zip, tmp_path / "bad.zip", inject)
    with pytest.raises(ValueError, match="surprise.*pickled"):
        load_model(bad)
    assert not marker.exists()


def test_a_class_outside_the_list_is_refused(clean_zip, tmp_path):
    def inject(data):
        data["policy_kwargs"] = {
            ":type:": "<class 'dict'>",
            ":serialized:": _blob(tmp_path / "pwned"),
            "optimizer_class": "<class 'os.system'>",
        }

    bad = _rewrite_data(clean_zip, tmp_path / "bad.zip", inject)
    with pytest.raises(ValueError, match="optimizer_class"):
        load_model(bad)
    assert not (tmp_path / "pwned").exists()


def test_not_a_model_zip_is_a_clear_error(tmp_path):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.zip"):
        load_model(junk)
    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("other", "x")
    with pytest.raises(ValueError, match="data"):
        load_model(empty)


def _optimizers(model) -> list:
    """The optimizer classes of a model (SAC has one for its actor and one for its critics)."""
    if hasattr(model, "actor"):
        return [type(model.actor.optimizer), type(model.critic.optimizer)]
    return [type(model.policy.optimizer)]


def test_every_study_configuration_round_trips(tmp_path):
    """Each configuration's zip (SAC's too) loads with the same actions, optimizer and
    schedules."""
    from cso_tutorial.navigation.study import ALGO_CONFIGS, RunSpec, build_model, make_vec_env

    extras = {"ppo": {"n_steps": 16, "batch_size": 16, "n_epochs": 1}}
    extras["sac"] = {"learning_starts": 8, "batch_size": 8, "buffer_size": 64}
    for config in ALGO_CONFIGS:
        spec = RunSpec(env="simple", config=config, n_envs=1, extra=extras.get(config[:3], {}))
        model = build_model(spec, make_vec_env(spec))
        model.learn(16)
        model.save(tmp_path / f"{config}.zip")
        loaded = load_model(tmp_path / f"{config}.zip")
        assert type(loaded) is type(model)
        np.testing.assert_array_equal(_actions(loaded), _actions(model))
        assert _optimizers(loaded) == _optimizers(model)
        for p in (1.0, 0.5, 0.1):
            assert loaded.lr_schedule(p) == model.lr_schedule(p)
            if hasattr(model, "clip_range"):
                assert loaded.clip_range(p) == model.clip_range(p)


def test_a_pickled_function_schedule_loads_for_prediction_only(tmp_path):
    from stable_baselines3 import PPO

    from cso_tutorial.navigation.checkpoints import LinearDecay

    env = gym.make(nav.ENV_IDS["simple"])
    model = PPO("MlpPolicy", env, learning_rate=lambda p: 3e-4 * p, n_steps=16, batch_size=16)
    model.save(tmp_path / "lambda.zip")
    loaded = load_model(tmp_path / "lambda.zip")
    np.testing.assert_array_equal(_actions(loaded), _actions(model))
    with pytest.raises(RuntimeError, match="learning_rate"):
        loaded.lr_schedule(0.5)
    again = load_model(tmp_path / "lambda.zip", learning_rate=LinearDecay(3e-4))
    assert again.lr_schedule(0.5) == pytest.approx(1.5e-4)


# ------------------------------------------------------------------------- members and limits
def _rewrite_member(src: Path, dest: Path, name: str, raw: bytes) -> Path:
    """Copy the zip ``src`` to ``dest`` with member ``name`` replaced by ``raw``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            zout.writestr(item.filename, raw if item.filename == name else zin.read(item))
    return dest


def test_a_pickle_payload_in_a_weights_member_is_refused_naming_the_member(clean_zip, tmp_path):
    import io

    import torch

    marker = tmp_path / "pwned"
    buffer = io.BytesIO()
    torch.save({"mlp_extractor.weight": _Payload(marker)}, buffer)
    bad = _rewrite_member(clean_zip, tmp_path / "bad.zip", "policy.pth", buffer.getvalue())
    with pytest.raises(ValueError) as err:
        load_model(bad)
    message = str(err.value)
    assert message.startswith(f"{bad}: member 'policy.pth': not a readable torch state dict")
    assert "refused it: UnpicklingError: Unsupported global: GLOBAL io.open" in message
    assert "\n" not in message and "Re-running" not in message  # no advice to load it unsafely
    assert not marker.exists()


def test_a_weights_member_that_is_no_torch_file_is_refused(clean_zip, tmp_path):
    bad = _rewrite_member(clean_zip, tmp_path / "bad.zip", "policy.optimizer.pth", b"junk" * 9)
    with pytest.raises(ValueError, match=r"bad\.zip: member 'policy\.optimizer\.pth': not a"):
        load_model(bad)


def _zip_with_data_of(path: Path, size: int) -> Path:
    """A zip whose ``data`` member inflates to ``size`` bytes of spaces, written in chunks."""
    chunk = b" " * (1 << 20)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open("data", "w", force_zip64=True) as fh:
            for _ in range(size // len(chunk)):
                fh.write(chunk)
            fh.write(b" " * (size % len(chunk)))
    return path


def test_a_data_member_that_inflates_past_its_limit_is_refused_unread(tmp_path):
    import tracemalloc

    from cso_tutorial.navigation.checkpoints import MAX_DATA_BYTES

    bomb = _zip_with_data_of(tmp_path / "bomb.zip", 300 * (1 << 20))
    assert bomb.stat().st_size < 1 << 20  # 300 MB of spaces in a small zip
    tracemalloc.start()
    try:
        with pytest.raises(
            ValueError,
            match=rf"bomb\.zip: member 'data' \(uncompressed\) is 314,572,800 bytes, above the "
            rf"limit of {MAX_DATA_BYTES:,} bytes",
        ):
            load_model(bomb)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * (1 << 20)  # the member was never inflated


def test_members_beyond_the_limits_are_refused(clean_zip, tmp_path, monkeypatch):
    import cso_tutorial.navigation.checkpoints as checkpoints

    monkeypatch.setattr(checkpoints, "MAX_MEMBER_BYTES", 1000)
    with pytest.raises(ValueError, match=r"clean\.zip: member '\w+\.pth' \(uncompressed\) is"):
        load_model(clean_zip)
    monkeypatch.undo()
    monkeypatch.setattr(checkpoints, "MAX_UNPACKED_BYTES", 1000)
    with pytest.raises(ValueError, match=r"clean\.zip: the members' total is [\d,]+ bytes, above"):
        load_model(clean_zip)
    monkeypatch.undo()
    monkeypatch.setattr(checkpoints, "MAX_ZIP_BYTES", 1000)
    with pytest.raises(ValueError, match=r"clean\.zip: the model zip is [\d,]+ bytes, above"):
        load_model(clean_zip)
    monkeypatch.undo()
    many = tmp_path / "many.zip"
    with zipfile.ZipFile(many, "w") as zf:
        for k in range(checkpoints.MAX_MEMBERS + 1):
            zf.writestr(f"m{k}", "")
    with pytest.raises(ValueError, match=rf"many\.zip: {checkpoints.MAX_MEMBERS + 1} members"):
        load_model(many)


def test_a_data_json_nested_too_deeply_is_refused(tmp_path):
    deep = tmp_path / "deep.zip"
    with zipfile.ZipFile(deep, "w") as zf:
        zf.writestr("data", "[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match=r"deep\.zip: member 'data': JSON nested too deeply"):
        load_model(deep)
    nested = tmp_path / "nested.zip"
    with zipfile.ZipFile(nested, "w") as zf:
        zf.writestr("data", json.dumps({"policy_kwargs": [[[[[[[[0]]]]]]]] * 1} | deep_dict(40)))
    with pytest.raises(ValueError, match=r"nested\.zip: member 'data': JSON nested 41 lists"):
        load_model(nested)


def deep_dict(depth: int) -> dict:
    """``{"k": {"k": ... {}}}``, ``depth`` objects deep."""
    value: dict = {}
    for _ in range(depth - 1):
        value = {"k": value}
    return {"deep": value}
