"""The one table of the course's global policies: what each is, where it lives, how it is made.

The registry (:data:`~cso_tutorial.exploration.policies.POLICIES`) builds a policy from its
name; this table says what the name stands for: its title in tables, its kind (a heuristic, a
learned policy, or a privileged ceiling that reads the ground truth), the module that defines it
and, for the CSO paper's comparisons, the row of the paper's Table 1 it stands for. The learned
comparators' modules each declare their training (``TRAINING``, a
:class:`~cso_tutorial.cso.comparators.ComparatorTraining`), which ``train-comparator`` runs.
A test checks that the table names every registered policy, and no other.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The kinds of global policy.
KINDS = ("heuristic", "learned", "privileged")


@dataclass(frozen=True)
class PolicyRow:
    """One global policy of the course."""

    name: str
    """its registry name (``make_policy(name)``, ``evaluate --policies``)"""
    title: str
    """its name in tables"""
    kind: str
    """heuristic, learned or privileged (:data:`KINDS`)"""
    module: str
    """the module that defines it"""
    paper_row: str | None = None
    """the row of the CSO paper's Table 1 it stands for (None: a row of ours only)"""
    comparator: bool = False
    """a learned comparator that ``train-comparator`` trains (its module's ``TRAINING``)"""


#: Every global policy, the rows of the paper's Table 1 first in its order.
POLICY_TABLE = (
    PolicyRow(
        "greedy-dist", "Greedy-Dist", "heuristic", "cso_tutorial.exploration.policies", "Greedy"
    ),
    PolicyRow(
        "greedy-info", "Greedy-Info", "heuristic", "cso_tutorial.exploration.policies", "Greedy"
    ),
    PolicyRow(
        "ans",
        "ANS (Active Neural SLAM's global policy)",
        "learned",
        "cso_tutorial.cso.ans",
        "ANS",
        comparator=True,
    ),
    PolicyRow(
        "rrt-info",
        "RRT-Info (UPEN's RRT, scored by information gain)",
        "heuristic",
        "cso_tutorial.exploration.rrt",
        "UPEN (RRT)",
    ),
    PolicyRow(
        "ariadne", "ARiADNE", "learned", "cso_tutorial.cso.ariadne", "ARiADNE", comparator=True
    ),
    PolicyRow(
        "neural-comapping",
        "NeuralCoMapping (single robot)",
        "learned",
        "cso_tutorial.cso.neural_comapping",
        "NeuralCoMapping",
        comparator=True,
    ),
    PolicyRow("cso", "CSO (shipped checkpoint)", "learned", "cso_tutorial.cso.policy", "CSO"),
    PolicyRow(
        "random", "Random (valid frontier)", "heuristic", "cso_tutorial.exploration.policies"
    ),
    PolicyRow(
        "frontier-cost",
        "Frontier cost (explore_lite)",
        "heuristic",
        "cso_tutorial.exploration.policies",
    ),
    PolicyRow(
        "oracle",
        "Oracle (privileged: reads the ground truth)",
        "privileged",
        "cso_tutorial.exploration.oracle",
    ),
)
#: name -> its row.
POLICY_ROWS = {row.name: row for row in POLICY_TABLE}
#: The learned comparators ``train-comparator`` trains, by name: their modules.
COMPARATORS = {row.name: row.module for row in POLICY_TABLE if row.comparator}


def title(name: str) -> str:
    """The policy's name in tables (a name not in the table, e.g. a ``--checkpoint`` one, as
    it is)."""
    row = POLICY_ROWS.get(name)
    return row.title if row else name
