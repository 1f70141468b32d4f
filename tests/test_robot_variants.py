import numpy as np
import pinocchio as pin
import pytest

from gfid_moo.data.simulation import simulate_pid
from gfid_moo.robots import RobotError, load_robot
from gfid_moo.robots import scara as scara_module
from gfid_moo.robots import vertical_arm as arm_module
from gfid_moo.robots.scara import ScaraParameters
from gfid_moo.robots.vertical_arm import VerticalArmParameters

G0 = 9.81
PARAMETERS = (ScaraParameters, VerticalArmParameters)


def old_scara_model() -> pin.Model:
    """The SCARA as scara_model built it from the module constants before ScaraParameters."""
    m = scara_module
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    placements = [[0, 0, m.BASE_HEIGHT_M], [m.LINK_LENGTHS_M[0], 0, 0], [m.LINK_LENGTHS_M[1], 0, 0], [0, 0, 0]]
    joints = [pin.JointModelRZ(), pin.JointModelRZ(), pin.JointModelPZ(), pin.JointModelRZ()]
    parent = 0
    for i, (joint, placement) in enumerate(zip(joints, placements)):
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), np.array(placement, dtype=float)), f"j{i}")
        inertia = np.diag([m.IXX_IYY_KG_M2[i][0], m.IXX_IYY_KG_M2[i][1], m.IZZ_KG_M2[i]])
        com = np.array([m.COM_ALONG_LINK_M[i], 0.0, 0.0])
        model.appendBodyToJoint(parent, pin.Inertia(m.MASSES_KG[i], com, inertia), pin.SE3.Identity())
    model.armature = np.array(m.ARMATURE, dtype=float)
    return model


def test_default_scara_parameters_reproduce_the_module_constants_bit_for_bit(rng):
    new, old = scara_module.scara_model(ScaraParameters()), old_scara_model()
    for q in rng.uniform(scara_module.Q_LOWER, scara_module.Q_UPPER, (4, 4)):
        assert np.array_equal(pin.crba(new, new.createData(), q), pin.crba(old, old.createData(), q))
        assert np.array_equal(pin.computeGeneralizedGravity(new, new.createData(), q),
                              pin.computeGeneralizedGravity(old, old.createData(), q))
    robot = scara_module.scara()
    assert robot.name == "scara" and np.array_equal(robot.viscous, scara_module.VISCOUS)
    assert scara_module.closed_form_constants(0.4) == scara_module.closed_form_constants(0.4, ScaraParameters())


@pytest.mark.parametrize("kind, module", [(ScaraParameters, scara_module), (VerticalArmParameters, arm_module)])
def test_drawn_parameters_lie_within_the_spread_and_keep_ranges(kind, module):
    nominal = kind()
    for seed in range(20):
        drawn = kind.drawn(np.random.default_rng(seed), spread=0.3)
        for name in kind.__dataclass_fields__:
            new, old = np.array(getattr(drawn, name)), np.array(getattr(nominal, name))
            if name not in module.DRAWN_FIELDS:
                assert np.array_equal(new, old), name
            else:
                assert np.all((new >= 0.7 * old) & (new <= 1.3 * old)), name  # zeros stay zero
        assert min(drawn.masses_kg) > 0
        links = np.zeros(len(drawn.com_along_link_m))
        links[:len(drawn.link_lengths_m)] = drawn.link_lengths_m  # the SCARA's quill and tool sit on the axis
        assert np.all(np.array(drawn.com_along_link_m) <= links)


@pytest.mark.parametrize("kind", PARAMETERS)
def test_drawn_parameters_differ_between_seeds_and_repeat_for_a_seed(kind):
    first, again, other = (kind.drawn(np.random.default_rng(s)) for s in (1, 1, 2))
    assert first == again
    assert first != other and first.masses_kg != other.masses_kg


def test_drawing_rejects_a_spread_that_could_make_masses_non_positive():
    with pytest.raises(ValueError, match="spread"):
        ScaraParameters.drawn(np.random.default_rng(0), spread=1.0)
    with pytest.raises(TypeError, match="Generator"):
        VerticalArmParameters.drawn(0)


def test_parameters_are_checked_at_the_door():
    with pytest.raises(RobotError, match="masses_kg"):
        ScaraParameters(masses_kg=(1.0, 2.0, 3.0))
    with pytest.raises(RobotError, match="com_along_link_m"):
        VerticalArmParameters(com_along_link_m=(0.5, 0.1))


