"""Robot descriptions: the paper's SCARA built in code, example-robot-data arms and user URDFs."""
from __future__ import annotations

from pathlib import Path

from gfid_moo.robots.robot import Robot, RobotError
from gfid_moo.robots import scara as _scara  # the module stays reachable as gfid_moo.robots.scara
from gfid_moo.robots.urdf import EXAMPLE_ROBOTS, example_robot, robot_from_urdf

ROBOT_NAMES = ("scara",) + tuple(EXAMPLE_ROBOTS)


def load_robot(name_or_path, *, friction=None, armature=None) -> Robot:
    """A robot by name (ROBOT_NAMES) or from a .urdf file.

    "scara" is the paper's RRPR SCARA (gfid_moo.robots.scara); "ur5", "panda" (fingers
    locked, 7 dof), "double_pendulum" and "asr_twodof" come from example-robot-data.
    URDF robots get the default armature, friction and ranges of gfid_moo.robots.urdf
    unless `friction` / `armature` (p,) are given.
    """
    if isinstance(name_or_path, str) and name_or_path in ROBOT_NAMES:
        if name_or_path == "scara":
            if friction is not None or armature is not None:
                raise RobotError("the scara's friction and armature are fixed (gfid_moo.robots.scara)")
            return _scara.scara()
        return example_robot(name_or_path, friction=friction, armature=armature)
    if not isinstance(name_or_path, (str, Path)):
        raise TypeError(f"load_robot takes a robot name or a URDF path, got {type(name_or_path).__name__}")
    path = Path(name_or_path)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise RobotError(f"unknown robot {str(name_or_path)!r}: use one of {list(ROBOT_NAMES)} or a path to a .urdf file")
    return robot_from_urdf(path, friction=friction, armature=armature)


__all__ = ["Robot", "RobotError", "load_robot", "ROBOT_NAMES"]
