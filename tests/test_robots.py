import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo.robots import ROBOT_NAMES, Robot, RobotError, load_robot
from gfid_moo.robots import scara as scara_module
from gfid_moo.robots.urdf import ARMATURE_FRACTION, VISCOUS_RATE_PER_S, mean_joint_inertia

EXPECTED_JOINTS = {"scara": 4, "ur5": 6, "panda": 7, "double_pendulum": 2, "asr_twodof": 2}

SIMPLE_URDF = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="j1" type="{kind}">
    <parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    {limit}
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def scara():
    return load_robot("scara")


def random_states(robot, rng, k=20):
    q = rng.uniform(robot.q_lower, robot.q_upper, (k, robot.n_joints))
    dq = rng.uniform(-robot.dq_max, robot.dq_max, (k, robot.n_joints))
    ddq = rng.normal(size=(k, robot.n_joints)) * 5
    return q, dq, ddq


def test_scara_true_torque_is_inertia_coriolis_gravity_and_friction(scara, rng):
    model, data = scara.model, scara.model.createData()
    q, dq, ddq = random_states(scara, rng)
    tau = scara.true_torque(q, dq, ddq)
    for k in range(len(q)):
        m = pin.crba(model, data, q[k])
        c = pin.computeCoriolisMatrix(model, data, q[k], dq[k])
        g = pin.computeGeneralizedGravity(model, data, q[k])
        np.testing.assert_allclose(m @ ddq[k] + c @ dq[k] + g + scara.viscous * dq[k], tau[k], atol=1e-10)


def test_scara_inertia_includes_the_reflected_rotor_inertias(scara, rng):
    q = rng.uniform(scara.q_lower, scara.q_upper)
    with_armature = scara.mass_matrix(q)
    bare = scara_module.scara_model()
    bare.armature = np.zeros(4)
    without = pin.crba(bare, bare.createData(), q)
    np.testing.assert_allclose(np.diag(with_armature - without), scara_module.ARMATURE, atol=1e-12)
    assert np.all(scara.armature > 0)


@settings(max_examples=25, deadline=None)
@given(q2=st.floats(-2.6, 2.6))
def test_scara_inertia_follows_the_closed_form(q2):
    robot = scara_module.scara()
    h = robot.mass_matrix(np.array([0.3, q2, 0.1, -0.5]))
    expected = scara_module.closed_form_constants(np.cos(q2))
    for name, (i, k) in {"D11": (0, 0), "D12": (0, 1), "D14": (0, 3), "D22": (1, 1), "D24": (1, 3),
                         "D33": (2, 2), "D44": (3, 3)}.items():
        assert h[i, k] == pytest.approx(expected[name], abs=1e-12), name
    assert h[0, 2] == h[1, 2] == h[2, 3] == 0.0


def test_scara_gravity_acts_on_the_quill_only(scara, rng):
    q = rng.uniform(scara.q_lower, scara.q_upper)
    g = pin.computeGeneralizedGravity(scara.model, scara.model.createData(), q)
    np.testing.assert_allclose(g, [0.0, 0.0, scara_module.closed_form_constants(0.0)["D3"], 0.0], atol=1e-12)
    assert g[2] == pytest.approx(67.1985, rel=1e-3)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_every_named_robot_loads_with_nq_equal_nv(name):
    robot = load_robot(name)
    assert robot.n_joints == EXPECTED_JOINTS[name]
    assert robot.model.nq == robot.model.nv == robot.n_joints
    assert np.all(robot.q_lower < robot.q_upper) and np.all(robot.dq_max > 0)
    revolute = ~robot.prismatic
    assert np.all(robot.q_upper[revolute] <= np.pi + 1e-12) and np.all(robot.q_lower[revolute] >= -np.pi - 1e-12)
    assert np.all(robot.armature > 0) and np.all(robot.viscous > 0)


def test_panda_locks_both_fingers():
    names = load_robot("panda").joint_names
    assert names == [f"panda_joint{i}" for i in range(1, 8)]


def test_urdf_robots_get_the_documented_default_armature_and_friction():
    robot = load_robot("ur5")
    bare = pin.Model(robot.model)
    bare.armature = np.zeros(robot.n_joints)
    mean_h = mean_joint_inertia(bare, robot.q_lower, robot.q_upper)
    np.testing.assert_allclose(robot.armature, ARMATURE_FRACTION * mean_h)
    np.testing.assert_allclose(robot.viscous, VISCOUS_RATE_PER_S * (mean_h + robot.armature))


def test_true_torque_of_a_urdf_robot_is_rnea_plus_friction(rng):
    robot = load_robot("ur5")
    q, dq, ddq = random_states(robot, rng, 3)
    data = robot.model.createData()
    expected = [pin.rnea(robot.model, data, q[k], dq[k], ddq[k]) + robot.viscous * dq[k] for k in range(3)]
    np.testing.assert_allclose(robot.true_torque(q, dq, ddq), expected, atol=1e-10)


def test_a_user_urdf_loads_with_its_limits(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(SIMPLE_URDF.format(name="arm", kind="revolute",
                                       limit='<limit lower="-1" upper="2" velocity="1.5" effort="10"/>'))
    robot = load_robot(path, viscous=[0.7])
    assert robot.name == "arm" and robot.n_joints == 1
    np.testing.assert_allclose([robot.q_lower[0], robot.q_upper[0], robot.dq_max[0]], [-1, 2, 1.5])
    assert robot.viscous[0] == 0.7 and robot.armature[0] > 0


def test_a_missing_urdf_is_named_in_the_error(tmp_path):
    path = tmp_path / "missing.urdf"
    with pytest.raises(RobotError, match="missing.urdf"):
        load_robot(path)


def test_a_corrupt_urdf_is_named_in_the_error(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(RobotError, match=r"broken\.urdf.*cannot read"):
        load_robot(str(path))


def test_an_unknown_name_lists_the_known_robots():
    with pytest.raises(RobotError, match="scara"):
        load_robot("puma560")


def test_robot_rejects_inconsistent_arrays():
    model = scara_module.scara_model()
    with pytest.raises(RobotError, match=r"viscous must have shape \(4,\)"):
        Robot("bad", model, np.ones(3), -np.ones(4), np.ones(4), np.ones(4))
    with pytest.raises(RobotError, match="q_lower < q_upper"):
        Robot("bad", model, np.ones(4), np.ones(4), np.ones(4), np.ones(4))
    with pytest.raises(RobotError, match="path_parity"):
        Robot("bad", model, np.ones(4), -np.ones(4), np.ones(4), np.ones(4), ("even",) * 3)


def test_robot_arrays_are_read_only(scara):
    with pytest.raises(ValueError):
        scara.viscous[0] = 1.0
