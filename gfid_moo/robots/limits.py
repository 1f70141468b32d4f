"""What a robot may do: the URDF's position, velocity and effort limits, and an acceleration limit.

A URDF carries position, velocity and effort limits but no acceleration limit; `ddq_max` is a setting: the
maker's published limits for the robots in PUBLISHED_DDQ_MAX, else DEFAULT_DDQ_MAX (Universal Robots publish
none for the UR5; the random Fourier paths of `simulate` reach 12-16 rad/s^2 on it). Positions are the robot's path ranges (the URDF's limits, revolute joints
clamped to [-pi, pi]: gfid_moo.robots.urdf.path_ranges), so a planned path is one `simulate` accepts.
A joint without a velocity or effort limit in its model (none in the URDF, or a robot built in code:
Pinocchio then holds 0 or the largest double) or a bounded joint without position limits is refused.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfid_moo.robots.joints import joint_kinds
from gfid_moo.robots.robot import Robot, RobotError

DEFAULT_DDQ_MAX = {"revolute": 20.0, "prismatic": 5.0}  # [rad/s^2 | m/s^2]
# Franka Emika's datasheet (libfranka's robot and interface specifications), joints 1-7
PUBLISHED_DDQ_MAX = {"panda": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)}
ABSENT = 1e300  # Pinocchio's "no limit" is the largest double


def _present(values) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return np.isfinite(values) & (values > 0) & (values < ABSENT)


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Per joint (p,): q_lower, q_upper [rad | m], dq_max [rad/s | m/s], ddq_max [rad/s^2 | m/s^2],
    effort [N m | N]."""

    q_lower: np.ndarray
    q_upper: np.ndarray
    dq_max: np.ndarray
    ddq_max: np.ndarray
    effort: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.q_lower)

    @classmethod
    def of(cls, robot: Robot, ddq_max=None) -> "JointLimits":
        """The limits of `robot`'s URDF; RobotError naming the joints that have none."""
        model = robot.model
        names = robot.joint_names
        kinds = joint_kinds(model)
        idx_q = [model.joints[j].idx_q for j in range(1, model.njoints)]
        lower = np.asarray(model.lowerPositionLimit, dtype=float)[idx_q]
        upper = np.asarray(model.upperPositionLimit, dtype=float)[idx_q]
        bounded = np.array([kind != "continuous" for kind in kinds])
        positioned = np.isfinite(lower) & np.isfinite(upper) & (upper > lower) & (np.abs(lower) < ABSENT) \
            & (np.abs(upper) < ABSENT)
        for label, ok in (("position", positioned | ~bounded), ("velocity", _present(model.velocityLimit)),
                          ("effort", _present(model.effortLimit))):
            if not ok.all():
                missing = [names[j] for j in np.flatnonzero(~ok)]
                raise RobotError(f"robot {robot.name!r} has no {label} limits for joint(s) {', '.join(missing)}: "
                                 "an experiment is planned within the URDF's position, velocity and effort limits")
        prismatic = robot.prismatic
        default = np.where(prismatic, DEFAULT_DDQ_MAX["prismatic"], DEFAULT_DDQ_MAX["revolute"])
        if robot.name in PUBLISHED_DDQ_MAX and len(PUBLISHED_DDQ_MAX[robot.name]) == robot.n_joints:
            default = np.array(PUBLISHED_DDQ_MAX[robot.name])
        ddq = default if ddq_max is None else np.broadcast_to(np.asarray(ddq_max, dtype=float), default.shape)
        if ddq.shape != default.shape or not np.all(np.isfinite(ddq) & (ddq > 0)):
            raise RobotError(f"robot {robot.name!r}: the acceleration limit must be one value > 0 or one per joint "
                             f"({robot.n_joints}), got {ddq_max!r}")
        dq_max = np.minimum(robot.dq_max, np.asarray(model.velocityLimit, dtype=float))
        return cls(np.array(robot.q_lower), np.array(robot.q_upper), dq_max,
                   np.array(ddq, dtype=float), np.array(model.effortLimit, dtype=float))

    def shrunk(self, margin: float) -> "JointLimits":
        """The limits less `margin`: the position range by margin x range at each end, the others times (1 - margin)."""
        if not (0 <= margin < 0.5):
            raise RobotError(f"margin must be in [0, 0.5) (a share of each limit), got {margin!r}")
        span = self.q_upper - self.q_lower
        keep = 1.0 - margin
        return JointLimits(self.q_lower + margin * span, self.q_upper - margin * span, keep * self.dq_max,
                           keep * self.ddq_max, keep * self.effort)
