"""Raw logs to uniformly sampled segments: stale rows, resampling, gaps, zero-phase low-pass, decimation.

A log as a real logger writes it has repeated (stale) rows, jittered timestamps and gaps. The steps,
in this order, each a setting of `LogOptions` (all off by default: the file must then be uniformly
sampled, as before):

1. drop_stale: a row equal to the previous one in every column, or in every column but t, is dropped
   (counted in meta["stale_rows_dropped"]).
2. resample: the log is cut at every step longer than max_gap_steps median steps (a gap), and each
   stretch is interpolated ("linear": np.interp; "cubic": scipy's not-a-knot CubicSpline) onto the
   grid t = t0 + k dt (dt = resample_s, or the median step rounded to 1 us; t0 the instant k dt nearest
   the file's first time, so that every stretch of a file shares one grid, t = k dt for a log from 0,
   and epoch times lose no precision: the arithmetic is in t - t0). Its size is bounded before it is
   allocated (gfid_moo.data.budget). Error on a simulated log (benchmarks/bench_resampling.py: UR5, PID at 1 kHz,
   logged at 1 kHz with uniform jitter of +-0.4 ms, noise-free, 20,000 samples), relative RMS against
   the same run logged without jitter, worst joint: linear 9e-7 (q), 6e-6 (dq), 3e-6 (tau); cubic 2e-9,
   3e-6, 1e-6; after the 15 Hz low-pass below ddq 8e-6 (linear), 5e-6 (cubic).
   With resampling off a non-uniform step is refused as before (naming the row), a gap too.
3. A test window (seconds of the file's t) is cut out here, before any filter, so that no filtered
   sample of the training part has seen the test part; the training part then has a gap there.
4. lowpass_hz > 0: Butterworth of lowpass_order, applied forward and backward (scipy's sosfiltfilt:
   zero phase, squared magnitude) alike to q, dq and tau; ddq by central differences of the filtered
   dq (np.gradient, second order, one-sided at the ends). lowpass_hz = 0: the Savitzky-Golay filter
   and derivative of gfid_moo.data.derivatives.
5. period_s > 0: every (period_s / dt)-th sample of each filtered stretch (a whole multiple of dt, the
   grid's step when resampled; without lowpass_hz the Savitzky-Golay window is the only anti-aliasing filter).

Every filter and derivative runs within one segment: never across a gap nor from one file into the next.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields

import numpy as np

from gfid_moo.data.joint_data import DataError

RESAMPLE_METHODS = ("off", "linear", "cubic")
COLUMN_KEYS = ("t", "q", "dq", "ddq", "tau")  # what a column map may name; joint columns by the placeholder {i}
JOINT_PLACEHOLDER = "{i}"
SIGNALS = ("q", "dq", "tau")
UNIFORM_RTOL = 1e-3  # a step within this of the median is uniform
MULTIPLE_RTOL = 1e-6  # period_s / dt within this of a whole number
GRID_ROUNDING_S = 1e-6
EDGE_DECAY = 1e-3  # a filter's edge effect counts until its impulse response is below this of its peak
EDGE_HORIZON = 100_000  # samples of impulse response looked at
GRID_STEP_RTOL = 1e-9  # a resampled segment's median step off its grid's step by more: stored times are rounded
# float64 values per resampled sample, GRID_FLOATS + GRID_FLOATS_JOINT p: t, row, the signals, interpolation,
# filters and the joint data (tracemalloc: 26 with 2 joints), about 1.5 times that
GRID_FLOATS, GRID_FLOATS_JOINT = 8, 16


@dataclass(frozen=True)
class LogOptions:
    """How a log becomes joint data (the module's steps 1-5); every default leaves a uniform file as it is.

    test_window: [start, stop) in seconds of each file's t; test_fraction: [start, stop) as fractions of
    each file's duration. Either one cuts the test part out of the log (read_experiments)."""

    drop_stale: bool = False
    resample: str = "off"
    resample_s: float = 0.0  # 0: the median step of each file
    max_gap_steps: float = 5.0  # a step longer than this many median steps is a gap
    lowpass_hz: float = 0.0  # 0: Savitzky-Golay
    lowpass_order: int = 4
    period_s: float = 0.0  # 0: keep the step
    test_window: tuple[float, float] | None = None
    test_fraction: tuple[float, float] | None = None
    columns: tuple[tuple[str, str], ...] | None = None  # (key, the file's column name) of COLUMN_KEYS
    time_scale: float = 1.0  # seconds per unit of the file's t column
    trim_edges: bool = True  # leave out the samples at a segment's ends that the filter cannot estimate

    def __post_init__(self):
        def fail(message):  # messages start with the setting's name (data.NAME in a problem file)
            raise DataError(message)

        if self.columns is not None:
            object.__setattr__(self, "columns", column_map(self.columns))
        if isinstance(self.time_scale, bool) or not (isinstance(self.time_scale, (int, float))
                                                     and math.isfinite(self.time_scale) and self.time_scale > 0):
            fail(f"time_scale must be a finite number > 0 (seconds per unit of t), got {self.time_scale!r}")

        if self.resample not in RESAMPLE_METHODS:
            fail(f"resample must be one of {RESAMPLE_METHODS}, got {self.resample!r}")
        for name in ("resample_s", "lowpass_hz", "period_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                fail(f"{name} must be a finite number >= 0 (0: off), got {value!r}")
        if not (isinstance(self.max_gap_steps, (int, float)) and self.max_gap_steps > 1
                and math.isfinite(self.max_gap_steps)):
            fail(f"max_gap_steps must be a finite number > 1, got {self.max_gap_steps!r}")
        if isinstance(self.lowpass_order, bool) or not isinstance(self.lowpass_order, int) \
                or not 1 <= self.lowpass_order <= 10:
            fail(f"lowpass_order must be an integer in [1, 10], got {self.lowpass_order!r}")
        for name, low, high in (("test_window", -math.inf, math.inf), ("test_fraction", 0.0, 1.0)):
            value = getattr(self, name)
            if value is None:
                continue
            ok = (isinstance(value, (tuple, list)) and len(value) == 2
                  and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
                  and low <= value[0] < value[1] <= high)
            if not ok:
                bounds = "" if name == "test_window" else " within [0, 1]"
                fail(f"{name} must be [start, stop] with start < stop{bounds}, got {value!r}")
            object.__setattr__(self, name, (float(value[0]), float(value[1])))
        if self.test_window is not None and self.test_fraction is not None:
            fail("test_window and test_fraction: give one, not both")

    def column_name(self, key: str) -> str:
        """The file's name for column `key` (COLUMN_KEYS; joint columns with the placeholder {i})."""
        mapped = dict(self.columns or ())
        return mapped.get(key, key if key == "t" else key + JOINT_PLACEHOLDER)

    @property
    def has_test_part(self) -> bool:
        return self.test_window is not None or self.test_fraction is not None

    def changed(self) -> list[str]:
        """Names of the settings that differ from their defaults."""
        return [f.name for f in fields(self) if getattr(self, f.name) != f.default]


def column_map(value) -> tuple[tuple[str, str], ...]:
    """A column map ({key: name} or "key=name,key=name") as sorted (key, name) pairs, checked: keys of
    COLUMN_KEYS, joint columns with the placeholder {i} (the joint number, 1..p), t without one."""
    if isinstance(value, str):
        pairs = []
        for item in (part.strip() for part in value.split(",")):
            key, sep, name = item.partition("=")
            if not sep or not key.strip() or not name.strip():
                raise DataError(f"columns: {item!r} is not KEY=NAME (e.g. t=Time,q=Position{{i}})")
            pairs.append((key.strip(), name.strip()))
    elif isinstance(value, dict):
        pairs = list(value.items())
    else:
        pairs = [tuple(pair) for pair in value]
    seen = set()
    for key, name in pairs:
        if key not in COLUMN_KEYS:
            raise DataError(f"columns: unknown key {key!r} (known: {', '.join(COLUMN_KEYS)})")
        if key in seen:
            raise DataError(f"columns: {key!r} is given twice")
        seen.add(key)
        if not isinstance(name, str) or not name:
            raise DataError(f"columns.{key} must be a column name, got {name!r}")
        placeholders = re.findall(r"\{[^}]*\}", name)
        wanted = [] if key == "t" else [JOINT_PLACEHOLDER]
        if placeholders != wanted:
            unknown = [p for p in placeholders if p != JOINT_PLACEHOLDER]
            what = (f"unknown placeholder {unknown[0]} (the joint number is {JOINT_PLACEHOLDER})" if unknown
                    else "t names one column, without a placeholder" if key == "t"
                    else f"needs the placeholder {JOINT_PLACEHOLDER} exactly once (the joint number)")
            raise DataError(f"columns.{key} = {name!r}: {what}")
    return tuple(sorted(pairs))


@dataclass(frozen=True, eq=False)
class Segment:
    """A stretch of one file without a gap: t (K,) increasing, signals q, dq, tau [, ddq] (K, p);
    `row` (K,) the file rows the samples come from (the row before, for resampled samples); step_s the
    grid's step of a resampled segment (0: not on a grid; its median step is used)."""

    t: np.ndarray
    signals: dict
    row: np.ndarray
    step_s: float = 0.0

    @property
    def n(self) -> int:
        return len(self.t)

    def take(self, keep) -> "Segment":
        return Segment(self.t[keep], {k: v[keep] for k, v in self.signals.items()}, self.row[keep], self.step_s)


def stale_rows(t: np.ndarray, signals: dict) -> np.ndarray:
    """(K,) True where a row repeats the previous row exactly in every signal column (t may differ)."""
    stale = np.zeros(len(t), dtype=bool)
    if len(t) > 1:
        stale[1:] = np.all(np.column_stack([v[1:] == v[:-1] for v in signals.values()]), axis=1)
    return stale


def median_step(t: np.ndarray) -> float:
    return float(np.median(np.diff(t)))


def segment_step(segment: Segment) -> float:
    """The step of a uniform segment: its median step, or a resampled segment's grid step where the median
    is off it by more than GRID_STEP_RTOL (times far from 0, e.g. epoch seconds, are stored to 2.4e-7 s)."""
    dt = median_step(segment.t) if segment.n > 1 else math.nan
    if segment.step_s and not abs(dt - segment.step_s) <= GRID_STEP_RTOL * segment.step_s:
        return segment.step_s
    return dt


def grid_step(median_s: float) -> float:
    """The resampling step for a median step: rounded to whole microseconds (a jittered 1 kHz log's median
    step is 1 ms +- a few us), unless shorter than 10 us."""
    return round(median_s / GRID_ROUNDING_S) * GRID_ROUNDING_S if median_s >= 10 * GRID_ROUNDING_S else median_s


def check_uniform(t: np.ndarray, rows: np.ndarray, source: str, max_gap_steps: float) -> None:
    """Refuses a non-uniform step (the row and both times named); a gap is named as one."""
    steps = np.diff(t)
    dt = np.median(steps)
    off = np.abs(steps - dt) > UNIFORM_RTOL * dt
    if not off.any():
        return
    i = int(np.flatnonzero(off)[0])
    row = int(rows[i + 1])
    if steps[i] > max_gap_steps * dt:
        raise DataError(
            f"{source}: column 't' row {row}: a gap of {steps[i]:.6g} s ({steps[i] / dt:.3g} median steps of "
            f"{dt:.6g} s) from t = {t[i]:.6g} s; with resampling on (resample = 'linear') the log is split there")
    raise DataError(
        f"{source}: column 't' row {row}: non-uniform sampling (step {steps[i]:.6g} s, median {dt:.6g} s); "
        "accelerations can only be estimated from uniformly sampled data (or give ddq1..ddqp, or resample)")


def split_at_gaps(segment: Segment, max_gap_steps: float) -> tuple[list[Segment], list[int]]:
    """Segments between steps longer than max_gap_steps median steps, and the rows that start after a gap."""
    steps = np.diff(segment.t)
    gaps = np.flatnonzero(steps > max_gap_steps * np.median(steps)) + 1
    bounds = np.concatenate([[0], gaps, [segment.n]])
    parts = [segment.take(slice(a, b)) for a, b in zip(bounds[:-1], bounds[1:])]
    return parts, [int(segment.row[g]) for g in gaps]


def grid_anchor(t_first: float, dt_s: float) -> float:
    """t0 of the grid t0 + k dt_s of a file whose first time is t_first: the instant k dt_s nearest it."""
    return round(t_first / dt_s) * dt_s


def grid_range(t: np.ndarray, dt_s: float, t0: float = 0.0) -> tuple[int, int]:
    """First and last k of the grid t0 + k dt_s within [t[0], t[-1]], up to the rounding of the stored times
    (last < first: none)."""
    tol = max(1e-9, 4 * float(np.spacing(max(abs(t[0]), abs(t[-1])))) / dt_s)  # in steps; coarser at epoch times
    return math.ceil((t[0] - t0) / dt_s - tol), math.floor((t[-1] - t0) / dt_s + tol)


def resample(segment: Segment, dt_s: float, method: str, t0: float = 0.0) -> Segment:
    """The segment interpolated onto t = t0 + k dt_s (k whole) within [t_first, t_last] (module step 2),
    computed in t - t0 (times near an epoch of 1.7e9 s keep their precision)."""
    t = segment.t - t0
    first, last = grid_range(segment.t, dt_s, t0)
    grid = np.arange(first, last + 1) * dt_s
    grid = np.clip(grid, t[0], t[-1])  # rounding at the ends: never extrapolate
    if len(grid) == 0:
        return Segment(grid + t0, {k: v[:0] for k, v in segment.signals.items()}, segment.row[:0], dt_s)
    from scipy.interpolate import CubicSpline  # scipy's submodules load when used: the CLI starts faster

    if method == "linear" or len(t) < 4:
        signals = {k: np.column_stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])])
                   for k, v in segment.signals.items()}
    else:
        signals = {k: CubicSpline(t, v, axis=0)(grid) for k, v in segment.signals.items()}
    before = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
    return Segment(t0 + grid, signals, segment.row[before], dt_s)


