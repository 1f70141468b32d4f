"""A desired path from a file (t, q, dq, ddq; tau ignored) for the PID of the data generation to track.

Between samples the path is the quintic Hermite polynomial through q, dq and ddq at both ends of the step
(C2, and exact at the samples); before the first sample it rests at the first q, after the last at the last q.
A file that starts away from rest (|dq| or |ddq| above REST_SHARE of the speed limit, per second for ddq) or
leaves the robot's ranges (q of a bounded joint outside [q_lower, q_upper], |dq| above dq_max) is refused,
naming the file, joint and row: a robot cannot run it from rest within its limits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfid_moo.data.joint_data import DataError

REST_SHARE = 1e-3
RANGE_TOL = 1e-9  # of the range: rounding in a written file


@dataclass(frozen=True, eq=False)
class SampledPath:
    """q, dq, ddq (K, p) at increasing t_s (K,) [s], t_s[0] = 0; `source` names the file."""

    t_s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    source: str = "<memory>"
    periodic = False  # simulate: the warm-up rests at the start instead of replaying the end

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def period_s(self) -> float:
        return self.duration_s

    @property
    def meta(self) -> dict:
        return {"kind": "file", "file": self.source, "duration_s": self.duration_s, "samples": len(self.t_s)}

    def evaluate(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq (K, p) at times t_s (K,) [s]."""
        t = np.clip(np.asarray(t_s, dtype=float).reshape(-1), 0.0, self.duration_s)
        i = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 2)
        h = (self.t_s[i + 1] - self.t_s[i])[:, None]
        s = (t[:, None] - self.t_s[i][:, None]) / h
        ends = [(v[i] * h**order, v[i + 1] * h**order) for order, v in enumerate((self.q, self.dq, self.ddq))]
        coefficients = _quintic(*ends)
        powers = s ** np.arange(6)[:, None, None]  # (6, K, 1)
        q = np.einsum("ekp,ek->kp", coefficients, powers[:, :, 0])
        dq = np.einsum("ekp,ek->kp", coefficients[1:] * np.arange(1, 6)[:, None, None], powers[:5, :, 0]) / h
        ddq = np.einsum("ekp,ek->kp", coefficients[2:] * (np.arange(2, 6) * np.arange(1, 5))[:, None, None],
                        powers[:4, :, 0]) / h**2
        given = np.asarray(t_s, dtype=float).reshape(-1)
        outside = (given < 0) | (given > self.duration_s)
        dq[outside], ddq[outside] = 0.0, 0.0
        return q, dq, ddq

    def repeated(self, duration_s: float) -> "SampledPath":
        """This path end to end until duration_s, cut there (a periodic plan: whole periods); DataError unless it
        ends where it starts."""
        if not (np.allclose(self.q[-1], self.q[0], atol=1e-9) and np.allclose(self.dq[-1], self.dq[0], atol=1e-9)
                and np.allclose(self.ddq[-1], self.ddq[0], atol=1e-9)):
            raise DataError(f"{self.source}: the path does not end where it starts: it cannot be repeated")
        copies = int(np.ceil(duration_s / self.duration_s - 1e-9))
        t = np.concatenate([self.t_s[:-1] + i * self.duration_s for i in range(copies)] + [[copies * self.duration_s]])
        keep = t <= duration_s + 1e-9
        values = [np.concatenate([v[:-1]] * copies + [v[-1:]])[keep] for v in (self.q, self.dq, self.ddq)]
        return SampledPath(t[keep], *values, source=f"{self.source} x {duration_s / self.duration_s:g}")

    def sample(self, n_samples: int, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """t_s, q, dq, ddq on the uniform grid t = k dt_s, k = 0..n_samples-1."""
        t_s = np.arange(int(n_samples)) * float(dt_s)
        return (t_s,) + self.evaluate(t_s)


def _quintic(q, v, a):
    """Coefficients (6, K, p) in s in [0, 1] of the quintic with value, slope and curvature q, v, a (pairs
    (start, end), slopes and curvatures already in units of s)."""
    (q0, q1), (v0, v1), (a0, a1) = q, v, a
    c3 = 10 * (q1 - q0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * (q1 - q0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * (q1 - q0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
    return np.stack([q0, v0, 0.5 * a0, c3, c4, c5])


def path_from_data(data, robot) -> SampledPath:
    """The SampledPath of JointData `data` (t, q, dq, ddq) for `robot`; DataError if it starts away from rest or
    leaves the robot's ranges (module docstring)."""
    source = data.source
    if data.n_joints != robot.n_joints:
        raise DataError(f"{source}: the path has {data.n_joints} joints, robot {robot.name!r} has {robot.n_joints}")
    if data.n_samples < 2:
        raise DataError(f"{source}: a path needs at least 2 samples, the file has {data.n_samples}")
    t = data.t_s - data.t_s[0]
    tol = REST_SHARE * robot.dq_max
    for name, values, unit in (("dq", data.dq[0], "rad/s"), ("ddq", data.ddq[0], "rad/s^2")):
        moving = np.abs(values) > tol
        if moving.any():
            j = int(np.argmax(moving))
            raise DataError(f"{source}: the path does not start at rest: {name}{j + 1} = {values[j]:.4g} {unit} in "
                            f"row 0 (at most {tol[j]:.3g}); a planned experiment starts and ends with dq = ddq = 0")
    bounded = ~robot.continuous
    span = robot.q_upper - robot.q_lower
    low = (data.q < robot.q_lower - RANGE_TOL * span) & bounded
    high = (data.q > robot.q_upper + RANGE_TOL * span) & bounded
    fast = np.abs(data.dq) > robot.dq_max * (1 + RANGE_TOL)
    for bad, what in ((low | high, "position"), (fast, "speed")):
        if bad.any():
            row, j = (int(v) for v in np.argwhere(bad)[0])
            value = data.q[row, j] if what == "position" else data.dq[row, j]
            allowed = (f"[{robot.q_lower[j]:.4g}, {robot.q_upper[j]:.4g}]" if what == "position"
                       else f"|dq| <= {robot.dq_max[j]:.4g}")
            raise DataError(f"{source}: row {row} (t = {data.t_s[row]:.4g} s) leaves the {what} range of robot "
                            f"{robot.name!r}: {'q' if what == 'position' else 'dq'}{j + 1} = {value:.6g}, allowed "
                            f"{allowed}")
    return SampledPath(t, data.q, data.dq, data.ddq, source)


def read_path_file(path, robot, n_samples: int | None, dt_s: float) -> tuple[SampledPath, int]:
    """(the SampledPath of the file `path` for `robot`, the samples at dt_s it lasts: n_samples if given, else
    the whole file); DataError naming the file if n_samples runs beyond its end."""
    from gfid_moo.data.files import read_joint_data

    sampled = path_from_data(read_joint_data(path, n_joints=robot.n_joints, require_torque=False), robot)
    whole = int(np.floor(sampled.duration_s / dt_s + 1e-9)) + 1
    if n_samples is None:
        return sampled, whole
    if n_samples > whole:
        raise DataError(f"{path}: the path lasts {sampled.duration_s:g} s, {whole} samples at {dt_s:g} s; "
                        f"--samples {n_samples} would run beyond its end")
    return sampled, int(n_samples)
