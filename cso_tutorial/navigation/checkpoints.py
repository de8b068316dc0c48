"""Model zips of the navigation study: load them without unpickling anything.

A stable-baselines3 zip holds the network weights (``*.pth``, read by ``torch.load`` with
``weights_only=True``, which only builds tensors and plain containers) and a JSON file ``data``
with the model's settings. SB3 stores every setting JSON cannot hold (the policy class, the
spaces, schedules, buffers) as a cloudpickle blob, a dict with a ``":serialized:"`` key, and its
``load`` unpickles those blobs: a crafted zip runs any code it likes at that moment.

:func:`load_model` therefore reads ``data`` first and rebuilds every pickled entry from its
readable fields instead (:data:`REBUILT`), passing the results to SB3 as ``custom_objects``, the
documented way of replacing an entry; SB3 unpickles no entry it finds there. A zip with a pickled
entry outside :data:`REBUILT` is refused with a ``ValueError`` before SB3 opens it.

What is rebuilt, and how:

* ``policy_class``: ``ActorCriticPolicy`` (the ``"MlpPolicy"`` of PPO and A2C) or, when the
  blob's readable ``__module__`` is SB3's SAC policies, ``SACPolicy`` (SAC's ``"MlpPolicy"``).
* ``observation_space``, ``action_space``: a ``Box`` from the dtype, shape and bounds SB3 writes
  beside the blob.
* ``learning_rate``, ``clip_range``, ``clip_range_vf``: a constant (``ConstantSchedule(val=x)``)
  or a :class:`LinearDecay` from their readable fields. A schedule saved as a plain function (zips
  written before :class:`LinearDecay`) has no readable fields: it becomes a
  :class:`ScheduleNotLoaded`, fine for prediction, an error if training calls it. Pass
  ``learning_rate=`` to train such a model further
  (:func:`~cso_tutorial.navigation.study.train_run` does, from the run's configuration).
* ``policy_kwargs``: its readable entries, with classes (optimizer, activation, features
  extractor) looked up by name in a short list of torch and SB3 classes.
* ``train_freq`` (SAC): a named tuple with no readable fields; rebuilt as SB3's default
  ``(1, "step")``, the study's value, or as ``load_model(..., train_freq=)`` says.
* ``lr_schedule``, ``rollout_buffer_class``, ``replay_buffer_class``, ``_last_obs``,
  ``_last_episode_starts``, ``_last_original_obs``, ``ep_info_buffer``, ``ep_success_buffer``:
  ``None``. SB3 rebuilds the first three from the other settings; the rest is state of the last
  rollout and of the training log, which SB3 resets before training when it is missing (it
  discards ``_last_obs`` anyway when an env is passed).

**Limits.** A zip is read within fixed limits (:mod:`cso_tutorial.limits`), checked against the
sizes its headers declare before anything is inflated: the file at most :data:`MAX_ZIP_BYTES`
(256 MiB), at most :data:`MAX_MEMBERS` (64) members, the ``data`` JSON at most
:data:`MAX_DATA_BYTES` (16 MiB uncompressed) and nested at most :data:`MAX_DATA_DEPTH` (32)
levels, any other member at most :data:`MAX_MEMBER_BYTES` (256 MiB), all members together at
most :data:`MAX_UNPACKED_BYTES` (512 MiB). The shipped zips are about 2 MB, their ``data`` 31 kB.
Every ``*.pth`` member is loaded once with ``torch.load(..., weights_only=True)`` before SB3
opens the zip, so one that holds anything but tensors and plain containers (a pickled object)
is refused with a ``ValueError`` naming the zip and the member; SB3 then reads the very bytes
that were checked.

SAC's replay buffer is not part of the zip. :func:`save_replay_buffer` writes it as a plain
``.npz`` of arrays (SB3's ``save_replay_buffer`` pickles it) and :func:`load_replay_buffer` reads
it back with ``allow_pickle=False``, so a resumed SAC run keeps its experience.
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..limits import MiB, check_zip, load_torch, parse_json, read_bytes, read_member

#: The key SB3 marks a cloudpickled entry of ``data`` with.
SERIALIZED = ":serialized:"
#: Limits on a model zip (see the module docstring): the file, its number of members, the
#: ``data`` JSON (uncompressed bytes and nesting depth), any other member, all members together.
MAX_ZIP_BYTES = 256 * MiB
MAX_MEMBERS = 64
MAX_DATA_BYTES = 16 * MiB
MAX_DATA_DEPTH = 32
MAX_MEMBER_BYTES = 256 * MiB
MAX_UNPACKED_BYTES = 512 * MiB
_HINT = "the limits are constants of cso_tutorial.navigation.checkpoints"


@dataclass(frozen=True)
class LinearDecay:
    """A learning rate decayed linearly to 0 over the run: ``start * progress_remaining``.

    ``progress_remaining`` goes from 1 at the start of training to 0 at its end (SB3's
    convention). A module-level class rather than a lambda, so that a saved model's ``data``
    shows ``start`` in readable JSON and :func:`load_model` can rebuild it without unpickling.

    Attributes:
        start: Learning rate at the start of training.
    """

    start: float

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining


@dataclass(frozen=True)
class ScheduleNotLoaded:
    """Stands for a schedule a zip held as a pickled function, which is never unpickled.

    Calling it (as training does) raises ``RuntimeError``; prediction never calls it.

    Attributes:
        path: The model zip, for the message.
        key: The ``data`` entry (``"learning_rate"``, ``"clip_range"``, ...).
    """

    path: str
    key: str

    def __call__(self, progress_remaining: float) -> float:
        raise RuntimeError(
            f"{self.path}: its {self.key} schedule was saved as a pickled function, which "
            "load_model does not unpickle (it could run code); the model predicts, but to train "
            f"it further load it with the schedule given, e.g. load_model(path, learning_rate=...)"
        )


def _open_zip(path: Path) -> tuple[bytes, zipfile.ZipFile]:
    """The bytes of a model zip and the zip over them, its members' sizes checked."""
    if not path.exists():
        raise FileNotFoundError(f"model file {path} does not exist")
    raw = read_bytes(path, MAX_ZIP_BYTES, "the model zip", _HINT)
    try:
        zf = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile as err:
        raise ValueError(
            f"{path} is not a stable-baselines3 model zip (a zip with a JSON 'data' file): {err}"
        ) from None
    check_zip(
        zf,
        str(path),
        member_limit=MAX_MEMBER_BYTES,
        total_limit=MAX_UNPACKED_BYTES,
        max_members=MAX_MEMBERS,
        limits={"data": MAX_DATA_BYTES},
        hint=_HINT,
    )
    return raw, zf


