"""The shipped procedural-layout navigation models: each loads in a fresh process through the
public loader and reproduces its card's success on 20 seeded test episodes (within 0.1)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from cso_tutorial.settings import data_dir

# Every shipped navigation model whose card says it trained on procedural layouts.
MODELS = [
    zip_path
    for zip_path in sorted(data_dir().glob("navigation_*.zip"))
    if json.loads(zip_path.with_suffix(".json").read_text()).get("options", {}).get("layouts")
    == "procedural"
]

SCRIPT = """
import json, sys
from cso_tutorial.navigation import load_policy
from cso_tutorial.navigation.study import evaluate_model
card = json.loads(open(sys.argv[2]).read())
policy = load_policy(sys.argv[1])
split = "test" if card["options"].get("layouts") == "procedural" else None
# the env the model acts in: the loader reads it off the model's own card (the map guide or none)
guide = policy.observation.env_kwargs.get("guide", "none")
assert guide == card["options"].get("guide", "none")
summary, _ = evaluate_model(
    policy,
    card["env"],
    20,
    card["reward"],
    deterministic=card["deterministic"],
    layout_split=split,
    guide=guide,
)
print(json.dumps(summary))
"""


@pytest.mark.skipif(not MODELS, reason="no shipped procedural-layout model")
@pytest.mark.parametrize("model", MODELS, ids=lambda p: p.stem)
def test_a_shipped_model_reproduces_its_card_in_a_fresh_process(model):
    card_path = model.with_suffix(".json")
    card = json.loads(card_path.read_text())
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(SCRIPT), str(model), str(card_path)],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["episodes"] == 20
    assert abs(got["success_rate"] - card["success_rate_20"]) <= 0.1
    assert got["success_rate"] == card["success_rate_20"]  # seeded and deterministic: exactly
