"""The run file of a study: one JSON per (problem, algorithm, seed), its paths, and its checks."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from gfid_moo.atomic import write_text_atomic
from gfid_moo.schema import entry, read
from gfid_moo.study.definition import RunSpec
from gfid_moo.errors import GfidMooError

RUN_FORMAT = "gfid_moo.study_run/1"


class RunFileError(GfidMooError, ValueError):
    """A run file that is corrupt or incomplete."""


def run_path(out, spec: RunSpec) -> Path:
    return Path(out) / "runs" / f"{spec.name}.json"


def timing_path(out, spec: RunSpec) -> Path:
    return Path(out) / "timing" / f"{spec.name}.json"


def write_json_atomic(path, content: dict) -> Path:
    """Temp file in the same folder, fsync, os.replace: readers see the old file or the whole new one."""
    return write_text_atomic(path, json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=True) + "\n")


@dataclass(frozen=True, kw_only=True)
class StructureMax:
    mfs: int = entry("most MFs a model of the problem can have", low=1)
    rules: int = entry("most rules", low=1)


@dataclass(frozen=True, kw_only=True)
class TestPreview:
    rel_rms_percent: list[float] = entry("the chosen model's relative RMS test error per joint [%]")
    t_s: list[float] = entry("the preview's times [s]")
    tau: list[list[float]] = entry("the measured torques (samples x joints)")
    predicted: list[list[float]] = entry("the chosen model's torques")


@dataclass(frozen=True, kw_only=True)
class RunFile:
    """One (problem, algorithm, seed) of a study: only what the seed determines."""

    format: str = entry(f"always {RUN_FORMAT}")
    name: str = entry("problem__algorithm__seed<k>")
    settings: dict = entry("the run's problem and search settings (RunSpec.settings)")
    objectives: list[str] = entry("the objectives' names", nonempty=True)
    log_objectives: list[int] = entry("indices of the objectives shown on a log scale", low=0)
    structure_max: StructureMax | None = entry("the structure objectives' denominators (null: no model)")
    n_eval: int = entry("evaluations made", low=0)
    F: list[list[float]] = entry("the final front's objectives, sorted", nonempty=True)
    chosen: int = entry("the chosen member's row of F", low=0)
    history: list[tuple[int, list[list[float]]]] = entry("[evaluations, front] whenever the front changed")
    test: TestPreview | None = entry("the chosen model on the test path (null: none)")
    model: dict | None = entry("the chosen model's model file (gfid_moo.greybox.model_file; null: none)")


def read_run(path) -> dict:
    """A run file's record, checked against RunFile and for the shapes of its contents (RunFileError naming the
    file and key if it is not a valid run file)."""
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunFileError(f"{path}: unreadable run file: {err}") from err
    if not isinstance(record, dict) or record.get("format") != RUN_FORMAT:
        raise RunFileError(f"{path}: not a {RUN_FORMAT} run file")
    _check_content(read(RunFile, record, str(path), finite=False, error=RunFileError), path)
    return record


def _check_content(run: RunFile, path: Path) -> None:
    """The shapes the schema's types leave open (RunFileError naming the file and key)."""
    from gfid_moo.greybox.model_file import model_from_dict

    def fail(message):
        raise RunFileError(f"{path}: {message}")

    n_obj = len(run.objectives)
    if not all(j < n_obj for j in run.log_objectives):
        fail(f"log_objectives must list objective indices in [0, {n_obj}), got {run.log_objectives}")
    for where, front in [("F", run.F)] + [(f"history[{i}] front", f) for i, (_, f) in enumerate(run.history)]:
        if any(len(row) != n_obj for row in front):
            fail(f"{where} must be a (n, {n_obj}) array of numbers")
    if not run.chosen < len(run.F):
        fail(f"chosen {run.chosen} is not an index of F (0 to {len(run.F) - 1})")
    if run.test is not None and run.test.t_s:
        p = len(run.test.rel_rms_percent)
        for key in ("tau", "predicted"):
            rows = getattr(run.test, key)
            if len(rows) != len(run.test.t_s) or any(len(row) != p for row in rows):
                fail(f"test.{key} must be a ({len(run.test.t_s)}, {p}) array: one row per test.t_s")
    if run.model is not None:
        try:
            model_from_dict(run.model, source=f"{path}: model")
        except ValueError as err:  # ModelFileError, StructureError: they name the key
            fail(str(err))
        except Exception as err:  # a malformed model can fail anywhere in the reader
            fail(f"model: {type(err).__name__}: {err}")
