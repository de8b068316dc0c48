"""The SB3 configurations of the navigation study: the paper's PPO and A2C comparison, and SAC.

Configurations (:data:`CONFIGS`), side by side, as a fair comparison needs (A2C's defaults suit
sparse rewards poorly):

* ``ppo_table1``: PPO with the paper's Table I values (n_steps 2279 with batch 64 leaves a
  truncated mini-batch; SB3 warns, as it did for the authors).
* ``ppo_default``: PPO with SB3's defaults.
* ``ppo_anneal``: PPO with SB3's defaults but the learning rate decayed linearly from 3e-4 to 0
  over the run (CleanRL's default), against the late-training collapse of a constant rate.
* ``ppo_batched``: ``ppo_anneal`` with rollouts of 512 steps per env and minibatches of 1024
  (SB3's default 64 makes 512 gradient steps per 16-env rollout of 2048 steps, each paying a
  fixed per-call cost; with 16 envs this is 8192 samples per rollout in 8 minibatches, the
  many-env setting of CleanRL's and SB3-zoo's continuous-control configurations).
* ``a2c_batched``: ``a2c_tuned`` for many envs: 32 steps per env per update (512 transitions
  with 16 envs), Adam at 7e-4 decayed linearly to 0, advantages normalised, GAE 0.95.
* ``a2c_default``: A2C with SB3's defaults (5-step returns, RMSprop, no advantage normalisation).
* ``a2c_tuned``: A2C with longer rollouts (64 steps), GAE 0.95, Adam and normalised advantages:
  5-step bootstrapped returns hardly carry a sparse goal reward back to the start, which is the
  usual reason A2C "never reaches the goal".

Off-policy (:data:`OFF_POLICY_CONFIGS`, beside :data:`CONFIGS`, which keeps the paper's PPO and
A2C comparison; :data:`ALGO_CONFIGS` holds both):

* ``sac``: SB3's SAC, a replay buffer of 300k steps, 10k uniformly random steps before learning,
  one gradient step per env step whatever ``n_envs`` (``gradient_steps=-1``), batch 256,
  automatic entropy tuning; SB3's [256, 256] networks. The replay buffer is checkpointed beside
  the model as a plain ``.npz`` (no pickle), so a resumed SAC run keeps its experience.
* ``sac_batched``: the same with 4 gradient steps per vectorised step (a quarter per env step
  with 16 envs), so a million env steps fit the time a PPO run of them takes.
"""

from __future__ import annotations

from typing import Any

#: The many-env PPO settings of the protocol runs (``ppo_batched``; ``ppo_wide`` builds on them).
_PPO_BATCHED = {"n_steps": 512, "batch_size": 1024, "learning_rate": "linear:3e-4"}
#: SAC's settings (``sac``; ``sac_batched`` changes only the gradient steps).
_SAC = {
    "learning_rate": 3e-4,
    "buffer_size": 300_000,
    "learning_starts": 10_000,
    "batch_size": 256,
    "tau": 0.005,
    "gamma": 0.99,
    "train_freq": 1,
    "gradient_steps": -1,
    "ent_coef": "auto",
}

#: SB3 class name and keyword arguments of each configuration of the paper's comparison.
CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "ppo_table1": (
        "PPO",
        {
            "learning_rate": 1.177e-4,
            "n_steps": 2279,
            "batch_size": 64,
            "gamma": 0.9880615,
            "clip_range": 0.1482,
            "gae_lambda": 0.9435888,
            "ent_coef": 9.68e-5,
            "vf_coef": 0.6330533,
        },
    ),
    "ppo_default": ("PPO", {}),
    "ppo_anneal": ("PPO", {"learning_rate": "linear:3e-4"}),
    "ppo_batched": ("PPO", _PPO_BATCHED),
    # ppo_batched with SB3's SAC-sized [256, 256] networks and an initial action std of
    # exp(-1) = 0.37 instead of 1: a warm-started mean is not drowned in exploration noise
    "ppo_wide": (
        "PPO",
        _PPO_BATCHED | {"policy_kwargs": {"net_arch": [256, 256], "log_std_init": -1.0}},
    ),
    "a2c_default": ("A2C", {}),
    "a2c_batched": (
        "A2C",
        {
            "n_steps": 32,
            "gae_lambda": 0.95,
            "learning_rate": "linear:7e-4",
            "use_rms_prop": False,
            "normalize_advantage": True,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
        },
    ),
    "a2c_tuned": (
        "A2C",
        {
            "n_steps": 64,
            "gae_lambda": 0.95,
            "learning_rate": 3e-4,
            "use_rms_prop": False,
            "normalize_advantage": True,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
        },
    ),
}
#: What ``study`` trains by default: the paper's comparison (``ppo_batched`` and ``a2c_batched``
#: are the many-env settings of the protocol runs, asked for by name).
DEFAULT_CONFIGS = tuple(c for c in CONFIGS if c not in ("ppo_batched", "ppo_wide", "a2c_batched"))
#: Off-policy configurations (see the module text), kept apart from the paper's PPO/A2C ones.
OFF_POLICY_CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "sac": ("SAC", _SAC),
    # SB3 counts train_freq in vectorised steps: with 16 envs, 4 gradient steps per 16 env steps
    "sac_batched": ("SAC", _SAC | {"gradient_steps": 4}),
}
#: Every configuration the study trains.
ALGO_CONFIGS: dict[str, tuple[str, dict[str, Any]]] = CONFIGS | OFF_POLICY_CONFIGS
