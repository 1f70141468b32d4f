"""Continuous (revolute unbounded) joints: one angle per joint in q, cos q and sin q only for Pinocchio."""
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from gfid_moo.cli import main
from gfid_moo.control import TrackingTask, tracking_path, true_feedforward
from gfid_moo.data.excitation import FourierPath
from gfid_moo.data.simulation import NoiseModel, simulate_pid
from gfid_moo.greybox.structure import load_structure
from gfid_moo.robots import Robot, RobotError, load_robot
from gfid_moo.robots.regressor import rigid_body_regressor
from gfid_moo.robots.urdf import robot_from_urdf

KINOVA = Path("/work/shared/real_logs/kinova_gen3")

LINK = """  <link name="{name}">
    <inertial><origin xyz="{com}" rpy="0.1 -0.2 0.3"/><mass value="{mass}"/>
      <inertia ixx="0.011" ixy="0.001" ixz="-0.002" iyy="0.021" iyz="0.0005" izz="0.017"/></inertial>
  </link>
"""
JOINT = """  <joint name="{name}" type="{kind}">
    <parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}" rpy="0.3 0 -0.4"/>
    <axis xyz="{axis}"/>{limit}
  </joint>
"""
# j1 continuous (z), j2 revolute with limits (y), j3 continuous about an unaligned axis
ARM = [("j1", "{kinds[0]}", "0 0 0.1", "0 0 1", '<limit velocity="1.5" effort="20"/>'),
       ("j2", "revolute", "0.1 0 0.3", "0 1 0", '<limit lower="-1.2" upper="2.0" velocity="1.0" effort="20"/>'),
       ("j3", "{kinds[1]}", "0.3 0.05 0", "0 0.6 0.8", '<limit velocity="2.5" effort="10"/>')]


def arm_urdf(folder: Path, name: str, kinds=("continuous", "continuous")) -> Path:
    """A 3-joint arm; kinds of j1 and j3 (j2 is revolute)."""
    text = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base"/>']
    for i, (joint, kind, xyz, axis, limit) in enumerate(ARM):
        text.append(LINK.format(name=f"l{i + 1}", com=f"0.1 {0.02 * i} 0.05", mass=1.5 - 0.3 * i))
        text.append(JOINT.format(name=joint, kind=kind.format(kinds=kinds), parent="base" if i == 0 else f"l{i}",
                                 child=f"l{i + 1}", xyz=xyz, axis=axis, limit=limit))
    path = folder / f"{name}.urdf"
    path.write_text("\n".join(text) + "</robot>\n")
    return path


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    """The arm with continuous j1, j3 and its twin with revolute (unlimited) j1, j3."""
    folder = tmp_path_factory.mktemp("continuous")
    return (load_robot(arm_urdf(folder, "wheel_arm")),
            load_robot(arm_urdf(folder, "revolute_arm", ("revolute", "revolute"))))


def states(robot, k=30, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.q_lower, robot.q_upper, (k, robot.n_joints))
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape) * 5


def test_a_continuous_joint_keeps_one_angle_in_q(arms):
    arm, _ = arms
    assert arm.n_joints == 3 and arm.model.nq == 5
    assert arm.continuous.tolist() == [True, False, True] and not arm.prismatic.any()
    np.testing.assert_array_equal(arm.q_lower, [-np.pi, -1.2, -np.pi])
    np.testing.assert_array_equal(arm.q_upper, [np.pi, 2.0, np.pi])
    np.testing.assert_array_equal(arm.dq_max, [1.5, 1.0, 2.5])


def test_configuration_puts_cos_and_sin_of_continuous_joints(arms):
    arm, twin = arms
    q = states(arm, 4)[0]
    c = arm.configuration(q)
    assert c.shape == (4, 5)
    np.testing.assert_array_equal(c, np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0]), q[:, 1],
                                                      np.cos(q[:, 2]), np.sin(q[:, 2])]))
    np.testing.assert_array_equal(arm.configuration(q[1]), c[1])
    assert twin.configuration(q) is q  # no continuous joint: q as it is


