"""The shipped robots parse, finalise and have the documented kinematics and drives."""

import math

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointIndex

from precise_insert.models_sdf import (
    ARM_HOME_Q,
    ARM_URL,
    PACKAGE_DIR,
    STAGE_URL,
    add_models_package,
)

ARM_JOINTS = [f"arm_joint{i}" for i in range(1, 8)]
STAGE_JOINTS = ["stage_x", "stage_y", "stage_z", "stage_rx", "stage_ry", "stage_rz"]

# Franka's modified DH table (independent ground truth, typed in from the public spec).
A = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
D = [0.333, 0, 0.316, 0, 0.384, 0, 0]
ALPHA = [0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2]


def _dh_flange(q):
    def rot_x(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def rot_z(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def trans(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    T = np.eye(4)
    for i in range(7):
        T = T @ rot_x(ALPHA[i]) @ trans(A[i], 0) @ rot_z(q[i]) @ trans(0, D[i])
    return T @ trans(0, 0.107)


def _load(url, base):
    plant = MultibodyPlant(time_step=1e-3)
    parser = Parser(plant)
    add_models_package(parser)
    (model,) = parser.AddModels(url=url)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, model))
    plant.Finalize()
    return plant, model


@pytest.fixture(scope="module")
def arm():
    return _load(ARM_URL, "arm_link0")


@pytest.fixture(scope="module")
def stage():
    return _load(STAGE_URL, "stage_base")


def test_add_models_package_is_idempotent_and_points_here():
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    add_models_package(parser)
    add_models_package(parser)
    assert parser.package_map().GetPath("precise_insert") == str(PACKAGE_DIR), (
        "package://precise_insert must resolve to the models_sdf folder"
    )


def test_add_models_package_rejects_non_parser():
    with pytest.raises(TypeError, match="parser"):
        add_models_package(object())


def test_arm_names_and_limits(arm):
    plant, model = arm
    assert plant.num_positions() == 7, f"arm has {plant.num_positions()} positions, expected 7"
    for i in range(8):
        assert plant.HasBodyNamed(f"arm_link{i}", model), f"arm_link{i} missing"
    for name in ("arm_flange", "ft_sensor"):
        assert plant.HasFrameNamed(name, model), f"frame {name} missing"
    lower = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    upper = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    np.testing.assert_allclose(plant.GetPositionLowerLimits(), lower, err_msg="position lower")
    np.testing.assert_allclose(plant.GetPositionUpperLimits(), upper, err_msg="position upper")
    v_max = np.array([2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(plant.GetVelocityUpperLimits(), v_max, err_msg="velocity limits")
    np.testing.assert_allclose(
        plant.GetEffortUpperLimits(), [87.0] * 4 + [12.0] * 3, err_msg="effort limits"
    )


def test_arm_actuators_reflected_inertia(arm):
    plant, model = arm
    expected = [0.605721456] * 2 + [0.462474144] * 2 + [0.205544064] * 3
    for name, refl in zip(ARM_JOINTS, expected, strict=True):
        actuator = plant.GetJointActuatorByName(name, model)
        assert actuator.joint().name() == name
        got = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
        assert got == pytest.approx(refl, rel=1e-9), f"{name}: reflected inertia {got}"
    # The reflected inertia appears on the mass-matrix diagonal (joint 7: link 7 alone
    # spins about its axis, so M[6,6] = I_zz(link 7 about axis) + reflected).
    context = plant.CreateDefaultContext()
    M = plant.CalcMassMatrix(context)
    assert M[6, 6] > 0.205544064, f"M[6,6] = {M[6, 6]} lacks the reflected inertia"
    assert M[6, 6] < 0.205544064 + 0.02, f"M[6,6] = {M[6, 6]} too large for link 7"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_arm_fk_matches_dh_chain(arm, seed):
    plant, model = arm
    rng = np.random.default_rng(seed)
    q = rng.uniform(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model, q)
    X_WF = plant.GetFrameByName("arm_flange", model).CalcPoseInWorld(context)
    np.testing.assert_allclose(
        X_WF.GetAsMatrix4(), _dh_flange(q), atol=1e-12, err_msg=f"flange FK differs at q={q}"
    )
    X_WS = plant.GetFrameByName("ft_sensor", model).CalcPoseInWorld(context)
    p_FS_W = X_WS.translation() - X_WF.translation()
    np.testing.assert_allclose(
        p_FS_W,
        0.03 * X_WF.rotation().matrix()[:, 2],
        atol=1e-12,
        err_msg="ft_sensor must sit 0.03 m beyond the flange along the flange z",
    )


def test_arm_home_pose_points_down_in_front(arm):
    plant, model = arm
    assert ARM_HOME_Q.shape == (7,)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model, ARM_HOME_Q)
    X_WS = plant.GetFrameByName("ft_sensor", model).CalcPoseInWorld(context)
    z_S = X_WS.rotation().matrix()[:, 2]
    np.testing.assert_allclose(z_S, [0, 0, -1], atol=1e-5, err_msg="tool z must point down")
    p = X_WS.translation()
    np.testing.assert_allclose(p, [0.5, 0.0, 0.17], atol=1e-5, err_msg="ft_sensor home position")
    # A 0.06 m part below the sensor must end above a hole top at z = 0.1 m.
    assert p[2] - 0.06 > 0.1, f"ft_sensor at z={p[2]} cannot hold a 0.06 m part above z=0.1"
    assert np.all(ARM_HOME_Q >= plant.GetPositionLowerLimits())
    assert np.all(ARM_HOME_Q <= plant.GetPositionUpperLimits())


def test_arm_gravity_torques_plausible(arm):
    plant, model = arm
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model, ARM_HOME_Q)
    tau_g = -plant.CalcGravityGeneralizedForces(context)  # torque that holds the arm
    assert abs(tau_g[0]) < 1e-9, f"joint 1 is vertical, gravity torque {tau_g[0]}"
    for j in (1, 3):
        assert 5.0 < abs(tau_g[j]) < 87.0, f"gravity torque on joint {j + 1} = {tau_g[j]} N·m"
    assert np.all(np.abs(tau_g) <= plant.GetEffortUpperLimits()), f"gravity {tau_g} exceeds limits"


def test_arm_has_no_collision_geometry(arm):
    plant, model = arm
    for body_index in plant.GetBodyIndices(model):
        body = plant.get_body(body_index)
        assert not plant.GetCollisionGeometriesForBody(body), f"{body.name()} has collision"


def test_stage_names_drives_limits(stage):
    plant, model = stage
    assert plant.num_positions() == 6
    types = []
    for name in STAGE_JOINTS:
        joint = plant.GetJointByName(name, model)
        types.append(joint.type_name())
        actuator = plant.GetJointActuatorByName(name, model)
        reflected = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
        if name in STAGE_JOINTS[:3]:
            assert 0.01 <= reflected <= 1.0, f"{name}: reflected mass {reflected} kg"
        else:
            assert 1e-4 <= reflected <= 1e-3, f"{name}: reflected inertia {reflected} kg·m²"
        assert actuator.effort_limit() > 0
    assert types == ["prismatic"] * 3 + ["revolute"] * 3, f"joint types {types}"
    np.testing.assert_allclose(plant.GetPositionUpperLimits(), [0.01] * 3 + [math.radians(10)] * 3)
    np.testing.assert_allclose(
        plant.GetPositionLowerLimits(), [-0.01] * 3 + [-math.radians(10)] * 3
    )
    for body_index in plant.GetBodyIndices(model):
        body = plant.get_body(body_index)
        assert not plant.GetCollisionGeometriesForBody(body), f"{body.name()} has collision"


def test_stage_fk_translates_one_to_one_and_rotates_about_sensor(stage):
    plant, model = stage
    context = plant.CreateDefaultContext()
    frame_S = plant.GetFrameByName("ft_sensor", model)
    X0 = frame_S.CalcPoseInWorld(context)
    np.testing.assert_allclose(X0.rotation().matrix(), np.eye(3), atol=1e-15)
    np.testing.assert_allclose(X0.translation(), [0, 0, 0.05], atol=1e-15)
    rng = np.random.default_rng(7)
    for _ in range(3):
        dq = rng.uniform(-0.01, 0.01, size=3)
        plant.SetPositions(context, model, np.concatenate([dq, np.zeros(3)]))
        p = frame_S.CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(p - X0.translation(), dq, atol=1e-15, err_msg="1:1 translation")
    # Rotations about the three axes leave the sensor origin in place.
    angles = np.radians([5.0, -3.0, 8.0])
    plant.SetPositions(context, model, np.concatenate([np.zeros(3), angles]))
    X = frame_S.CalcPoseInWorld(context)
    np.testing.assert_allclose(X.translation(), [0, 0, 0.05], atol=1e-15, err_msg="axes miss So")
    from pydrake.math import RotationMatrix

    expected = (
        RotationMatrix.MakeXRotation(angles[0])
        @ RotationMatrix.MakeYRotation(angles[1])
        @ RotationMatrix.MakeZRotation(angles[2])
    )
    np.testing.assert_allclose(X.rotation().matrix(), expected.matrix(), atol=1e-14)


def test_joint_index_count_matches_names(stage, arm):
    for (plant, _model), names in ((stage, STAGE_JOINTS), (arm, ARM_JOINTS)):
        got = [plant.get_joint(JointIndex(i)).name() for i in range(plant.num_joints())]
        for name in names:
            assert name in got, f"{name} missing from {got}"
