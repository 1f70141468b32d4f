"""Robots from URDF files: example-robot-data's arms and users' own files.

example-robot-data 6.0.0 ships URDFs only (`import example_robot_data` fails, and the
example-robot-data-loaders package pins 5.0.0); the files are found under the cmeel prefix of the
active environment and loaded with `pin.buildModelFromUrdf` (fixed base).

URDFs carry no rotor inertia and Pinocchio ignores <dynamics damping>, so
every URDF robot gets, unless given explicitly (documented defaults):
- armature_j = ARMATURE_FRACTION * m_j and
- viscous_j = VISCOUS_RATE_PER_S * (m_j + armature_j),
  with m_j the mean of H_jj(q) over DEFAULT_SAMPLES configurations drawn
  uniformly within the path range (fixed generator, so always the same).
  ARMATURE_FRACTION = 0.5 (reflected rotor inertia half the link inertia),
  VISCOUS_RATE_PER_S = 5 s^-1 (a joint time constant H_jj / f_j of 0.2 s;
  the paper's SCARA has 0.03-0.35 s). Units follow the joint: kg m^2 and
  N m s/rad for revolute joints, kg and N s/m for prismatic ones.
- Path ranges: the URDF's position limits, clamped to [-pi, pi] rad for
  revolute joints (a +-2 pi joint's path stays within one turn); joints
  without limits, continuous ones among them, get [-pi, pi] rad or
  [-0.5, 0.5] m. Speed limits: the URDF's velocity limits, or 2 rad/s
  (0.5 m/s) where the URDF gives none.
Continuous joints keep one angle in q (gfid_moo.robots.joints).
"""
from __future__ import annotations

import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin

from gfid_moo.robots.joints import JointMap, joint_kinds, unsupported_joints
from gfid_moo.robots.robot import Robot, RobotError, prismatic_joints

ARMATURE_FRACTION = 0.5
VISCOUS_RATE_PER_S = 5.0
DEFAULT_SAMPLES = 64
UNLIMITED_REVOLUTE_RAD = np.pi
UNLIMITED_PRISMATIC_M = 0.5
DEFAULT_DQ_MAX = {"revolute": 2.0, "prismatic": 0.5}

EXAMPLE_ROBOT_DATA = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"

# name: (file under EXAMPLE_ROBOT_DATA, joints locked at their neutral position)
EXAMPLE_ROBOTS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", ()),
    "asr_twodof": ("asr_twodof_description/urdf/TwoDofs.urdf", ()),
}


def example_robot_path(name: str) -> Path:
    """The URDF of one of example-robot-data's robots in EXAMPLE_ROBOTS."""
    if name not in EXAMPLE_ROBOTS:
        raise RobotError(f"unknown example robot {name!r}; known: {sorted(EXAMPLE_ROBOTS)}")
    path = EXAMPLE_ROBOT_DATA / EXAMPLE_ROBOTS[name][0]
    if not path.exists():
        raise RobotError(f"{path}: example-robot-data's {name} URDF is missing (is example-robot-data 6.0.0 installed?)")
    return path


def _build_model(path: Path, locked: tuple[str, ...], text: str | None = None) -> pin.Model:
    """The model of the URDF file `path`, or of its text `text` (path then only names it)."""
    if text is None and not path.exists():
        raise RobotError(f"{path}: no such URDF file")
    if text is None and not path.is_file():
        raise RobotError(f"{path}: not a file (expected a .urdf file)")
    try:
        model = pin.buildModelFromUrdf(str(path)) if text is None else pin.buildModelFromXML(text)
    except Exception as err:  # pinocchio raises ValueError/RuntimeError with parser messages
        raise RobotError(f"{path}: cannot read as URDF: {str(err).strip() or type(err).__name__}") from err
    if locked:
        missing = [n for n in locked if not model.existJointName(n)]
        if missing:
            raise RobotError(f"{path}: joints {missing} to lock are not in the model")
        ids = [model.getJointId(n) for n in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))  # Pinocchio's configuration of q = 0
    unsupported = unsupported_joints(model)
    if unsupported:
        raise RobotError(f"{path}: {unsupported}")
    if model.nv == 0:
        raise RobotError(f"{path}: the URDF has no movable joints")
    return model


