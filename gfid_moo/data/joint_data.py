"""Sampled joint trajectories: the measured data every identification starts from."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from gfid_moo.errors import GfidMooError


class DataError(GfidMooError, ValueError):
    """Input data that cannot be used, with a message naming what is wrong."""


class _Samples:
    """K samples of p joints: t_s (K,), q (K, p)."""

    @property
    def n_samples(self) -> int:
        return len(self.t_s)

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]


@dataclass(frozen=True)
class JointData(_Samples):
    """K samples of a p-joint robot.

    t_s [s] (K,), q [rad | m] (K, p), dq, ddq, tau [N m | N] (K, p).
    `source` names where the data came from, for error messages.
    `segment` (K,) ints, or None for one experiment: the experiment (file, or stretch of a file
    between gaps) each sample belongs to; t increases within one, and no filter or derivative
    ever runs across two (gfid_moo.data.preparation).
    `experiment` (K,) ints, or None for one: the file each sample comes from.
    `torque_measured` (p,) bools, or None for all: False where a joint's torque column holds no
    measurement; such a joint is left out of every fit and error.
    `weight` (K, p) in [0, 1], or None for all 1: each equation's weight in every fit (robust weights:
    a glitch or a transient gets 0).
    """

    t_s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    source: str = "<memory>"
    meta: dict = field(default_factory=dict, compare=False)
    segment: np.ndarray | None = field(default=None, compare=False)
    experiment: np.ndarray | None = field(default=None, compare=False)
    torque_measured: np.ndarray | None = field(default=None, compare=False)
    weight: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        k = len(self.t_s)
        if np.ndim(self.t_s) != 1:
            raise DataError(f"{self.source}: t_s must be 1-D, got shape {np.shape(self.t_s)}")
        p = np.shape(self.q)[1] if np.ndim(self.q) == 2 else None
        for name in ("q", "dq", "ddq", "tau"):
            shape = np.shape(getattr(self, name))
            if len(shape) != 2 or shape[0] != k or shape[1] != p:
                raise DataError(
                    f"{self.source}: {name} must have shape ({k}, p) like q {np.shape(self.q)}, got {shape}"
                )
        for name in ("t_s", "q", "dq", "ddq", "tau"):
            values = getattr(self, name)
            bad = ~np.isfinite(values)
            if bad.any():
                row = int(np.argwhere(bad)[0][0])
                raise DataError(f"{self.source}: {name} has a non-finite value (NaN or inf) at row {row}")
        for name in ("segment", "experiment"):
            if getattr(self, name) is not None and np.shape(getattr(self, name)) != (k,):
                raise DataError(f"{self.source}: {name} must have shape ({k},), got {np.shape(getattr(self, name))}")
        if self.torque_measured is not None:
            measured = np.asarray(self.torque_measured, dtype=bool)
            if measured.shape != (p,):
                raise DataError(f"{self.source}: torque_measured must have shape ({p},), got {measured.shape}")
            object.__setattr__(self, "torque_measured", None if measured.all() else measured)
        if self.weight is not None:
            weight = np.asarray(self.weight, dtype=float)
            if weight.shape != (k, p) or not (np.isfinite(weight).all() and (weight >= 0).all() and (weight <= 1).all()):
                raise DataError(f"{self.source}: weight must be ({k}, {p}) numbers in [0, 1]")
            object.__setattr__(self, "weight", weight)

    @property
    def n_segments(self) -> int:
        return 1 if self.segment is None else len(np.unique(self.segment))

    @property
    def measured(self) -> np.ndarray:
        """(p,) True for every joint whose torque is measured."""
        return np.ones(self.n_joints, bool) if self.torque_measured is None else self.torque_measured.copy()

    def with_weight(self, weight) -> "JointData":
        """These data with every equation weighted by weight (K, p) in [0, 1] (None: all 1)."""
        return replace(self, weight=None if weight is None else np.asarray(weight, dtype=float))

    def with_measured(self, measured) -> "JointData":
        """These data with `measured` (p,) saying which torque columns hold a measurement."""
        return replace(self, torque_measured=np.asarray(measured, dtype=bool))

    def subset(self, rows) -> "JointData":
        """The samples at `rows` (indices, a boolean mask or a slice), in that order."""
        rows = rows if isinstance(rows, slice) else np.asarray(rows)
        return JointData(
            self.t_s[rows], self.q[rows], self.dq[rows], self.ddq[rows], self.tau[rows],
            source=f"{self.source}[subset]", meta=dict(self.meta),
            segment=None if self.segment is None else self.segment[rows],
            experiment=None if self.experiment is None else self.experiment[rows],
            torque_measured=self.torque_measured,
            weight=None if self.weight is None else self.weight[rows],
        )


@dataclass(frozen=True)
class RawLog(_Samples):
    """A log as a logger writes it: t_s [s] (K,), q, dq, tau (K, p), unfiltered, no accelerations;
    t may be jittered and rows may repeat (gfid_moo.data.simulation.simulate_log)."""

    t_s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    source: str = "<memory>"
    meta: dict = field(default_factory=dict, compare=False)

