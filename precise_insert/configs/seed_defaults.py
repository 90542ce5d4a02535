"""What the five seed papers fix for a run, as data: default tasks, env settings, table bins.

The learners (``learning/``) know algorithms, not papers; the paper defaults a
run starts from live here, below every layer that needs them (the run builder
of ``learning/runs.py``, the seed experiments, the SB3 runner's seed-003
table), so no layer imports upwards to read them. Plain values and one
function; nothing here imports outside ``configs``.

- :data:`SEED_SCENARIO`: the scenario preset an algorithm's seed paper runs
  on (on a precise_insert env; "" = the env's default).
- :func:`seed_env_defaults`: the seed paper's env config fields for an
  algorithm on ``precise_insert/Insertion-v0`` (applied before a run's own
  ``env`` settings).
- :data:`SEED004_FORCE_LIMIT`: seed 004's force termination, N.
- :data:`S003_RADIUS_BINS`: seed 003's Table I bins of the hole-offset radius.
"""

from __future__ import annotations

import math

__all__ = ["S003_RADIUS_BINS", "SEED004_FORCE_LIMIT", "SEED_SCENARIO", "seed_env_defaults"]

SEED_SCENARIO: dict[str, str] = {
    "dqfd": "micro_peg",  # seed 000: round pegs, µm clearance
    "naf": "pin_header",  # seed 001: 4-pin header into a PCB
    "td3": "",
    "td3-recurrent": "frame_insert",  # seed 002: object into frame
    "ddpg": "shaft_bearing",  # seed 004: shaft into a ball bearing
    "qg-ddpg": "shaft_bearing",
}

SEED004_FORCE_LIMIT = 100.0
"""N, the seed-004 env's force termination. The paper has no force
termination; at the env's default 50 N one-step peaks of ~53 N cut
near-insertions of the ±3 N·m random baseline (1 of 4 probed)."""

S003_RADIUS_BINS: tuple[tuple[str, float], ...] = (
    ("le_2.5mm", 2.5e-3),
    ("le_5mm", 5e-3),
    ("le_10mm", 10e-3),
    ("total", math.inf),
)
"""Seed 003 Table I: (name, upper bound of the hole-offset radius, m), cumulative
(a bin holds every episode of the bins before it; "total" holds all)."""


def seed_env_defaults(algorithm: str) -> dict:
    """The seed paper's ``InsertionEnvConfig`` fields for ``algorithm`` (a fresh dict).

    naf (seed 001): GMR base and the hierarchical + fuzzy reward; ddpg and
    qg-ddpg (seed 004): hybrid base, sparse −1/0 reward with the failure
    reward stated as −1 (QG-DDPG's a-priori bounds take every reward in
    [−1, 0]; a whole-episode failure cost would fall outside them) and the
    force limit :data:`SEED004_FORCE_LIMIT`; td3-recurrent (seed 002): the
    decaying blend. Other algorithms: {}.
    """
    from precise_insert.configs.envs import TerminationConfig

    if algorithm == "naf":
        return dict(base_policy="gmr", reward="hierarchical")
    if algorithm in ("ddpg", "qg-ddpg"):
        return dict(base_policy="hybrid", success_reward=0.0, step_reward=-1.0,
                    failure_reward=-1.0,
                    termination=TerminationConfig(force_limit=SEED004_FORCE_LIMIT))
    if algorithm == "td3-recurrent":  # seed 002: blend, 15 Hz, 100 steps, σ = 15 mm
        return dict(base_policy="blend")
    return {}
