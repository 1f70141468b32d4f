"""Run every (problem, algorithm, seed) of a study, serially or on Dask, resumably.

Each finished run is one JSON file OUT/runs/<problem>__<algorithm>__seed<k>.json, written
atomically (temp file + os.replace) by the process that drives the study. The file holds only
what the seed determines, so the same study gives byte-identical run files serially and on Dask;
wall-clock times go to OUT/timing/<name>.json. On start, valid run files are kept, corrupt ones
(unreadable, incomplete, or with contents of the wrong type or shape) are reported and redone,
so are those of another RESULTS_VERSION (study.kept), and a run file made with other settings
stops the study.
"""
from __future__ import annotations

import os
import platform
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymoo.core.problem import Problem

from gfid_moo.atomic import check_output_dir
from gfid_moo.study.definition import PYMOO_PREFIX, ProblemRef, RunSpec, StudyDefinition, load_study
from gfid_moo.schema import write
from gfid_moo.study.run_file import (  # noqa: F401 (read_run, RunFileError: part of the runner's API)
    RUN_FORMAT, RunFile, RunFileError, StructureMax, TestPreview, read_run, run_path, timing_path, write_json_atomic,
)
from gfid_moo.errors import GfidMooError

LAST_INVOCATION = "last_invocation.json"  # what one invocation did and how long it took
PREVIEW_S = 3.0  # seconds of the test path whose torques a run file keeps for the figures


class RunConflictError(GfidMooError, ValueError):
    """Run files in OUT that were made with other settings than the study's."""


# ---- problems, built once per process -------------------------------------------------------
class PymooBenchmark(Problem):
    """A pymoo test problem (`pymoo:zdt1`) as `identify` expects it: no model behind a solution."""

    def __init__(self, name: str):
        from pymoo.problems import get_problem

        self.name_, self.inner = name, get_problem(name)
        inner = self.inner
        super().__init__(n_var=inner.n_var, n_obj=inner.n_obj, n_ieq_constr=inner.n_ieq_constr,
                         n_eq_constr=inner.n_eq_constr, xl=inner.xl, xu=inner.xu, vtype=inner.vtype)

    def _evaluate(self, X, out, *args, **kwargs):
        out.update(self.inner.evaluate(X, return_values_of=list(out), return_as_dictionary=True))

    n_bits = 12  # binary coding of its real variables for the paper's GA

    def model(self, x, data=None):
        return None


_BUILT: dict[tuple[str, str], object] = {}
_DATA: dict[tuple, tuple] = {}


def built_problem(ref: ProblemRef):
    """The BuiltProblem of a problem file (or a PymooBenchmark), cached per process by path and content;
    problems that simulate the same data (robot, samples, seed, noise) share one simulation."""
    key = (ref.source, ref.digest())
    if key not in _BUILT:
        if ref.is_pymoo:
            _BUILT[key] = PymooBenchmark(ref.source[len(PYMOO_PREFIX):])
        else:
            from gfid_moo.problems.definition import ProblemDefinition
            from gfid_moo.problems.pipeline import build_problem

            definition = ProblemDefinition.from_toml(ref.source)
            data_key = (definition.robot, definition.data_file, definition.test_file, definition.samples,
                        definition.test_samples, definition.seed, definition.noise)
            if data_key not in _DATA:
                _DATA[data_key] = definition.load_data()
            _BUILT[key] = build_problem(definition, *_DATA[data_key])
    return _BUILT[key]


