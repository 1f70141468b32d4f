"""The closed loop of every simulation: a decentralised PID at the control rate on the robot's forward dynamics
(Pinocchio's ABA), one explicit-midpoint step per control period with the torque held; `simulate_pid`,
`simulate_log` (gfid_moo.data.simulation) and the tracking comparison (gfid_moo.control) run it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from gfid_moo.data.excitation import FourierPath
from gfid_moo.data.midpoint_kernels import DQ_MID, NET, Q_MID, TAU_MID, advance, midpoint_stage, net_torque, workspace
from gfid_moo.robots.robot import Robot
from gfid_moo.errors import UsageError

DEFAULT_BANDWIDTH_RAD_S = 40.0
PROGRESS_STEPS = 100


@dataclass(frozen=True)
class PIDGains:
    """Decentralised PID u = kp e + kd de/dt + ki int(e) dt per joint [N m/rad, N m s/rad, N m/(rad s)]."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray


def pid_gains(robot: Robot, q_samples, bandwidth_rad_s: float = DEFAULT_BANDWIDTH_RAD_S) -> PIDGains:
    """Gains placing a triple closed-loop pole at -bandwidth_rad_s for the mean joint inertia.

    With m_i the mean of H_ii(q) over q_samples: kp = 3 m w^2, kd = 3 m w, ki = m w^3,
    so m s^3 + kd s^2 + kp s + ki = m (s + w)^3 for a decoupled joint.
    """
    if not (bandwidth_rad_s > 0):
        raise UsageError(f"bandwidth_rad_s must be > 0, got {bandwidth_rad_s!r}")
    data = robot.model.createData()
    configurations = robot.configuration(np.atleast_2d(q_samples))
    m = np.mean([np.diag(pin.crba(robot.model, data, c)) for c in configurations], axis=0)
    w = float(bandwidth_rad_s)
    return PIDGains(kp=3 * m * w**2, kd=3 * m * w, ki=m * w**3)


def aba_of(robot: Robot):
    """pin.aba taking joint values q (p,): pin.aba itself for a robot without continuous joints."""
    if not robot.continuous.any():
        return pin.aba
    configuration, aba = robot.configuration, pin.aba
    return lambda model, data, q, dq, tau: aba(model, data, configuration(q), dq, tau)