def butterworth(cutoff_hz: float, order: int, dt_s: float, source: str):
    """Second-order sections of the Butterworth low-pass; refuses a cutoff at or above Nyquist."""
    from scipy.signal import butter

    nyquist = 0.5 / dt_s
    if not cutoff_hz < nyquist:
        raise DataError(f"{source}: lowpass_hz = {cutoff_hz:g} Hz is not below the Nyquist frequency "
                        f"{nyquist:.6g} Hz of the step {dt_s:.6g} s")
    return butter(order, cutoff_hz, fs=1.0 / dt_s, output="sos")


def lowpass(x: np.ndarray, sos) -> np.ndarray:
    """Zero-phase Butterworth low-pass of each column (forward and backward, scipy's sosfiltfilt)."""
    from scipy.signal import sosfiltfilt

    return sosfiltfilt(sos, x, axis=0)


def min_lowpass_samples(sos) -> int:
    """Fewest samples sosfiltfilt filters with its default padding."""
    zeros = min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())
    return 3 * (2 * len(sos) + 1 - int(zeros)) + 1


def decimation_ratio(dt_s: float, period_s: float, source: str) -> int:
    """period_s / dt_s, refused unless a whole number >= 1."""
    ratio = period_s / dt_s
    r = int(round(ratio))
    if ratio < 1 - MULTIPLE_RTOL:
        raise DataError(f"{source}: period_s = {period_s:g} s is shorter than the step {dt_s:.6g} s")
    if abs(ratio - r) > MULTIPLE_RTOL * ratio:
        raise DataError(f"{source}: period_s = {period_s:g} s is not a whole multiple of the step {dt_s:.6g} s "
                        f"(ratio {ratio:.6g}); choose a multiple, or resample_s")
    return r


