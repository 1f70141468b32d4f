"""Training and test data by simulation (sections 4 and 6).

`simulate_pid` is the paper's experiment: a well-tuned simple PID (no model
feedforward) tracks a persistently exciting path; the controller's output is
the measured torque; q, dq and tau are logged every dt_s (5 ms in the paper)
with measurement noise; the accelerations come from windowed polynomial fits
and q, dq, tau pass through the same low-pass (parallel filtering).

`random_test_path` is the paper's "complex random path" for testing: another
random path, noise-free, with exact accelerations and exact torques.

`simulate_log` is the run of `simulate_pid` logged as a real logger writes it:
unfiltered, without ddq, at jittered instants, with stale rows (a known answer
for gfid_moo.data.preparation). The robot's Coulomb and Stribeck friction
(Robot.coulomb, Robot.stribeck) acts at both midpoint stages; a friction slope
that the step cannot follow is refused.

Timing and integration, chosen by measuring the model-consistency error (the
relative RMS of tau - rnea(q, dq, ddq) - f dq on filtered noise-free SCARA
data, 20,000 samples; benchmarks/bench_simulation.py prints it per robot):
- The controller runs at control_rate_hz (1 kHz) and holds its output
  (zero-order hold) until the next control instant. The physics take one
  explicit-midpoint (RK2) step per control period: 1e-5 to 3e-5, as good as
  RK4 (0.7e-5 to 1.2e-5) at half the aba calls; semi-implicit Euler leaves
  1e-3 to 2e-3 with one step and 3e-4 to 4e-4 with four sub-steps.
- A held torque acts, on average, half a control period late, so logging the
  controller output at the sample instant biases the torque-acceleration
  relation by 0.14-0.22 %. The logged torque is the mean applied torque over
  the control period centred on the sample instant, (u(t_k - h) + u(t_k)) / 2,
  which removes that bias (the 1e-5 to 3e-5 above).
- The controller sees the same noisy position and velocity measurements that
  are logged (one sensor), so measurement noise also drives the torque.
- The run starts WARMUP_S before the logged record (the path is periodic) on
  the path with an empty integrator, so the logged data carry no start-up
  transient and the controller uses no model knowledge at all.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from gfid_moo.data.budget import check_memory
from gfid_moo.data.closed_loop import (  # noqa: F401 (PIDGains, pid_gains: part of this module's API)
    DEFAULT_BANDWIDTH_RAD_S, PIDGains, aba_of, check_friction_step, desired_motion, pid_gains, run_pid,
)
from gfid_moo.data.derivatives import DEFAULT_ORDER, DEFAULT_WINDOW, filter_and_differentiate
from gfid_moo.data.excitation import FourierPath, excitation_path
from gfid_moo.data.joint_data import DataError, JointData, RawLog
from gfid_moo.robots.robot import Robot
from gfid_moo.errors import UsageError

TRAINING_STREAM = 0  # SeedSequence keys: the training and test paths never coincide
TEST_STREAM = 1
NOISE_STREAM = 2
LOG_STREAM = 3  # jitter of the sample instants and stale rows (simulate_log)
WARMUP_S = 1.0
# float64 values per joint held at once, per control step and per logged sample (paths, references, noise,
# the loop's arrays, the log, filters and the written table): about twice what tracemalloc measures
FLOATS_PER_STEP = 12
FLOATS_PER_SAMPLE = 24


NOISE_FIELDS = ("position_std", "velocity_std", "torque_std")
# Defaults per joint kind (the same for every seed):
# revolute: 2e-6 rad (a 19-bit motor encoder behind a 100:1 gear, ~16 counts),
#   2e-4 rad/s (that encoder differentiated at 1 kHz and smoothed), 0.05 N m
#   (5 mA of motor current noise at 0.1 N m/A through the gear);
# prismatic (10 mm ball screw): 3e-7 m, 3e-5 m/s, 0.3 N (the same motor-side noise).
REVOLUTE_NOISE = (2e-6, 2e-4, 0.05)
PRISMATIC_NOISE = (3e-7, 3e-5, 0.3)


@dataclass(frozen=True)
class NoiseModel:
    """Zero-mean Gaussian measurement noise, independent per sample and joint.

    position_std [rad | m], velocity_std [rad/s | m/s], torque_std [N m | N]: a scalar
    (all joints), a (p,) sequence, or None for the default of each joint's kind
    (REVOLUTE_NOISE, PRISMATIC_NOISE above; seed-independent). NoiseModel.none() is
    noise-free.
    """

    position_std: float | tuple | None = None
    velocity_std: float | tuple | None = None
    torque_std: float | tuple | None = None

    def __post_init__(self):
        for name in NOISE_FIELDS:
            raw = getattr(self, name)
            if raw is None:
                continue
            value = np.asarray(raw, dtype=float)
            if value.ndim > 1 or np.any(~np.isfinite(value)) or np.any(value < 0):
                raise UsageError(f"NoiseModel.{name} must be None, a finite scalar or (p,) sequence >= 0, got {raw!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value) if value.ndim == 1 else float(value))

    @classmethod
    def none(cls) -> "NoiseModel":
        return cls(0.0, 0.0, 0.0)

    @property
    def is_none(self) -> bool:
        return all(getattr(self, n) is not None and not np.any(getattr(self, n)) for n in NOISE_FIELDS)

    def stds(self, prismatic) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-joint (position, velocity, torque) stds for joints whose kinds are `prismatic` (p,) bool."""
        prismatic = np.asarray(prismatic, dtype=bool).reshape(-1)
        p = len(prismatic)
        out = []
        for i, name in enumerate(NOISE_FIELDS):
            raw = getattr(self, name)
            if raw is None:
                value = np.where(prismatic, PRISMATIC_NOISE[i], REVOLUTE_NOISE[i])
            else:
                value = np.asarray(raw, dtype=float)
                if value.ndim == 1 and value.shape != (p,):
                    raise UsageError(f"NoiseModel.{name} has {len(value)} values for a {p}-joint robot")
            out.append(np.broadcast_to(value, (p,)).astype(float))
        return out[0], out[1], out[2]


