"""The rigid-body backbone of a structure: the base parameters of a robot's regressor as constant columns.

tau = Y_b(q, dq, ddq) theta_b + (friction, offsets, FLS terms): Y_b the base columns of the URDF's
rigid-body regressor (Pinocchio's joint-torque regressor with armature columns). The base columns are
structural: chosen by pivoted QR on BASE_SAMPLES random states over the robot's path ranges (fixed
generator), so they depend on the robot only, never on the data. With every other term constant this
is the classical base-parameter fit.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.linalg import qr

from gfid_moo.robots import load_robot
from gfid_moo.robots.urdf import robot_from_urdf, urdf_source
from gfid_moo.robots.regressor import rigid_body_column_names, rigid_body_parameters, rigid_body_regressor
from gfid_moo.robots.robot import Robot
from gfid_moo.errors import UsageError

BASE_SAMPLES = 400
BASE_RANK_RTOL = 1e-8


EMBEDDED = "urdf-sha256:"  # a spec of a URDF known by its text (a model file's), by its digest
_EMBEDDED_TEXTS: dict[str, tuple[str, str, tuple[str, ...]]] = {}  # digest -> (name, text, locked joints)


def urdf_digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def embedded_spec(name: str, text: str, locked: tuple[str, ...] = ()) -> str:
    """A spec for the robot of a URDF's text (e.g. read from a model file): no file needed."""
    digest = urdf_digest(text)
    _EMBEDDED_TEXTS[digest] = (name, text, tuple(locked))
    return EMBEDDED + digest


@lru_cache(maxsize=8)
def backbone_robot(spec: str) -> Robot:
    """The robot named by `spec` (a name of gfid_moo.robots.load_robot, a URDF path or an embedded_spec),
    loaded once."""
    if spec.startswith(EMBEDDED):
        name, text, locked = _EMBEDDED_TEXTS[spec[len(EMBEDDED):]]
        return robot_from_urdf(name, Path(name).stem, locked_joints=locked, text=text)
    return load_robot(spec)


def random_states(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """BASE_SAMPLES states (q, dq, ddq) over the robot's path ranges, always the same."""
    rng = np.random.default_rng(0)
    p = robot.n_joints
    q = rng.uniform(robot.q_lower, robot.q_upper, size=(BASE_SAMPLES, p))
    dq = rng.uniform(-robot.dq_max, robot.dq_max, size=(BASE_SAMPLES, p))
    ddq = rng.normal(0.0, 3.0 * robot.dq_max, size=(BASE_SAMPLES, p))
    return q, dq, ddq


def structural_base_columns(robot: Robot, rtol: float = BASE_RANK_RTOL) -> np.ndarray:
    """Sorted indices of a maximal independent set of rigid_body_regressor columns over random states."""
    y = rigid_body_regressor(robot, *random_states(robot))
    return independent_columns(y.reshape(-1, y.shape[-1]), rtol)


def independent_columns(y: np.ndarray, rtol: float = BASE_RANK_RTOL, first: int = 0) -> np.ndarray:
    """Sorted indices of a maximal independent set of the columns of y (pivoted QR, unit-norm columns);
    the first `first` columns, independent themselves, are kept and the others added only where they
    are independent of those."""
    norms = np.linalg.norm(y, axis=0)
    unit = y / np.where(norms > 0, norms, 1.0)
    basis, keep = np.zeros((len(y), 0)), []
    if first:
        basis = np.linalg.qr(unit[:, :first])[0]
        keep = list(range(first))
    rest = np.arange(first, y.shape[1])
    rest = rest[norms[rest] > rtol * norms.max(initial=0.0)]  # a column of rounding noise is zero
    if len(rest):
        residual = unit[:, rest] - basis @ (basis.T @ unit[:, rest])
        _, r, pivots = qr(residual, mode="economic", pivoting=True)
        diag = np.abs(np.diag(r))
        scale = diag[0] if not first else 1.0
        keep += list(rest[pivots[: int(np.sum(diag > rtol * scale))]])
    return np.sort(np.array(keep, dtype=int))


@lru_cache(maxsize=8)
def _base_map(spec: str, columns: tuple[int, ...]) -> np.ndarray:
    y = rigid_body_regressor(backbone_robot(spec), *random_states(backbone_robot(spec)))
    y = y.reshape(-1, y.shape[-1])
    p_map = np.linalg.lstsq(y[:, list(columns)], y, rcond=None)[0]
    p_map[np.abs(p_map) < 1e-12 * np.abs(p_map).max()] = 0.0
    p_map.setflags(write=False)
    return p_map


def joint_multiplier(kind: str, dq_i: np.ndarray) -> np.ndarray:
    """(K,): what a per-joint term of joint i multiplies in its own equation, from its speed dq_i (K,):
    offset 1, Coulomb sign(dq_i), viscous dq_i."""
    if kind == "offset":
        return np.ones_like(dq_i)
    if kind == "coulomb":
        return np.sign(dq_i)
    if kind == "viscous":
        return dq_i
    raise UsageError(f"{kind!r} is not a per-joint term")


@dataclass(frozen=True)
class RigidBody:
    """The backbone: robot spec (name or URDF path) and its base columns (indices and names)."""

    robot: str
    columns: tuple[int, ...]
    column_names: tuple[str, ...]

    @classmethod
    def of(cls, spec: str) -> "RigidBody":
        robot = backbone_robot(str(spec))
        columns = structural_base_columns(robot)
        names = rigid_body_column_names(robot)
        return cls(str(spec), tuple(int(c) for c in columns), tuple(names[c] for c in columns))

    @property
    def n_joints(self) -> int:
        return backbone_robot(self.robot).n_joints

    def states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return random_states(backbone_robot(self.robot))

    def multipliers(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """(K, p, n_base): what each base parameter multiplies in each torque equation."""
        return rigid_body_regressor(backbone_robot(self.robot), q, dq, ddq)[:, :, list(self.columns)]

    def physical_multipliers(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """(K, p, 10 n_bodies + p): what each body's inertial parameters and each armature multiply."""
        return rigid_body_regressor(backbone_robot(self.robot), q, dq, ddq)

    def base_map(self) -> np.ndarray:
        """P (n_base, 10 n_bodies + p): the base parameters of physical parameters theta are P theta."""
        return _base_map(self.robot, self.columns)

    def physical_parameters(self) -> np.ndarray:
        """The robot's own physical parameters (every body's inertial parameters, then the armatures)."""
        return rigid_body_parameters(backbone_robot(self.robot))

    def physical_names(self) -> list[str]:
        return rigid_body_column_names(backbone_robot(self.robot))

    def urdf(self) -> dict | None:
        """What a model file needs to rebuild the robot anywhere: its name, the URDF's text and digest and the
        joints locked; None for a robot built in code (known by its name)."""
        if self.robot.startswith(EMBEDDED):
            name, text, locked = _EMBEDDED_TEXTS[self.robot[len(EMBEDDED):]]
        else:
            source = urdf_source(self.robot)
            if source is None:
                return None
            (text, locked), name = source, self.robot
        return {"name": name, "text": text, "sha256": urdf_digest(text), "locked_joints": list(locked)}
