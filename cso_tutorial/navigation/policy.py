"""A trained navigation policy as one object: load it, reset it per episode, feed it raw obs.

A model may have been trained behind SB3's observation wrappers: ``VecNormalize`` (running mean
and variance of the observations) and ``VecFrameStack`` (the last ``n`` observations side by
side). Its network then expects what those wrappers produce, not the env's observation.
:func:`load_policy` rebuilds that pipeline from files beside the model zip, so that
:meth:`LoadedPolicy.act` takes the raw env's observation::

    policy = load_policy("runs/x/model.zip")
    obs, _ = env.reset(seed=0)
    policy.reset()
    action = policy.act(obs)

Files (for a model ``<stem>.zip``), all plain data, nothing unpickled (a crafted file cannot run
code; the zip itself is read by :func:`~cso_tutorial.navigation.checkpoints.load_model`):

* ``<stem>.zip``: the SB3 model.
* ``<stem>.policy.json`` (optional, written by :func:`save_policy`): ``frame_stack`` (int),
  ``normalisation`` (a file name beside the zip, or null) and, optionally, ``observation``: the
  :class:`~cso_tutorial.navigation.observations.ObservationOptions` the model was trained with
  (previous action appended, goal bearing as cos/sin; absent: neither). :class:`LoadedPolicy`
  applies them to the raw observation first, keeping the previous action itself.
* ``<stem>.vecnormalize.json`` (optional; the default normalisation file): the observation
  statistics of a ``VecNormalize`` as JSON (:func:`save_normalisation`). SB3's own
  ``VecNormalize.save`` writes a pickle, which is refused, never read.

Without a card, the frame stack is read off the first observation: the model's input size over
the observation's. The order of the two wrappers is read off the statistics' size: per frame
(``VecFrameStack(VecNormalize(env))``) or over the whole stack
(``VecNormalize(VecFrameStack(env))``). Both wrappers are reproduced exactly: a stack starts as
zeros with the first observation last and shifts left by one frame per step; normalisation is
``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` cast to float32.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_path, atomic_write_text
from .checkpoints import load_model
from .observations import ObservationOptions, previous_action

#: The ``format`` tag of the two JSON files.
CARD_FORMAT = "cso_tutorial/policy-card-v1"
NORMALISATION_FORMAT = "cso_tutorial/vecnormalize-v1"
#: Suffixes of the files beside ``<stem>.zip``.
CARD_SUFFIX = ".policy.json"
NORMALISATION_SUFFIX = ".vecnormalize.json"
#: Pickled ``VecNormalize`` files that are refused if found beside a model without a JSON one.
PICKLED_NORMALISATION = ("{stem}_vecnormalize.pkl", "{stem}.vecnormalize.pkl", "vecnormalize.pkl")


@dataclass(frozen=True, eq=False)
class ObsNormalisation:
    """The observation statistics of a ``VecNormalize``, as SB3 applies them.

    Attributes:
        mean: ``(D,)`` running mean of the observations (float64).
        var: ``(D,)`` running variance (float64, >= 0).
        count: Observations the statistics were computed from (information only).
        clip_obs: Normalised values are clipped to ``[-clip_obs, clip_obs]``.
        epsilon: Added to the variance before the square root.
    """

    mean: np.ndarray
    var: np.ndarray
    count: float
    clip_obs: float
    epsilon: float

    @property
    def size(self) -> int:
        """Number of observation entries the statistics cover."""
        return int(self.mean.shape[0])

    def apply(self, obs: np.ndarray) -> np.ndarray:
        """``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` as float32."""
        z = (obs - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    @classmethod
    def from_vec_normalize(cls, venv) -> ObsNormalisation:
        """The statistics of an SB3 ``VecNormalize`` (Box observations, ``norm_obs=True``).

        Raises:
            ValueError: ``norm_obs`` is off or the observations are a dict.
        """
        rms = venv.obs_rms
        if not venv.norm_obs or isinstance(rms, dict):
            raise ValueError("only a VecNormalize with norm_obs=True on Box observations")
        return cls(
            np.asarray(rms.mean, dtype=np.float64).ravel().copy(),
            np.asarray(rms.var, dtype=np.float64).ravel().copy(),
            float(rms.count),
            float(venv.clip_obs),
            float(venv.epsilon),
        )

    def to_json(self) -> str:
        """The JSON text of the normalisation file (floats written exactly, by ``repr``)."""
        data = {
            "format": NORMALISATION_FORMAT,
            "mean": self.mean.tolist(),
            "var": self.var.tolist(),
            "count": self.count,
            "clip_obs": self.clip_obs,
            "epsilon": self.epsilon,
        }
        return json.dumps(data, indent=1)


def _numbers(data: dict, key: str, path: Path) -> np.ndarray:
    """``data[key]`` as a non-empty 1-D float64 array of finite numbers, or ValueError."""
    value = data.get(key)
    if not (isinstance(value, list) and value and all(_is_number(v) for v in value)):
        raise ValueError(f"{path}: {key!r} must be a non-empty list of numbers")
    arr = np.asarray(value, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"{path}: {key!r} holds a non-finite number")
    return arr


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _number(data: dict, key: str, path: Path, low: float) -> float:
    """``data[key]`` as a finite float ``>= low``, or ValueError."""
    value = data.get(key)
    if not _is_number(value) or not math.isfinite(value) or value < low:
        raise ValueError(f"{path}: {key!r} must be a finite number >= {low}, got {value!r}")
    return float(value)


def _read_json(path: Path, what: str) -> dict:
    """A JSON object from ``path``; FileNotFoundError or ValueError naming the file."""
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path} is not a JSON {what}: {err}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a {what} must be a JSON object")
    return data


def read_normalisation(path: str | Path) -> ObsNormalisation:
    """Read a normalisation file written by :func:`save_normalisation`.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` is not such a file (not JSON, another format, missing or bad
            fields, mean and var of different sizes); the message names the file.
    """
    path = Path(path)
    data = _read_json(path, "normalisation file")
    if data.get("format") != NORMALISATION_FORMAT:
        raise ValueError(
            f"{path}: format must be {NORMALISATION_FORMAT!r}, got {data.get('format')!r}"
        )
    mean, var = _numbers(data, "mean", path), _numbers(data, "var", path)
    if mean.shape != var.shape or (var < 0).any():
        raise ValueError(f"{path}: 'mean' and 'var' must have one length and var >= 0")
    return ObsNormalisation(
        mean,
        var,
        _number(data, "count", path, 0.0),
        _number(data, "clip_obs", path, 0.0),
        _number(data, "epsilon", path, 0.0),
    )


def save_normalisation(stats, path: str | Path) -> Path:
    """Write the observation statistics of a ``VecNormalize`` (or an :class:`ObsNormalisation`)
    to ``path`` as JSON, atomically; return the path."""
    if not isinstance(stats, ObsNormalisation):
        stats = ObsNormalisation.from_vec_normalize(stats)
    return atomic_write_text(path, stats.to_json())


def save_policy(
    model,
    path: str | Path,
    *,
    normalisation=None,
    frame_stack: int = 1,
    observation: ObservationOptions | None = None,
) -> Path:
    """Save a model with what :func:`load_policy` needs to act on raw observations.

    Writes ``path`` (the SB3 zip, atomically, as the study's checkpoints are written), the card
    ``<stem>.policy.json`` and, with ``normalisation``, ``<stem>.vecnormalize.json``.

    Args:
        model: An SB3 PPO, A2C or SAC model.
        path: The zip to write (``.zip`` is added if missing).
        normalisation: None, the training ``VecNormalize`` or an :class:`ObsNormalisation`.
        frame_stack: ``n_stack`` of the training ``VecFrameStack`` (1: none).
        observation: The observation options of the training env (None: none).

    Returns:
        The zip's path.

    Raises:
        ValueError: ``frame_stack < 1``.
    """
    if int(frame_stack) < 1:
        raise ValueError(f"frame_stack must be >= 1, got {frame_stack}")
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_name(path.name + ".zip")
    with atomic_path(path) as tmp:
        model.save(tmp)
    write_card(path, normalisation=normalisation, frame_stack=frame_stack, observation=observation)
    return path


def write_card(
    path: str | Path,
    *,
    normalisation=None,
    frame_stack: int = 1,
    observation: ObservationOptions | None = None,
) -> Path:
    """Write the card ``<stem>.policy.json`` (and, with ``normalisation``,
    ``<stem>.vecnormalize.json``) beside the model zip ``path``, as :func:`save_policy` does
    (e.g. beside a copy of a zip); return the card's path."""
    path = Path(path)
    if int(frame_stack) < 1:
        raise ValueError(f"frame_stack must be >= 1, got {frame_stack}")
    norm_name = None
    if normalisation is not None:
        norm_name = path.stem + NORMALISATION_SUFFIX
        save_normalisation(normalisation, path.with_name(norm_name))
    card = {"format": CARD_FORMAT, "frame_stack": int(frame_stack), "normalisation": norm_name}
    card["observation"] = (observation or ObservationOptions()).to_dict()
    card_path = path.with_name(path.stem + CARD_SUFFIX)
    return atomic_write_text(card_path, json.dumps(card, indent=1))


class LoadedPolicy:
    """A model with its observation pipeline: ``reset()`` per episode, ``act(obs)`` per step.

    The pipeline, in the training wrappers' order: the observation options (previous action,
    cos/sin bearing), then normalisation per frame or over the stack, and the frame stack.

    Attributes:
        model: The SB3 model (loaded without unpickling anything).
        path: The model zip.
        frame_stack: Frames stacked (None until the first observation when no card said it).
        normalisation: The :class:`ObsNormalisation`, or None.
        observation: The :class:`~cso_tutorial.navigation.observations.ObservationOptions`.
        last_action: The previous executed action the next observation is given (zeros after
            :meth:`reset`; set by :meth:`act` and :meth:`predict`; set it yourself when another
            controller drove the last step, as behaviour cloning does).
    """

    def __init__(
        self,
        model,
        path: Path,
        frame_stack: int | None,
        normalisation: ObsNormalisation | None,
        normalisation_path: Path | None = None,
        observation: ObservationOptions | None = None,
    ) -> None:
        self.model = model
        self.path = Path(path)
        self.frame_stack = frame_stack
        self.normalisation = normalisation
        self.observation = observation or ObservationOptions()
        self._norm_path = normalisation_path
        self.input_size = int(np.prod(model.observation_space.shape))
        self._per_frame = False  # normalise each frame before stacking
        self._stack: np.ndarray | None = None
        self.last_action = np.zeros(2, dtype=np.float32)

    def reset(self) -> None:
        """Start a new episode: the frame stack empties (zeros, as ``VecFrameStack`` resets)
        and the previous action is zeros again."""
        self._stack = None
        self.last_action = np.zeros(2, dtype=np.float32)

    def configure(self, obs_size: int) -> None:
        """Fix the pipeline for observations of ``obs_size`` entries (done on the first one).

        Infers the frame stack when no card gave it, and the wrapper order from the statistics'
        size.

        Raises:
            ValueError: The sizes do not fit the model's input; the message names the file.
        """
        if self.frame_stack is None:
            if obs_size < 1 or self.input_size % obs_size:
                raise ValueError(
                    f"{self.path}: the model takes {self.input_size} inputs, not a whole number "
                    f"of observations of {obs_size}"
                )
            self.frame_stack = self.input_size // obs_size
        if obs_size * self.frame_stack != self.input_size:
            raise ValueError(
                f"{self.path}: the model takes {self.input_size} inputs; {self.frame_stack} "
                f"stacked observations of {obs_size} make {obs_size * self.frame_stack}"
            )
        norm = self.normalisation
        if norm is not None and norm.size not in (obs_size, self.input_size):
            raise ValueError(
                f"{self._norm_path}: statistics of {norm.size} entries fit neither an "
                f"observation ({obs_size}) nor the model's input ({self.input_size})"
            )
        self._per_frame = norm is not None and norm.size == obs_size

    def model_input(self, obs: Any) -> np.ndarray:
        """The model's input for the raw observation ``obs``; advances the frame stack."""
        frame = self.observation.transform(obs, self.last_action)
        if self._stack is None:
            self.configure(frame.size)
            self._stack = np.zeros(self.input_size, dtype=np.float32)
        elif frame.size * self.frame_stack != self.input_size:
            self.configure(frame.size)  # raises: the observation changed size mid-episode
        if self._per_frame:
            frame = self.normalisation.apply(frame)
        n = frame.size
        self._stack = np.concatenate([self._stack[n:], frame])
        x = self._stack
        if self.normalisation is not None and not self._per_frame:
            x = self.normalisation.apply(x)
        return x.reshape(self.model.observation_space.shape)

    def act(self, obs: Any) -> np.ndarray:
        """The deterministic (mean) action for the raw observation ``obs`` (one call per step)."""
        action, _ = self.model.predict(self.model_input(obs), deterministic=True)
        self.last_action = previous_action(action)
        return action

    def predict(self, obs: Any, state=None, episode_start=None, deterministic: bool = True):
        """SB3-style ``(action, None)``, so :func:`~cso_tutorial.navigation.evaluate.evaluate`
        can drive it (it calls :meth:`reset` per episode); ``deterministic=False`` samples."""
        action, _ = self.model.predict(self.model_input(obs), deterministic=deterministic)
        self.last_action = previous_action(action)
        return action, None


def _read_card(zip_path: Path) -> dict | None:
    """The card beside ``zip_path`` (checked), or None if there is none."""
    path = zip_path.with_name(zip_path.stem + CARD_SUFFIX)
    if not path.exists():
        return None
    card = _read_json(path, "policy card")
    stack, norm = card.get("frame_stack"), card.get("normalisation")
    if card.get("format") != CARD_FORMAT:
        raise ValueError(f"{path}: format must be {CARD_FORMAT!r}, got {card.get('format')!r}")
    if not (isinstance(stack, int) and not isinstance(stack, bool) and stack >= 1):
        raise ValueError(f"{path}: 'frame_stack' must be an int >= 1, got {stack!r}")
    if norm is not None and not (isinstance(norm, str) and norm and Path(norm).name == norm):
        raise ValueError(f"{path}: 'normalisation' must be null or a file name, got {norm!r}")
    card["observation"] = ObservationOptions.from_dict(
        card.get("observation", {}), f"{path}: 'observation'"
    )
    return card


def _normalisation_path(zip_path: Path, card: dict | None) -> Path | None:
    """The normalisation file to read: the card's, else ``<stem>.vecnormalize.json`` if present.

    Raises:
        ValueError: No JSON file, but a pickled ``VecNormalize`` lies beside the model.
    """
    if card is not None:
        name = card["normalisation"]
        return None if name is None else zip_path.with_name(name)
    default = zip_path.with_name(zip_path.stem + NORMALISATION_SUFFIX)
    if default.exists():
        return default
    for pattern in PICKLED_NORMALISATION:
        pickled = zip_path.with_name(pattern.format(stem=zip_path.stem))
        if pickled.exists():
            raise ValueError(
                f"{pickled} is a pickled VecNormalize, which load_policy never unpickles (it "
                f"could run code); in a trusted session, load it with VecNormalize.load and "
                f"write {default.name} with save_normalisation(venv, path)"
            )
    return None


def load_policy(path: str | Path) -> LoadedPolicy:
    """Load a navigation model zip and its observation pipeline (see the module text).

    Args:
        path: The model zip (its card and normalisation file are looked for beside it).

    Returns:
        A :class:`LoadedPolicy`: call ``reset()`` at each episode start and ``act(obs)`` with
        the raw env's observation at each step. A model trained with the map guide acts on the
        observations of an env made with its ``guide``: ``policy.observation.env_kwargs``
        holds the keyword arguments the env needs (``{}`` for the others).

    Raises:
        FileNotFoundError: The zip, or the normalisation file its card names, does not exist.
        ValueError: The zip, card or normalisation file is malformed, holds a pickled entry
            :func:`~cso_tutorial.navigation.checkpoints.load_model` does not rebuild, or a
            pickled ``VecNormalize`` lies beside it instead of the JSON file; every message
            names the file.
    """
    path = Path(path)
    model = load_model(path)
    card = _read_card(path)
    norm_path = _normalisation_path(path, card)
    norm = None if norm_path is None else read_normalisation(norm_path)
    stack = None if card is None else card["frame_stack"]
    observation = None if card is None else card["observation"]
    policy = LoadedPolicy(model, path, stack, norm, norm_path, observation)
    if stack is not None:  # check the card and the statistics against the model now
        if policy.input_size % stack:
            raise ValueError(
                f"{path.with_name(path.stem + CARD_SUFFIX)}: frame_stack {stack} does not divide "
                f"the model's {policy.input_size} inputs"
            )
        policy.configure(policy.input_size // stack)
    return policy