def _control_ratio(dt_s: float, control_rate_hz: float) -> int:
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise UsageError(f"dt_s must be > 0, got {dt_s!r}")
    if not (np.isfinite(control_rate_hz) and control_rate_hz > 0):
        raise UsageError(f"control_rate_hz must be > 0, got {control_rate_hz!r}")
    ratio = dt_s * control_rate_hz
    r = int(round(ratio))
    if r < 1 or abs(ratio - r) > 1e-9 * ratio:
        raise UsageError(
            f"dt_s * control_rate_hz must be a whole number >= 1 (control steps per logged sample), "
            f"got {dt_s} s * {control_rate_hz} Hz = {ratio}"
        )
    return r


def _check_robot(robot) -> None:
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a gfid_moo.robots.Robot (see load_robot), got {type(robot).__name__}")


def _check_samples(n_samples, minimum: int) -> int:
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < minimum:
        raise UsageError(f"n_samples must be an integer >= {minimum}, got {n_samples!r}")
    return int(n_samples)


class _Run(NamedTuple):
    """What simulate_pid and simulate_log share: the closed-loop run's settings, references and noise."""

    path: FourierPath
    gains: PIDGains
    ratio: int
    h_s: float
    n_warmup: int
    n_steps: int
    q_des: np.ndarray
    dq_des: np.ndarray
    q_noise: np.ndarray
    dq_noise: np.ndarray
    tau_noise: np.ndarray
    stds: tuple
    at_rest: bool = False  # a start transient: no warm-up, the robot at rest at the path's start


