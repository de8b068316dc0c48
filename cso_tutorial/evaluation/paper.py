"""The CSO paper's own numbers that the course sets its measurements beside.

Its supplementary Table 1 gives each method's planning time per decision (on the authors'
machine); :data:`PAPER_ROW` says which row each of our registered policies stands for (the
policies not in it, such as Random, have no row there).
"""

from __future__ import annotations

from .catalog import POLICY_TABLE

#: The CSO paper's Table 1: planning time per decision, seconds.
PAPER_TABLE1: dict[str, float] = {
    "Greedy": 0.015,
    "ANS": 0.004,
    "UPEN (RRT)": 0.878,
    "ARiADNE": 0.012,
    "NeuralCoMapping": 0.019,
    "CSO": 0.024,
}
#: Our policy -> the paper's row it stands for (the rest are extra rows of ours), in the order of
#: the one policy table (:mod:`.catalog`).
PAPER_ROW: dict[str, str] = {row.name: row.paper_row for row in POLICY_TABLE if row.paper_row}
