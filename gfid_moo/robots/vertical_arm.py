"""A vertical planar 2-link arm (RR, horizontal joint axes): gravity on both joints.

Both joints rotate about y, the links point along x, gravity is (0, 0, -9.81)
m/s^2. With R_y(q) x = (cos q, 0, -sin q), q1 = 0 is horizontal, q1 = +pi/2
hangs down and -pi/2 points up; q2 is relative to link 1.

Nominal parameters (SI; inertias about the body's centre of mass):

    body / joint   l [m]  m [kg]  com along x [m]  Iyy [kg m^2]      armature Jr [kg m^2]    viscous friction f
    1 upper arm    0.40   4.0     lc1 = 0.20       m1 l1^2/12 = 0.0533  1e-4 x 100^2 = 1.00   f1 = 10.0 N m s/rad
    2 forearm      0.30   2.5     lc2 = 0.15       m2 l2^2/12 = 0.01875 1e-4 x 50^2 = 0.25    f2 = 2.5 N m s/rad

    Ixx (about the link) = m r^2 / 2 for a 30 mm radius; Izz = Iyy (slender link).
    ranges q1 +-pi rad, q2 +-2.5 rad; speed limits 3 rad/s, 4 rad/s.

Mean inertias H11 = 1.69 + 0.30 cos q2, H22 = 0.325 kg m^2 give joint time
constants H_ii / f_i of 0.17 s and 0.13 s.

Closed form (g0 = 9.81 m/s^2): gravity tau2 = -m2 g0 lc2 cos(q1 + q2),
tau1 = -(m1 lc1 + m2 l1) g0 cos q1 + tau2 (at most 21 N m).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from gfid_moo.robots.robot import Robot, RobotError
from gfid_moo.robots.scara import check_fields, scaled_fields

GRAVITY_M_S2 = 9.81
LINK_RADIUS_M = 0.03

LINK_LENGTHS_M = (0.40, 0.30)
MASSES_KG = (4.0, 2.5)
COM_ALONG_LINK_M = (0.20, 0.15)
IYY_KG_M2 = tuple(m * l**2 / 12 for m, l in zip(MASSES_KG, LINK_LENGTHS_M))  # about the joint axis
IXX_KG_M2 = tuple(m * LINK_RADIUS_M**2 / 2 for m in MASSES_KG)  # about the link
ARMATURE = (1e-4 * 100**2, 1e-4 * 50**2)  # rotor inertia x gear ratio^2
VISCOUS = (10.0, 2.5)
Q_LOWER = (-np.pi, -2.5)
Q_UPPER = (np.pi, 2.5)
DQ_MAX = (3.0, 4.0)
# what VerticalArmParameters.drawn scales; ranges and speed limits stay
DRAWN_FIELDS = ("link_lengths_m", "masses_kg", "com_along_link_m", "iyy_kg_m2", "ixx_kg_m2", "armature", "viscous")


@dataclass(frozen=True)
class VerticalArmParameters:
    """The vertical arm's parameters (SI, module docstring); defaults = the nominal arm.

    iyy_kg_m2 is about the joint axis through the com; Izz is taken equal to it.
    """

    link_lengths_m: tuple = LINK_LENGTHS_M
    masses_kg: tuple = MASSES_KG
    com_along_link_m: tuple = COM_ALONG_LINK_M
    iyy_kg_m2: tuple = IYY_KG_M2
    ixx_kg_m2: tuple = IXX_KG_M2
    armature: tuple = ARMATURE  # [kg m^2]
    viscous: tuple = VISCOUS  # [N m s/rad]
    q_lower: tuple = Q_LOWER  # [rad]
    q_upper: tuple = Q_UPPER
    dq_max: tuple = DQ_MAX  # [rad/s]

    def __post_init__(self):
        check_fields(self, {name: (2,) for name in DRAWN_FIELDS + ("q_lower", "q_upper", "dq_max")},
                     nonnegative=DRAWN_FIELDS)
        if min(self.link_lengths_m) <= 0 or min(self.masses_kg) <= 0:
            raise RobotError(f"VerticalArmParameters: link lengths and masses must be > 0, got "
                             f"{self.link_lengths_m} and {self.masses_kg}")
        if np.any(np.array(self.com_along_link_m) > np.array(self.link_lengths_m)):
            raise RobotError(f"VerticalArmParameters.com_along_link_m must lie on the links "
                             f"[0, {self.link_lengths_m}] m, got {self.com_along_link_m}")

    @classmethod
    def drawn(cls, rng: np.random.Generator, spread: float = 0.3) -> "VerticalArmParameters":
        """A random arm: each length, mass, com, inertia, armature and friction of the nominal
        arm times its own factor uniform in [1 - spread, 1 + spread]; ranges and limits kept.

        The com is clipped to its link (it cannot leave it for spread <= 1/3 anyway).
        """
        nominal = cls()
        scaled = scaled_fields(nominal, DRAWN_FIELDS, rng, spread)
        scaled["com_along_link_m"] = np.minimum(scaled["com_along_link_m"], scaled["link_lengths_m"])
        return replace(nominal, **scaled)


def vertical_arm_model(params: VerticalArmParameters | None = None) -> pin.Model:
    """The vertical RR arm as a pin.Model with armature, gravity (0, 0, -9.81) m/s^2."""
    params = VerticalArmParameters() if params is None else params
    model = pin.Model()
    model.name = "vertical_arm"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY_M_S2]), np.zeros(3))
    placements = [np.zeros(3), np.array([params.link_lengths_m[0], 0.0, 0.0])]
    parent = 0
    for i, (placement, name) in enumerate(zip(placements, ["shoulder", "elbow"])):
        parent = model.addJoint(parent, pin.JointModelRY(), pin.SE3(np.eye(3), placement), name)
        inertia = np.diag([params.ixx_kg_m2[i], params.iyy_kg_m2[i], params.iyy_kg_m2[i]])
        com = np.array([params.com_along_link_m[i], 0.0, 0.0])
        model.appendBodyToJoint(parent, pin.Inertia(params.masses_kg[i], com, inertia), pin.SE3.Identity())
    model.armature = np.array(params.armature, dtype=float)
    return model


def vertical_arm(params: VerticalArmParameters | None = None, name: str = "vertical_arm") -> Robot:
    """The vertical 2-link arm (nominal, or the one of `params`) as a Robot called `name`."""
    params = VerticalArmParameters() if params is None else params
    return Robot(name, vertical_arm_model(params), np.array(params.viscous), np.array(params.q_lower),
                 np.array(params.q_upper), np.array(params.dq_max))
