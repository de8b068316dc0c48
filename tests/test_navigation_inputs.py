"""Bad input to the navigation study's commands fails with one line, before any work.

``study``, ``nav-baseline`` and ``nav-ship-model`` check their options and output paths before
an episode or a training run starts (``error: <message>`` on stderr, exit code 2), and a run
folder's malformed ``spec.json``, ``eval.json`` or ``bc.json`` is refused naming the file and the
field, never with a KeyError or TypeError from deep inside a report. Nothing here trains: every
check fires before the first step.
"""

from __future__ import annotations

import importlib
import json
import re

import pytest

from cso_tutorial.cli import main
from cso_tutorial.evaluation.nav_protocol import protocol_rows
from cso_tutorial.navigation.report import eval_table
from cso_tutorial.navigation.study import read_run_spec


@pytest.fixture
def no_work(monkeypatch):
    """Any episode, evaluation or training run fails the test."""

    def boom(*args, **kwargs):
        raise AssertionError("work started before the options were checked")

    targets = [
        ("cso_tutorial.navigation.evaluate", "evaluate"),
        ("cso_tutorial.navigation.run_eval", "evaluate_model"),
        ("cso_tutorial.navigation.ship", "evaluate_model"),
        ("cso_tutorial.navigation.sweep", "train_run"),
        ("cso_tutorial.commands.study", "train_runs"),
    ]
    modules = [importlib.import_module(module) for module, _ in targets]  # all, before patching
    for module, (_, name) in zip(modules, targets, strict=True):
        monkeypatch.setattr(module, name, boom)


