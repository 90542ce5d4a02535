"""Seed 001's demonstrations respect its 30 mN radial stop once the stage executes each step.

With the admittance's default spring reference the stage follows a target at
D/K = 0.65 s, so the demonstrator's steps pile up and meet the pin hard; with
the target fed forward (``controller.admittance.reference=feedforward``, what
s001 runs) each step is executed and only the contact offset yields.
Measured 2026-12-23 on 4 episodes: 54–80 mN spring, 3–19 mN fed forward.
"""

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def _peak_radial_mN(extra):
    from precise_insert import demos as d
    from precise_insert.experiments import s001

    overrides = [o for o in s001.FAST_PIN if o not in s001.STAGE] + extra
    env = d.make_demo_env(d.CONTINUOUS_ENV_ID, scenario="pin_header",
                          scenario_overrides=overrides, max_episode_steps=s001.K_MAX)
    rec = d.record_demonstrations(env, d.StageStepDemonstrator(), episodes=2, seed=100)
    env.close()
    return 1e3 * rec.radial_force_max(), rec.episode_success


def test_fed_forward_stage_keeps_the_demonstrations_under_the_stop_the_spring_does_not():
    ff, ff_ok = _peak_radial_mN(["controller.admittance.reference=feedforward"])
    assert ff_ok.all(), f"fed-forward demonstrations must insert: {ff_ok}"
    assert np.all(ff < 30.0), f"fed-forward peaks {ff} mN must stay under seed 001's 30 mN"
    spring, _ = _peak_radial_mN([])
    assert spring.max() > 30.0, f"spring-reference peaks {spring} mN: the lag no longer shows"


def test_demonstrations_insert_s001s_four_pin_header_with_pitch_errors_without_jamming():
    """The errors load the pins (2026-12-24, seed 100: peaks 26 and 43 mN, one pin's 3-19)
    but do not lock them: a ±15 µm header jams at ~1 N (tests/test_strategies.py)."""
    from precise_insert import demos as d
    from precise_insert.experiments import s001

    env = d.make_demo_env(d.CONTINUOUS_ENV_ID, scenario="pin_header",
                          scenario_overrides=s001.HEADER, max_episode_steps=s001.K_MAX)
    assert env.unwrapped.scenario.peg.num_pins == 4, "s001's header must have four pins"
    rec = d.record_demonstrations(env, d.StageStepDemonstrator(), episodes=2, seed=100)
    env.close()
    peaks = 1e3 * rec.radial_force_max()
    assert rec.episode_success.all(), f"demonstrations on the header must insert: {peaks} mN"
    assert np.all(peaks < 100.0), f"header demonstrations peak at {peaks} mN: pins near jamming"
    assert peaks.max() > 20.0, f"peaks {peaks} mN: the pitch errors no longer load the pins"
