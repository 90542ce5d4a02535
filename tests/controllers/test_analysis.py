"""Controller analysis on real controllers: poles vs analytic, sampled-data verdicts, results."""

import json
import math

import numpy as np
import pytest
from plants import add_gantry, z_mass
from pydrake.multibody.plant import MultibodyPlant

from precise_insert.configs.controllers import HybridGains, ImpedanceGains
from precise_insert.controllers import analysis

H = 1e-3


def _gantry_model():
    plant = MultibodyPlant(0.0)
    instance, frame_E = add_gantry(plant)
    plant.Finalize()
    return analysis.AnalysisModel(plant, frame_E, instance, np.zeros(6))


def test_sampled_impedance_poles_match_the_analytic_mass_spring_damper():
    k, zeta, k_env = 400.0, 0.4, 2000.0
    gains = ImpedanceGains(
        stiffness=np.diag([30.0] * 3 + [k] * 3).tolist(),
        damping_ratio=zeta,
        nullspace_stiffness=0.0,
        nullspace_damping=0.0,
    )
    res = analysis.analyze_impedance(_gantry_model(), gains, k_env=k_env, control_period=H)
    m = z_mass()
    d = 2 * zeta * math.sqrt(k * m)  # modal damping designed on the free-space mode
    s_poles = np.log(res.poles[np.abs(res.poles) > 1e-6].astype(complex)) / H
    for p in np.roots([m, d, k + k_env]):
        got = s_poles[np.argmin(np.abs(s_poles - p))]
        assert abs(got - p) / abs(p) < 0.05, f"sampled pole {got} vs analytic {p}"
    assert res.stable and res.passivity["passive"], res.to_json()
    assert res.margins.phase_margin_deg is not None, "the impedance loop has a named break"


def test_hybrid_sampled_verdict_follows_the_stiffness_the_continuous_check_does_not():
    model = _gantry_model()
    soft = analysis.analyze_hybrid(model, HybridGains(), k_env=1e4, control_period=H)
    assert soft.stable and soft.meets_margins(), soft.to_json()
    stiff = analysis.analyze_hybrid(model, HybridGains(), k_env=1e7, control_period=H)
    assert stiff.continuous_stable, "the continuous idealisation is stable at any k_env"
    assert not stiff.stable and stiff.spectral_radius > 1.0, stiff.to_json()
    assert "sampled-data" in stiff.loop and "1 ms" in stiff.loop, stiff.loop
    # Drake's semi-implicit contact step damps the stiff mode: that model disagrees.
    sap = analysis.analyze_hybrid(
        model, HybridGains(), k_env=1e7, control_period=H, discretization="sap"
    )
    assert sap.spectral_radius < stiff.spectral_radius, (sap.spectral_radius, stiff.spectral_radius)


def test_result_is_typed_with_named_models_and_serialises():
    res = analysis.analyze_hybrid(_gantry_model(), HybridGains(), k_env=1e4, control_period=H)
    out = json.loads(json.dumps(res.to_json()))
    assert not [k for k in out if k.startswith("_")], out.keys()
    models = out["models"]
    assert set(models) == {"plant", "controller", "sensor", "loop_gain", "closed_loop"}
    assert "F_meas" in models["controller"]["inputs"] and models["closed_loop"]["dt"] == H
    assert res.closed_loop.output_labels[:2] == ["z_E", "f_contact"]
    assert res.loop_gain.ninputs == 1 and res.loop_gain.dt == H
    assert out["break_point"] == "force_measured_z" and out["stable"] is True
    fig = res.figures["bode"]
    assert fig.axes, "the result carries its Bode figure"


def test_bad_inputs_name_the_field():
    model = _gantry_model()
    with pytest.raises(ValueError, match="k_env"):
        analysis.analyze_impedance(model, ImpedanceGains(), k_env=-1.0, control_period=H)
    with pytest.raises(ValueError, match="k_env"):
        analysis.analyze_hybrid(model, HybridGains(), k_env=0.0, control_period=H)
    with pytest.raises(TypeError, match="HybridGains"):
        analysis.analyze_hybrid(model, ImpedanceGains(), k_env=1e4, control_period=H)


