"""Joint data files: CSV or Parquet with columns t, q1..qp, dq1..dqp, [ddq1..ddqp], tau1..taup, [segment]."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from gfid_moo.atomic import atomic_path
from gfid_moo.data.budget import check_memory
from gfid_moo.data.joint_data import DataError, JointData, RawLog
from gfid_moo.data.preparation import (
    GRID_FLOATS, GRID_FLOATS_JOINT, LogOptions, Segment, butterworth, check_uniform, cut_window, decimation_ratio,
    edge_samples, filter_segment, grid_anchor, grid_range, grid_step, median_step,
    min_lowpass_samples, resample, segment_step, split_at_gaps, stale_rows, window_of,
)

SUFFIXES = {".csv": "csv", ".csv.gz": "csv", ".parquet": "parquet", ".pq": "parquet"}
# Largest |q|, |dq|, |ddq|, |tau| accepted: far beyond any robot, small enough that squares and
# products in the regressor and the SVD stay finite.
MAX_ABS = 1e15


def _format(path: Path) -> str:
    name = path.name.lower()
    for suffix in sorted(SUFFIXES, key=len, reverse=True):
        if name.endswith(suffix):
            return SUFFIXES[suffix]
    raise DataError(f"{path}: unknown file type {path.suffix!r}; use .csv, .csv.gz or .parquet")


def check_data_suffix(path) -> Path:
    """`path` if it names a CSV or Parquet file; DataError naming it otherwise (check before the work)."""
    path = Path(path)
    _format(path)
    return path


def _read_table(path: Path) -> pd.DataFrame:
    kind = _format(path)
    if not path.exists():
        raise DataError(f"{path}: no such file")
    try:
        frame = pd.read_csv(path) if kind == "csv" else pd.read_parquet(path)
    except Exception as err:  # pandas/pyarrow raise many types for corrupt files
        raise DataError(f"{path}: cannot read as {kind}: {err}") from err
    if frame.empty:
        raise DataError(f"{path}: the file holds no samples")
    return frame


JOINT_PREFIXES = ("q", "dq", "ddq", "tau")


def _standard_columns(frame: pd.DataFrame, path: Path, options: LogOptions,
                      require_torque: bool) -> tuple[pd.DataFrame, int, int]:
    """(the frame with columns t, q1..qp, dq1..dqp, [ddq1..ddqp], [tau1..taup], [segment] as the column map
    names them, p, how many other columns it ignores)."""
    names = {str(c) for c in frame.columns}
    mapped = dict(options.columns or ())
    t_name = options.column_name("t")
    if t_name not in names:
        hint = "" if "t" in mapped else " (name the file's time column with a column map: columns t=NAME)"
        raise DataError(f"{path}: missing column {t_name!r}{hint}")
    counts = {}
    for prefix in JOINT_PREFIXES:
        before, _, after = options.column_name(prefix).partition("{i}")
        pattern = re.compile(re.escape(before) + r"([0-9]+)" + re.escape(after))
        counts[prefix] = {int(m.group(1)): c for c in frame.columns if (m := pattern.fullmatch(str(c)))}
    p = len(counts["q"])
    q_name = options.column_name("q")
    if p == 0:
        expected = "" if "q" in mapped else " (expected t, q1..qp, dq1..dqp, [ddq1..ddqp], tau1..taup, or a column map)"
        raise DataError(f"{path}: missing column {q_name.replace('{i}', '1')!r}{expected}")
    needed = ("q", "dq") + (("tau",) if require_torque or counts["tau"] else ()) + (("ddq",) if counts["ddq"] else ())
    for prefix in needed:
        numbers = sorted(counts[prefix])
        expected = list(range(1, p + 1))
        if numbers != expected:
            name = options.column_name(prefix)
            missing = [name.replace("{i}", str(i)) for i in expected if i not in numbers]
            extra = [name.replace("{i}", str(i)) for i in numbers if i not in expected]
            q_range = f"{q_name.replace('{i}', '1')}..{q_name.replace('{i}', str(p))}"
            what = f"missing column {missing[0]!r}" if missing else f"column {extra[0]!r} beyond {q_range}"
            raise DataError(f"{path}: {what}: the {q_name.replace('{i}', '')} columns give {p} joints")
    rename = {t_name: "t"}
    for prefix in needed:
        rename.update({counts[prefix][i]: f"{prefix}{i}" for i in range(1, p + 1)})
    keep = list(rename) + (["segment"] if "segment" in names and "segment" not in rename else [])
    ignored = len(frame.columns) - len(keep)
    return frame[keep].rename(columns=rename), p, ignored


def _numeric_column(frame: pd.DataFrame, column: str, path: Path) -> np.ndarray:
    series = frame[column]
    kind = series.dtype
    if pd.api.types.is_bool_dtype(kind):
        raise DataError(f"{path}: column {column!r} holds booleans ({kind}), not numbers")
    if pd.api.types.is_datetime64_any_dtype(kind) or pd.api.types.is_timedelta64_dtype(kind):
        raise DataError(f"{path}: column {column!r} holds {kind} values; give numbers (t in seconds)")
    if kind == object:
        flags = series.map(lambda v: isinstance(v, (bool, np.bool_))).to_numpy(dtype=bool)
        if flags.any():
            row = int(np.flatnonzero(flags)[0])
            raise DataError(f"{path}: column {column!r} row {row}: '{series.iloc[row]}' is a boolean, not a number")
    values = pd.to_numeric(series, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise DataError(f"{path}: column {column!r} row {row}: '{series.iloc[row]}' is not a finite number")
    if column != "t":
        large = np.abs(values) > MAX_ABS
        if large.any():
            row = int(np.flatnonzero(large)[0])
            raise DataError(f"{path}: column {column!r} row {row}: {values[row]:.6g} is out of range "
                            f"(|value| > {MAX_ABS:.0e}; the products of eq. (1) would overflow)")
    return values


def _check_time(t_s: np.ndarray, path: Path, frame: pd.DataFrame | None = None,
                rows: np.ndarray | None = None) -> None:
    """Time must increase (uniform sampling, needed only to estimate accelerations: preparation.check_uniform)."""
    if len(t_s) < 2:
        return
    steps = np.diff(t_s)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        row = i if rows is None else int(rows[i])
        hint = ""
        if frame is not None and rows is None and frame.iloc[i].equals(frame.iloc[i - 1]):
            hint = f"; the row repeats row {row - 1} exactly (a stale row: drop_stale drops them)"
        raise DataError(f"{path}: column 't' row {row}: time does not increase ({t_s[i - 1]} -> {t_s[i]}){hint}")


def read_joint_data(path, n_joints: int | None = None, require_torque: bool = True,
                    options: LogOptions | None = None, measured_torque: bool = False) -> JointData:
    """Read and validate a joint data file; accelerations are estimated when absent.

    With require_torque=False a file without tau columns is accepted (e.g. a path to predict
    torques for): its tau is zeros and meta["torque"] is "absent". `options` prepare a raw log
    (gfid_moo.data.preparation; the default leaves a uniformly sampled file as it is); a test
    window needs read_experiments. measured_torque: refuse a file whose torque columns are all constant
    (to fit or test on).
    """
    options = LogOptions() if options is None else options
    if options.has_test_part:
        raise DataError(f"{path}: a test window or fraction splits the log: read it with read_experiments")
    training, _, meta = _file_segments(Path(path), n_joints, require_torque, options, measured_torque)
    return _joint_data(training, str(path), meta)


def read_experiments(paths, options: LogOptions | None = None, n_joints: int | None = None,
                     require_torque: bool = True) -> tuple[JointData, JointData | None]:
    """Several experiment files as one training set, and the test part of options.test_window /
    test_fraction (None without one): each file prepared apart, its segments kept apart
    (JointData.segment), so that no filter or derivative runs from one file into the next. A test
    window applies to every file, in its own t."""
    options = LogOptions() if options is None else options
    paths = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
    if not paths:
        raise DataError("no data file given")
    training, test, metas = [], [], []
    for number, path in enumerate(paths):
        part, held_out, meta = _file_segments(path, n_joints, require_torque, options, for_training=True)
        n_joints = part[0].signals["q"].shape[1] if part else held_out[0].signals["q"].shape[1]
        training += [(number, piece) for piece in part]
        test += [(number, piece) for piece in held_out]
        metas.append(meta)
    source = " + ".join(str(p) for p in paths)
    meta = metas[0] if len(metas) == 1 else {
        "files": [str(p) for p in paths], "file_meta": metas,
        "stale_rows_dropped": sum(m.get("stale_rows_dropped", 0) for m in metas),
        "notes": [n for m in metas for n in m.get("notes", [])]}
    if not training:
        raise DataError(f"{source}: the test part leaves no training samples")
    held = None
    if options.has_test_part:
        what = (f"test_window [{options.test_window[0]:g}, {options.test_window[1]:g}) s" if options.test_window
                else f"test_fraction [{options.test_fraction[0]:g}, {options.test_fraction[1]:g})")
        if not test:
            raise DataError(f"{source}: {what} holds no sample")
        held = _joint_data(test, f"{source} ({what})", {"files": [str(p) for p in paths], "test": what})
        meta = {**meta, "test": what}
    return _joint_data(training, source, meta), held


def _file_segments(path: Path, n_joints, require_torque: bool, options: LogOptions, for_training: bool = False):
    """(training segments, test segments, meta) of one file, prepared as `options` say."""
    frame, p, ignored = _standard_columns(_read_table(path), path, options, require_torque)
    has_torque = "tau1" in frame.columns
    has_ddq = "ddq1" in frame.columns
    if n_joints is not None and p != n_joints:
        raise DataError(f"{path}: the file has {p} joints, expected {n_joints}")
    t_s = _numeric_column(frame, "t", path) * options.time_scale
    labels = _segment_column(frame, path)
    if not options.drop_stale and labels is None:
        _check_time(t_s, path, frame=frame)
    signal = {
        prefix: np.column_stack([_numeric_column(frame, f"{prefix}{i}", path) for i in range(1, p + 1)])
        for prefix in ("q", "dq") + (("tau",) if has_torque else ()) + (("ddq",) if has_ddq else ())
    }
    meta = {"file": str(path)}
    notes = [f"{path}: {ignored} other column(s) ignored"] if ignored else []
    if has_torque and all(np.ptp(v) == 0 for v in signal["tau"].T):
        if for_training:
            raise DataError(f"{path}: every torque column is constant ({options.column_name('tau').replace('{i}', '1')}"
                            f" = {signal['tau'][0, 0]:g}, ...): the file holds no torque measurement to fit or "
                            "test on")
        meta["torque"] = "constant"
    rows = np.arange(len(t_s))
    if options.drop_stale:
        stale = stale_rows(t_s, signal)
        keep = ~stale
        t_s, rows = t_s[keep], rows[keep]
        signal = {k: v[keep] for k, v in signal.items()}
        labels = None if labels is None else labels[keep]
        meta["stale_rows_dropped"] = int(stale.sum())
        notes.append(f"{path}: {int(stale.sum())} stale rows dropped (repeating the previous row exactly)")
    if not has_torque:
        signal["tau"] = np.zeros_like(signal["q"])
        meta["torque"] = "absent"
    whole = Segment(t_s, signal, rows)
    if labels is None:
        pieces = [whole]
    else:
        change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
        bounds = np.concatenate([[0], change, [len(t_s)]])
        pieces = [whole.take(slice(a, b)) for a, b in zip(bounds[:-1], bounds[1:])]
    if options.drop_stale or labels is not None:
        for piece in pieces:
            _check_time(piece.t, path, rows=piece.row)
    if has_ddq:
        if any(n in options.changed() for n in ("resample", "lowpass_hz", "period_s")):
            notes.append(f"{path}: ddq given: used as it is (no resampling, low-pass or decimation)")
        training, test = _cut(pieces, options, t_s)
    else:
        training, test = _cut(_uniform(pieces, path, options, notes), options, t_s)
        training, test = _filtered(training, path, options, notes), _filtered(test, path, options, [])
        meta["accelerations"] = "estimated"
    if not training and not test:
        raise DataError(f"{path}: too few samples ({len(t_s)}) to estimate accelerations")
    if options.changed() or len(training) + len(test) > 1:
        meta["segments"] = [{"rows": [int(s.row[0]), int(s.row[-1])], "t_s": [float(s.t[0]), float(s.t[-1])],
                             "samples": s.n} for s in training]
    if notes:
        meta["notes"] = notes
    return training, test, meta


def _segment_column(frame: pd.DataFrame, path: Path) -> np.ndarray | None:
    """The optional 'segment' column (written for data of several experiments), as integers."""
    if "segment" not in frame.columns:
        return None
    values = _numeric_column(frame, "segment", path)
    bad = values != np.round(values)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise DataError(f"{path}: column 'segment' row {row}: {values[row]!r} is not an integer")
    return values.astype(np.int64)


def _uniform(pieces: list[Segment], path: Path, options: LogOptions, notes: list[str]) -> list[Segment]:
    """Uniformly sampled segments: checked (resampling off) or split at gaps and resampled."""
    if options.resample == "off":
        for piece in pieces:
            if piece.n > 1:
                check_uniform(piece.t, piece.row, str(path), options.max_gap_steps)
        return pieces
    dt_raw = median_step(np.concatenate([piece.t for piece in pieces])) if sum(p.n for p in pieces) > 1 else 0.0
    dt = options.resample_s if options.resample_s > 0 else grid_step(dt_raw)
    if not dt > 0:
        raise DataError(f"{path}: too few samples to resample")
    t0 = grid_anchor(pieces[0].t[0], dt)
    parts, gap_rows = [], []
    for piece in pieces:
        split, rows = split_at_gaps(piece, options.max_gap_steps) if piece.n > 2 else ([piece], [])
        gap_rows += rows
        parts += [part for part in split if part.n > 1]
    _check_grid_size(parts, dt, t0, path, options)
    out = [resample(part, dt, options.resample, t0) for part in parts]
    notes.append(f"{path}: resampled ({options.resample}) onto t = {f'{t0:.15g} + ' if t0 else ''}k * {dt:.6g} s"
                 + (f"; split at {len(gap_rows)} gap(s) longer than {options.max_gap_steps:g} median steps, "
                    f"at row(s) {', '.join(map(str, gap_rows[:10]))}{' ...' if len(gap_rows) > 10 else ''}"
                    if gap_rows else ""))
    return [piece for piece in out if piece.n > 0]


def _check_grid_size(parts: list[Segment], dt: float, t0: float, path: Path, options: LogOptions) -> None:
    """Refuses resampling grids beyond the memory budget, naming resample_s and max_gap_steps."""
    if not parts:
        return
    n = sum(max(last - first + 1, 0) for first, last in (grid_range(part.t, dt, t0) for part in parts))
    longest = max(float(np.diff(part.t).max()) for part in parts)
    check_memory(8 * n * (GRID_FLOATS + GRID_FLOATS_JOINT * parts[0].signals["q"].shape[1]),
                 f"{path}: resampling onto a grid of {n:.3g} samples of resample_s = {dt:.6g} s (its longest step, "
                 f"{longest:.6g} s, is no gap at max_gap_steps = {options.max_gap_steps:g})", DataError)


def _cut(pieces: list[Segment], options: LogOptions, t_s: np.ndarray):
    window = window_of(t_s, options) if len(t_s) else None
    return (pieces, []) if window is None else cut_window(pieces, window)


def _filtered(pieces: list[Segment], path: Path, options: LogOptions, notes: list[str]) -> list[Segment]:
    """Every segment low-passed, differentiated and decimated apart, without the samples at its ends the filter
    cannot estimate (trim_edges); segments too short to filter dropped."""
    out, short, edges = [], [], 0
    for piece in pieces:
        dt = segment_step(piece)
        sos, needed = None, 3
        if options.lowpass_hz > 0 and piece.n > 1:
            sos = butterworth(options.lowpass_hz, options.lowpass_order, dt, str(path))
            needed = min_lowpass_samples(sos)
        ratio = decimation_ratio(dt, options.period_s, str(path)) if options.period_s > 0 and piece.n > 1 else 1
        if options.lowpass_hz > 0 and ratio > 1 and not options.lowpass_hz < 0.5 / (ratio * dt):
            raise DataError(f"{path}: lowpass_hz = {options.lowpass_hz:g} Hz is not below the Nyquist frequency "
                            f"{0.5 / (ratio * dt):.6g} Hz of period_s = {options.period_s:g} s: the decimated data "
                            "would alias")
        trim = -(-edge_samples(sos) // ratio) * ratio if options.trim_edges else 0  # on the decimated grid
        if piece.n < max(needed, 2 * trim + ratio):
            short.append(piece)
            continue
        filtered = filter_segment(piece, dt, sos, ratio, trim)
        edges += len(range(0, piece.n, ratio)) - filtered.n
        out.append(filtered)
    if edges:
        notes.append(f"{path}: {edges} samples at the ends of {len(out)} segment(s) left out (the filter's edges)")
    if short and (out or len(pieces) > 1):
        notes.append(f"{path}: {len(short)} segment(s) too short to filter dropped (from row(s) "
                     f"{', '.join(str(int(p.row[0])) for p in short[:10])})")
    elif short:
        raise DataError(f"{path}: too few samples ({short[0].n}) to estimate accelerations")
    if options.lowpass_hz > 0 and out:
        notes.append(f"{path}: zero-phase Butterworth low-pass {options.lowpass_hz:g} Hz (order "
                     f"{options.lowpass_order}) on q, dq, tau; ddq by central differences")
    if options.period_s > 0 and out:
        notes.append(f"{path}: decimated to {options.period_s:g} s")
    return out


def _joint_data(segments: list, source: str, meta: dict) -> JointData:
    """The segments (or (file number, segment) pairs) end to end; their labels in JointData.segment when there
    are several, the file numbers in JointData.experiment when there are several files."""
    files = [f for f, _ in segments] if segments and isinstance(segments[0], tuple) else [0] * len(segments)
    segments = [s[1] if isinstance(s, tuple) else s for s in segments]
    cat = {k: np.concatenate([s.signals[k] for s in segments]) for k in ("q", "dq", "ddq", "tau")}
    labels = experiments = None
    counts = [s.n for s in segments]
    if len(segments) > 1:
        labels = np.repeat(np.arange(len(segments)), counts)
    if len(set(files)) > 1:
        experiments = np.repeat(np.asarray(files), counts)
    return JointData(np.concatenate([s.t for s in segments]), cat["q"], cat["dq"], cat["ddq"], cat["tau"],
                     source=source, meta=meta, segment=labels, experiment=experiments)


def joint_data_frame(data: JointData | RawLog) -> pd.DataFrame:
    """Columns t, q.., dq.., ddq.. (none for a RawLog), tau.., and 'segment' for several experiments."""
    columns = {"t": data.t_s}
    for prefix in ("q", "dq", "ddq", "tau"):
        values = getattr(data, prefix, None)
        if values is not None:
            columns.update({f"{prefix}{i + 1}": values[:, i] for i in range(data.n_joints)})
    if getattr(data, "segment", None) is not None:
        columns["segment"] = data.segment
    return pd.DataFrame(columns)


def write_table(frame: pd.DataFrame, path) -> Path:
    """Write CSV or Parquet atomically: a crash never leaves a half-written file."""
    path = Path(path)
    kind = _format(path)
    with atomic_path(path) as tmp:
        if kind == "csv":
            frame.to_csv(tmp, index=False, float_format="%.17g",
                         compression="gzip" if path.name.lower().endswith(".gz") else None)
        else:
            frame.to_parquet(tmp, index=False)
    return path


def write_joint_data(data: JointData | RawLog, path) -> Path:
    return write_table(joint_data_frame(data), path)
