"""Per-episode F/T noise seeds through estimation.wrench_source.reset_wrench_source."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from precise_insert.controllers.wiring import add_default_controller
from precise_insert.estimation.wrench_source import (
    add_wrench_source,
    episode_sensor_seed,
    reset_wrench_source,
)
from precise_insert.scenarios import make_scenario
from precise_insert.station import add_insertion_station


@pytest.fixture(scope="module")
def sensed_sim():
    scenario = make_scenario("round_peg_20um")
    scenario.estimation.wrench_source = "sensed"
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    add_default_controller(builder=builder, station=station, scenario=scenario, kind="zero")
    source = add_wrench_source(builder=builder, station=station, scenario=scenario)
    simulator = Simulator(builder.Build())
    default = simulator.get_context().Clone()
    return simulator, default, station, source


def _episode(sensed_sim, **seeding) -> np.ndarray:
    """Restore the default context, reset the source, return 20 raw sensor samples (6, 20)."""
    simulator, default, station, source = sensed_sim
    root = simulator.get_context()
    root.SetTimeStateAndParametersFrom(default)
    port = station.ports["X_WE"]
    X_WE = port.Eval(port.get_system().GetMyContextFromRoot(root))
    reset_wrench_source(source, root, X_WE, **seeding)
    simulator.Initialize()
    out = source.sensor.GetOutputPort("wrench_sensor_measured")
    samples = []
    for k in range(1, 21):
        simulator.AdvanceTo(k * 1e-3)
        samples.append(np.array(out.Eval(source.sensor.GetMyContextFromRoot(root))))
    return np.array(samples).T


def test_episode_generator_sets_the_sensor_seed(sensed_sim):
    a = _episode(sensed_sim, rng=np.random.default_rng(11))
    b = _episode(sensed_sim, rng=np.random.default_rng(11))
    c = _episode(sensed_sim, rng=np.random.default_rng(12))
    assert np.array_equal(a, b), "same episode generator gave different sensor readings"
    assert not np.array_equal(a, c), "different episode generators repeated the sensor noise"
    seed = episode_sensor_seed(np.random.default_rng(11))
    assert np.array_equal(a, _episode(sensed_sim, seed=seed)), "rng draw != explicit seed"


def test_without_a_generator_the_scenario_seed_is_kept(sensed_sim):
    first = _episode(sensed_sim)
    _episode(sensed_sim, seed=99)  # a seeded episode in between must not leak
    assert np.array_equal(first, _episode(sensed_sim)), "default-seed episodes differ"


def test_bad_seeding_arguments(sensed_sim):
    simulator, _, _, source = sensed_sim
    with pytest.raises(ValueError, match="rng or seed"):
        reset_wrench_source(
            source, simulator.get_context(), None, rng=np.random.default_rng(0), seed=1
        )
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        episode_sensor_seed(3)