def _data(zf: zipfile.ZipFile, path: Path) -> dict[str, Any]:
    """The parsed ``data`` member of an open model zip."""
    try:
        raw = read_member(zf, "data", MAX_DATA_BYTES, str(path))
    except KeyError:
        raise ValueError(
            f"{path} is not a stable-baselines3 model zip (a zip with a JSON 'data' file): it "
            "has no member 'data'"
        ) from None
    data = parse_json(raw, f"{path}: member 'data'", MAX_DATA_DEPTH)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: its 'data' file is not a JSON object")
    return data


def _check_weights(zf: zipfile.ZipFile, path: Path) -> None:
    """Load every ``*.pth`` member as SB3 will, ``weights_only``; ValueError naming the member."""
    for name in zf.namelist():
        if Path(name).suffix == ".pth":
            raw = read_member(zf, name, MAX_MEMBER_BYTES, str(path))
            load_torch(raw, f"{path}: member {name!r}", MAX_MEMBER_BYTES, _HINT)


def read_zip_data(path: str | Path) -> dict[str, Any]:
    """The ``data`` JSON of a model zip, parsed but not deserialised.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` is not a zip with a JSON object named ``data``, or exceeds a limit
            (see the module docstring).
    """
    path = Path(path)
    _, zf = _open_zip(path)
    with zf:
        return _data(zf, path)


def pickled_keys(data: dict[str, Any]) -> list[str]:
    """The entries of ``data`` that SB3 would unpickle (dicts with a ``":serialized:"`` key)."""
    return [k for k, v in data.items() if isinstance(v, dict) and SERIALIZED in v]