def edge_samples(sos) -> int:
    """Samples at each end of a segment that the filter cannot estimate: for the Butterworth (`sos`), until
    its impulse response has decayed below EDGE_DECAY of its peak; for Savitzky-Golay, half its window."""
    from gfid_moo.data.derivatives import DEFAULT_WINDOW

    if sos is None:
        return DEFAULT_WINDOW // 2
    from scipy.signal import sosfilt

    impulse = np.zeros(EDGE_HORIZON)
    impulse[0] = 1.0
    response = np.abs(sosfilt(sos, impulse))
    return int(np.flatnonzero(response > EDGE_DECAY * response.max())[-1]) + 1


def filter_segment(segment: Segment, dt_s: float, sos, ratio: int, trim: int = 0) -> Segment:
    """Low-pass q, dq, tau alike and estimate ddq within one uniform segment (Butterworth when `sos`,
    else Savitzky-Golay), leave out `trim` samples at each end, then keep every ratio-th sample (steps 4, 5)."""
    from gfid_moo.data.derivatives import filter_and_differentiate

    q, dq, tau = (segment.signals[k] for k in SIGNALS)
    if sos is not None:
        out = {k: lowpass(v, sos) for k, v in zip(SIGNALS, (q, dq, tau))}
        out["ddq"] = np.gradient(out["dq"], dt_s, axis=0, edge_order=2)
    else:
        out = filter_and_differentiate(segment.t, q, dq, tau, dt_s=dt_s)
    filtered = Segment(segment.t, out, segment.row)
    if trim:
        filtered = filtered.take(slice(trim, max(segment.n - trim, trim)))
    return filtered if ratio == 1 else filtered.take(slice(None, None, ratio))


def window_of(t: np.ndarray, options: LogOptions) -> tuple[float, float] | None:
    """The test window [start, stop) in seconds of a file whose times are t."""
    if options.test_window is not None:
        return options.test_window
    if options.test_fraction is not None:
        span = t[-1] - t[0]
        start, stop = options.test_fraction
        return t[0] + start * span, math.inf if stop >= 1 else t[0] + stop * span  # stop = 1: the end included
    return None


def cut_window(segments: list[Segment], window) -> tuple[list[Segment], list[Segment]]:
    """(training, test): the samples with start <= t < stop go to test, the rest (split there) to training."""
    training, test = [], []
    for segment in segments:
        inside = (segment.t >= window[0]) & (segment.t < window[1])
        change = np.flatnonzero(np.diff(inside.astype(np.int8))) + 1
        bounds = np.concatenate([[0], change, [segment.n]])
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b > a:
                (test if inside[a] else training).append(segment.take(slice(a, b)))
    return training, test
