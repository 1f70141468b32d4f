"""Faults a real log has, added to a simulated one so that their effect can be measured with a known answer."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from gfid_moo.data.joint_data import JointData, RawLog
from gfid_moo.errors import UsageError

FAULT_STREAM = 4  # SeedSequence key beside the simulation's streams
DEFAULT_SPIKE_SIZE = 10.0  # times the joint's RMS torque


def with_spikes(data: JointData | RawLog, fraction: float, seed: int = 0, size: float = DEFAULT_SPIKE_SIZE):
    """The data with torque spikes: round(fraction K) rows drawn at random (Generator of `seed`), every
    joint's torque there offset by +-size times its RMS torque (a glitch or a corrupt packet); the rows
    are recorded in meta["spike_rows"]."""
    if not (np.isfinite(fraction) and 0 <= fraction < 1):
        raise UsageError(f"the spike fraction must be in [0, 1), got {fraction!r}")
    if not (np.isfinite(size) and size > 0):
        raise UsageError(f"the spike size must be > 0 (times the RMS torque), got {size!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), FAULT_STREAM]))
    k = data.n_samples
    rows = np.sort(rng.choice(k, size=int(round(fraction * k)), replace=False))
    tau = data.tau.copy()
    rms = np.sqrt(np.mean(data.tau**2, axis=0))
    tau[rows] += size * rms * rng.choice([-1.0, 1.0], size=(len(rows), data.n_joints))
    meta = {**data.meta, "spike_rows": rows.tolist(), "spike_size": float(size)}
    return replace(data, tau=tau, meta=meta)
