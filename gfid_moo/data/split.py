"""Training, validation and fitting sets drawn from one record without sharing samples."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gfid_moo.data.joint_data import DataError


class Split(NamedTuple):
    """Sorted sample indices of the training and validation parts (disjoint)."""

    training: np.ndarray
    validation: np.ndarray


def contiguous_split(n_samples: int, fraction: float, n_segments: int, guard: int) -> Split:
    """Validation = n_segments contiguous stretches holding `fraction` of the record, spread evenly
    over it; `guard` samples on each side of a stretch belong to neither part, so that filtered,
    correlated neighbours cannot leak from training into validation. fraction = 0: no validation.
    Indices run on across the segments of several experiments (JointData.segment): a stretch may span
    two, which leaks nothing, since every filter ran within its own segment."""
    if not 0 <= fraction < 1:
        raise DataError(f"validation fraction must be in [0, 1), got {fraction}")
    if n_segments < 1 or guard < 0:
        raise DataError(f"validation needs n_segments >= 1 and guard >= 0, got {n_segments} and {guard}")
    everything = np.arange(n_samples)
    if fraction == 0:
        return Split(everything, everything[:0])
    length = int(round(fraction * n_samples / n_segments))
    if length < 1 or n_samples - n_segments * (length + 2 * guard) < 1:
        raise DataError(f"{n_samples} samples cannot hold {n_segments} validation stretches of "
                        f"{fraction:.0%} with {guard} guard samples each side")
    part = np.zeros(n_samples, np.int8)  # 0 training, 1 validation, 2 guard
    for s in range(n_segments):
        centre = (s + 0.5) * n_samples / n_segments
        start = int(round(centre - length / 2))
        part[max(start - guard, 0):start + length + guard] = 2
        part[start:start + length] = 1
    return Split(np.flatnonzero(part == 0), np.flatnonzero(part == 1))


def evenly_spaced(indices: np.ndarray, count: int) -> np.ndarray:
    """`count` of `indices` (sorted) spread evenly over them (all of them if there are fewer)."""
    indices = np.asarray(indices)
    if count >= len(indices):
        return indices.copy()
    return indices[np.unique(np.round(np.linspace(0, len(indices) - 1, count)).astype(int))]
