"""The paper's test robot (section 6): an RRPR SCARA built in code.

Joints: 1 RZ shoulder, 2 RZ elbow, 3 PZ quill (axis up, so gravity acts on it
with D3 = (m3 + m4) g0 > 0), 4 RZ tool roll. All rotation axes are vertical.

Parameters (SI; inertias about the body's centre of mass; x along the link):

    body / joint      mass [kg]  com along x [m]  Izz [kg m^2]  armature Jr          viscous friction f
    1 upper arm       m1 = 6.0   lc1 = 0.175      0.070         Jr1 = 2.2425 kg m^2  f1 = 14.5 N m s/rad
    2 forearm         m2 = 4.0   lc2 = 0.120      0.030         Jr2 = 0.7006 kg m^2  f2 = 13.8 N m s/rad
    3 quill           m3 = 3.0   0 (on the axis)  0.0015        Jr3 = 123.40 kg      f3 = 3949 N s/m
    4 tool + payload  m4 = 3.85  0 (on the axis)  0.0040        Jr4 = 0.405 kg m^2   f4 = 13.4 N m s/rad

    link lengths l1 = 0.350 m, l2 = 0.250 m; base height 0.40 m (no dynamic
    effect); gravity g0 = 9.81 m/s^2 along -z.
    path ranges: q1 +-2.5 rad, q2 +-2.6 rad, q3 0..0.2 m, q4 +-pi rad;
    speed limits 3 rad/s, 4 rad/s, 0.5 m/s, 6 rad/s.

The armatures are reflected rotor inertias: Jr1 = 2.2e-4 kg m^2 x 100^2,
Jr2 = 2.8e-4 x 50^2, Jr3 = 3.1e-4 kg m^2 x (2 pi / 10 mm)^2 (ball screw),
Jr4 = 3.1e-4 x 36^2; the viscous frictions are motor-side friction seen
through the same gears.

Closed form (m34 = m3 + m4 = 6.85 kg, beta = l1 (m2 lc2 + m34 l2) = 0.7674,
K1 = Izz1 + m1 lc1^2 + (m2 + m34) l1^2 = 1.5829, K2 = Izz2 + m2 lc2^2 + Izz3 +
Izz4 + m34 l2^2 = 0.5212): D11 = K1 + K2 + Jr1 + 2 beta cos q2, D12 = K2 +
beta cos q2, D22 = K2 + Jr2 = 1.2218, D14 = D24 = Izz4, D33 = m34 + Jr3 =
130.25, D44 = Izz4 + Jr4 = 0.409, D3 = m34 g0 = 67.20; Coriolis tau1 =
-beta sin q2 (2 dq1 dq2 + dq2^2), tau2 = beta sin q2 dq1^2.

Table 1 is not this closed form but the least-squares constants of the
paper's structure (gfid_moo/greybox/structures/scara_paper.toml) on one path. Jr1,
Jr2 and l1 were chosen so that those constants on the default training data
(simulate_pid(scara()), seed 0, 55,000 samples, mean cos q2 = 0.466) are
Table 1's within 1 %: D11 5.019, D12 0.848, D22 1.1445 (the constant fit of
the cos q2 terms correlates with ddq2 on that path and pulls D22 below
K2 + Jr2). Other seeds move mean cos q2 and with it D11, D12 (seeds 1-3:
D11 +1 to +5 %, D12 +12 to +19 %, D22 +3 to +9 %, D14 and D24 within 11 %);
the frictions, D33, D44 and D3 stay within 1.5 %.

`ScaraParameters` holds these numbers (defaults = the constants below);
`ScaraParameters.drawn(rng)` gives a random variant for generalisation tests.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from gfid_moo.robots.robot import Robot, RobotError
from gfid_moo.errors import UsageError

GRAVITY_M_S2 = 9.81

LINK_LENGTHS_M = (0.350, 0.250)
BASE_HEIGHT_M = 0.40
MASSES_KG = (6.0, 4.0, 3.0, 3.85)
COM_ALONG_LINK_M = (0.175, 0.120, 0.0, 0.0)
IZZ_KG_M2 = (0.070, 0.030, 0.0015, 0.0040)
# Ixx, Iyy of each body about its centre of mass (no effect on an all-vertical-axis SCARA)
IXX_IYY_KG_M2 = ((0.010, 0.060), (0.006, 0.030), (0.010, 0.010), (0.003, 0.003))
ARMATURE = (2.2425, 0.7006, 123.40, 0.405)
VISCOUS = (14.5, 13.8, 3949.0, 13.4)
Q_LOWER = (-2.5, -2.6, 0.0, -np.pi)
Q_UPPER = (2.5, 2.6, 0.2, np.pi)
DQ_MAX = (3.0, 4.0, 0.5, 6.0)
PATH_PARITY = ("even", "even", "odd", "odd")  # arm joints vs quill and tool (excitation.py)
# what ScaraParameters.drawn scales; ranges, speed limits and parities stay
DRAWN_FIELDS = ("link_lengths_m", "masses_kg", "com_along_link_m", "izz_kg_m2", "ixx_iyy_kg_m2", "armature",
                "viscous")


def scaled_fields(nominal, names, rng: np.random.Generator, spread: float) -> dict[str, np.ndarray]:
    """The fields `names` of `nominal`, each value times its own factor uniform in [1 - spread, 1 + spread].

    Drawn in the order of `names`; spread in [0, 1) keeps every factor > 0.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if isinstance(spread, bool) or not (isinstance(spread, (int, float)) and 0 <= spread < 1):
        raise UsageError(f"spread must be a number in [0, 1), got {spread!r}")
    out = {}
    for name in names:
        values = np.asarray(getattr(nominal, name), dtype=float)
        out[name] = values * rng.uniform(1.0 - spread, 1.0 + spread, values.shape)
    return out