@pytest.mark.parametrize("seed", [0, 7])
def test_closed_form_of_a_drawn_scara_matches_pinocchio(seed):
    params = ScaraParameters.drawn(np.random.default_rng(seed))
    robot = scara_module.scara(params)
    for q2 in (-1.9, 0.0, 0.8):
        h = robot.mass_matrix(np.array([0.4, q2, 0.05, 1.0]))
        expected = scara_module.closed_form_constants(np.cos(q2), params)
        for name, (i, k) in {"D11": (0, 0), "D12": (0, 1), "D22": (1, 1), "D33": (2, 2), "D44": (3, 3)}.items():
            assert h[i, k] == pytest.approx(expected[name], abs=1e-12), name
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), np.array([0.4, 0.8, 0.05, 1.0]))
    np.testing.assert_allclose(g, [0.0, 0.0, expected["D3"], 0.0], atol=1e-12)


@pytest.mark.parametrize("params", [VerticalArmParameters(), VerticalArmParameters.drawn(np.random.default_rng(5))])
def test_vertical_arm_gravity_follows_the_closed_form(params):
    robot = arm_module.vertical_arm(params)
    (m1, m2), (l1, _), (lc1, lc2) = params.masses_kg, params.link_lengths_m, params.com_along_link_m
    for q1, q2 in ((0.3, -0.7), (-1.2, 2.0)):
        g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), np.array([q1, q2]))
        # z of the coms: -lc1 sin q1 and -(l1 sin q1 + lc2 sin(q1 + q2)); g = dV/dq
        tau2 = -m2 * G0 * lc2 * np.cos(q1 + q2)
        tau1 = -(m1 * lc1 + m2 * l1) * G0 * np.cos(q1) + tau2
        np.testing.assert_allclose(g, [tau1, tau2], atol=1e-12)


def test_vertical_arm_inertia_includes_armature_and_the_elbow_coupling():
    params = VerticalArmParameters()
    (m1, m2), (l1, _), (lc1, lc2) = params.masses_kg, params.link_lengths_m, params.com_along_link_m
    i1, i2 = params.iyy_kg_m2
    h = arm_module.vertical_arm(params).mass_matrix(np.array([0.5, 1.1]))
    h22 = i2 + m2 * lc2**2
    expected_h11 = i1 + m1 * lc1**2 + h22 + m2 * l1**2 + 2 * m2 * l1 * lc2 * np.cos(1.1) + params.armature[0]
    assert h[0, 0] == pytest.approx(expected_h11, abs=1e-12)
    assert h[0, 1] == pytest.approx(h22 + m2 * l1 * lc2 * np.cos(1.1), abs=1e-12)
    assert h[1, 1] == pytest.approx(h22 + params.armature[1], abs=1e-12)


@pytest.mark.parametrize("name", ["random_scara:3", "random_vertical_arm:3"])
def test_a_random_robot_name_gives_the_same_robot_twice(name, rng):
    first, second = load_robot(name), load_robot(name)
    assert first.name == second.name == name.replace(":", "_")
    for q in rng.uniform(first.q_lower, first.q_upper, (3, first.n_joints)):
        assert np.array_equal(first.mass_matrix(q), second.mass_matrix(q))
    assert np.array_equal(first.viscous, second.viscous)
    nominal = load_robot(name.split(":")[0].removeprefix("random_"))
    assert not np.array_equal(first.viscous, nominal.viscous)


def test_vertical_arm_loads_by_name():
    robot = load_robot("vertical_arm")
    assert robot.name == "vertical_arm" and robot.n_joints == 2 and not robot.prismatic.any()


@pytest.mark.parametrize("name", ["random_scara:", "random_scara:x", "random_vertical_arm:-1",
                                  "random_scara:1.5", "random_scara"])
def test_a_bad_seed_names_the_accepted_forms(name):
    with pytest.raises(RobotError, match="random_scara:SEED"):
        load_robot(name)


@pytest.mark.parametrize("name", ["random_puma:3", "vertical_arms"])
def test_an_unknown_built_name_lists_the_known_robots(name):
    with pytest.raises(RobotError, match="vertical_arm"):
        load_robot(name)


def test_built_robots_refuse_friction_and_armature():
    with pytest.raises(RobotError, match="fixed"):
        load_robot("random_vertical_arm:1", viscous=[1.0, 1.0])


def test_pid_tracks_the_vertical_arm_well_below_the_path_amplitude():
    robot = load_robot("vertical_arm")
    data = simulate_pid(robot, n_samples=2000, seed=0)
    assert all(np.all(np.isfinite(a)) for a in (data.q, data.dq, data.ddq, data.tau))
    amplitude = np.ptp(data.q, axis=0) / 2
    assert np.all(amplitude > 0.5)  # the path uses the range
    assert np.all(np.array(data.meta["tracking_rms"]) < 0.01 * amplitude)
    assert np.all(np.array(data.meta["tracking_max"]) < 0.02 * amplitude)
