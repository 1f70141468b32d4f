"""The joints a Robot supports and the map from joint angles to Pinocchio's configuration.

Everywhere in gfid_moo q holds one value per joint (nv): an angle [rad] or a position [m].
Pinocchio's configuration holds cos q, sin q for a continuous (revolute unbounded) joint, so
nq = nv + the number of those; `JointMap` maps q to it and is the only place that does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

# Pinocchio's shortname() of each supported joint model, by kind
JOINT_KINDS = {
    "revolute": ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"),
    "prismatic": ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"),
    "continuous": ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"),
}
_KIND_OF = {short: kind for kind, shorts in JOINT_KINDS.items() for short in shorts}


def joint_kinds(model: pin.Model) -> list[str]:
    """Per joint of the model: "revolute", "prismatic", "continuous", or Pinocchio's shortname if none."""
    shorts = [model.joints[j].shortname() for j in range(1, model.njoints)]
    return [_KIND_OF.get(short, short) for short in shorts]


def unsupported_joints(model: pin.Model) -> str:
    """'' if every joint is revolute, prismatic or continuous, else a message naming the others."""
    bad = [f"{model.names[j + 1]} ({kind})" for j, kind in enumerate(joint_kinds(model)) if kind not in JOINT_KINDS]
    if not bad:
        return ""
    return (f"{'joints' if len(bad) > 1 else 'joint'} {', '.join(bad)} not supported: only revolute, prismatic "
            "and continuous (revolute unbounded) joints are")


@dataclass(frozen=True, eq=False)
class JointMap:
    """Where each joint's q goes in Pinocchio's configuration (a model of supported joints only).

    gather (nq,) indexes [q, cos q, sin q] (3 nv values): q for revolute and prismatic joints,
    cos q then sin q for continuous ones; None without continuous joints (the configuration is q).
    """

    gather: np.ndarray | None

    @classmethod
    def of(cls, model: pin.Model) -> "JointMap":
        kinds = joint_kinds(model)
        if "continuous" not in kinds:
            return cls(None)
        gather = np.empty(model.nq, dtype=int)
        for j, kind in enumerate(kinds):
            joint = model.joints[j + 1]
            if kind == "continuous":
                gather[joint.idx_q: joint.idx_q + 2] = (model.nv + joint.idx_v, 2 * model.nv + joint.idx_v)
            else:
                gather[joint.idx_q] = joint.idx_v
        return cls(gather)

    def configuration(self, q) -> np.ndarray:
        """Pinocchio's configuration (..., nq) of joint values q (..., nv); q itself (as float) without
        continuous joints."""
        q = np.asarray(q, dtype=float)
        if self.gather is None:
            return q
        return np.concatenate((q, np.cos(q), np.sin(q)), axis=-1).take(self.gather, axis=-1)
