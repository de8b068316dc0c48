"""The CSO paper's own numbers that the course sets its measurements beside.

Its supplementary Table 1 gives each method's planning time per decision (on the authors'
machine); :data:`PAPER_ROW` says which row each of our registered policies stands for (the
policies not in it, such as Random, have no row there).
"""

from __future__ import annotations

#: The CSO paper's Table 1: planning time per decision, seconds.
PAPER_TABLE1: dict[str, float] = {
    "Greedy": 0.015,
    "ANS": 0.004,
    "UPEN (RRT)": 0.878,
    "ARiADNE": 0.012,
    "NeuralCoMapping": 0.019,
    "CSO": 0.024,
}
#: Our policy -> the paper's row it stands for (the rest are extra rows of ours).
PAPER_ROW: dict[str, str] = {
    "greedy-dist": "Greedy",
    "greedy-info": "Greedy",
    "ans": "ANS",
    "rrt-info": "UPEN (RRT)",
    "ariadne": "ARiADNE",
    "neural-comapping": "NeuralCoMapping",
    "cso": "CSO",
}