# ---- one run ---------------------------------------------------------------------------------
def run_one(spec: RunSpec) -> dict:
    """The run file's content for one run: a pure function of `spec` (and the library's code)."""
    from gfid_moo.greybox.model_file import model_to_dict
    from gfid_moo.search.identify import identify
    from gfid_moo.problems.greybox_fuzzy import relative_rms_percent
    from gfid_moo.threads import one_blas_thread

    built = built_problem(spec.problem)
    problem = built if spec.problem.is_pymoo else built.problem
    with one_blas_thread():  # many small BLAS calls; and bit-reproducible across processes
        parts = {} if spec.problem.is_pymoo else {**built.parts(), "test": None}
        result = identify(problem, spec.search, **parts)
        test = None if spec.problem.is_pymoo else built.test
        preview = None
        if test is not None and result.model is not None:
            predicted = result.model.predict(test)
            keep = test.t_s - test.t_s[0] <= PREVIEW_S
            preview = TestPreview(rel_rms_percent=relative_rms_percent(predicted, test.tau).tolist(),
                                  t_s=test.t_s[keep].tolist(), tau=test.tau[keep].tolist(),
                                  predicted=predicted[keep].tolist())
    if spec.problem.is_pymoo:
        objectives = [f"f{i + 1}" for i in range(problem.n_obj)]
        log_objectives, structure_max = [], None
    else:
        tsk, n_c = problem.layout.tsk, len(problem.layout.candidates)
        objectives, log_objectives = ["error", "mfs_ratio", "rules_ratio"], [0]
        structure_max = StructureMax(mfs=int(n_c * tsk.max_n_mfs), rules=int(n_c * tsk.max_n_rules))
    history, last = [], None
    for n_eval, front in result.history:  # keep the generations where the archive front changed
        if front is not None and (last is None or not np.array_equal(front, last)):
            history.append([int(n_eval), _sorted(front).tolist()])
            last = front
    order = np.lexsort(result.F.T[::-1])
    return write(RunFile(
        format=RUN_FORMAT, name=spec.name, settings=spec.settings(), objectives=objectives,
        log_objectives=log_objectives, structure_max=structure_max, n_eval=int(result.n_eval),
        F=result.F[order].tolist(), chosen=int(np.flatnonzero(order == result.chosen)[0]),
        history=history, test=preview, model=None if result.model is None else model_to_dict(result.model)))


def _sorted(F: np.ndarray) -> np.ndarray:
    return F[np.lexsort(F.T[::-1])]


def timed_run(run_function, spec: RunSpec) -> tuple[dict, dict]:
    """(record, timing) of one run; timing is kept apart from the record, which must be reproducible.
    The problem is built (or taken from this process's cache) before the run's clock starts."""
    start = time.perf_counter()
    built_problem(spec.problem)
    built = time.perf_counter()
    record = run_function(spec)
    return record, {"seconds": time.perf_counter() - built, "build_seconds": built - start,
                    "host": socket.gethostname(), "pid": os.getpid()}


# ---- run files -------------------------------------------------------------------------------
@dataclass
class Scan:
    """The state of OUT for a study: valid run files, runs still to do, and corrupt files found."""

    done: dict[str, Path] = field(default_factory=dict)
    todo: list[RunSpec] = field(default_factory=list)
    corrupt: list[tuple[Path, str]] = field(default_factory=list)


def scan_runs(study: StudyDefinition, out, fresh: bool = False) -> Scan:
    """Check every run file of the study in OUT/runs (removing temp files a killed write left); fresh: every
    run to do again."""
    runs_dir = Path(out) / "runs"
    for folder in (runs_dir, Path(out) / "timing"):
        for tmp in folder.glob(".*.json.*.tmp") if folder.is_dir() else []:
            tmp.unlink(missing_ok=True)
    scan, conflicts = Scan(), []
    for spec in study.runs():
        path = run_path(out, spec)
        if fresh or not path.exists():
            scan.todo.append(spec)
            continue
        try:
            record = read_run(path)
        except RunFileError as err:
            scan.corrupt.append((path, str(err)))
            scan.todo.append(spec)
            continue
        settings = spec.settings()
        if record["settings"] == settings:
            scan.done[spec.name] = path
        elif _without_version(record["settings"]) == _without_version(settings):
            scan.todo.append(spec)  # made by a package whose numbers differ
        else:
            differ = {k: (record["settings"].get(k), v) for k, v in settings.items() if record["settings"].get(k) != v}
            conflicts.append(f"{path.name}: {', '.join(f'{k} {a!r} != {b!r}' for k, (a, b) in differ.items())}")
    if conflicts:
        raise RunConflictError(f"{runs_dir}: {len(conflicts)} run file(s) were made with other settings than "
                               f"{study.source}, e.g. {conflicts[0]}; remove them or choose another output folder")
    return scan


