"""Tracking a path no model was trained on: the data generation's PID alone, or with a model's feedforward.

The closed loop is simulate_pid's (gfid_moo.data.simulation): the same PID design (a triple pole at
the bandwidth for the mean joint inertia along the path), the controller at control_rate_hz with a
zero-order hold, one explicit-midpoint step per control period, the robot's friction in the plant, the
sensor noise of the data generation on the measured q and dq (unless noise-free), and WARMUP_S on the
periodic path before the record so that no start-up transient enters it. A feedforward controller adds
tau_ff = model(q_d, dq_d, ddq_d) to the PID's output, evaluated in one batch on the desired path at the
middle of each control period (the held torque's mean instant): with the true model the tracking error
is then the integrator's, O(h^2) in the control period h.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from gfid_moo.data.budget import check_memory
from gfid_moo.data.excitation import FourierPath, excitation_path
from gfid_moo.data.joint_data import JointData
from gfid_moo.data.closed_loop import (DEFAULT_BANDWIDTH_RAD_S, PIDGains, check_friction_step, desired_motion,
                                       pid_gains, run_pid)
from gfid_moo.data.simulation import NOISE_STREAM, TEST_STREAM, WARMUP_S, NoiseModel
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxModel
from gfid_moo.robots import robot_identity
from gfid_moo.robots.robot import Robot
from gfid_moo.errors import GfidMooError

CONTROL_RATE_HZ = 1000.0
PATH_KINDS = ("test", "fourier")
FOURIER_STREAM = 4  # SeedSequence key of --path fourier, beside the simulation's streams 0-3
MIN_STEPS = 10
# float64 values held at once per control step, FLOATS_PER_STEP + FLOATS_PER_STEP_JOINT p: the path, references,
# noise, the loop, every controller's record and the figure (tracemalloc: 45 with 2 joints, 69 with 6), doubled
FLOATS_PER_STEP, FLOATS_PER_STEP_JOINT = 48, 16
Feedforward = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (q, dq, ddq) (K, p) -> tau (K, p)


class ControlError(GfidMooError, ValueError):
    """A control experiment that cannot run as asked (e.g. a model of another joint count)."""


def tracking_path(robot: Robot, kind: str, duration_s: float, seed: int,
                  control_rate_hz: float = CONTROL_RATE_HZ) -> FourierPath:
    """The path to track at control_rate_hz, one period of duration_s.

    "test": random_test_path's path (its stream of `seed`; never a training path);
    "fourier": a fresh excitation path from a stream no data command uses.
    """
    if kind not in PATH_KINDS:
        raise ControlError(f"path must be one of {PATH_KINDS}, got {kind!r}")
    _check_duration(duration_s)
    _check_memory(duration_s, control_rate_hz, robot.n_joints)
    stream = TEST_STREAM if kind == "test" else FOURIER_STREAM
    return excitation_path(robot, duration_s, np.random.default_rng(np.random.SeedSequence([int(seed), stream])))


def _check_duration(duration_s) -> float:
    if not (isinstance(duration_s, (int, float)) and np.isfinite(duration_s) and duration_s > 0):
        raise ControlError(f"duration must be a positive number of seconds, got {duration_s!r}")
    return float(duration_s)


def _check_memory(duration_s: float, control_rate_hz: float, n_joints: int) -> None:
    n_steps = duration_s * control_rate_hz
    check_memory(8 * n_steps * (FLOATS_PER_STEP + FLOATS_PER_STEP_JOINT * n_joints),
                 f"duration = {duration_s:g} s ({n_steps:.3g} control steps at {control_rate_hz:g} Hz, {n_joints} "
                 "joints)", ControlError)


def true_feedforward(robot: Robot) -> Feedforward:
    """The robot's own inverse dynamics (friction included): the best feedforward there is."""
    return robot.true_torque


def check_model(model: FuzzyGreyBoxModel, robot: Robot, label: str = "model") -> None:
    """Refuses a model (named `label` in the message) of another joint count than the robot's."""
    if not isinstance(model, FuzzyGreyBoxModel):
        raise TypeError(f"{label} must be a FuzzyGreyBoxModel (see load_model), got {type(model).__name__}")
    p_model, p_robot = model.layout.structure.n_joints, robot.n_joints
    if p_model != p_robot:
        raise ControlError(f"{label} is a model of {p_model} joints but robot {robot.name!r} has {p_robot}: "
                           "a model controls only the robot it was identified on")


def check_model_robot(recorded: tuple[str, str] | None, robot: str, label: str = "model") -> None:
    """Refuses a model whose file records (`recorded`: its key, a robot name or URDF path) another robot than
    `robot`, where the two compare: robots built in code by name, URDF robots by the file's contents."""
    if recorded is None:
        return
    key, spec = recorded
    found, wanted = robot_identity(spec), robot_identity(robot)
    if wanted is not None and found is not None and found[0] == wanted[0] and found != wanted:
        raise ControlError(f"{label} is a model of robot {spec!r} ({key}), not of {robot!r}: a model "
                           "controls only the robot it was identified on")


def model_feedforward(model: FuzzyGreyBoxModel, robot: Robot, label: str = "model") -> Feedforward:
    """An identified model's torque as feedforward (check_model first)."""
    check_model(model, robot, label)

    def torque(q, dq, ddq):
        data = JointData(np.arange(len(q), dtype=float), q, dq, ddq, np.zeros_like(q), source=label)
        return model.predict(data)

    return torque