def _fails(argv, capsys) -> str:
    """The one error line of a command that must exit 2."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err
    return err.strip()


# ------------------------------------------------------------------------------ output paths
@pytest.mark.parametrize("command", ["nav-baseline", "nav-ship-model"])
def test_an_empty_out_is_refused_before_any_episode(command, tmp_path, capsys, no_work):
    argv = [command, "--out", ""]
    if command == "nav-ship-model":
        argv += ["--results", str(tmp_path)]
    assert _fails(argv, capsys) == "error: --out: an empty path; give a file name"


@pytest.mark.parametrize("command", ["nav-baseline", "nav-ship-model"])
def test_an_out_that_is_a_folder_is_refused_before_any_episode(command, tmp_path, capsys, no_work):
    argv = [command, "--out", str(tmp_path)]
    if command == "nav-ship-model":
        argv += ["--results", str(tmp_path / "no-study")]  # the output is checked first
    assert _fails(argv, capsys) == f"error: --out: {tmp_path} is a folder; give a file name"


def test_an_out_below_a_file_is_refused_before_any_episode(tmp_path, capsys, no_work):
    (tmp_path / "f").write_text("")
    argv = ["nav-ship-model", "--results", str(tmp_path), "--out", str(tmp_path / "f" / "m.zip")]
    err = _fails(argv, capsys)
    assert err.startswith("error: --out (its folder): ") and "is a file" in err


def test_report_only_refuses_an_empty_out(capsys, no_work):
    err = _fails(["study", "--report-only", "--out", ""], capsys)
    assert err == "error: --out: an empty path; give the study folder to report on"


# ------------------------------------------------------------------------- study's options
@pytest.mark.parametrize("seeds", ["0", "-2"])
def test_study_needs_at_least_one_seed(seeds, tmp_path, capsys, no_work):
    out = tmp_path / "study"
    err = _fails(["study", "--seeds", seeds, "--out", str(out)], capsys)
    assert err == (
        f"error: --seeds must be >= 1 (the number of seeds per configuration, 0..N-1), got {seeds}"
    )
    assert not out.exists()


@pytest.mark.parametrize(
    ("option", "flag"),
    [
        (["--guide", "map"], "--guide"),
        (["--batched-env"], "--batched-env"),
        (["--curriculum"], "--curriculum"),
        (["--curriculum", "success"], "--curriculum"),
        (["--layouts", "procedural"], "--layouts"),
        (["--lidar", "log"], "--lidar"),
    ],
)
def test_complex_env_options_are_refused_without_the_complex_env(
    option, flag, tmp_path, capsys, no_work
):
    out = tmp_path / "study"
    err = _fails(["study", "--env", "simple", *option, "--out", str(out)], capsys)
    assert err == (
        f"error: {flag} applies to --env complex only; this call trains --env simple: "
        f"add complex or leave {flag} out"
    )
    assert not out.exists()


def test_complex_env_options_still_apply_to_the_complex_runs_of_a_two_env_call():
    from cso_tutorial.cli import build_parser
    from cso_tutorial.commands.study import study_specs

    argv = ["study", "--env", "simple", "complex", "--algos", "ppo_default", "--guide", "map"]
    specs = study_specs(build_parser().parse_args(argv))
    assert [(s.env, s.guide) for s in specs] == [("simple", "none"), ("complex", "map")]


# ------------------------------------------------------------------------------ run files
SUMMARY = {
    "episodes": 4,
    "success_rate": 0.5,
    "collision_rate": 0.25,
    "timeout_rate": 0.25,
    "out_of_range_rate": 0.0,
    "path_ratio": 1.5,
}
SPEC = {"env": "complex", "config": "ppo_default", "reward": "sparse", "seed": 0}
EVAL = {
    "run": "complex_sparse_ppo_default_s0",
    "timesteps": 1000,
    "train_wall_s": 10.0,
    "eval": SUMMARY,
    "eval_stochastic": SUMMARY,
    "eval_heldout_layouts": SUMMARY,
    "eval_heldout_layouts_stochastic": SUMMARY,
    "selection": {"chosen": "model.zip", "episodes": 2, "validation_success": {"model.zip": 0.5}},
}


def _run(folder, spec=SPEC, report=EVAL):
    """A finished run folder; a str for ``spec`` or ``report`` is written as it is."""
    run = folder / "complex_sparse_ppo_default_s0"
    run.mkdir(parents=True)
    for name, data in (("spec.json", spec), ("eval.json", report)):
        (run / name).write_text(data if isinstance(data, str) else json.dumps(data))
    return run


def test_well_formed_run_files_are_read(tmp_path):
    _run(tmp_path)
    (row,) = protocol_rows(tmp_path)
    assert row["success"] == 0.5 and row["steps_per_s"] == 100
    assert "| complex_sparse_ppo_default_s0 | 1000 | 10 | 0.50 |" in eval_table(tmp_path)
    assert read_run_spec(tmp_path / "complex_sparse_ppo_default_s0" / "spec.json").seed == 0


BAD_EVAL = [  # (eval.json, the error after "<path>: ")
    pytest.param(EVAL | {"eval": None}, "field 'eval' must be a JSON object, got None", id="null"),
    pytest.param(
        {k: v for k, v in EVAL.items() if k != "timesteps"},
        "field 'timesteps' is missing",
        id="no timesteps",
    ),
    pytest.param(
        EVAL | {"timesteps": "1000"},
        "field 'timesteps' must be an integer >= 0, got '1000'",
        id="str timesteps",
    ),
    pytest.param(
        EVAL | {"train_wall_s": None},
        r"field 'train_wall_s' must be a finite number in \[0, inf\], got None",
        id="null wall",
    ),
    pytest.param(
        EVAL | {"eval": SUMMARY | {"success_rate": "high"}},
        r"field 'eval.success_rate' must be a finite number in \[0, 1\], got 'high'",
        id="str rate",
    ),
    pytest.param(
        EVAL | {"eval": {"success_rate": 0.5}}, "field 'eval.episodes' is missing", id="no episodes"
    ),
    pytest.param(
        EVAL | {"selection": {"chosen": "other.zip"}},
        "field 'selection.chosen' must be one of 'model.zip', 'best_model.zip', got 'other.zip'",
        id="bad chosen",
    ),
    pytest.param(
        EVAL | {"selection": {"chosen": "best_model.zip"}},
        "field 'best_eval' is missing",
        id="no best eval",
    ),
    pytest.param([1, 2], "must hold a JSON object, got list", id="a list"),
    pytest.param("{", "not valid JSON", id="truncated"),
]


@pytest.mark.parametrize(("report", "message"), BAD_EVAL)
def test_a_malformed_eval_json_is_refused_naming_the_file_and_the_field(report, message, tmp_path):
    run = _run(tmp_path, spec=SPEC | {"layouts": "procedural"}, report=report)
    match = re.escape(str(run / "eval.json")) + ": " + message
    with pytest.raises(ValueError, match=match):
        protocol_rows(tmp_path)
    if "selection" not in message and "best" not in message:
        with pytest.raises(ValueError, match=match):
            eval_table(tmp_path)


BAD_SPEC = [  # (spec.json, the error after "<path>: ")
    pytest.param({"config": "ppo_default"}, "field 'env' is missing", id="no env"),
    pytest.param(
        SPEC | {"env": "maze"},
        "field 'env' must be one of 'complex', 'simple', got 'maze'",
        id="bad env",
    ),
    pytest.param(
        SPEC | {"layouts": 3},
        "field 'layouts' must be one of 'fixed', 'procedural', got 3",
        id="bad layouts",
    ),
    pytest.param(
        SPEC | {"guide": ["map"]},
        "field 'guide' must be one of 'none', 'map', 'map_route'",
        id="bad guide",
    ),
]


@pytest.mark.parametrize(("spec", "message"), BAD_SPEC)
def test_a_malformed_spec_json_is_refused_by_the_protocol(spec, message, tmp_path):
    run = _run(tmp_path, spec=spec)
    with pytest.raises(ValueError, match=re.escape(str(run / "spec.json")) + ": " + message):
        protocol_rows(tmp_path)


FULL_SPEC_ERRORS = [  # (spec.json, the error after "<path>: ")
    pytest.param({"env": "complex"}, "field 'config' is missing", id="no config"),
    pytest.param(
        SPEC | {"colour": "red"},
        "field 'colour' is not a run spec field; allowed: env, config",
        id="unknown field",
    ),
    pytest.param(SPEC | {"timesteps": "x"}, "timesteps must be an int, got 'x'", id="str steps"),
    pytest.param(SPEC | {"seed": -1}, "seed must be an int >= 0, got -1", id="negative seed"),
    pytest.param(SPEC | {"log_every": 0}, "log_every must be an int >= 1, got 0", id="log_every"),
    pytest.param(
        SPEC | {"extra": []}, r"extra must be a dict of SB3 arguments, got \[\]", id="extra"
    ),
    pytest.param(SPEC | {"config": "td3"}, "config must be one of", id="bad config"),
]


@pytest.mark.parametrize(("spec", "message"), FULL_SPEC_ERRORS)
def test_a_malformed_spec_json_is_refused_by_report_only_with_one_line(
    spec, message, tmp_path, capsys
):
    run = _run(tmp_path, spec=spec)
    err = _fails(["study", "--report-only", "--out", str(tmp_path)], capsys)
    assert re.fullmatch("error: " + re.escape(str(run / "spec.json")) + ": " + message + ".*", err)
    assert sorted(p.name for p in tmp_path.iterdir()) == [run.name]  # nothing written


def test_a_malformed_bc_json_is_refused_naming_the_field(tmp_path):
    run = _run(tmp_path)
    (run / "bc.json").write_text(json.dumps({"episodes": 3}))
    with pytest.raises(ValueError, match=re.escape(str(run / "bc.json")) + ": field 'samples'"):
        protocol_rows(tmp_path)


def test_ship_model_names_a_malformed_spec_json(tmp_path, capsys, no_work):
    run = _run(tmp_path / "study", spec={"env": "complex"})
    (run / "model.zip").write_bytes(b"")
    argv = [
        "nav-ship-model",
        "--results",
        str(tmp_path / "study"),
        "--out",
        str(tmp_path / "m.zip"),
    ]
    err = _fails(argv, capsys)
    assert err == f"error: {run / 'spec.json'}: field 'config' is missing"


def test_study_checks_the_run_files_already_in_out_before_training(tmp_path, capsys, no_work):
    run = _run(tmp_path, report=EVAL | {"eval": None})
    err = _fails(["study", "--timesteps", "64", "--out", str(tmp_path)], capsys)
    assert err == f"error: {run / 'eval.json'}: field 'eval' must be a JSON object, got None"


def test_a_run_that_trained_in_no_time_is_refused_by_the_protocol(tmp_path):
    # The speed column is timesteps / train_wall_s: a zero wall time is a broken file, named.
    run = _run(tmp_path, spec=SPEC | {"layouts": "procedural"}, report=EVAL | {"train_wall_s": 0})
    match = re.escape(str(run / "eval.json")) + r": field 'train_wall_s' must be > 0"
    with pytest.raises(ValueError, match=match):
        protocol_rows(tmp_path)
