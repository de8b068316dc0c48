"""Command-line options generated from the config dataclasses (``commands/options.py``)."""

from __future__ import annotations

import dataclasses

import pytest

from cso_tutorial.cli import build_parser, main, subparsers_of
from cso_tutorial.commands import train_cso
from cso_tutorial.commands.options import field_docs, plain, resolve
from cso_tutorial.cso.train import TrainConfig

NESTED = {"ppo", "agent"}  # sub-configs: their own fields are options where listed


def test_every_train_config_field_has_its_flag():
    paths = {o.path for o in train_cso.FLAGS}
    top = {f.name for f in dataclasses.fields(TrainConfig)} - NESTED
    assert top - paths == set()


def test_every_flag_has_the_help_of_its_field():
    parser = subparsers_of(build_parser())["train-cso"]
    helps = {a.dest: a.help for a in parser._actions}
    config = TrainConfig()
    for option in train_cso.FLAGS:
        owner, name = resolve(config, option.path)
        doc = plain(field_docs(type(owner))[name])
        assert doc.split(" (")[0][:40] in helps[option.dest].replace("%%", "%"), option
        default = getattr(owner, name)
        assert f"(default {'none' if default is None else default})" in helps[option.dest]


def test_field_docs_reads_the_docstring_under_each_field():
    docs = field_docs(TrainConfig)
    assert docs["episodes"] == "training episodes in total"
    assert docs["val_every"] == "updates between validation runs (0: never)"
    assert plain("mean over ``val_max_local_steps``, :func:`~.dagger.validate_steps`") == (
        "mean over val_max_local_steps, validate_steps"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--val-every", "-1"], "--val-every: TrainConfig.val_every must be an integer >= 0"),
        (["--val-scenes", "30"], "--val-scenes: TrainConfig.val_scenes must be between 1 and 29"),
        (["--learning-rate", "0"], "--learning-rate: TrainConfig.ppo.learning_rate must be"),
        (["--kl-ref", "-1"], "--kl-ref: TrainConfig.ppo.kl_ref_coef must be a finite number"),
        (["--update-epochs", "0"], "--update-epochs: TrainConfig.ppo.update_epochs must be >= 1"),
        (["--episodes", "0"], "--episodes: TrainConfig.episodes must be an integer >= 1"),
        (["--gamma-per-local-step", "2"], "--gamma-per-local-step: TrainConfig.gamma_per"),
        (["--dagger-expert", "nobody"], "nobody"),
    ],
)
def test_a_bad_flag_is_refused_by_the_config_naming_the_flag(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["train-cso", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_none_and_switches_set_their_fields(monkeypatch, tmp_path):
    seen = {}

    def fake_train(config, out, resume=False, progress=True, command=""):
        seen.update(config=config, command=command)
        raise SystemExit(0)

    monkeypatch.setattr(train_cso, "train", fake_train)
    argv = ["train-cso", "--prior", "none", "--gamma-per-local-step", "none", "--no-random-start"]
    argv += ["--augment", "--val-scenes", "7", "--out", str(tmp_path / "run")]
    with pytest.raises(SystemExit):
        main(argv)
    config = seen["config"]
    assert config.agent.actor.prior is None and config.gamma_per_local_step is None
    assert config.random_start is False and config.augment is True
    assert config.val_scenes == config.dagger_val_scenes == 7
    # The recorded command says what was given, and only that, in the help's order.
    assert seen["command"].endswith(
        "--prior none --augment --val-scenes 7 --no-random-start --gamma-per-local-step none"
    )
    assert "--episodes" not in seen["command"]


def _parsed_config(monkeypatch, argv: list[str]) -> tuple[TrainConfig, str]:
    seen = {}

    def fake_train(config, out, resume=False, progress=True, command=""):
        seen.update(config=config, command=command)
        raise SystemExit(0)

    monkeypatch.setattr(train_cso, "train", fake_train)
    with pytest.raises(SystemExit):
        main(["train-cso", *argv])
    return seen["config"], seen["command"]


def test_the_shipped_recipe_is_the_shipped_checkpoints_training_config(monkeypatch, tmp_path):
    import json

    from cso_tutorial.settings import data_dir

    meta = json.loads((data_dir() / "checkpoints" / "cso" / "config.json").read_text())
    stored = TrainConfig.from_dict(meta["train"])
    config, command = _parsed_config(
        monkeypatch, ["--recipe", "shipped", "--seed", str(stored.seed), "--out", str(tmp_path)]
    )
    assert config.to_dict() == stored.to_dict()
    assert "--recipe shipped" in command and "--search-generations 5" in command


def test_a_flag_given_wins_over_the_recipe(monkeypatch, tmp_path, capsys):
    config, _ = _parsed_config(
        monkeypatch, ["--recipe", "prior-mix+search", "--search-episodes", "3", "--out", "x"]
    )
    assert config.search_episodes == 3 and config.search_generations == 5
    assert main(["train-cso", "--recipe", "fast", "--out", str(tmp_path / "r")]) == 2
    assert "--recipe: no recipe 'fast'; recipes: shipped," in capsys.readouterr().err


def test_every_evaluation_config_field_has_its_flag_and_help():
    from cso_tutorial.commands import evaluate
    from cso_tutorial.evaluation.config import EvaluationConfig

    assert {o.path for o in evaluate.OPTIONS} == {
        f.name for f in dataclasses.fields(EvaluationConfig)
    }
    parser = subparsers_of(build_parser())["evaluate"]
    helps = {a.dest: a.help for a in parser._actions}
    config = EvaluationConfig()
    for option in evaluate.OPTIONS:
        doc = plain(field_docs(EvaluationConfig)[option.path])
        assert doc[:40] in helps[option.dest], option
        default = getattr(config, option.path)
        shown = " ".join(default) if isinstance(default, tuple) else default
        assert f"(default {shown or 'none'})" in helps[option.dest]


def test_evaluate_parses_lists_and_repeated_flags_into_the_config():
    from cso_tutorial.commands.evaluate import evaluation_config

    parser = subparsers_of(build_parser())["evaluate"]
    args = parser.parse_args(
        [
            "--policies",
            "random",
            "greedy-dist",
            "--checkpoint",
            "a=x",
            "--checkpoint",
            "b=y",
            "--maps",
            "--split",
            "val",
            "--scenes",
            "2",
        ]  # fmt: skip
    )
    config = evaluation_config(args)
    assert config.policies == ("random", "greedy-dist")
    assert config.checkpoint == ("a=x", "b=y")
    assert config.maps == () and config.split == "val" and config.scenes == 2
    assert config.episodes == 3 and config.sensor == "depth" and config.backend == "process"