def test_passivity_check_on_known_systems():
    A = np.array([[0.0, 1.0], [-100.0, -2.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 1.0]])  # velocity out of a mass-spring-damper: positive real
    w = np.logspace(-1, 3, 200)
    assert analysis.passivity_check(A, B, C, w)["passive"]
    assert not analysis.passivity_check(A, B, -C, w)["passive"]


def test_step_metrics_of_a_known_second_order_response():
    zeta, wn = 0.5, 10.0
    t = np.linspace(0, 5, 50001)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    info = analysis.step_metrics(t, y, 1.0)
    assert info["overshoot_pct"] == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-3
    )
    assert info["steady_state_error"] == pytest.approx(0.0, abs=1e-6)
    assert 0.1 < info["rise_time"] < 0.25 and 0.6 < info["settling_time"] < 0.9, info


class _Spring:
    """Builds a LeafSystem: a world-z spring on Eo of a continuous plant (force and port)."""

    @staticmethod
    def make(plant, frame_E, k_env: float, preload: float):
        from pydrake.common.value import AbstractValue
        from pydrake.multibody.math import SpatialForce
        from pydrake.multibody.plant import ExternallyAppliedSpatialForce
        from pydrake.systems.framework import LeafSystem

        ctx = plant.CreateDefaultContext()
        z0 = plant.CalcRelativeTransform(ctx, plant.world_frame(), frame_E).translation()[2]
        body = frame_E.body().index()

        class Spring(LeafSystem):
            def __init__(self):
                super().__init__()
                self.DeclareVectorInputPort("state", plant.num_multibody_states())
                self.DeclareVectorOutputPort("F_E_W", 6, self._calc_F)
                self.DeclareAbstractOutputPort(
                    "applied",
                    lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                    self._calc_applied,
                )

            def _F(self, context):
                plant.SetPositionsAndVelocities(ctx, self.get_input_port().Eval(context))
                z = plant.CalcRelativeTransform(ctx, plant.world_frame(), frame_E).translation()[2]
                F = np.zeros(6)
                F[5] = preload - k_env * (z - z0)
                return F

            def _calc_F(self, context, output):
                output.SetFromVector(self._F(context))

            def _calc_applied(self, context, output):
                f = ExternallyAppliedSpatialForce()
                f.body_index = body
                f.p_BoBq_B = np.zeros(3)
                F = self._F(context)
                f.F_Bq_W = SpatialForce(F[:3], F[3:])
                output.set_value([f])

        return Spring()


def _simulated_force_spread(k_env: float, duration: float = 0.25) -> float:
    """Real hybrid controller (1 ms) on the continuous gantry + spring, integrated by Drake's
    error-controlled RK3, from its equilibrium with a small kick: the largest deviation of the
    contact force from the reference, N (inf if it blew up)."""
    from pydrake.common.value import AbstractValue
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantValueSource, LogVectorOutput

    from precise_insert.controllers.analysis_linearize import make_arm_controller

    b = DiagramBuilder()
    plant = b.AddSystem(MultibodyPlant(0.0))
    instance, frame_E = add_gantry(plant)
    plant.Finalize()
    model = analysis.AnalysisModel(plant, frame_E, instance, np.zeros(6))
    gains = HybridGains()
    ctrl = b.AddSystem(make_arm_controller(model, gains, H))
    spring = b.AddSystem(_Spring.make(plant, frame_E, k_env, -gains.force_reference))
    X0 = plant.CalcRelativeTransform(plant.CreateDefaultContext(), plant.world_frame(), frame_E)
    src = b.AddSystem(ConstantValueSource(AbstractValue.Make(X0)))
    b.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    b.Connect(plant.get_state_output_port(), ctrl.GetInputPort("robot_state_measured"))
    b.Connect(plant.get_state_output_port(), spring.get_input_port())
    b.Connect(spring.GetOutputPort("F_E_W"), ctrl.GetInputPort("F_E_W_measured"))
    b.Connect(spring.GetOutputPort("applied"), plant.get_applied_spatial_force_input_port())
    b.Connect(ctrl.GetOutputPort("arm_torque_commanded"), plant.get_actuation_input_port())
    log = LogVectorOutput(spring.GetOutputPort("F_E_W"), b, H)
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    cctx = ctrl.GetMyMutableContextFromRoot(ctx)
    # Start at the pushing equilibrium (held torque = the law's own output there), then
    # perturb the z joint's speed by 0.1 mm/s.
    tau_eq = ctrl.EvalUniquePeriodicDiscreteUpdate(cctx).get_vector(ctrl.torque_state_index)
    cctx.SetDiscreteState(ctrl.torque_state_index, tau_eq.CopyToVector())
    v = np.zeros(6)
    v[2] = 1e-4
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(ctx), v)
    try:
        sim.AdvanceTo(duration)
    except RuntimeError:  # the controller refuses a non-finite state: it diverged
        return math.inf
    f = log.FindLog(sim.get_context()).data()[5] + gains.force_reference
    return float(np.abs(f).max()) if np.isfinite(f).all() else math.inf


