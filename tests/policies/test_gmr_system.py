"""GmrPolicySystem: the Drake LeafSystem reproduces GmrPolicy.predict in a diagram."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from precise_insert.policies.gmr import GmrPolicy
from precise_insert.policies.gmr_system import GmrPolicySystem


@pytest.fixture(scope="module")
def policy():
    rng = np.random.default_rng(0)
    s = rng.uniform(-2.0, 2.0, size=(300, 2))
    a = np.column_stack([np.tanh(s[:, 0]) + 0.5 * s[:, 1], s[:, 0] * s[:, 1]])
    a += 0.02 * rng.standard_normal(a.shape)
    return GmrPolicy.fit(s, a, k_range=range(2, 7), seed=0)


def test_ports_and_no_state(policy):
    system = GmrPolicySystem(policy)
    assert system.get_input_port(0).get_name() == "s"
    assert system.get_output_port(0).get_name() == "a"
    assert system.get_input_port(0).size() == 2 and system.get_output_port(0).size() == 2
    ctx = system.CreateDefaultContext()
    assert ctx.num_total_states() == 0, "policy system must be stateless"
    assert system.HasDirectFeedthrough(0, 0), "a must depend directly on s"


def test_output_equals_predict(policy):
    system = GmrPolicySystem(policy)
    ctx = system.CreateDefaultContext()
    for s in ([0.3, -1.1], [1.9, 1.9], [50.0, -50.0]):
        system.get_s_input_port().FixValue(ctx, s)
        out = system.get_a_output_port().Eval(ctx)
        np.testing.assert_array_equal(out, policy.predict(np.array(s)), err_msg=f"s={s}")


def test_in_diagram_with_simulator(policy):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([0.5, -0.25]))
    gmr = builder.AddSystem(GmrPolicySystem(policy, clip=False))
    log = builder.AddSystem(VectorLogSink(2, publish_period=0.01))
    builder.Connect(source.get_output_port(), gmr.get_s_input_port())
    builder.Connect(gmr.get_a_output_port(), log.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.05)
    data = log.FindLog(sim.get_context()).data()
    expected = policy.predict(np.array([0.5, -0.25]), clip=False)
    np.testing.assert_allclose(data, np.repeat(expected[:, None], data.shape[1], 1), rtol=1e-12)
    truth = np.array([np.tanh(0.5) - 0.125, -0.125])
    assert np.max(np.abs(expected - truth)) < 0.1, f"GMR {expected} far from truth {truth}"


def test_rejects_non_policy():
    with pytest.raises(TypeError, match="GmrPolicy"):
        GmrPolicySystem(lambda s: s)