def path_ranges(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q_lower, q_upper, dq_max for paths, from the URDF limits (module docstring)."""
    prismatic = prismatic_joints(model)
    idx_q = [model.joints[j].idx_q for j in range(1, model.njoints)]
    lower = np.array(model.lowerPositionLimit, dtype=float)[idx_q]
    upper = np.array(model.upperPositionLimit, dtype=float)[idx_q]
    continuous = np.array([kind == "continuous" for kind in joint_kinds(model)])
    unlimited = continuous | ~(np.isfinite(lower) & np.isfinite(upper) & (upper > lower))
    default = np.where(prismatic, UNLIMITED_PRISMATIC_M, UNLIMITED_REVOLUTE_RAD)
    lower = np.where(unlimited, -default, lower)
    upper = np.where(unlimited, default, upper)
    lower = np.where(prismatic, lower, np.maximum(lower, -UNLIMITED_REVOLUTE_RAD))
    upper = np.where(prismatic, upper, np.minimum(upper, UNLIMITED_REVOLUTE_RAD))
    velocity = np.array(model.velocityLimit, dtype=float)
    fallback = np.where(prismatic, DEFAULT_DQ_MAX["prismatic"], DEFAULT_DQ_MAX["revolute"])
    dq_max = np.where(np.isfinite(velocity) & (velocity > 0), velocity, fallback)
    return lower, upper, dq_max


def mean_joint_inertia(model: pin.Model, q_lower, q_upper, n_samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """Mean diagonal of H(q) without armature over configurations uniform in the range (fixed generator)."""
    rng = np.random.default_rng(0)
    data = model.createData()
    configuration = JointMap.of(model).configuration
    h = [np.diag(pin.crba(model, data, configuration(rng.uniform(q_lower, q_upper)))) for _ in range(n_samples)]
    return np.mean(h, axis=0) - np.asarray(model.armature, dtype=float)


def robot_from_urdf(path, name: str | None = None, *, viscous=None, armature=None,
                    locked_joints: tuple[str, ...] = (), text: str | None = None) -> Robot:
    """A Robot from a URDF file (or its text, `path` then naming it) with the default armature, friction and
    ranges of the module docstring."""
    path = Path(path)
    model = _build_model(path, tuple(locked_joints), text)
    name = name or path.stem
    q_lower, q_upper, dq_max = path_ranges(model)
    mean_h = mean_joint_inertia(model, q_lower, q_upper)
    p = model.nv
    if armature is None:
        armature = ARMATURE_FRACTION * mean_h
    armature = np.broadcast_to(np.asarray(armature, dtype=float), (p,)).copy()
    if viscous is None:
        viscous = VISCOUS_RATE_PER_S * (mean_h + armature)
    model.armature = armature
    return Robot(name, model, np.asarray(viscous, dtype=float), q_lower, q_upper, dq_max)


def example_robot(name: str, *, viscous=None, armature=None) -> Robot:
    """One of example-robot-data's robots (EXAMPLE_ROBOTS); the panda with both fingers locked (7 dof)."""
    return robot_from_urdf(example_robot_path(name), name, viscous=viscous, armature=armature,
                           locked_joints=EXAMPLE_ROBOTS[name][1])


def urdf_source(spec: str) -> tuple[str, tuple[str, ...]] | None:
    """(the URDF's text, the joints locked) of a robot spec that is an example robot's name or a URDF file;
    None for the robots built in code."""
    if spec in EXAMPLE_ROBOTS:
        return example_robot_path(spec).read_text(encoding="utf-8"), tuple(EXAMPLE_ROBOTS[spec][1])
    path = Path(spec)
    if path.suffix.lower() == ".urdf" or path.is_file():
        if not path.is_file():
            raise RobotError(f"{path}: no such URDF file")
        try:
            return path.read_text(encoding="utf-8"), ()
        except (OSError, UnicodeDecodeError) as err:
            raise RobotError(f"{path}: cannot read the URDF: {err}") from err
    return None