def _set_up(robot, n_samples, seed, dt_s, control_rate_hz, noise, progress, bandwidth_rad_s, path,
            start_transient: bool = False) -> _Run:
    _check_robot(robot)
    n_samples = _check_samples(n_samples, 3)
    ratio = _control_ratio(dt_s, control_rate_hz)
    if not isinstance(noise, NoiseModel):
        raise TypeError(f"noise must be a NoiseModel, got {type(noise).__name__}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable(fraction) or None, got {type(progress).__name__}")
    p = robot.n_joints
    check_memory(8 * p * (FLOATS_PER_STEP * n_samples * ratio + FLOATS_PER_SAMPLE * n_samples),
                 f"samples = {n_samples} every {dt_s:g} s ({n_samples * ratio:.3g} control steps at "
                 f"{control_rate_hz:g} Hz, {p} joints)")
    duration_s = n_samples * dt_s
    path_seed, noise_seed = (np.random.SeedSequence([int(seed), stream]) for stream in (TRAINING_STREAM, NOISE_STREAM))
    if path is None:
        path = excitation_path(robot, duration_s, np.random.default_rng(path_seed))
    elif not (isinstance(path, FourierPath) or hasattr(path, "evaluate")) or path.n_joints != p:
        raise UsageError(f"path must be a FourierPath or a SampledPath (gfid_moo.data.path_file) for {p} joints, "
                         f"got {path!r}")
    h_s = 1.0 / control_rate_hz
    n_steps = n_samples * ratio
    n_warmup = 0 if start_transient else int(np.ceil(WARMUP_S / dt_s)) * ratio
    t_ctrl = (np.arange(n_warmup + n_steps) - n_warmup) * h_s
    q_des, dq_des, _ = desired_motion(path, t_ctrl, n_warmup, n_steps, h_s)

    rng = np.random.default_rng(noise_seed)
    q_std, dq_std, tau_std = noise.stds(robot.prismatic)
    q_noise = rng.standard_normal(q_des.shape) * q_std
    dq_noise = rng.standard_normal(q_des.shape) * dq_std
    tau_noise = rng.standard_normal((n_samples, p)) * tau_std

    gains = pid_gains(robot, q_des[n_warmup::max(1, n_steps // 200)], bandwidth_rad_s)
    if robot.has_nonlinear_friction:
        check_friction_step(robot, gains, bandwidth_rad_s, h_s)
    return _Run(path, gains, ratio, h_s, n_warmup, n_steps, q_des, dq_des, q_noise, dq_noise, tau_noise,
                (q_std, dq_std, tau_std), start_transient)


def _meta(robot: Robot, seed, run: _Run, control_rate_hz, bandwidth_rad_s, tracking) -> dict:
    q_std, dq_std, tau_std = run.stds
    gains, path = run.gains, run.path
    meta = {
        "robot": robot.name, "seed": int(seed),
        "noise": {"position_std": q_std.tolist(), "velocity_std": dq_std.tolist(), "torque_std": tau_std.tolist()},
        "controller": {"kind": "pid", "rate_hz": float(control_rate_hz), "bandwidth_rad_s": float(bandwidth_rad_s),
                       "kp": gains.kp.tolist(), "kd": gains.kd.tolist(), "ki": gains.ki.tolist(),
                       "integrator": "midpoint", "torque_log": "period mean"},
        "path": getattr(path, "meta", None) or {"kind": "fourier", "period_s": path.period_s,
                                                "n_harmonics": path.n_harmonics},
        "tracking_rms": np.sqrt(np.mean(tracking**2, axis=0)).tolist(),
        "tracking_max": np.abs(tracking).max(axis=0).tolist(),
    }
    if robot.has_nonlinear_friction:
        meta["friction"] = {name: getattr(robot, name).tolist()
                            for name in ("viscous", "coulomb", "stribeck", "stribeck_velocity", "friction_eps")}
    return meta


def simulate_pid(
    robot: Robot, n_samples: int = 55_000, seed: int = 0, dt_s: float = 0.005,
    control_rate_hz: float = 1000.0, noise: NoiseModel = NoiseModel(), filter_window: int = DEFAULT_WINDOW,
    filter_order: int = DEFAULT_ORDER, progress=None, *, bandwidth_rad_s: float = DEFAULT_BANDWIDTH_RAD_S,
    path: FourierPath | None = None, start_transient: bool = False,
) -> JointData:
    """PID-controlled run along a random exciting path (section 4), logged every dt_s.

    The path (unless given) is `excitation_path(robot, n_samples * dt_s, rng)` with rng
    derived from `seed`; the noise has its own generator derived from `seed`. `progress`,
    if given, is called with the completed fraction in (0, 1]. Returns filtered q, dq, tau
    and ddq (Savitzky-Golay derivative of dq); meta records robot, seed, noise, filter,
    controller and the RMS tracking error [rad | m]. start_transient: no warm-up, the run starts at rest
    at the path's start (the torque steps at t = 0), as a log of a real start-up does.
    """
    run = _set_up(robot, n_samples, seed, dt_s, control_rate_hz, noise, progress, bandwidth_rad_s, path,
                  start_transient)
    q_true, dq_true, tau = run_pid(robot, run.gains, run.q_des - run.q_noise, run.dq_des - run.dq_noise, run.h_s,
                                    run.ratio, run.n_warmup, progress, at_rest=run.at_rest)
    logged = slice(run.n_warmup, None, run.ratio)
    q_meas = q_true + run.q_noise[logged]
    dq_meas = dq_true + run.dq_noise[logged]
    tau_meas = tau + run.tau_noise
    t_s = np.arange(n_samples) * dt_s
    filtered = filter_and_differentiate(t_s, q_meas, dq_meas, tau_meas, filter_window, filter_order)
    meta = _meta(robot, seed, run, control_rate_hz, bandwidth_rad_s, q_true - run.q_des[logged])
    meta["filter"] = {"kind": "savgol", "window": int(filter_window), "order": int(filter_order),
                      "acceleration_from": "velocity"}
    try:
        return JointData(t_s, filtered["q"], filtered["dq"], filtered["ddq"], filtered["tau"],
                         source=f"simulate_pid({robot.name}, seed={seed})", meta=meta)
    except DataError as err:
        raise DataError(f"simulation of {robot.name!r} diverged (unstable controller?): {err}") from err


def simulate_log(
    robot: Robot, n_samples: int = 55_000, seed: int = 0, dt_s: float = 0.005,
    control_rate_hz: float = 1000.0, noise: NoiseModel = NoiseModel(), jitter_s: float = 0.0,
    stale_fraction: float = 0.0, progress=None, *, bandwidth_rad_s: float = DEFAULT_BANDWIDTH_RAD_S,
    path: FourierPath | None = None, start_transient: bool = False,
) -> RawLog:
    """The run of simulate_pid logged as a real logger writes it: noisy q, dq, tau, unfiltered, no ddq.

    Sample k is taken at t_k = k dt_s + U(-jitter_s / 2, jitter_s / 2) (jitter_s < dt_s keeps t
    increasing): the state by a partial midpoint step of the closed loop from the control instant
    before t_k, the torque as the mean applied torque over [t_k - h/2, t_k + h/2] (h the control
    period; what simulate_pid logs), the position and velocity noise of that control step. Then
    round(stale_fraction K) rows drawn at random are written twice, exactly (stale rows). Jitter and
    stale rows come from their own generator (LOG_STREAM of `seed`). With jitter_s = stale_fraction = 0
    the rows are simulate_pid's measurements before its filter.
    """
    if not (np.isfinite(jitter_s) and 0 <= jitter_s < dt_s):
        raise UsageError(f"jitter_s must be in [0, dt_s = {dt_s}) s so that t increases, got {jitter_s!r}")
    if not (np.isfinite(stale_fraction) and 0 <= stale_fraction < 1):
        raise UsageError(f"stale_fraction must be in [0, 1), got {stale_fraction!r}")
    run = _set_up(robot, n_samples, seed, dt_s, control_rate_hz, noise, progress, bandwidth_rad_s, path,
                  start_transient)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), LOG_STREAM]))
    offsets = (rng.random(n_samples) - 0.5) * jitter_s
    ref_q, ref_dq = run.q_des - run.q_noise, run.dq_des - run.dq_noise
    if jitter_s == 0:
        q_true, dq_true, tau = run_pid(robot, run.gains, ref_q, ref_dq, run.h_s, run.ratio, run.n_warmup, progress,
                                        at_rest=run.at_rest)
        step = np.arange(n_samples) * run.ratio + run.n_warmup
        t_s = np.arange(n_samples) * dt_s
    else:
        held = np.empty_like(ref_q)
        q_all, dq_all, _ = run_pid(robot, run.gains, ref_q, ref_dq, run.h_s, 1, 0, progress, held=held,
                                    at_rest=run.at_rest)
        t_s = np.arange(n_samples) * dt_s + offsets
        q_true, dq_true, tau, step = _sample_between_steps(robot, q_all, dq_all, held, t_s, run.h_s, run.n_warmup)
    q_meas = q_true + run.q_noise[step]
    dq_meas = dq_true + run.dq_noise[step]
    tau_meas = tau + run.tau_noise
    n_stale = int(round(stale_fraction * n_samples))
    repeats = np.ones(n_samples, dtype=int)
    repeats[rng.choice(n_samples, n_stale, replace=False)] += 1
    rows = np.repeat(np.arange(n_samples), repeats)
    meta = _meta(robot, seed, run, control_rate_hz, bandwidth_rad_s, q_true - run.q_des[step])
    meta["log"] = {"dt_s": float(dt_s), "jitter_s": float(jitter_s), "stale_rows": n_stale}
    return RawLog(t_s[rows], q_meas[rows], dq_meas[rows], tau_meas[rows],
                  source=f"simulate_log({robot.name}, seed={seed})", meta=meta)


