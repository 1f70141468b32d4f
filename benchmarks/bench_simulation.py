"""Wall time of simulate_pid per robot, against the bare cost of its two aba calls (same run).

Also prints the model-consistency error of the noise-free data: the relative RMS of
tau - (rnea(q, dq, ddq) + f dq) on the filtered samples (edges excluded), i.e. how far
integration, controller timing and filtering move the data away from the true dynamics.

Run from the repo root: OPENBLAS_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/bench_simulation.py [N]
"""
from __future__ import annotations

import sys
import time

import numpy as np
import pinocchio as pin

from gfid_moo.data.simulation import NoiseModel, simulate_pid
from gfid_moo.robots import ROBOT_NAMES, load_robot

EDGE_SAMPLES = 50


def aba_floor_s(robot, n_steps: int) -> float:
    """Seconds for 2 n_steps aba calls alone: the floor of any Python RK2 loop."""
    model, data = robot.model, robot.model.createData()
    q, dq, tau = np.zeros(robot.n_joints), np.zeros(robot.n_joints), np.zeros(robot.n_joints)
    start = time.perf_counter()
    for _ in range(2 * n_steps):
        pin.aba(model, data, q, dq, tau)
    return time.perf_counter() - start


def consistency(robot, data) -> np.ndarray:
    rows = slice(EDGE_SAMPLES, -EDGE_SAMPLES)
    error = data.tau - robot.true_torque(data.q, data.dq, data.ddq)
    return np.sqrt(np.mean(error[rows] ** 2, axis=0) / np.mean(data.tau[rows] ** 2, axis=0))


def main():
    n_samples = int(sys.argv[1]) if len(sys.argv) > 1 else 55_000
    print(f"simulate_pid, {n_samples} samples at 5 ms, controller at 1 kHz ({5 * n_samples} control steps)")
    print(f"{'robot':>16} {'p':>2} {'wall [s]':>9} {'k steps/s':>10} {'2x aba [s]':>11} {'ratio':>6} "
          f"{'track rms/range':>16} {'consistency (noise-free, max joint)':>36}")
    for name in ROBOT_NAMES:
        robot = load_robot(name)
        start = time.perf_counter()
        data = simulate_pid(robot, n_samples=n_samples)
        wall = time.perf_counter() - start
        n_steps = 5 * n_samples
        floor = aba_floor_s(robot, n_steps)
        tracking = np.max(np.asarray(data.meta["tracking_rms"]) / (robot.q_upper - robot.q_lower))
        clean = simulate_pid(robot, n_samples=min(n_samples, 20_000), noise=NoiseModel.none())
        print(f"{name:>16} {robot.n_joints:>2} {wall:9.2f} {n_steps / wall / 1e3:10.1f} {floor:11.2f} "
              f"{wall / floor:6.2f} {tracking:16.2e} {consistency(robot, clean).max():36.2e}", flush=True)


if __name__ == "__main__":
    main()
