"""Error of resampling a jittered log onto a uniform grid (gfid_moo.data.preparation, step 2).

The same PID run (noise-free) is logged twice by simulate_log: at t = k dt and at t = k dt + U(-J/2, J/2).
The jittered log is resampled onto t = k dt and compared with the uniform one, sample by sample: the
relative RMS error sqrt(mean(e^2) / mean(x^2)) of q, dq, tau (the largest over joints), raw and after the
same preparation of both (a 15 Hz zero-phase Butterworth, central differences; or Savitzky-Golay). Also
the time of reading the jittered file with resampling and the low-pass.

Run from the repo root:
OPENBLAS_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/bench_resampling.py [ROBOT] [SAMPLES] [JITTER_MS]
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gfid_moo.data.files import read_joint_data, write_joint_data
from gfid_moo.data.preparation import LogOptions, Segment, resample
from gfid_moo.data.simulation import NoiseModel, simulate_log
from gfid_moo.robots import load_robot

DT_S = 0.001
EDGE = 250  # samples left out at each end (filter edges)


def relative_rms(error: np.ndarray, reference: np.ndarray) -> float:
    return float(np.max(np.sqrt(np.mean(error ** 2, axis=0) / np.mean(reference ** 2, axis=0))))


def common(a_t, b_t):
    """Rows of a and b at the same grid instants k dt."""
    ka, kb = np.round(a_t / DT_S).astype(int), np.round(b_t / DT_S).astype(int)
    _, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    return ia[EDGE:-EDGE], ib[EDGE:-EDGE]


def main():
    robot = load_robot(sys.argv[1] if len(sys.argv) > 1 else "ur5")
    n_samples = int(sys.argv[2]) if len(sys.argv) > 2 else 20_000
    jitter_s = (float(sys.argv[3]) if len(sys.argv) > 3 else 0.8) / 1000
    uniform = simulate_log(robot, n_samples, seed=0, dt_s=DT_S, noise=NoiseModel.none())
    jittered = simulate_log(robot, n_samples, seed=0, dt_s=DT_S, noise=NoiseModel.none(), jitter_s=jitter_s)
    steps = np.diff(jittered.t_s)
    print(f"{robot.name}, {n_samples} samples logged every {DT_S * 1e3:g} ms with jitter +-{jitter_s * 500:g} ms "
          f"(steps {steps.min() * 1e3:.3g}-{steps.max() * 1e3:.3g} ms), noise-free")
    print("relative RMS error against the uniform log (largest joint)")
    print(f"{'method':8s} {'stage':26s} {'q':>9s} {'dq':>9s} {'tau':>9s}")
    raw = Segment(jittered.t_s, {"q": jittered.q, "dq": jittered.dq, "tau": jittered.tau}, np.arange(n_samples))
    with tempfile.TemporaryDirectory() as folder:
        paths = [write_joint_data(log, Path(folder) / f"{name}.csv")
                 for name, log in (("uniform", uniform), ("jittered", jittered))]
        for method in ("linear", "cubic"):
            grid = resample(raw, DT_S, method)
            ia, ib = common(grid.t, uniform.t_s)
            errors = [relative_rms(grid.signals[k][ia] - getattr(uniform, k)[ib], getattr(uniform, k)[ib])
                      for k in ("q", "dq", "tau")]
            print(f"{method:8s} {'interpolated':26s} " + " ".join(f"{e:9.2g}" for e in errors))
            for label, extra in (("Savitzky-Golay", {}), ("Butterworth 15 Hz, order 4", {"lowpass_hz": 15.0})):
                start = time.perf_counter()
                got = read_joint_data(paths[1], options=LogOptions(resample=method, resample_s=DT_S, **extra))
                seconds = time.perf_counter() - start
                ref = read_joint_data(paths[0], options=LogOptions(resample=method, resample_s=DT_S, **extra))
                ia, ib = common(got.t_s, ref.t_s)
                errors = [relative_rms(getattr(got, k)[ia] - getattr(ref, k)[ib], getattr(ref, k)[ib])
                          for k in ("q", "dq", "ddq", "tau")]
                print(f"{method:8s} {label:26s} " + " ".join(f"{e:9.2g}" for e in errors[:2] + errors[3:])
                      + f"   ddq {errors[2]:.2g}, read in {seconds:.2f} s")


if __name__ == "__main__":
    main()