def test_configuration_refuses_q_of_another_joint_count(arms):
    with pytest.raises(RobotError, match=r"q must have shape \(\.\.\., 3\), got \(2, 5\)"):
        arms[0].configuration(np.zeros((2, 5)))


@pytest.mark.parametrize("quantity", ["torque", "mass_matrix", "regressor", "forward_dynamics"])
def test_a_continuous_arm_has_the_dynamics_of_its_revolute_twin(arms, quantity):
    arm, twin = arms
    q, dq, ddq = states(arm)
    np.testing.assert_allclose(arm.armature, twin.armature, rtol=1e-12)  # default armature from mean H(q)
    compute = {"torque": lambda r: r.true_torque(q, dq, ddq),
               "mass_matrix": lambda r: np.array([r.mass_matrix(qk) for qk in q]),
               "regressor": lambda r: rigid_body_regressor(r, q, dq, ddq),
               "forward_dynamics": lambda r: r.forward_dynamics(q, dq, ddq)}[quantity]
    expected = compute(twin)
    assert np.abs(expected).max() > 0.1
    np.testing.assert_allclose(compute(arm), expected, rtol=0, atol=1e-10)


def test_the_torque_is_2pi_periodic_in_a_continuous_joint(arms):
    arm, _ = arms
    q, dq, ddq = states(arm)
    turns = np.array([3, 0, -2]) * 2 * np.pi  # q leaves [-pi, pi] in the continuous joints
    tau = arm.true_torque(q, dq, ddq)
    np.testing.assert_allclose(arm.true_torque(q + turns, dq, ddq), tau, rtol=0, atol=1e-10)
    half = arm.true_torque(q + np.array([np.pi, 0, 0]), dq, ddq)
    assert np.abs(half - tau).max() > 1e-3  # a half turn is another configuration


def test_a_simulation_wraps_a_continuous_joint_freely(arms):
    arm, twin = arms
    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 0.05, (2, 3, 4))
    path = FourierPath(2.0, [0.2, 0.3, -0.1], a, b)
    turned = FourierPath(2.0, [0.2 + 4 * np.pi, 0.3, -0.1 - 2 * np.pi], a, b)
    runs = [simulate_pid(robot, 600, seed=1, noise=NoiseModel.none(), path=p)
            for robot, p in ((twin, path), (arm, path), (arm, turned))]
    np.testing.assert_allclose(runs[1].tau, runs[0].tau, rtol=0, atol=1e-8)
    np.testing.assert_allclose(runs[2].tau, runs[0].tau, rtol=0, atol=1e-8)
    assert np.all(runs[2].q[:, 0] > 3 * np.pi)  # outside [-pi, pi] all along
    np.testing.assert_allclose(runs[2].q - [4 * np.pi, 0, -2 * np.pi], runs[0].q, rtol=0, atol=1e-8)


def test_the_true_model_tracks_a_continuous_arm_as_its_revolute_twin(arms):
    arm, twin = arms
    path = tracking_path(arm, "test", 1.5, 3)
    runs = [TrackingTask(robot, path, 1.5, noise=NoiseModel.none()).run("true", true_feedforward(robot))
            for robot in (arm, twin)]
    assert runs[1].rms_error.max() > 0
    np.testing.assert_allclose(runs[0].error, runs[1].error, rtol=0, atol=1e-12)


def test_the_backbone_of_a_continuous_arm_has_the_base_parameters_of_its_twin(tmp_path):
    arm = load_structure("rigid_body", 3, str(arm_urdf(tmp_path, "arm")))
    twin = load_structure("rigid_body", 3, str(arm_urdf(tmp_path, "twin", ("revolute", "revolute"))))
    assert arm.rigid_body.columns == twin.rigid_body.columns and len(arm.rigid_body.columns) > 3
    assert [u.kind for u in arm.unknowns] == [u.kind for u in twin.unknowns]


