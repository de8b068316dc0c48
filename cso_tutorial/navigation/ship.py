"""Shipping a study's best model: the run and checkpoint chosen on validation only, copied with
its policy card and a JSON model card (``nav-ship-model``)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ..files import atomic_path, atomic_write_text, check_output_dir
from .policy import CARD_SUFFIX, load_policy, write_card
from .run_eval import evaluate_model
from .run_spec import EVAL_SEED0, RunSpec, read_run_spec
from .runfiles import CHECKPOINTS, RunFile


@dataclass(frozen=True)
class _Candidate:
    """A checkpoint of a finished run and the evaluation that ranks it."""

    run_dir: Path
    prefix: str  # "" for model.zip, "best_" for best_model.zip
    deterministic: bool
    success_rate: float

    @property
    def zip_path(self) -> Path:
        return self.run_dir / ("best_model.zip" if self.prefix else "model.zip")


def _best_candidate(
    results: Path, env: str, algo_prefix: str, reward: str | None = None
) -> _Candidate:
    """The validated checkpoint of the best run: among the finished ``env`` runs below
    ``results`` whose configuration starts with ``algo_prefix`` (and whose reward is ``reward``,
    when given) and that hold a validation choice (``eval.json``'s ``selection``,
    :func:`~.run_eval.select_on_validation`), the one whose chosen checkpoint has the highest
    deterministic validation success; the first in name order wins a tie. The test episodes play
    no part in the choice.

    Raises:
        FileNotFoundError: No such run with a validation choice and its zip.
    """
    best: _Candidate | None = None
    for path in sorted(results.glob(f"{env}_*/eval.json")):
        spec = read_run_spec(path.parent / "spec.json")
        if not spec.config.startswith(algo_prefix):
            continue
        if reward is not None and spec.reward != reward:
            continue
        chosen, rate = _validated_choice(RunFile.read(path))
        if rate is None:
            continue
        cand = _Candidate(path.parent, "best_" if chosen == "best_model.zip" else "", True, rate)
        if cand.zip_path.exists() and rate > (best.success_rate if best else -1.0):
            best = cand
    if best is None:
        raise FileNotFoundError(
            f"no finished {env} {algo_prefix} run"
            + (f" with the {reward} reward" if reward else "")
            + f" and a validation choice (eval.json 'selection') in {results}"
        )
    return best


def _validated_choice(rep: RunFile) -> tuple[str | None, float | None]:
    """The checkpoint an ``eval.json`` chose on validation and its validation success, or
    ``(None, None)`` for a run without a choice (made before the selection existed)."""
    sel = rep.section("selection", default={})
    chosen = sel.choice("chosen", CHECKPOINTS, default=None)
    if chosen is None:
        return None, None
    rates = sel.section("validation_success", default={})
    return chosen, rates.number(chosen, 0.0, 1.0, default=None)


def _model_card(best, spec, rep, policy, env, check, check_episodes) -> dict[str, Any]:
    """The JSON card of a shipped model (:func:`ship_best_model` adds ``made_by``); ``rep`` is
    the run's ``eval.json``, a :class:`~.runfiles.RunFile` (its fields checked here)."""
    p = best.prefix
    summary = rep.summary(f"{p}eval", ("success_rate",))
    return {
        "run": best.run_dir.name,
        "checkpoint": best.zip_path.name,
        "env": env,
        "config": spec.config,
        "reward": spec.reward,
        "curriculum": spec.curriculum,
        "options": spec_options(spec),
        "timesteps": int(policy.model.num_timesteps),
        "run_timesteps": rep.integer("timesteps"),
        "train_wall_s": rep.number("train_wall_s", 0.0),
        "deterministic": best.deterministic,
        "validation_success": best.success_rate,
        "validation_episodes": rep.section("selection").integer("episodes", 1),
        "success_rate_100": summary["success_rate"],
        "eval": summary,
        "eval_stochastic": rep.value(f"{p}eval_stochastic", None),
        "eval_heldout_layouts": rep.value(f"{p}eval_heldout_layouts", None),
        "eval_heldout_layouts_stochastic": rep.value(f"{p}eval_heldout_layouts_stochastic", None),
        f"success_rate_{check_episodes}": check["success_rate"],
        "eval_seeds": f"{EVAL_SEED0}..{EVAL_SEED0 + 99}"
        + (" (test split layouts)" if spec.layouts == "procedural" else ""),
    }


