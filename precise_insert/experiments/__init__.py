"""The five seed papers' headline experiments on one benchmark, and the sweep runner.

``EXPERIMENTS`` maps each experiment name (``s000`` … ``s004``) to the module
that runs it; every such module exposes ``run(*, quick, seeds, out_dir,
backend, ray_address) -> ExperimentReport``. Importing this package is cheap.
"""

EXPERIMENTS = {
    "s000": "precise_insert.experiments.s000",
    "s001": "precise_insert.experiments.s001",
    "s002": "precise_insert.experiments.s002",
    "s003": "precise_insert.experiments.s003",
    "s004": "precise_insert.experiments.s004",
}

__all__ = ["EXPERIMENTS"]
