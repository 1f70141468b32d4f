"""Joint data files: CSV or Parquet with columns t, q1..qp, dq1..dqp, [ddq1..ddqp], tau1..taup."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from gfid_moo.atomic import atomic_path
from gfid_moo.data.derivatives import filter_and_differentiate
from gfid_moo.data.joint_data import DataError, JointData

SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
UNIFORM_RTOL = 1e-3
# Largest |q|, |dq|, |ddq|, |tau| accepted: far beyond any robot, small enough that squares and
# products in the regressor and the SVD stay finite.
MAX_ABS = 1e15


def _format(path: Path) -> str:
    try:
        return SUFFIXES[path.suffix.lower()]
    except KeyError:
        raise DataError(f"{path}: unknown file type {path.suffix!r}; use .csv or .parquet") from None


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


def _joint_count(frame: pd.DataFrame, path: Path, require_torque: bool = True) -> int:
    counts = {}
    for prefix in ("q", "dq", "ddq", "tau"):
        numbers = sorted(int(m.group(1)) for c in frame.columns if (m := re.fullmatch(rf"{prefix}(\d+)", str(c))))
        counts[prefix] = numbers
    p = len(counts["q"])
    if p == 0:
        raise DataError(f"{path}: missing column 'q1' (expected t, q1..qp, dq1..dqp, [ddq1..ddqp], tau1..taup)")
    needed = ("q", "dq") + (("tau",) if require_torque or counts["tau"] else ()) + (("ddq",) if counts["ddq"] else ())
    for prefix in needed:
        expected = list(range(1, p + 1))
        if counts[prefix] != expected:
            missing = [f"{prefix}{i}" for i in expected if i not in counts[prefix]]
            extra = [f"{prefix}{i}" for i in counts[prefix] if i not in expected]
            what = f"missing column {missing[0]!r}" if missing else f"column {extra[0]!r} beyond q1..q{p}"
            raise DataError(f"{path}: {what}: the q columns give {p} joints")
    return p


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


def _check_time(t_s: np.ndarray, path: Path, uniform: bool) -> None:
    """Time must increase; uniform sampling is needed only to estimate accelerations."""
    if len(t_s) < 2:
        return
    steps = np.diff(t_s)
    if (steps <= 0).any():
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DataError(f"{path}: column 't' row {row}: time does not increase ({t_s[row - 1]} -> {t_s[row]})")
    if not uniform:
        return
    dt = np.median(steps)
    off = np.abs(steps - dt) > UNIFORM_RTOL * dt
    if off.any():
        row = int(np.flatnonzero(off)[0]) + 1
        raise DataError(
            f"{path}: column 't' row {row}: non-uniform sampling (step {steps[row - 1]:.6g} s, median {dt:.6g} s); "
            "accelerations can only be estimated from uniformly sampled data (or give ddq1..ddqp)"
        )


def read_joint_data(path, n_joints: int | None = None, require_torque: bool = True) -> JointData:
    """Read and validate a joint data file; accelerations are estimated when absent.

    With require_torque=False a file without tau columns is accepted (e.g. a path to predict
    torques for): its tau is zeros and meta["torque"] is "absent".
    """
    path = Path(path)
    frame = _read_table(path)
    if "t" not in frame.columns:
        raise DataError(f"{path}: missing column 't'")
    p = _joint_count(frame, path, require_torque)
    has_torque = "tau1" in frame.columns
    if n_joints is not None and p != n_joints:
        raise DataError(f"{path}: the file has {p} joints, expected {n_joints}")
    t_s = _numeric_column(frame, "t", path)
    _check_time(t_s, path, uniform="ddq1" not in frame.columns)
    signal = {
        prefix: np.column_stack([_numeric_column(frame, f"{prefix}{i}", path) for i in range(1, p + 1)])
        for prefix in ("q", "dq") + (("tau",) if has_torque else ()) + (("ddq",) if "ddq1" in frame.columns else ())
    }
    meta = {"file": str(path)}
    if not has_torque:
        signal["tau"] = np.zeros_like(signal["q"])
        meta["torque"] = "absent"
    if "ddq" not in signal:
        if len(t_s) < 3:
            raise DataError(f"{path}: too few samples ({len(t_s)}) to estimate accelerations")
        filtered = filter_and_differentiate(t_s, signal["q"], signal["dq"], signal["tau"])
        signal.update(filtered)
        meta["accelerations"] = "estimated"
    return JointData(t_s, signal["q"], signal["dq"], signal["ddq"], signal["tau"], source=str(path), meta=meta)


def joint_data_frame(data: JointData) -> pd.DataFrame:
    columns = {"t": data.t_s}
    for prefix in ("q", "dq", "ddq", "tau"):
        values = getattr(data, prefix)
        columns.update({f"{prefix}{i + 1}": values[:, i] for i in range(data.n_joints)})
    return pd.DataFrame(columns)


def write_table(frame: pd.DataFrame, path) -> Path:
    """Write CSV or Parquet atomically: a crash never leaves a half-written file."""
    path = Path(path)
    kind = _format(path)
    with atomic_path(path) as tmp:
        if kind == "csv":
            frame.to_csv(tmp, index=False, float_format="%.17g")
        else:
            frame.to_parquet(tmp, index=False)
    return path


def write_joint_data(data: JointData, path) -> Path:
    return write_table(joint_data_frame(data), path)
