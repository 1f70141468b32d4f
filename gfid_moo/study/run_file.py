"""The run file of a study: one JSON per (problem, algorithm, seed), its paths, and its checks."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gfid_moo.atomic import write_text_atomic
from gfid_moo.study.definition import RunSpec
from gfid_moo.errors import GfidMooError

RUN_FORMAT = "gfid_moo.study_run/1"
RUN_KEYS = ("format", "name", "settings", "objectives", "log_objectives", "structure_max", "n_eval", "F",
            "chosen", "history", "test", "model")


class RunFileError(GfidMooError, ValueError):
    """A run file that is corrupt or incomplete."""


def run_path(out, spec: RunSpec) -> Path:
    return Path(out) / "runs" / f"{spec.name}.json"


def timing_path(out, spec: RunSpec) -> Path:
    return Path(out) / "timing" / f"{spec.name}.json"


def write_json_atomic(path, content: dict) -> Path:
    """Temp file in the same folder, fsync, os.replace: readers see the old file or the whole new one."""
    return write_text_atomic(path, json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=True) + "\n")


def read_run(path) -> dict:
    """A run file's record, checked for completeness and for the types and shapes of its contents
    (RunFileError naming the file and key if it is not a valid run file)."""
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunFileError(f"{path}: unreadable run file: {err}") from err
    if not isinstance(record, dict) or record.get("format") != RUN_FORMAT:
        raise RunFileError(f"{path}: not a {RUN_FORMAT} run file")
    missing = [k for k in RUN_KEYS if k not in record]
    if missing:
        raise RunFileError(f"{path}: missing {missing}")
    _check_content(record, path)
    return record


def _numbers(value, ndim: int, where: str, path: Path, columns: int | None = None) -> np.ndarray:
    """`value` as a float array of `ndim` dimensions (and `columns` columns), else RunFileError naming
    the file and key. Booleans and strings are not numbers."""
    try:
        array = np.asarray(value, dtype=float)
        ok = array.ndim == ndim and np.asarray(value, dtype=object).ndim == ndim and not any(
            isinstance(v, (bool, str)) for v in np.asarray(value, dtype=object).ravel())
    except (TypeError, ValueError):
        ok = False
    if not ok or (columns is not None and array.shape[-1] != columns):
        shape = "(n,)" if ndim == 1 else f"(n, {columns if columns is not None else 'p'})"
        raise RunFileError(f"{path}: {where} must be a {shape} array of numbers, got {_preview(value)}")
    return array


def _preview(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_content(record: dict, path: Path) -> None:
    """Types and shapes of every key a study's analysis reads (RunFileError naming the file and key)."""
    from gfid_moo.greybox.model_file import model_from_dict

    def fail(message):
        raise RunFileError(f"{path}: {message}")

    if not isinstance(record["name"], str):
        fail(f"name must be a string, got {_preview(record['name'])}")
    if not isinstance(record["settings"], dict):
        fail(f"settings must be a table, got {_preview(record['settings'])}")
    objectives = record["objectives"]
    if not (isinstance(objectives, list) and objectives and all(isinstance(o, str) for o in objectives)):
        fail(f"objectives must be a non-empty list of names, got {_preview(objectives)}")
    n_obj = len(objectives)
    log = record["log_objectives"]
    if not (isinstance(log, list) and all(_integer(j) and 0 <= j < n_obj for j in log)):
        fail(f"log_objectives must list objective indices in [0, {n_obj}), got {_preview(log)}")
    limits = record["structure_max"]
    if limits is not None and not (isinstance(limits, dict) and set(limits) == {"mfs", "rules"}
                                   and all(_integer(v) and v > 0 for v in limits.values())):
        fail(f"structure_max must be null or {{mfs, rules}} positive integers, got {_preview(limits)}")
    if not (_integer(record["n_eval"]) and record["n_eval"] >= 0):
        fail(f"n_eval must be an integer >= 0, got {_preview(record['n_eval'])}")
    F = _numbers(record["F"], 2, "F", path, n_obj)
    if len(F) == 0:
        fail("F must not be empty")
    if not (_integer(record["chosen"]) and 0 <= record["chosen"] < len(F)):
        fail(f"chosen {_preview(record['chosen'])} is not an index of F (0 to {len(F) - 1})")
    history = record["history"]
    if not isinstance(history, list):
        fail(f"history must be a list of [n_eval, front] pairs, got {_preview(history)}")
    for i, entry in enumerate(history):
        if not (isinstance(entry, list) and len(entry) == 2 and _integer(entry[0])):
            fail(f"history[{i}] must be a pair [n_eval, front], got {_preview(entry)}")
        _numbers(entry[1], 2, f"history[{i}] front", path, n_obj)
    test = record["test"]
    if test is not None:
        keys = {"rel_rms_percent", "t_s", "tau", "predicted"}
        if not (isinstance(test, dict) and keys <= set(test)):
            fail(f"test must be null or a table with {sorted(keys)}, got {_preview(test)}")
        errors = _numbers(test["rel_rms_percent"], 1, "test.rel_rms_percent", path)
        t = _numbers(test["t_s"], 1, "test.t_s", path)
        for key in ("tau", "predicted"):
            array = _numbers(test[key], 2, f"test.{key}", path, len(errors)) if len(t) else None
            if array is not None and len(array) != len(t):
                fail(f"test.{key} has {len(array)} rows, test.t_s {len(t)}")
    if record["model"] is not None:
        try:
            model_from_dict(record["model"], source="model")
        except ValueError as err:  # ModelFileError, StructureError: they name the key
            fail(str(err))
        except Exception as err:  # a malformed model can fail anywhere in the reader
            fail(f"model: {type(err).__name__}: {err}")