def test_a_continuous_joint_can_be_locked(tmp_path):
    robot = robot_from_urdf(arm_urdf(tmp_path, "arm"), locked_joints=("j1",))
    assert robot.joint_names == ["j2", "j3"] and robot.continuous.tolist() == [False, True]


@pytest.mark.parametrize("kind, shortname", [("planar", "JointModelPlanar"), ("floating", "JointModelFreeFlyer")])
def test_other_joint_kinds_are_refused_in_one_line(tmp_path, kind, shortname):
    path = arm_urdf(tmp_path, "odd", kinds=("continuous", kind))
    with pytest.raises(RobotError) as refused:
        load_robot(path)
    message = str(refused.value)
    assert "\n" not in message and "odd.urdf" in message and f"j3 ({shortname})" in message
    assert "j1" not in message  # the continuous joint is supported


def test_a_robot_built_in_code_refuses_a_spherical_joint():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(RobotError, match=r"joint ball \(JointModelSpherical\) not supported"):
        Robot("ball", model, np.zeros(3), -np.ones(3), np.ones(3), np.ones(3))


def test_simulate_baseline_and_predict_run_on_a_continuous_arm(arms, tmp_path, capsys):
    urdf = arm_urdf(tmp_path, "wheel_arm")
    train, test = tmp_path / "train.csv", tmp_path / "test.csv"
    assert main(["simulate", "--robot", str(urdf), "--samples", "1500", "--seed", "0", "--out", str(train)]) == 0
    assert main(["simulate", "--robot", str(urdf), "--samples", "400", "--seed", "1", "--test-path",
                 "--out", str(test)]) == 0
    capsys.readouterr()
    assert main(["baseline", str(train), "--urdf", str(urdf), "--test", str(test), "--out", str(tmp_path / "fit"),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert max(summary["test_rel_rms_percent"]) < 1.0  # the robot's own backbone
    assert main(["predict", str(tmp_path / "fit" / "model.json"), str(test), "--out", str(tmp_path / "p.csv")]) == 0


@pytest.mark.skipif(not KINOVA.is_dir(), reason=f"{KINOVA} is missing")
def test_the_kinova_gen3_with_continuous_joints_matches_its_revolute_copy(tmp_path):
    kinova = load_robot(KINOVA / "kinovaGen3.urdf")
    assert kinova.n_joints == 7 and kinova.model.nq == 11
    assert kinova.continuous.tolist() == [True, False, True, False, True, False, True]
    q, dq, ddq = states(kinova, 20)
    # gen3.urdf has the same kinematics (the regressor) but other link masses and one inertia
    gen3 = load_robot(KINOVA / "gen3.urdf")
    np.testing.assert_allclose(rigid_body_regressor(kinova, q, dq, ddq), rigid_body_regressor(gen3, q, dq, ddq),
                               rtol=0, atol=1e-10)
    assert np.abs(kinova.true_torque(q, dq, ddq) - gen3.true_torque(q, dq, ddq)).max() > 0.1
    # so the dynamics are compared with a copy of kinovaGen3.urdf whose continuous joints are revolute
    copy = tmp_path / "kinovaGen3_revolute.urdf"
    copy.write_text((KINOVA / "kinovaGen3.urdf").read_text().replace('type="continuous"', 'type="revolute"'))
    revolute = load_robot(copy)
    np.testing.assert_allclose(kinova.true_torque(q, dq, ddq), revolute.true_torque(q, dq, ddq), rtol=0, atol=1e-10)
    np.testing.assert_allclose(kinova.mass_matrix(q[0]), revolute.mass_matrix(q[0]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(rigid_body_regressor(kinova, q, dq, ddq), rigid_body_regressor(revolute, q, dq, ddq),
                               rtol=0, atol=1e-10)
    turns = 2 * np.pi * np.array([1, 0, -1, 0, 2, 0, -3])
    np.testing.assert_allclose(kinova.true_torque(q + turns, dq, ddq), kinova.true_torque(q, dq, ddq),
                               rtol=0, atol=1e-10)