def check_output_file(path: str | Path, option: str = "--out") -> Path:
    """``path`` as the name of a file to write, checked before any work: not empty (which
    would name the working directory), not an existing folder, and in a folder that can be
    written (:func:`~cso_tutorial.files.check_output_dir`, which creates it).

    Raises:
        ValueError: Naming ``option``.
    """
    if not str(path).strip():
        raise ValueError(f"{option}: an empty path; give a file name")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder; give a file name")
    check_output_dir(path.parent, option=f"{option} (its folder)")
    return path


def ship_best_model(
    results: str | Path,
    dest: str | Path,
    env: str = "complex",
    algo_prefix: str = "ppo",
    check_episodes: int = 20,
    reward: str | None = None,
) -> dict[str, Any]:
    """Copy the best finished run's model zip to ``dest`` with a JSON card beside it.

    1. Pick the run and checkpoint on validation only (:func:`_best_candidate`: the highest
       deterministic validation success of a run's validated checkpoint, among ``env`` runs
       whose configuration starts with ``algo_prefix`` and, when given, whose reward is
       ``reward``).
    2. Load it (:func:`~cso_tutorial.navigation.policy.load_policy`: nothing unpickled) and
       re-measure it on the first ``check_episodes`` evaluation seeds (the test split for
       procedural layouts).
    3. Copy it (with its policy card and normalisation file, renamed after ``dest``, when it
       has them: :func:`~cso_tutorial.navigation.policy.load_policy` then acts on raw
       observations) and write the card: the run, its steps, reward mode, options, its
       validation success, its deterministic test success on the 100 evaluation episodes (the
       headline) and the re-measured rate.

    Raises:
        FileNotFoundError: No finished run with a model zip below ``results``.
        ValueError: ``dest`` is empty or a folder, or its folder cannot be written
            (:func:`check_output_file`, checked before anything else); a run's ``spec.json`` or
            ``eval.json`` lacks a field or holds a bad one; the chosen zip holds a pickled entry
            :func:`load_model` refuses.
    """
    import shutil

    results, dest = Path(results), check_output_file(dest)
    best = _best_candidate(results, env, algo_prefix, reward)
    spec = read_run_spec(best.run_dir / "spec.json")
    rep = RunFile.read(best.run_dir / "eval.json")
    policy = load_policy(best.zip_path)
    check, _ = evaluate_model(
        policy,
        env,
        check_episodes,
        spec.reward,
        deterministic=best.deterministic,
        layout_split=spec.split("test"),
        guide=spec.guide,
    )
    with atomic_path(dest) as tmp:
        shutil.copyfile(best.zip_path, tmp)
    if best.zip_path.with_name(best.zip_path.stem + CARD_SUFFIX).exists():
        write_card(
            dest,
            normalisation=policy.normalisation,
            frame_stack=policy.frame_stack,
            observation=policy.observation,
        )
    card = _model_card(best, spec, rep, policy, env, check, check_episodes)
    card["made_by"] = f"python -m cso_tutorial nav-ship-model --results {results} --out {dest}" + (
        f" --reward {reward}" if reward else ""
    )
    atomic_write_text(dest.with_suffix(".json"), json.dumps(card, indent=1))
    return card


def spec_options(spec: RunSpec) -> dict[str, Any]:
    """The options of ``spec`` that differ from a default :class:`~.run_spec.RunSpec` (its
    ``env`` and ``config``), for a model card."""
    default = asdict(RunSpec(env=spec.env, config=spec.config))
    keys = ("layouts", "episodes_per_layout", "shaping_weight", "shaping_anneal_steps")
    keys += ("shaping_gamma",)
    keys += ("prev_action", "goal_bearing", "lidar", "guide", "frame_stack", "normalize")
    keys += ("bc_episodes", "bc_epochs", "bc_expert", "dagger_rounds", "batched_env")
    keys += ("update_threads",)
    return {k: v for k, v in asdict(spec).items() if k in keys and v != default[k]}