def _without_version(settings: dict) -> dict:
    return {key: value for key, value in settings.items() if key != "results_version"}


# ---- the study -------------------------------------------------------------------------------
class StudyProgress:
    """done/total, elapsed and ETA on a stream (one line per finished run; redrawn on a terminal)."""

    def __init__(self, label: str, total: int, done: int, stream=None, enabled: bool = True):
        self.label, self.total, self.done, self.stream = label, total, done, stream or sys.stderr
        self.enabled, self.start, self.finished, self.failed = enabled, time.perf_counter(), 0, 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def message(self, text: str) -> None:
        if self.enabled:
            print(("\n" if self.tty else "") + text, file=self.stream, flush=True)

    def update(self, name: str, seconds: float | None, ok: bool = True) -> None:
        self.finished += 1
        self.failed += not ok
        self.done += ok
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        remaining = self.total - self.done - self.failed
        eta = elapsed / self.finished * remaining if remaining else 0.0
        last = f"{name} ({seconds:.1f} s)" if ok and seconds is not None else f"{name} FAILED"
        text = (f"[{self.label}] {self.done}/{self.total} done" + (f", {self.failed} failed" if self.failed else "")
                + f" | elapsed {_clock(elapsed)} | ETA {_clock(eta)} | last: {last}")
        print(("\r\033[K" if self.tty else "") + text, end="" if self.tty else "\n", file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes}m{secs:02d}s"


@dataclass
class StudyRun:
    """What run_study did."""

    total: int
    kept: list[str]
    ran: list[str]
    failed: dict[str, str]
    corrupt: list[tuple[Path, str]]
    seconds: float

    @property
    def complete(self) -> bool:
        return not self.failed


def run_study(study: StudyDefinition, out, scheduler: str = "local", n_workers: int = 2, progress: bool = True,
              run_function=run_one, stream=None, fresh: bool = False) -> StudyRun:
    """Run the study's missing runs into OUT/runs; scheduler is "serial", "local" (a LocalCluster of
    n_workers single-threaded processes) or the address of a running Dask scheduler. With Dask,
    run_function must be importable by the workers. fresh: the kept runs are made again."""
    start = time.perf_counter()
    out = Path(out)
    scan = scan_runs(study, out, fresh)
    total = len(study.runs())
    display = StudyProgress(study.label, total, len(scan.done), stream, enabled=progress)
    for path, reason in scan.corrupt:
        display.message(f"[{study.label}] corrupt run file, redoing it: {reason}")
    display.message(f"[{study.label}] {total} runs: {len(scan.done)} already done, {len(scan.todo)} to run "
                    f"({scheduler})")
    ran, failed = [], {}

    def finish(spec, outcome=None, error=None):
        if error is None:
            record, timing = outcome
            write_json_atomic(timing_path(out, spec), timing)  # first, so a run file always has its timing
            write_json_atomic(run_path(out, spec), record)
            ran.append(spec.name)
            display.update(spec.name, timing["seconds"])
        else:
            failed[spec.name] = f"{type(error).__name__}: {error}"
            display.update(spec.name, None, ok=False)
            display.message(f"[{study.label}] {spec.name} failed: {failed[spec.name]}")

    if scan.todo and scheduler == "serial":
        for spec in scan.todo:
            try:
                outcome = timed_run(run_function, spec)
            except Exception as err:  # one failed run must not stop the others
                finish(spec, error=err)
            else:
                finish(spec, outcome)
    elif scan.todo:
        _run_dask(scan.todo, scheduler, n_workers, run_function, finish)
    if display.tty and progress:
        print(file=display.stream)
    return StudyRun(total, sorted(scan.done), ran, failed, scan.corrupt, time.perf_counter() - start)