@dataclass(frozen=True)
class Tracking:
    """One controller's record: t_s (K,), error q - q_d (K, p) [rad | m], held torque (K, p) [N m | N]."""

    controller: str
    t_s: np.ndarray
    error: np.ndarray
    torque: np.ndarray

    @property
    def rms_error(self) -> np.ndarray:
        return np.sqrt(np.mean(self.error ** 2, axis=0))

    @property
    def max_error(self) -> np.ndarray:
        return np.abs(self.error).max(axis=0)

    @property
    def rms_torque(self) -> np.ndarray:
        return np.sqrt(np.mean(self.torque ** 2, axis=0))


@dataclass(frozen=True, eq=False)
class TrackingTask:
    """What is tracked, and how: robot, path (one period of duration_s), control rate, sensor noise, noise seed."""

    robot: Robot
    path: FourierPath
    duration_s: float
    control_rate_hz: float = CONTROL_RATE_HZ
    noise: NoiseModel = NoiseModel()
    seed: int = 0
    bandwidth_rad_s: float = DEFAULT_BANDWIDTH_RAD_S

    def __post_init__(self):
        if not isinstance(self.robot, Robot):
            raise TypeError(f"robot must be a gfid_moo.robots.Robot, got {type(self.robot).__name__}")
        if not isinstance(self.path, FourierPath) or self.path.n_joints != self.robot.n_joints:
            raise ControlError(f"path must be a FourierPath for the robot's {self.robot.n_joints} joints")
        _check_duration(self.duration_s)
        if not (np.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise ControlError(f"control rate must be > 0 Hz, got {self.control_rate_hz!r}")
        _check_memory(self.duration_s, self.control_rate_hz, self.robot.n_joints)
        if self.n_steps < MIN_STEPS:
            raise ControlError(f"duration {self.duration_s} s at {self.control_rate_hz:g} Hz is {self.n_steps} "
                               f"control steps; need at least {MIN_STEPS}")
        if not isinstance(self.noise, NoiseModel):
            raise TypeError(f"noise must be a NoiseModel, got {type(self.noise).__name__}")

    @property
    def h_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def n_steps(self) -> int:
        return int(round(self.duration_s * self.control_rate_hz))

    @property
    def n_warmup(self) -> int:
        return int(np.ceil(WARMUP_S * self.control_rate_hz))

    def desired(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """t [s], q_d, dq_d at every control instant, the warm-up (t < 0) included."""
        t_ctrl = (np.arange(self.n_warmup + self.n_steps) - self.n_warmup) * self.h_s
        q_des, dq_des, _ = desired_motion(self.path, t_ctrl, self.n_warmup, self.n_steps, self.h_s)
        return t_ctrl, q_des, dq_des

    def gains(self, q_des: np.ndarray | None = None) -> PIDGains:
        """The data generation's PID design for this path (mean joint inertia over 200 of its samples)."""
        q_des = self.desired()[1] if q_des is None else q_des
        return pid_gains(self.robot, q_des[self.n_warmup::max(1, self.n_steps // 200)], self.bandwidth_rad_s)

    def run(self, controller: str = "pid", feedforward: Feedforward | None = None, progress=None) -> Tracking:
        """The closed loop with `feedforward` (None: the PID alone); the record after the warm-up."""
        robot, h_s, n_warmup = self.robot, self.h_s, self.n_warmup
        t_ctrl, q_des, dq_des = self.desired()
        rng = np.random.default_rng(np.random.SeedSequence([int(self.seed), NOISE_STREAM]))
        q_std, dq_std, _ = self.noise.stds(robot.prismatic)
        q_noise = rng.standard_normal(q_des.shape) * q_std  # the same for every controller
        dq_noise = rng.standard_normal(q_des.shape) * dq_std
        gains = self.gains(q_des)
        if robot.has_nonlinear_friction:
            check_friction_step(robot, gains, self.bandwidth_rad_s, h_s)
        tau_ff = None
        if feedforward is not None:
            tau_ff = np.asarray(feedforward(*self.path.evaluate(t_ctrl + 0.5 * h_s)), dtype=float)
            if tau_ff.shape != q_des.shape or not np.all(np.isfinite(tau_ff)):
                raise ControlError(f"{controller}: the feedforward torque must be finite with shape {q_des.shape}")
        held = np.empty_like(q_des)
        q, _, _ = run_pid(robot, gains, q_des - q_noise, dq_des - dq_noise, h_s, 1, n_warmup, progress,
                           held=held, feedforward=tau_ff)
        error = q - q_des[n_warmup:]
        if not np.all(np.isfinite(error)):
            raise ControlError(f"{controller}: the closed loop of {robot.name!r} diverged")
        return Tracking(controller, t_ctrl[n_warmup:], error, held[n_warmup:])


def compare_controllers(task: TrackingTask, models: dict[str, FuzzyGreyBoxModel], progress=None) -> list[Tracking]:
    """The PID alone, the PID with each model's feedforward (by name), and with the true model's."""
    taken = {"pid", "true"} & set(models)
    if taken:
        raise ControlError(f"the names {sorted(taken)} are the PID alone's and the true model's; "
                           "name the models otherwise")
    feedforwards = {"pid": None}
    feedforwards.update({name: model_feedforward(model, task.robot, name) for name, model in models.items()})
    feedforwards["true"] = true_feedforward(task.robot)
    runs = []
    for i, (name, feedforward) in enumerate(feedforwards.items()):
        part = None if progress is None else (lambda f, i=i: progress((i + f) / len(feedforwards)))
        runs.append(task.run(name, feedforward, part))
    return runs