# ------------------------------------------------------------------------------ rebuilders
def _box(entry: dict[str, Any], where: str):
    """A ``gymnasium.spaces.Box`` from the readable fields SB3 writes beside a pickled Box."""
    from gymnasium import spaces

    if entry.get(":type:") != "<class 'gymnasium.spaces.box.Box'>":
        raise ValueError(f"{where}: only Box spaces are loaded, got {entry.get(':type:')!r}")
    dtype = entry.get("dtype")
    shape = entry.get("_shape")
    if dtype not in ("float32", "float64"):
        raise ValueError(f"{where}: dtype must be 'float32' or 'float64', got {dtype!r}")
    if not (isinstance(shape, list) and shape and all(isinstance(n, int) and n > 0 for n in shape)):
        raise ValueError(f"{where}: _shape must be a list of positive ints, got {shape!r}")
    low = _array(entry.get("low"), shape, dtype, f"{where}.low")
    high = _array(entry.get("high"), shape, dtype, f"{where}.high")
    return spaces.Box(low, high, dtype=np.dtype(dtype))


def _array(text: Any, shape: list[int], dtype: str, where: str) -> np.ndarray:
    """Parse numpy's printed form of an array (``"[ 0. -1.  0.008]"``) into ``shape``."""
    if not isinstance(text, str):
        raise ValueError(f"{where}: expected numpy's printed array, got {text!r}")
    tokens = text.replace("[", " ").replace("]", " ").split()
    try:
        values = np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{where}: not a list of numbers: {text[:80]!r}") from None
    if values.size != math.prod(shape) or np.isnan(values).any():
        raise ValueError(f"{where}: expected {math.prod(shape)} numbers, got {text[:80]!r}")
    return values.astype(dtype).reshape(shape)


_CONSTANT = re.compile(r"ConstantSchedule\(val=([^()]+)\)")
_LINEAR = re.compile(r"LinearDecay\(start=([^()]+)\)")


def _schedule(entry: dict[str, Any], where: str) -> float | LinearDecay | None:
    """A schedule from its readable fields; None when it was a plain function (nothing to read).

    Readable: SB3's ``FloatSchedule`` around a ``ConstantSchedule`` or a :class:`LinearDecay`
    (shown by their printed form), or a bare :class:`LinearDecay` (its ``start`` field).
    """
    kind = entry.get(":type:")
    if kind == f"<class '{LinearDecay.__module__}.LinearDecay'>":
        return LinearDecay(_finite(entry.get("start"), f"{where}.start"))
    if kind == "<class 'stable_baselines3.common.utils.FloatSchedule'>":
        text = str(entry.get("value_schedule", ""))
        if m := _CONSTANT.fullmatch(text):
            return _finite(m.group(1), where)
        if m := _LINEAR.fullmatch(text):
            return LinearDecay(_finite(m.group(1), where))
    return None