def _sample_between_steps(robot: Robot, q_all, dq_all, held, t_s, h_s: float, n_warmup: int):
    """True q, dq at instants t_s between control steps (a partial midpoint step with the held torque,
    the robot's friction included), the mean applied torque over [t - h/2, t + h/2] and the step index."""
    model, data = robot.model, robot.model.createData()
    aba = aba_of(robot)
    position = t_s / h_s + n_warmup
    step = np.minimum(np.floor(position).astype(int), len(q_all) - 1)
    s_all = (position - step) * h_s
    q_out, dq_out = np.empty((len(t_s), robot.n_joints)), np.empty((len(t_s), robot.n_joints))
    friction = robot.viscous

    def net(u, dq):
        torque = u - friction * dq
        return torque - robot.nonlinear_friction(dq) if robot.has_nonlinear_friction else torque

    for k, (n, s) in enumerate(zip(step, s_all)):
        q, dq, u = q_all[n], dq_all[n], held[n]
        ddq1 = aba(model, data, q, dq, net(u, dq))
        dq_mid = dq + 0.5 * s * ddq1
        ddq2 = aba(model, data, q + 0.5 * s * dq, dq_mid, net(u, dq_mid))
        q_out[k] = q + s * dq_mid
        dq_out[k] = dq + s * ddq2
    # the window [t - h/2, t + h/2] covers the end of step `first` and the start of step first + 1
    start = position - 0.5
    first = np.floor(start).astype(int)
    weight = (first + 1 - start)[:, None]
    last = np.minimum(first + 1, len(held) - 1)
    tau = weight * held[np.maximum(first, 0)] + (1 - weight) * held[last]
    return q_out, dq_out, tau, step


def random_test_path(robot: Robot, n_samples: int = 10_000, seed: int = 1, dt_s: float = 0.005) -> JointData:
    """The paper's "complex random path" for testing (section 6).

    Another random Fourier path (its own SeedSequence stream, so never the training path
    of the same seed), noise-free, with analytic q, dq, ddq and tau = robot.true_torque.
    """
    _check_robot(robot)
    n_samples = _check_samples(n_samples, 1)
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise UsageError(f"dt_s must be > 0, got {dt_s!r}")
    check_memory(8 * robot.n_joints * FLOATS_PER_SAMPLE * n_samples,
                 f"samples = {n_samples} (a test path of {robot.n_joints} joints)")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), TEST_STREAM]))
    path = excitation_path(robot, n_samples * dt_s, rng)
    t_s, q, dq, ddq = path.sample(n_samples, dt_s)
    tau = robot.true_torque(q, dq, ddq)
    meta = {"robot": robot.name, "seed": int(seed), "noise": None, "kind": "random test path",
            "path": {"kind": "fourier", "period_s": path.period_s, "n_harmonics": path.n_harmonics}}
    return JointData(t_s, q, dq, ddq, tau, source=f"random_test_path({robot.name}, seed={seed})", meta=meta)
