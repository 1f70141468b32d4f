"""Is a model's mass matrix positive definite? Read off the model itself, FLS terms included:
column j of H(q) is tau(q, 0, e_j) - tau(q, 0, 0), at random states within the joint ranges."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gfid_moo.data.joint_data import JointData

DEFAULT_STATES = 300


class MassMatrixCheck(NamedTuple):
    states: int
    not_positive: int  # states with an eigenvalue <= 0
    min_eigenvalue: float  # the smallest over all states [kg m^2 | kg]

    @property
    def passed(self) -> bool:
        return self.not_positive == 0

    def as_dict(self) -> dict:
        return {"states": self.states, "not_positive_definite": self.not_positive,
                "min_eigenvalue": self.min_eigenvalue, "positive_definite": self.passed}


def mass_matrices(model, q: np.ndarray) -> np.ndarray:
    """(K, p, p) H(q) of `model` (anything with predict(JointData) -> tau (K, p)) at configurations q (K, p)."""
    k, p = q.shape
    rows = np.concatenate([np.zeros((k, p))[None], np.broadcast_to(np.eye(p)[:, None, :], (p, k, p))])  # (p + 1, K, p)
    q_all = np.tile(q, (p + 1, 1))
    ddq = rows.reshape(-1, p)
    data = JointData(np.arange(len(q_all), dtype=float), q_all, np.zeros_like(q_all), ddq, np.zeros_like(q_all),
                     source="mass matrix states")
    tau = model.predict(data).reshape(p + 1, k, p)
    h = np.moveaxis(tau[1:] - tau[0][None], 0, -1)  # (K, p_row, p_column)
    return 0.5 * (h + np.swapaxes(h, 1, 2))


def has_inertia(structure) -> bool:
    """Whether a structure models the mass matrix at all (inertia functions or a rigid-body backbone)."""
    return any(u.kind in ("inertia", "rigid_body") for u in structure.unknowns)


def check_mass_matrix(model, q_lower=None, q_upper=None, n_states: int = DEFAULT_STATES,
                      seed: int = 0) -> MassMatrixCheck:
    """The model's H(q) at n_states configurations drawn uniformly within [q_lower, q_upper] (Generator(seed));
    without ranges (a structure without inertia functions) the check of no state, passed."""
    if q_lower is None:
        return MassMatrixCheck(0, 0, float("nan"))
    rng = np.random.default_rng(seed)
    q = rng.uniform(np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float),
                    size=(n_states, len(q_lower)))
    eig = np.linalg.eigvalsh(mass_matrices(model, q))[:, 0]
    return MassMatrixCheck(n_states, int(np.sum(eig <= 0)), float(eig.min()))
