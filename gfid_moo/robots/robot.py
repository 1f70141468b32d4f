"""What a robot is: a Pinocchio model with friction and the ranges a path may use.

The `Robot` is an immutable description (Pinocchio's Model/Data split): it holds
no work buffers; every method that computes creates its own `pin.Data`. q is one value
per joint; `Robot.configuration` maps it to Pinocchio's (cos q, sin q of continuous joints).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from gfid_moo.robots.joints import JointMap, joint_kinds, unsupported_joints
from gfid_moo.errors import GfidMooError

PARITIES = ("all", "even", "odd")
DEFAULT_FRICTION_EPS = 0.02  # [rad/s | m/s]: tanh(dq / eps) reaches 0.96 of sign(dq) at 2 eps
DEFAULT_STRIBECK_VELOCITY = 0.1  # [rad/s | m/s]


class RobotError(GfidMooError, ValueError):
    """A robot description that cannot be used, with a message naming what is wrong."""


def prismatic_joints(model: pin.Model) -> np.ndarray:
    """(nv,) True for prismatic joints (PX, PY, PZ, unaligned), False for revolute and continuous ones."""
    return np.array([kind == "prismatic" for kind in joint_kinds(model)])


def _vector(name: str, value, n: int, robot: str) -> np.ndarray:
    array = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.full(n, float(value))
    if array.shape != (n,):
        raise RobotError(f"robot {robot!r}: {name} must have shape ({n},), got {np.shape(value)}")
    if not np.all(np.isfinite(array)):
        raise RobotError(f"robot {robot!r}: {name} must be finite, got {array}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Robot:
    """A p-joint serial robot for identification experiments.

    name      label used in data sources and metadata
    model     pin.Model; `model.armature` holds the reflected rotor inertias
              [kg m^2 | kg] and is used by rnea/crba/aba
    viscous   (p,) viscous friction coefficients f_i of eq. (1) [N m s/rad | N s/m];
              Pinocchio ignores model.damping/friction, so they live here
    q_lower, q_upper  (p,) joint range a path may use [rad | m]
    dq_max    (p,) speed limit a path may use [rad/s | m/s]
    path_parity  per joint "all", "even" or "odd": the harmonics an excitation
              path may use (gfid_moo.data.excitation). Joint groups whose
              dynamics do not couple can be given disjoint sets (even vs odd) so
              that their cross terms are orthogonal over the record; None = all.
    coulomb   (p,) Coulomb friction tau_c [N m | N], smoothed: tau_c tanh(dq / friction_eps)
    stribeck  (p,) Stribeck bump tau_s - tau_c [N m | N]:
              (tau_s - tau_c) exp(-(dq / stribeck_velocity)^2) tanh(dq / friction_eps)
    stribeck_velocity, friction_eps  (p,) v_s and eps [rad/s | m/s], > 0

    The torque of eq. (1) is tau = rnea(q, dq, ddq) + viscous * dq (+ the nonlinear friction
    when coulomb or stribeck is non-zero; both are zero by default, and `viscous` stays the
    viscous part alone).
    """

    name: str
    model: pin.Model
    viscous: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    dq_max: np.ndarray
    path_parity: tuple[str, ...] | None = None
    coulomb: np.ndarray | float = 0.0
    stribeck: np.ndarray | float = 0.0
    stribeck_velocity: np.ndarray | float = DEFAULT_STRIBECK_VELOCITY
    friction_eps: np.ndarray | float = DEFAULT_FRICTION_EPS

    def __post_init__(self):
        model = self.model
        if not isinstance(model, pin.Model):
            raise RobotError(f"robot {self.name!r}: model must be a pinocchio.Model, got {type(model).__name__}")
        unsupported = unsupported_joints(model)
        if unsupported:
            raise RobotError(f"robot {self.name!r}: {unsupported}")
        if model.nv == 0:
            raise RobotError(f"robot {self.name!r}: the model has no joints")
        object.__setattr__(self, "_joint_map", JointMap.of(model))
        p = model.nv
        for name in ("viscous", "q_lower", "q_upper", "dq_max"):
            object.__setattr__(self, name, _vector(name, getattr(self, name), p, self.name))
        if np.any(self.viscous < 0):
            raise RobotError(f"robot {self.name!r}: viscous friction must be >= 0, got {self.viscous}")
        for name, positive in (("coulomb", False), ("stribeck", False), ("stribeck_velocity", True),
                               ("friction_eps", True)):
            value = _vector(name, getattr(self, name), p, self.name)
            if np.any(value <= 0 if positive else value < 0):
                raise RobotError(f"robot {self.name!r}: {name} must be {'> 0' if positive else '>= 0'}, got {value}")
            object.__setattr__(self, name, value)
        if np.any(self.q_upper <= self.q_lower):
            raise RobotError(f"robot {self.name!r}: need q_lower < q_upper, got {self.q_lower} and {self.q_upper}")
        if np.any(self.dq_max <= 0):
            raise RobotError(f"robot {self.name!r}: dq_max must be > 0, got {self.dq_max}")
        if self.path_parity is not None:
            parity = tuple(self.path_parity)
            if len(parity) != p or any(v not in PARITIES for v in parity):
                raise RobotError(f"robot {self.name!r}: path_parity must give one of {PARITIES} per joint "
                                 f"({p}), got {self.path_parity!r}")
            object.__setattr__(self, "path_parity", parity)
        if np.any(np.asarray(model.armature) < 0):
            raise RobotError(f"robot {self.name!r}: model.armature must be >= 0, got {model.armature}")

    @property
    def n_joints(self) -> int:
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertias [kg m^2 | kg] (a copy of model.armature)."""
        return np.array(self.model.armature, dtype=float)

    @property
    def prismatic(self) -> np.ndarray:
        """(p,) True where the joint is prismatic (units m, N) rather than revolute (rad, N m)."""
        return prismatic_joints(self.model)

    @property
    def continuous(self) -> np.ndarray:
        """(p,) True where the joint is continuous (revolute unbounded: q wraps, no position limits)."""
        return np.array([kind == "continuous" for kind in joint_kinds(self.model)])

    def configuration(self, q) -> np.ndarray:
        """Pinocchio's configuration (..., nq) of joint values q (..., p): cos q, sin q for continuous
        joints; q itself (as float) for a robot without them."""
        if np.shape(q)[-1:] != (self.n_joints,):
            raise RobotError(f"robot {self.name!r}: q must have shape (..., {self.n_joints}), got {np.shape(q)}")
        return self._joint_map.configuration(q)

    @property
    def has_nonlinear_friction(self) -> bool:
        return bool(np.any(self.coulomb) or np.any(self.stribeck))

    def nonlinear_friction(self, dq) -> np.ndarray:
        """Coulomb + Stribeck torque of velocities dq (..., p) [N m | N]:
        (tau_c + (tau_s - tau_c) exp(-(dq / v_s)^2)) tanh(dq / eps)."""
        dq = np.asarray(dq, dtype=float)
        return (self.coulomb + self.stribeck * np.exp(-(dq / self.stribeck_velocity) ** 2)) \
            * np.tanh(dq / self.friction_eps)

    def friction_slope(self) -> np.ndarray:
        """(p,) the steepest slope of the nonlinear friction, at dq = 0: (tau_c + (tau_s - tau_c)) / eps."""
        return (self.coulomb + self.stribeck) / self.friction_eps

    def _states(self, q, dq, ddq=None):
        arrays = [np.asarray(a, dtype=float) for a in (q, dq) + (() if ddq is None else (ddq,))]
        p = self.n_joints
        for name, a in zip(("q", "dq", "ddq"), arrays):
            if a.ndim != 2 or a.shape[1] != p or a.shape[0] != arrays[0].shape[0]:
                raise RobotError(
                    f"robot {self.name!r}: {name} must have shape (K, {p}) like q {arrays[0].shape}, got {a.shape}"
                )
        return arrays

    def true_torque(self, q, dq, ddq) -> np.ndarray:
        """(K, p) torques of eq. (1): rnea (armature included) + viscous * dq [+ nonlinear friction] [N m | N]."""
        q, dq, ddq = self._states(np.atleast_2d(q), np.atleast_2d(dq), np.atleast_2d(ddq))
        data = self.model.createData()
        tau = np.empty_like(q)
        configuration = self.configuration(q)
        for k in range(len(q)):
            tau[k] = pin.rnea(self.model, data, configuration[k], dq[k], ddq[k])
        tau = tau + self.viscous * dq
        return tau + self.nonlinear_friction(dq) if self.has_nonlinear_friction else tau

    def mass_matrix(self, q) -> np.ndarray:
        """(p, p) joint-space inertia H(q) of eq. (2), armature on the diagonal (crba)."""
        q = np.asarray(q, dtype=float).reshape(self.n_joints)
        return np.array(pin.crba(self.model, self.model.createData(), self.configuration(q)))

    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        """(K, p) accelerations for motor torques tau (friction subtracted), by aba."""
        q, dq, tau = self._states(np.atleast_2d(q), np.atleast_2d(dq), np.atleast_2d(tau))
        data = self.model.createData()
        net = tau - self.viscous * dq
        if self.has_nonlinear_friction:
            net = net - self.nonlinear_friction(dq)
        configuration = self.configuration(q)
        return np.array([pin.aba(self.model, data, configuration[k], dq[k], net[k]) for k in range(len(q))])

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, {self.n_joints} joints)"
