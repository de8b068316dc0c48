"""The command layer: one module per ``python -m cso_tutorial <command>`` job.

It sits above every domain package (world, mapping, viz, planning, exploration, navigation, cso,
evaluation) and is the only place that parses arguments, prints for a user or records provenance.
Each module exposes ``register(subparsers)``, which adds its sub-parser with
``set_defaults(func=...)``; a command's ``func(args)`` returns the process exit code.
"""

#: Modules that register a sub-command, in the order they appear in ``--help``.
COMMAND_MODULES = [
    "cso_tutorial.commands.maps",  # show-map, make-maps
    "cso_tutorial.commands.explore",  # explore
    "cso_tutorial.commands.study",  # study, nav-baseline, nav-ship-model
    "cso_tutorial.commands.train_cso",  # train-cso
    "cso_tutorial.commands.train_comparator",  # train-comparator
    "cso_tutorial.commands.evaluate",  # evaluate
    "cso_tutorial.commands.cso_ablation",  # cso-ablation
    "cso_tutorial.commands.ship_cso",  # ship-cso
    "cso_tutorial.commands.readme",  # readme
    "cso_tutorial.commands.book",  # book
    "cso_tutorial.commands.grade",  # grade
]