def _floats(value):
    """Nested tuples of floats (a frozen, comparable copy of a sequence)."""
    return tuple(_floats(v) for v in value) if np.ndim(value) else float(value)


def check_fields(params, shapes: dict[str, tuple], nonnegative) -> None:
    """Check that each field of `params` in `shapes` is finite with that shape (and >= 0 if in
    `nonnegative`), and store it as nested tuples of floats; a RobotError names the field."""
    kind = type(params).__name__
    for name, shape in shapes.items():
        value = getattr(params, name)
        array = np.asarray(value, dtype=float) if np.shape(value) == shape else None
        if array is None or not np.all(np.isfinite(array)) or (name in nonnegative and np.any(array < 0)):
            sign = " >= 0" if name in nonnegative else ""
            raise RobotError(f"{kind}.{name} must be {shape} finite numbers{sign}, got {value!r}")
        object.__setattr__(params, name, _floats(value))


@dataclass(frozen=True)
class ScaraParameters:
    """The RRPR SCARA's parameters (SI, module docstring); defaults = the paper's robot."""

    link_lengths_m: tuple = LINK_LENGTHS_M
    masses_kg: tuple = MASSES_KG
    com_along_link_m: tuple = COM_ALONG_LINK_M
    izz_kg_m2: tuple = IZZ_KG_M2
    ixx_iyy_kg_m2: tuple = IXX_IYY_KG_M2
    armature: tuple = ARMATURE  # [kg m^2 | kg]
    viscous: tuple = VISCOUS  # [N m s/rad | N s/m]
    q_lower: tuple = Q_LOWER  # [rad | m]
    q_upper: tuple = Q_UPPER
    dq_max: tuple = DQ_MAX  # [rad/s | m/s]
    path_parity: tuple = PATH_PARITY

    def __post_init__(self):
        check_fields(self, {"link_lengths_m": (2,), "masses_kg": (4,), "com_along_link_m": (4,), "izz_kg_m2": (4,),
                            "ixx_iyy_kg_m2": (4, 2), "armature": (4,), "viscous": (4,), "q_lower": (4,),
                            "q_upper": (4,), "dq_max": (4,)}, nonnegative=DRAWN_FIELDS)
        object.__setattr__(self, "path_parity", tuple(self.path_parity))
        if min(self.link_lengths_m) <= 0 or min(self.masses_kg) <= 0:
            raise RobotError(f"ScaraParameters: link lengths and masses must be > 0, got "
                             f"{self.link_lengths_m} and {self.masses_kg}")
        links = np.array(self.link_lengths_m + (0.0, 0.0))  # quill and tool sit on the axis
        if np.any(np.array(self.com_along_link_m) > links):
            raise RobotError(f"ScaraParameters.com_along_link_m must lie on the links [0, {links.tolist()}] m, "
                             f"got {self.com_along_link_m}")

    @classmethod
    def drawn(cls, rng: np.random.Generator, spread: float = 0.3) -> "ScaraParameters":
        """A random SCARA: each length, mass, com, inertia, armature and friction of the nominal
        robot times its own factor uniform in [1 - spread, 1 + spread]; ranges and limits kept.

        The com is clipped to its link (it cannot leave it for spread <= 1/3 anyway).
        """
        nominal = cls()
        scaled = scaled_fields(nominal, DRAWN_FIELDS, rng, spread)
        links = np.concatenate([scaled["link_lengths_m"], [0.0, 0.0]])  # quill and tool sit on the axis
        scaled["com_along_link_m"] = np.minimum(scaled["com_along_link_m"], links)
        return replace(nominal, **scaled)


