"""The named ``train-cso`` recipes: the shipped one and the ablation's rows, each written once.

A recipe is the argument list of one ``train-cso`` run after :data:`COMMON` (and before its
``--seed`` and ``--out``). ``train-cso --recipe NAME`` starts from it (a flag given on the command
line wins), ``cso-ablation`` trains each as a row of its table, and :data:`SHIPPED` names the one
whose three seeds ``ship-cso`` shipped as ``data/checkpoints/cso``.
"""

from __future__ import annotations

#: The common part of every recipe: the depth regime (the comparison's), two workers.
COMMON = ["--sensor", "depth", "--workers", "2"]
#: PPO rows: model rollouts, long episodes, validation by steps to 95 %.
PPO = [
    "--rollouts",
    "model",
    "--max-local-steps",
    "1500",
    "--update-epochs",
    "4",
    "--val-every",
    "20",
    "--val-metric",
    "steps_to_95",
    "--val-scenes",
    "4",
]
#: DAgger rows: the oracle labels one round of training episodes, no PPO.
DAGGER = ["--dagger-rounds", "1", "--dagger-episodes", "10", "--episodes", "0", "--val-every", "0"]
#: The blend search (the first stage of the shipped recipe, ``data/checkpoints/cso``).
SEARCH = ["--prior", "greedy-mix", "--search-generations", "5", "--search-population", "8"]
SEARCH += ["--search-episodes", "8", "--episodes", "0", "--val-every", "0", "--val-scenes", "12"]

#: PPO after an imitation or search stage: the time reward, a KL penalty to the policy PPO
#: starts from, the update on both cores.
FINE_TUNE = ["--reward", "time", "--kl-ref", "0.1", "--update-threads", "2"]

#: recipe name -> (what it tests, its train-cso arguments after :data:`COMMON`).
RECIPES: dict[str, tuple[str, list[str]]] = {
    "ppo-scratch": (
        "PPO from random weights (the CSO paper's recipe), time reward",
        [*PPO, "--prior", "none", "--reward", "time", "--episodes", "80"],
    ),
    "bc-greedy-info+ppo": (
        "cloning Greedy-Info, then PPO, time reward",
        [*PPO, "--prior", "none", "--bc-policy", "greedy-info", "--bc-episodes", "20"]
        + ["--reward", "time"]
        + ["--episodes", "80"],
    ),
    "prior-info+dagger": (
        "Greedy-Info prior + DAgger on the oracle's labels (the GNN residual learns)",
        [*DAGGER, "--prior", "greedy-info"],
    ),
    "prior-mix+ppo": (
        "learned greedy blend + PPO, time reward",
        [*PPO, "--prior", "greedy-mix", "--prior-lr-scale", "10", "--reward", "time"]
        + ["--episodes", "80"],
    ),
    "prior-mix+ppo-area": (
        "learned greedy blend + PPO, the area reward",
        [*PPO, "--prior", "greedy-mix", "--prior-lr-scale", "10", "--reward", "area"]
        + ["--episodes", "80"],
    ),
    "prior-mix+search": (
        "learned greedy blend, cross-entropy search of its weights, no PPO",
        SEARCH,
    ),
    "prior-info+dagger+ppo": (
        "Greedy-Info prior + DAgger on the oracle's labels, then PPO with a KL penalty to it, "
        "time reward",
        [*DAGGER[:4], *PPO, *FINE_TUNE, "--prior", "greedy-info", "--episodes", "80"],
    ),
    "prior-mix+search+ppo": (
        "the searched blend, then PPO of the GNN residual with a KL penalty to the blend, "
        "rotation and flip augmentation, privileged critic, time reward (the shipped recipe)",
        [*SEARCH[:8], *PPO, *FINE_TUNE, "--augment", "--prior-lr-scale", "10"]
        + ["--episodes", "80", "--val-scenes", "12"],
    ),
}
#: The recipe of the shipped checkpoint (``train-cso --recipe shipped``).
SHIPPED = "prior-mix+search+ppo"
#: Names ``--recipe`` also takes.
ALIASES = {"shipped": SHIPPED}


def recipe_argv(name: str) -> list[str]:
    """The ``train-cso`` arguments of recipe ``name`` (an alias allowed), common part first.

    Raises:
        ValueError: an unknown name, listing the recipes.
    """
    key = ALIASES.get(name, name)
    if key not in RECIPES:
        names = ", ".join([*ALIASES, *RECIPES])
        raise ValueError(f"--recipe: no recipe {name!r}; recipes: {names}")
    return [*COMMON, *RECIPES[key][1]]