def _run_dask(todo: list[RunSpec], scheduler: str, n_workers: int, run_function, finish) -> None:
    import logging

    from distributed import Client, LocalCluster, as_completed

    import dask

    threads = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cluster = None
    if scheduler == "local":
        # Dask's default pre-spawn environment also sets MALLOC_TRIM_THRESHOLD_=65536, which makes
        # glibc return memory after every large temporary: measured 1/3 of the CPU time in the kernel
        with dask.config.set({"distributed.nanny.pre-spawn-environ": threads}):
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.WARNING, env=threads)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        tag = uuid.uuid4().hex[:8]  # unique keys: a shared scheduler may hold another study's runs
        futures = {client.submit(timed_run, run_function, spec, pure=False, key=f"{spec.name}-{tag}"): spec
                   for spec in todo}
        for future in as_completed(futures):
            spec = futures[future]
            try:
                outcome = future.result()
            except Exception as err:
                finish(spec, error=err)
            else:
                finish(spec, outcome)
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---- the command -----------------------------------------------------------------------------
def run_and_report(study: StudyDefinition, out, scheduler: str = "local", progress: bool = True,
                   fresh: bool = False) -> StudyRun:
    """Run the study, then write its tables and figures into OUT."""
    from gfid_moo.study.analysis import analyse, write_tables
    from gfid_moo.study.figures import write_figures

    run = run_study(study, out, scheduler=scheduler, progress=progress, fresh=fresh)
    if run.failed:
        print(f"[{study.label}] {len(run.failed)} run(s) failed; the analysis covers the finished ones",
              file=sys.stderr)
    analysis = analyse(study, out)
    write_tables(analysis, out)
    write_figures(analysis, out)
    run_seconds = analysis.runs["seconds"].sum() if len(analysis.runs) else 0.0
    write_json_atomic(Path(out) / "study.json", {
        "label": study.label, "source": study.source,
        "problems": {p.key: p.source if p.is_pymoo else os.path.relpath(p.source) for p in study.problems},
        "algorithms": list(study.algorithms), "seeds": list(study.seeds), "n_evals": study.n_evals,
        "pop_size": study.pop_size, "rel_tol": study.rel_tol, "n_runs": run.total, "failed": run.failed,
        "missing": analysis.missing, "sum_run_seconds": round(float(run_seconds), 2),
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}",
    })
    write_json_atomic(Path(out) / LAST_INVOCATION, {  # not committed: it changes with every invocation
        "scheduler": scheduler, "n_kept": len(run.kept), "n_ran": len(run.ran), "wall_seconds": round(run.seconds, 2),
    })
    return run


def default_out(study: StudyDefinition) -> Path:
    return Path("results") / study.label


def cmd_study(args) -> int:
    """`gfid-moo study FILE [--scheduler ADDRESS|local|serial] [--out DIR] [--quick]`."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    study = load_study(args.file, quick=getattr(args, "quick", False))
    out = check_output_dir(Path(args.out) if getattr(args, "out", None) else default_out(study), inputs=[args.file])
    scheduler = getattr(args, "scheduler", None) or "local"
    run = run_and_report(study, out, scheduler=scheduler, fresh=getattr(args, "fresh", False))
    print(f"{study.label}: {len(run.kept) + len(run.ran)}/{run.total} runs in {out}/runs "
          f"({len(run.ran)} run now, {len(run.kept)} kept, {len(run.failed)} failed), {run.seconds:.1f} s")
    return 0 if run.complete else 1


def add_study_arguments(parser) -> None:
    """The arguments of `gfid-moo study`."""
    parser.add_argument("file", help="study file, e.g. studies/paper_study.toml")
    parser.add_argument("--scheduler", default="local",
                        help="serial | local (a LocalCluster of 2 single-threaded workers) | ADDRESS of a Dask scheduler")
    parser.add_argument("--out", default=None, help="output folder (default: results/<study label>)")
    parser.add_argument("--quick", action="store_true", help="apply the study file's [quick] overrides")
    parser.add_argument("--fresh", action="store_true", help="make every run again, kept ones included")