def scara_model(params: ScaraParameters | None = None) -> pin.Model:
    """The RRPR SCARA as a pin.Model with armature, gravity (0, 0, -9.81) m/s^2."""
    params = ScaraParameters() if params is None else params
    model = pin.Model()
    model.name = "scara"
    model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY_M_S2]), np.zeros(3))
    l1, l2 = params.link_lengths_m
    placements = [np.array([0.0, 0.0, BASE_HEIGHT_M]), np.array([l1, 0.0, 0.0]),
                  np.array([l2, 0.0, 0.0]), np.zeros(3)]
    joints = [pin.JointModelRZ(), pin.JointModelRZ(), pin.JointModelPZ(), pin.JointModelRZ()]
    names = ["shoulder", "elbow", "quill", "tool_roll"]
    parent = 0
    for i, (joint, placement, name) in enumerate(zip(joints, placements, names)):
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), placement), name)
        ixx, iyy = params.ixx_iyy_kg_m2[i]
        inertia = np.diag([ixx, iyy, params.izz_kg_m2[i]])
        com = np.array([params.com_along_link_m[i], 0.0, 0.0])
        model.appendBodyToJoint(parent, pin.Inertia(params.masses_kg[i], com, inertia), pin.SE3.Identity())
    model.armature = np.array(params.armature, dtype=float)
    return model


def scara(params: ScaraParameters | None = None, name: str = "scara") -> Robot:
    """The paper's SCARA (section 6), or the one of `params`, as a Robot called `name`."""
    params = ScaraParameters() if params is None else params
    return Robot(name, scara_model(params), np.array(params.viscous), np.array(params.q_lower),
                 np.array(params.q_upper), np.array(params.dq_max), params.path_parity)


def closed_form_constants(mean_cos_q2: float, params: ScaraParameters | None = None) -> dict[str, float]:
    """Table 1's constants of this SCARA (or of `params`) for a given mean cos q2 (module docstring)."""
    params = ScaraParameters() if params is None else params
    m1, m2, m3, m4 = params.masses_kg
    l1, l2 = params.link_lengths_m
    lc1, lc2 = params.com_along_link_m[:2]
    izz1, izz2, izz3, izz4 = params.izz_kg_m2
    armature, viscous = params.armature, params.viscous
    m34 = m3 + m4
    beta = l1 * (m2 * lc2 + m34 * l2)
    k1 = izz1 + m1 * lc1**2 + (m2 + m34) * l1**2
    k2 = izz2 + m2 * lc2**2 + izz3 + izz4 + m34 * l2**2
    return {
        "D11": k1 + k2 + armature[0] + 2 * beta * mean_cos_q2, "D12": k2 + beta * mean_cos_q2,
        "D14": izz4, "D22": k2 + armature[1], "D24": izz4, "D33": m34 + armature[2],
        "D44": izz4 + armature[3], "D3": m34 * GRAVITY_M_S2,
        "f1": viscous[0], "f2": viscous[1], "f3": viscous[2], "f4": viscous[3],
    }
