"""What a learned comparator's training run records about itself: the exact command that made
it (:func:`python_command`) and its card, ``README.md`` (:func:`write_card`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from ..files import atomic_write_text
from .comparator_config import ComparatorTrainConfig

#: The card of a comparator run.
CARD = "README.md"


def python_command(module: str, function: str, kwargs: dict, imports: dict[str, str]) -> str:
    """The ``python -c`` line that calls ``module.function(**kwargs)`` (reprs of the values;
    ``imports`` maps the class names those reprs use to their modules)."""
    lines = [f"from {mod} import {name}" for name, mod in sorted(imports.items())]
    lines.append(f"from {module} import {function}")
    args = ", ".join(f"{k}={v!r}" for k, v in kwargs.items())
    return f'python -c "{"; ".join(lines)}; {function}({args})"'


@dataclass
class Card:
    """What a run's ``README.md`` says besides its settings and results."""

    title: str
    """first line, e.g. ``"NeuralCoMapping (single robot)"``"""
    paper: str
    """the paper the policy rebuilds"""
    summary: str
    """what the policy is and how it differs from the paper (markdown)"""
    load: str
    """how to use the checkpoint (markdown)"""


def write_card(
    out: Path,
    card: Card,
    command: str,
    config: ComparatorTrainConfig,
    agent_config,
    final: dict,
    seconds: float,
) -> Path:
    """The run's ``README.md``: what it is, the exact command, settings, last update's numbers."""
    settings = "\n".join(f"| `{k}` | `{v}` |" for k, v in config.to_dict().items() if k != "ppo")
    ppo = "\n".join(f"| `ppo.{k}` | `{v}` |" for k, v in asdict(config.ppo).items())
    last = "\n".join(
        f"| `{k}` | {v:.4g} |" if isinstance(v, float) else f"| `{k}` | {v} |"
        for k, v in final.items()
    )
    text = f"""# {out.name}: {card.title}

Rebuilds the global policy of {card.paper}.

{card.summary}

{card.load}

Made by ({seconds:.0f} s):

```
{command}
```

| file | what |
| --- | --- |
| `config.json`, `agent.pt` | the final weights (`kind`, architecture, settings, command) |
| `train_log.csv` | one row per PPO update: returns, coverage, losses, KL, clip fraction |
| `episodes.csv` | one row per training episode: scene, return, decisions, local steps, coverage |

Architecture: `{agent_config!r}`

| setting | value |
| --- | --- |
{settings}
{ppo}

Last update:

| | |
| --- | --- |
{last}
"""
    return atomic_write_text(out / CARD, text)