def run_pid(robot: Robot, gains: PIDGains, ref_q: np.ndarray, ref_dq: np.ndarray, h_s: float,
            ratio: int, n_warmup: int, progress, held=None,
            feedforward=None, at_rest: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed loop at the control rate; returns true q, dq and the logged torque at every ratio-th step.

    ref_q, ref_dq (n_steps, p) are the desired path minus the measurement noise, so the
    error e = ref_q - q is the one the controller sees. One explicit-midpoint step per
    control period with the torque held (zero-order hold); the robot's nonlinear friction
    acts at both stages. `held` (n_steps, p), if given, receives the held torque u of every step;
    `feedforward` (n_steps, p) [N m | N], if given, is added to the PID's output of every step.
    at_rest: the robot starts at the path's first position with zero velocity (else on the path).
    """
    model = robot.model
    data = model.createData()
    n_steps, p = ref_q.shape
    kp, kd, ki_h = gains.kp, gains.kd, gains.ki * h_s
    # u = kp e + kd (ref_dq - dq) + ki_h (sum of past e + e). With R = sum of past ref_q and
    # Q = sum of past q (a state): u = C - K [q, dq, Q], C = (kp + ki_h) ref_q + kd ref_dq + ki_h R
    past_ref = np.cumsum(ref_q, axis=0) - ref_q
    c_all = (kp + ki_h) * ref_q + kd * ref_dq + ki_h * past_ref
    if feedforward is not None:
        c_all = c_all + feedforward
    k_state = np.hstack([np.diag(kp + ki_h), np.diag(kd), np.diag(ki_h)])
    k_net = k_state + np.hstack([np.zeros((p, p)), np.diag(robot.viscous), np.zeros((p, p))])
    work = workspace(h_s, robot.viscous)
    net, q_mid, dq_mid, tau_mid = work[NET], work[Q_MID], work[DQ_MID], work[TAU_MID]
    nonlinear = robot.has_nonlinear_friction
    friction_of = robot.nonlinear_friction

    state = np.zeros(3 * p)
    q, dq = state[:p], state[p:2 * p]
    q[:] = ref_q[0]
    dq[:] = 0.0 if at_rest else ref_dq[0]
    aba = aba_of(robot)

    n_log = (n_steps - n_warmup) // ratio
    q_log, dq_log, tau_log = (np.empty((n_log, p)) for _ in range(3))
    chunk = max(ratio, (n_steps // PROGRESS_STEPS) // ratio * ratio)
    states = np.empty((chunk, 3 * p))
    u_previous = np.zeros(p)
    for start in range(0, n_steps, chunk):
        stop = min(start + chunk, n_steps)
        block = states[: stop - start]
        for i, j in enumerate(range(start, stop)):
            net_torque(c_all, j, k_net, state, work)
            if nonlinear:
                ddq1 = aba(model, data, q, dq, net - friction_of(dq))
                midpoint_stage(state, ddq1, work, states, i)
                ddq2 = aba(model, data, q_mid, dq_mid, tau_mid - friction_of(dq_mid))
            else:
                ddq1 = aba(model, data, q, dq, net)
                midpoint_stage(state, ddq1, work, states, i)
                ddq2 = aba(model, data, q_mid, dq_mid, tau_mid)
            advance(state, ddq2, work)
        u = c_all[start:stop] - block @ k_state.T
        if held is not None:
            held[start:stop] = u
        first = max(start, n_warmup)
        rows = np.arange(first + (-(first - n_warmup)) % ratio, stop, ratio)
        if len(rows):
            k = (rows - n_warmup) // ratio
            local = rows - start
            before = np.where(local > 0, local - 1, 0)
            u_before = np.where((local > 0)[:, None], u[before], u_previous)
            q_log[k], dq_log[k] = block[local, :p], block[local, p:2 * p]
            tau_log[k] = 0.5 * (u_before + u[local])  # mean applied torque over [t - h/2, t + h/2]
        u_previous = u[-1].copy()
        if progress is not None:
            progress(stop / n_steps)
    return q_log, dq_log, tau_log


def check_friction_step(robot: Robot, gains: PIDGains, bandwidth_rad_s: float, h_s: float) -> None:
    """Refuses a Coulomb/Stribeck slope the explicit midpoint step cannot follow: h slope / m <= 1
    (m the mean joint inertia of the gains, kd = 3 m w)."""
    inertia = gains.kd / (3 * bandwidth_rad_s)
    ratio = h_s * robot.friction_slope() / inertia
    if np.any(ratio > 1):
        j = int(np.argmax(ratio))
        needed = h_s * (robot.coulomb[j] + robot.stribeck[j]) / inertia[j]
        raise UsageError(
            f"robot {robot.name!r} joint {j + 1}: Coulomb + Stribeck friction {robot.coulomb[j] + robot.stribeck[j]:.4g} "
            f"over friction_eps {robot.friction_eps[j]:.4g} is too steep for the {1 / h_s:g} Hz integrator "
            f"(mean inertia {inertia[j]:.4g}): give friction_eps >= {needed:.4g}")


def desired_motion(path: FourierPath, t_ctrl: np.ndarray, n_warmup: int, n_steps: int, h_s: float):
    """The path at the control instants; the FFT grid when the record is whole periods."""
    _, q, dq, ddq = path.sample(n_steps, h_s)
    if n_warmup == 0:
        return q, dq, ddq
    periods = n_steps * h_s / path.period_s
    periodic = getattr(path, "periodic", True)  # a path from a file rests at its start instead
    if periodic and abs(periods - round(periods)) < 1e-9 * max(periods, 1.0) and n_warmup <= n_steps:
        return tuple(np.concatenate([a[n_steps - n_warmup:], a]) for a in (q, dq, ddq))
    head = path.evaluate(t_ctrl[:n_warmup])
    return tuple(np.concatenate([a, b]) for a, b in zip(head, (q, dq, ddq)))