@pytest.mark.slow
def test_sampled_data_verdict_matches_a_continuous_plant_simulation():
    # Ground truth independent of the linear model: the shipped hybrid LeafSystem at 1 ms on
    # the continuous gantry with an exact spring; the analysis must call both right.
    model = _gantry_model()
    for k_env, expect_stable in ((1e4, True), (1e7, False)):
        res = analysis.analyze_hybrid(model, HybridGains(), k_env=k_env, control_period=H)
        spread = _simulated_force_spread(k_env)
        simulated_stable = spread < 5.0
        assert simulated_stable is expect_stable, f"k={k_env:g}: simulated spread {spread} N"
        assert res.stable is expect_stable, (k_env, res.spectral_radius)


def test_sensed_and_estimated_force_paths_add_their_lag_to_the_loop():
    from precise_insert.configs.estimation import EstimationConfig
    from precise_insert.controllers.analysis_loop import measurement_model

    sensed = measurement_model(EstimationConfig(wrench_source="sensed"), H)
    assert sensed.delay_steps == EstimationConfig().sensor.latency_steps + 2, sensed
    b, a = sensed.filter_tf
    assert sum(b) / sum(a) == pytest.approx(1.0), "the Butterworth path must pass DC"
    observed = measurement_model(EstimationConfig(wrench_source="estimated"), H)
    b, a = observed.filter_tf
    assert sum(b) / sum(a) == pytest.approx(1.0) and observed.delay_steps == 1
    from precise_insert.controllers.analysis_sampled import frequency_response

    model = _gantry_model()
    loops = {}
    for name, path in (("true", None), ("sensed", sensed), ("estimated", observed)):
        kwargs = {} if path is None else {"measurement": path}
        res = analysis.analyze_hybrid(model, HybridGains(), k_env=1e5, control_period=H, **kwargs)
        expected = path.description if path is not None else "true contact force sampled at t_k"
        assert res.measurement == expected, (name, res.measurement)
        loops[name] = res
    w_c = loops["true"].margins.gain_crossover_rad_s
    phase = {
        k: float(
            np.angle(
                frequency_response(r.loop_gain, [w_c])[0]
                / frequency_response(loops["true"].loop_gain, [w_c])[0]
            )
        )
        for k, r in loops.items()
    }
    # The extra path is a low-pass with delay: it lags the true-force loop at its crossover.
    assert phase["sensed"] < 0 and phase["estimated"] < 0, phase


def test_validation_agreement_is_20_percent_or_the_floor():
    from precise_insert.controllers.analysis_validate import compare

    sim = {
        "overshoot_pct": 10.0,
        "rise_time": 0.010,
        "settling_time": None,
        "steady_state_error": 0.0,
    }
    pred = {
        "overshoot_pct": 12.5,
        "rise_time": 0.008,
        "settling_time": 0.03,
        "steady_state_error": 0.005,
    }
    got = compare(sim, pred, step=1.0, h=H)
    assert got == {
        "overshoot_pct": False,  # 2.5 pp > 20 % of 10 % (2 pp)
        "rise_time": True,  # 2 ms: within the two-period floor
        "settling_time": False,  # the simulation never settled, the model did
        "steady_state_error": True,  # 0.5 % of the step: within the 1 % floor
    }, got
