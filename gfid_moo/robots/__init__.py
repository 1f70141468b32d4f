"""Robot descriptions: the paper's SCARA and a vertical arm built in code, random variants of both,
example-robot-data arms and user URDFs."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np

from gfid_moo.robots.robot import Robot, RobotError
from gfid_moo.robots import scara as _scara  # the module stays reachable as gfid_moo.robots.scara
from gfid_moo.robots import vertical_arm as _vertical_arm
from gfid_moo.robots.urdf import EXAMPLE_ROBOTS, example_robot, example_robot_path, robot_from_urdf

ROBOT_NAMES = ("scara",) + tuple(EXAMPLE_ROBOTS)
# built in code beside ROBOT_NAMES; SEED a non-negative int, parameters drawn with DRAWN_SPREAD
BUILT_NAMES = ("vertical_arm", "random_scara:SEED", "random_vertical_arm:SEED")
DRAWN_SPREAD = 0.3
_BUILDERS = {
    "scara": (_scara.ScaraParameters, _scara.scara),
    "vertical_arm": (_vertical_arm.VerticalArmParameters, _vertical_arm.vertical_arm),
}


def _built_robot(name: str) -> Robot | None:
    """The robot of a BUILT_NAMES form (or "scara"), None if `name` is not one of them."""
    if name in _BUILDERS:
        return _BUILDERS[name][1]()
    kind, _, seed = name.partition(":")
    if not (kind.startswith("random_") and kind[len("random_"):] in _BUILDERS):
        return None
    if not re.fullmatch(r"[0-9]+", seed):
        raise RobotError(f"bad robot name {name!r}: the seed must be a non-negative integer, "
                         f"as in {list(BUILT_NAMES)} (e.g. 'random_scara:3')")
    parameters, build = _BUILDERS[kind[len("random_"):]]
    drawn = parameters.drawn(np.random.default_rng(int(seed)), DRAWN_SPREAD)
    return build(drawn, name=f"{kind}_{int(seed)}")


def load_robot(name_or_path, *, viscous=None, armature=None) -> Robot:
    """A robot by name (ROBOT_NAMES, BUILT_NAMES) or from a .urdf file.

    "scara" is the paper's RRPR SCARA (gfid_moo.robots.scara), "vertical_arm" a 2-link arm
    with horizontal axes (gfid_moo.robots.vertical_arm); "random_scara:SEED" and
    "random_vertical_arm:SEED" draw their parameters with spread DRAWN_SPREAD from
    np.random.default_rng(SEED) (named e.g. "random_scara_3"). "ur5", "panda" (fingers
    locked, 7 dof), "double_pendulum" and "asr_twodof" come from example-robot-data.
    URDF robots get the default armature, viscous friction and ranges of gfid_moo.robots.urdf
    unless `viscous` / `armature` (p,) are given.
    """
    if isinstance(name_or_path, str):
        robot = _built_robot(name_or_path)
        if robot is not None:
            if viscous is not None or armature is not None:
                raise RobotError(f"the viscous friction and armature of {name_or_path!r} are fixed by its parameters "
                                 "(gfid_moo.robots.scara, gfid_moo.robots.vertical_arm)")
            return robot
        if name_or_path in EXAMPLE_ROBOTS:
            return example_robot(name_or_path, viscous=viscous, armature=armature)
    if not isinstance(name_or_path, (str, Path)):
        raise TypeError(f"load_robot takes a robot name or a URDF path, got {type(name_or_path).__name__}")
    path = Path(name_or_path)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise RobotError(f"unknown robot {str(name_or_path)!r}: use one of {list(ROBOT_NAMES + BUILT_NAMES)} "
                         "or a path to a .urdf file")
    return robot_from_urdf(path, viscous=viscous, armature=armature)


def robot_identity(name_or_path) -> tuple[str, str] | None:
    """What a robot name or URDF path stands for, the same for every spelling: ("built", the robot's name) for
    those built in code, ("urdf", the sha256 of the file) for example-robot-data's and URDF files; None if
    it names nothing (a file that is gone)."""
    try:
        robot = _built_robot(str(name_or_path))
        if robot is not None:
            return "built", robot.name
        path = example_robot_path(name_or_path) if name_or_path in EXAMPLE_ROBOTS else Path(name_or_path)
        return "urdf", hashlib.sha256(path.read_bytes()).hexdigest()
    except (RobotError, OSError):
        return None


__all__ = ["Robot", "RobotError", "load_robot", "robot_identity", "ROBOT_NAMES", "BUILT_NAMES"]
