"""Persistently exciting joint paths: finite Fourier series per joint (section 4).

Each joint follows (Swevers, Ganseman, De Schutter, Van Brussel 1997)

    q_j(t) = c_j + sum_{l=1}^{L} a_jl sin(l w t) + b_jl cos(l w t),   w = 2 pi / period_s

with analytic dq and ddq. Random coefficients are drawn from an explicit
numpy Generator with standard deviation ~ l^-spectrum_exponent; the default
exponent 1 gives a velocity spectrum that is flat up to max_frequency_hz, so
the position wanders over the whole joint range (slow harmonics) while the
fast harmonics keep every acceleration excited. The series is then scaled per
joint to stay within [q_lower, q_upper] less a margin and below dq_max.

With the fundamental period equal to the record length the path never
repeats within the record and has L = max_frequency_hz * period_s harmonics,
which makes it persistently exciting over the whole record.

`parity` restricts a joint to the even or the odd harmonics (frequency
multiplexing): any function of even-harmonic signals (e.g. cos q2 ddq1) has
period T/2, i.e. even harmonics only, so over a whole period it is orthogonal
to every signal with odd harmonics only (e.g. ddq4 or dq1 dq4, odd x even).
For the SCARA (q1, q2 even; q3, q4 odd) the cos q2 and Coriolis terms that the
paper's constant structure cannot express then do not leak into D14, D24,
D114, D214 (Table 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfid_moo.errors import UsageError

DEFAULT_MAX_FREQUENCY_HZ = 1.0
DEFAULT_SPECTRUM_EXPONENT = 1.0
DEFAULT_MARGIN = 0.05
GRID_POINTS_PER_CYCLE = 32  # of the highest harmonic, when locating the extremes for scaling
EVALUATE_CHUNK = 4096
PARITY_KEEPS = {
    "all": lambda l: np.ones(len(l), dtype=bool),
    "even": lambda l: l % 2 == 0,
    "odd": lambda l: l % 2 == 1,
}


@dataclass(frozen=True, eq=False)
class FourierPath:
    """q_j(t) = offset_j + sum_l sin_coef[j, l-1] sin(l w t) + cos_coef[j, l-1] cos(l w t) [rad | m]."""

    period_s: float
    offset: np.ndarray
    sin_coef: np.ndarray
    cos_coef: np.ndarray

    def __post_init__(self):
        offset = np.array(self.offset, dtype=float).reshape(-1)
        sin_coef = np.array(self.sin_coef, dtype=float)
        cos_coef = np.array(self.cos_coef, dtype=float)
        if not (np.isfinite(self.period_s) and self.period_s > 0):
            raise UsageError(f"period_s must be a positive number, got {self.period_s!r}")
        if sin_coef.ndim != 2 or sin_coef.shape != cos_coef.shape or sin_coef.shape[0] != len(offset):
            raise UsageError(
                f"sin_coef and cos_coef must both have shape (p, L) with p = len(offset) = {len(offset)}, "
                f"got {sin_coef.shape} and {cos_coef.shape}"
            )
        for name, value in (("offset", offset), ("sin_coef", sin_coef), ("cos_coef", cos_coef)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n_joints(self) -> int:
        return len(self.offset)

    @property
    def n_harmonics(self) -> int:
        return self.sin_coef.shape[1]

    @property
    def fundamental_rad_s(self) -> float:
        return 2.0 * np.pi / self.period_s

    def evaluate(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq, each (K, p), at arbitrary times t_s (K,) [s], by direct summation."""
        t_s = np.asarray(t_s, dtype=float).reshape(-1)
        w = self.fundamental_rad_s
        lw = w * np.arange(1, self.n_harmonics + 1)
        out = [np.empty((len(t_s), self.n_joints)) for _ in range(3)]
        a, b = self.sin_coef.T, self.cos_coef.T
        for start in range(0, len(t_s), EVALUATE_CHUNK):
            phase = np.outer(t_s[start:start + EVALUATE_CHUNK], lw)
            s, c = np.sin(phase), np.cos(phase)
            rows = slice(start, start + len(phase))
            out[0][rows] = self.offset + s @ a + c @ b
            out[1][rows] = c @ (lw[:, None] * a) - s @ (lw[:, None] * b)
            out[2][rows] = -(s @ (lw[:, None] ** 2 * a) + c @ (lw[:, None] ** 2 * b))
        return out[0], out[1], out[2]

    def sample(self, n_samples: int, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """t_s, q, dq, ddq on the uniform grid t = k dt_s, k = 0..n_samples-1.

        When the grid spans a whole number of periods the series is summed by an
        inverse real FFT (exact up to rounding, O(K log K)); otherwise directly.
        """
        n_samples = int(n_samples)
        t_s = np.arange(n_samples) * float(dt_s)
        periods = n_samples * dt_s / self.period_s
        m = int(round(periods))
        if m >= 1 and abs(periods - m) < 1e-9 * max(periods, 1.0) and n_samples > 2 * m * self.n_harmonics:
            return (t_s,) + self._sample_fft(n_samples, m)
        return (t_s,) + self.evaluate(t_s)

    def _sample_fft(self, n: int, m: int):
        l = np.arange(1, self.n_harmonics + 1)
        w = l * self.fundamental_rad_s
        bins = m * l
        # cos term b and sin term a of harmonic l sit in bin m l as (n / 2) (b - i a)
        base = 0.5 * n * (self.cos_coef - 1j * self.sin_coef)
        out = []
        for order in range(3):
            spectrum = np.zeros((self.n_joints, n // 2 + 1), dtype=complex)
            spectrum[:, bins] = base * (1j * w) ** order
            values = np.fft.irfft(spectrum, n, axis=1).T
            out.append(values + self.offset if order == 0 else values)
        return tuple(np.ascontiguousarray(v) for v in out)


def _check_limits(q_lower, q_upper, dq_max):
    q_lower, q_upper, dq_max = (np.array(v, dtype=float).reshape(-1) for v in (q_lower, q_upper, dq_max))
    if not (q_lower.shape == q_upper.shape == dq_max.shape):
        raise UsageError(
            f"q_lower, q_upper and dq_max must have the same shape (p,), got {q_lower.shape}, "
            f"{q_upper.shape}, {dq_max.shape}"
        )
    if np.any(~np.isfinite(q_lower)) or np.any(~np.isfinite(q_upper)) or np.any(q_upper <= q_lower):
        raise UsageError(f"need finite q_lower < q_upper, got {q_lower} and {q_upper}")
    if np.any(~(dq_max > 0)) or np.any(~np.isfinite(dq_max)):
        raise UsageError(f"dq_max must be finite and > 0, got {dq_max}")
    return q_lower, q_upper, dq_max


def random_fourier_path(
    q_lower, q_upper, dq_max, period_s: float, rng: np.random.Generator, *,
    max_frequency_hz: float = DEFAULT_MAX_FREQUENCY_HZ, spectrum_exponent: float = DEFAULT_SPECTRUM_EXPONENT,
    margin: float = DEFAULT_MARGIN, parity=None,
) -> FourierPath:
    """A random Fourier path within [q_lower + m, q_upper - m] (m = margin * range) and |dq| <= (1 - margin) dq_max.

    Harmonics l = 1..L with L = max(1, floor(max_frequency_hz * period_s)); coefficients
    ~ N(0, 1) * l^-spectrum_exponent from `rng`, then one scale factor per joint, the largest
    that keeps both the range and the speed limit. `parity` (p,) of "all" | "even" | "odd"
    keeps only those harmonics of each joint (None: all).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    q_lower, q_upper, dq_max = _check_limits(q_lower, q_upper, dq_max)
    if not (np.isfinite(period_s) and period_s > 0):
        raise UsageError(f"period_s must be > 0, got {period_s!r}")
    if not (max_frequency_hz > 0):
        raise UsageError(f"max_frequency_hz must be > 0, got {max_frequency_hz!r}")
    if not (0 <= margin < 0.5):
        raise UsageError(f"margin must be in [0, 0.5), got {margin!r}")
    p = len(q_lower)
    parity = ("all",) * p if parity is None else tuple(parity)
    if len(parity) != p or any(v not in PARITY_KEEPS for v in parity):
        raise UsageError(f"parity must give one of {tuple(PARITY_KEEPS)} for each of the {p} joints, got {parity!r}")
    n_harmonics = max(2 if "even" in parity else 1, int(np.floor(max_frequency_hz * period_s + 1e-9)))
    l = np.arange(1, n_harmonics + 1)
    weight = l.astype(float) ** -float(spectrum_exponent)
    keep = np.array([PARITY_KEEPS[v](l) for v in parity])
    sin_coef = rng.standard_normal((p, n_harmonics)) * weight * keep
    cos_coef = rng.standard_normal((p, n_harmonics)) * weight * keep
    unit = FourierPath(period_s, np.zeros(p), sin_coef, cos_coef)
    n_grid = max(1024, 2 * ((GRID_POINTS_PER_CYCLE * n_harmonics + 1) // 2))
    _, y, dy, _ = unit.sample(n_grid, period_s / n_grid)
    low, high = y.min(axis=0), y.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    scale = np.minimum((1 - 2 * margin) * (q_upper - q_lower) / span,
                       (1 - margin) * dq_max / np.maximum(np.abs(dy).max(axis=0), 1e-300))
    offset = 0.5 * (q_lower + q_upper) - scale * 0.5 * (low + high)
    return FourierPath(period_s, offset, sin_coef * scale[:, None], cos_coef * scale[:, None])


def excitation_path(robot, period_s: float, rng: np.random.Generator, **options) -> FourierPath:
    """A random Fourier path within `robot`'s q_lower, q_upper, dq_max and path_parity.

    options as random_fourier_path (an explicit `parity` overrides the robot's).
    """
    options.setdefault("parity", robot.path_parity)
    return random_fourier_path(robot.q_lower, robot.q_upper, robot.dq_max, period_s, rng, **options)