def _finite(value: Any, where: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")
    return x


def _classes_by_name() -> dict[str, type]:
    """The classes ``policy_kwargs`` may name, keyed by their printed form."""
    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor

    allowed = (
        torch.optim.Adam,
        torch.optim.AdamW,
        torch.optim.RMSprop,
        torch.optim.SGD,
        torch.nn.Tanh,
        torch.nn.ReLU,
        torch.nn.ELU,
        torch.nn.LeakyReLU,
        FlattenExtractor,
    )
    return {str(c): c for c in allowed}


#: ``policy_kwargs`` entries that hold a class (looked up by name) or plain JSON values.
_CLASS_KWARGS = ("optimizer_class", "activation_fn", "features_extractor_class")
_PLAIN_KWARGS = (
    "net_arch",
    "ortho_init",
    "log_std_init",
    "full_std",
    "use_expln",
    "squash_output",
    "share_features_extractor",
    "normalize_images",
    "use_sde",
    "n_critics",
    "clip_mean",
    "optimizer_kwargs",
    "features_extractor_kwargs",
)


def _policy_kwargs(entry: dict[str, Any], where: str) -> dict[str, Any]:
    """``policy_kwargs`` from its readable entries (classes by name from a short list)."""
    if entry.get(":type:") != "<class 'dict'>":
        raise ValueError(f"{where}: expected a dict, got {entry.get(':type:')!r}")
    classes = _classes_by_name()
    out: dict[str, Any] = {}
    for key, value in entry.items():
        if key in (":type:", SERIALIZED):
            continue
        if key in _CLASS_KWARGS:
            if value not in classes:
                raise ValueError(
                    f"{where}.{key}: {value!r} is not one of the classes load_model rebuilds "
                    f"({sorted(classes)})"
                )
            out[key] = classes[value]
        elif key in _PLAIN_KWARGS and not _holds_text(value):
            out[key] = value
        else:
            raise ValueError(
                f"{where}.{key}: {value!r} cannot be rebuilt without unpickling; load_model "
                f"rebuilds {_CLASS_KWARGS} by name and plain numbers, lists and dicts of "
                f"{_PLAIN_KWARGS}"
            )
    return out


def _holds_text(value: Any) -> bool:
    """True if ``value`` is or contains a string (SB3 prints objects JSON cannot hold)."""
    if isinstance(value, str):
        return True
    if isinstance(value, dict):
        return any(_holds_text(v) for v in value.values())
    if isinstance(value, list):
        return any(_holds_text(v) for v in value)
    return False


def _policy_class(entry: dict[str, Any], where: str):
    """``SACPolicy`` if the blob's readable ``__module__`` says so, else ``ActorCriticPolicy``."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    module = entry.get("__module__")
    if module == "stable_baselines3.sac.policies":
        return SACPolicy
    if module not in (None, "stable_baselines3.common.policies"):
        raise ValueError(f"{where}: only PPO, A2C and SAC policies are loaded, got {module!r}")
    return ActorCriticPolicy


def _train_freq(entry: dict[str, Any], where: str) -> tuple[int, str]:
    """SB3's default train frequency (the pickled named tuple has no readable fields)."""
    return (1, "step")


def _none(entry: dict[str, Any], where: str) -> None:
    return None


#: Pickled ``data`` entries :func:`load_model` rebuilds, and how (see the module text).
REBUILT: dict[str, Callable[[dict[str, Any], str], Any]] = {
    "policy_class": _policy_class,
    "observation_space": _box,
    "action_space": _box,
    "learning_rate": _schedule,
    "clip_range": _schedule,
    "clip_range_vf": _schedule,
    "policy_kwargs": _policy_kwargs,
    "train_freq": _train_freq,
    "lr_schedule": _none,
    "rollout_buffer_class": _none,
    "replay_buffer_class": _none,
    "_last_obs": _none,
    "_last_episode_starts": _none,
    "_last_original_obs": _none,
    "ep_info_buffer": _none,
    "ep_success_buffer": _none,
}
_SCHEDULES = ("learning_rate", "clip_range", "clip_range_vf")


def safe_custom_objects(data: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """``custom_objects`` that replace every pickled entry of ``data``, so SB3 unpickles nothing.

    A schedule with nothing readable becomes a :class:`ScheduleNotLoaded`.

    Raises:
        ValueError: A pickled entry outside :data:`REBUILT`, or one whose fields do not rebuild.
    """
    objects: dict[str, Any] = {}
    for key in pickled_keys(data):
        entry = data[key]
        if key not in REBUILT:
            raise ValueError(
                f"{path}: refusing to load: its data entry {key!r} is a pickled "
                f"{entry.get(':type:', 'object')}, which could run code when unpickled; "
                f"load_model rebuilds only {sorted(REBUILT)}"
            )
        value = REBUILT[key](entry, f"{path}: data[{key!r}]")
        if value is None and key in _SCHEDULES:
            value = ScheduleNotLoaded(str(path), key)
        objects[key] = value
    return objects


def model_class(data: dict[str, Any]):
    """The SB3 class of a zip's ``data``: PPO (it has a ``clip_range``), SAC (a replay buffer's
    ``buffer_size``) or A2C."""
    import stable_baselines3 as sb3

    if "clip_range" in data:
        return sb3.PPO
    return sb3.SAC if "buffer_size" in data else sb3.A2C


def load_model(
    path: str | Path,
    env=None,
    *,
    learning_rate: float | Callable | None = None,
    train_freq: int | tuple[int, str] | None = None,
):
    """Load a PPO, A2C or SAC model zip of the study without unpickling anything (see the
    module).

    Args:
        path: The model zip (``model.zip``, ``best_model.zip`` or a shipped copy).
        env: Optional env (or VecEnv) to continue training on; its spaces must match the zip's.
        learning_rate: A float or a schedule ``f(progress_remaining)`` replacing the zip's
            learning rate (needed to train further a zip whose schedule was a pickled function).
        train_freq: SAC only: the training frequency to continue with (default ``(1, "step")``,
            SB3's and the study's; the zip's own cannot be read without unpickling).

    Returns:
        The SB3 model on the CPU, of :func:`model_class`.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` is not a model zip, exceeds a limit, has a ``*.pth`` member that is
            not plain weights, or holds a pickled entry that is not rebuilt.
    """
    from stable_baselines3.common.utils import FloatSchedule

    path = Path(path)
    raw, zf = _open_zip(path)
    with zf:
        data = _data(zf, path)
        _check_weights(zf, path)
    objects = safe_custom_objects(data, path)
    if learning_rate is not None:
        objects["learning_rate"] = learning_rate
    if train_freq is not None and "train_freq" in objects:
        objects["train_freq"] = train_freq
    # The policy's optimizer is built with lr_schedule(1) while loading (then its saved state,
    # learning rate included, is restored): a schedule that raises must wait until after.
    lr = objects.get("learning_rate")
    if isinstance(lr, ScheduleNotLoaded):
        objects["learning_rate"] = 0.0
    # SB3 reads the bytes checked above, not the file again (which could have changed since).
    model = model_class(data).load(io.BytesIO(raw), env=env, device="cpu", custom_objects=objects)
    if isinstance(lr, ScheduleNotLoaded):
        model.learning_rate = lr
        model.lr_schedule = FloatSchedule(lr)
    return model


#: Arrays of an SB3 ``ReplayBuffer`` that :func:`save_replay_buffer` writes.
REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_replay_buffer(model, path: str | Path) -> Path:
    """Write ``model.replay_buffer`` (an SB3 ``ReplayBuffer``) to ``path`` as a plain ``.npz``.

    Only the filled rows are written, with ``pos`` and ``full``; atomically. Nothing in it is a
    pickle: :func:`load_replay_buffer` reads it with ``allow_pickle=False``.
    """
    from ..files import atomic_open

    buf = model.replay_buffer
    rows = buf.buffer_size if buf.full else buf.pos
    arrays = {k: getattr(buf, k)[:rows] for k in REPLAY_ARRAYS if getattr(buf, k, None) is not None}
    with atomic_open(path, "wb") as fh:
        np.savez(fh, pos=np.int64(buf.pos), full=np.bool_(buf.full), **arrays)
    return Path(path)


def load_replay_buffer(model, path: str | Path) -> int:
    """Fill ``model.replay_buffer`` from a :func:`save_replay_buffer` file; return its rows.

    Raises:
        ValueError: The file is not such a file or its arrays do not fit the model's buffer
            (another observation size, more envs, a larger buffer); the message names the file.
    """
    buf = model.replay_buffer
    try:
        with np.load(path, allow_pickle=False) as npz:
            pos, full = int(npz["pos"]), bool(npz["full"])
            arrays = {k: npz[k] for k in REPLAY_ARRAYS if getattr(buf, k, None) is not None}
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"{path} is not a replay buffer file: {err}") from None
    rows = buf.buffer_size if full else pos
    for key, arr in arrays.items():
        target = getattr(buf, key)
        if arr.shape != (rows, *target.shape[1:]) or rows > target.shape[0]:
            raise ValueError(
                f"{path}: {key} has shape {arr.shape}, the model's buffer takes "
                f"({rows}, {', '.join(map(str, target.shape[1:]))}) rows of at most "
                f"{target.shape[0]}"
            )
        target[:rows] = arr
    buf.pos, buf.full = pos % buf.buffer_size, full
    return rows
