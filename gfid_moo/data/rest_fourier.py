"""Periodic excitation trajectories that start and end at rest: the finite Fourier series of experiment design.

Per joint j (Swevers et al. 1997, "Optimal robot excitation and identification")

    q_j(t) = c_j + sum_{l=1}^{L} a_jl / (l w) sin(l w t) - b_jl / (l w) cos(l w t),   w = 2 pi base_hz

so a_jl, b_jl are velocity amplitudes [rad/s | m/s]: dq_j = sum a_jl cos(l w t) + b_jl sin(l w t). Rest at
t = 0 and at every whole period (dq = ddq = 0) is the linear condition sum_l a_jl = 0 and sum_l l b_jl = 0;
`rest_projection` maps any coefficients onto it (the nearest point, so a search may move freely in a box).
A planned experiment is a whole number of periods, so it ends where it started, at rest.
The genes of one trajectory are, per joint, a_j1..a_jL, b_j1..b_jL, c_j (GENES_PER_JOINT(L) = 2 L + 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfid_moo.data.excitation import FourierPath


def genes_per_joint(n_harmonics: int) -> int:
    return 2 * int(n_harmonics) + 1


def split_genes(x: np.ndarray, n_joints: int, n_harmonics: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a, b (N, p, L) and c (N, p) of genes x (N, p (2 L + 1)), as stored (not projected)."""
    x = np.asarray(x, dtype=float).reshape(len(x), n_joints, genes_per_joint(n_harmonics))
    return x[:, :, :n_harmonics], x[:, :, n_harmonics:2 * n_harmonics], x[:, :, -1]


def join_genes(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The genes (N, p (2 L + 1)) of a, b (N, p, L) and c (N, p)."""
    return np.concatenate([a, b, c[:, :, None]], axis=2).reshape(len(a), -1)


def rest_projection(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest coefficients (..., L) with sum_l a_l = 0 and sum_l l b_l = 0: dq = ddq = 0 at t = 0."""
    l = np.arange(1, a.shape[-1] + 1, dtype=float)
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - (b @ l)[..., None] * l / (l @ l)
    return a, b


@dataclass(frozen=True, eq=False)
class FourierGrid:
    """The series' basis at times t_s (K,) for L harmonics of base_hz: synthesis of many trajectories at once."""

    base_hz: float
    n_harmonics: int
    t_s: np.ndarray

    @classmethod
    def one_period(cls, base_hz: float, n_harmonics: int, n_samples: int) -> "FourierGrid":
        """n_samples evenly spaced instants k T / n_samples of one period T = 1 / base_hz."""
        return cls(float(base_hz), int(n_harmonics), np.arange(int(n_samples)) / (float(base_hz) * int(n_samples)))

    @property
    def lw(self) -> np.ndarray:
        return 2 * np.pi * self.base_hz * np.arange(1, self.n_harmonics + 1)

    def synthesise(self, a, b, c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq (N, K, p) of projected coefficients a, b (N, p, L) and offsets c (N, p)."""
        phase = np.outer(self.t_s, self.lw)
        sin, cos = np.sin(phase), np.cos(phase)  # (K, L)
        lw = self.lw
        q = c[:, None, :] + np.einsum("kl,npl->nkp", sin, a / lw) - np.einsum("kl,npl->nkp", cos, b / lw)
        dq = np.einsum("kl,npl->nkp", cos, a) + np.einsum("kl,npl->nkp", sin, b)
        ddq = np.einsum("kl,npl->nkp", cos, b * lw) - np.einsum("kl,npl->nkp", sin, a * lw)
        return q, dq, ddq


def fourier_path(a, b, c, base_hz: float) -> FourierPath:
    """The FourierPath of one trajectory: a, b (p, L) velocity amplitudes (projected onto rest), c (p,)."""
    a, b = rest_projection(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    lw = 2 * np.pi * base_hz * np.arange(1, a.shape[-1] + 1)
    return FourierPath(1.0 / base_hz, np.asarray(c, dtype=float), a / lw, -b / lw)
