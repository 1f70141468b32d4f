"""A study script (studies/*.py) as a list of cases: each case's run is kept in a file while the settings that
made it are unchanged (gfid_moo.study.kept); the missing runs are made in this process, in one process per case
(its peak memory its own) or in a pool of processes, with a line per case; then the study's report is made from
the kept runs."""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from gfid_moo.search.settings import SearchSettings
from gfid_moo.study.kept import keep_run, kept_run

ISOLATIONS = ("inline", "process", "pool")


def runs_file(out: Path, name: str) -> Path:
    return out / "runs" / f"{name}.json"


@dataclass(frozen=True)
class CaseStudy:
    """cases: case names, or cases(args): case name -> what the study's functions take (else the name itself);
    settings(case, args): what its run depends
    on; run(case, args): its record; report(runs, args): tables and figures from the runs by case name
    (a nonzero return fails the study). `options` adds the study's own command-line options; `isolation`
    says where a run is made (ISOLATIONS; process: `script --case NAME`, pool: args.workers processes);
    `order` sorts the runs to make. The functions are module-level (a pool pickles them)."""

    label: str
    description: str
    out: Path
    cases: Sequence[str] | Callable[[argparse.Namespace], Mapping[str, object]]
    settings: Callable[[object, argparse.Namespace], dict]
    run: Callable[[object, argparse.Namespace], dict]
    report: Callable[[dict[str, dict], argparse.Namespace], int | None]
    evals: int | None = SearchSettings.n_evals  # the --evals default; None: no such option
    options: Callable[[argparse.ArgumentParser], None] | None = None
    isolation: str = "inline"
    order: Callable[[str], object] | None = None
    run_file: Callable[[Path, str], Path] = runs_file
    script: str | None = None

    def __post_init__(self):
        if self.isolation not in ISOLATIONS:
            raise ValueError(f"isolation must be one of {ISOLATIONS}, got {self.isolation!r}")
        if self.isolation == "process" and self.script is None:
            raise ValueError("isolation 'process' needs the study's script")

    def parser(self) -> argparse.ArgumentParser:
        """--out, --evals (the budget of every search, unless evals is None), --fresh, --only and the study's own."""
        parser = argparse.ArgumentParser(description=self.description,
                                         formatter_class=argparse.RawDescriptionHelpFormatter)
        parser.add_argument("--out", type=Path, default=self.out, help="output folder (default: %(default)s)")
        if self.evals is not None:
            parser.add_argument("--evals", type=int, default=self.evals,
                                help="budget of every search (default: %(default)s)")
        parser.add_argument("--fresh", action="store_true", help="make the runs again, kept or not")
        parser.add_argument("--only", nargs="+", default=None, metavar="CASE", help="make only these cases' runs")
        parser.add_argument("--case", default=None, help=argparse.SUPPRESS)  # one case, in this process
        if self.options is not None:
            self.options(parser)
        return parser

    def main(self, argv: list[str] | None = None) -> int:
        argv = list(sys.argv[1:] if argv is None else argv)
        parser = self.parser()
        args = parser.parse_args(argv)
        cases = dict(self.cases(args)) if callable(self.cases) else {name: name for name in self.cases}
        wanted = [args.case] if args.case is not None else args.only or list(cases)
        unknown = [name for name in wanted if name not in cases]
        if unknown:
            parser.error(f"unknown cases {unknown}; known: {list(cases)}")
        if args.case is not None:
            self._make(args.case, cases[args.case], args)
            return 0
        settings = {name: self.settings(case, args) for name, case in cases.items()}
        kept = {name: kept_run(self.run_file(args.out, name), settings[name], args.fresh and name in wanted)
                for name in cases}
        todo = [name for name in wanted if kept[name] is None]
        if self.order is not None:
            todo.sort(key=self.order)
        print(f"{self.label}: {len(wanted) - len(todo)} runs kept, {len(todo)} to make", file=sys.stderr, flush=True)
        for name, record in self._made(todo, cases, argv, args):
            if record is None:
                print(f"{self.label}: case {name} failed", file=sys.stderr, flush=True)
                return 1
            kept[name] = record
        runs = {name: record for name, record in kept.items() if record is not None}
        if len(runs) < len(cases):
            print(f"{self.label}: the report covers the {len(runs)} of {len(cases)} cases with a current run",
                  file=sys.stderr, flush=True)
        return int(self.report(runs, args) or 0)

    def _make(self, name: str, case, args) -> dict:
        return make_run(self.run, self.settings, self.run_file(args.out, name), case, args)

    def _made(self, todo: list[str], cases: dict, argv: list[str], args):
        """(name, record or None if it failed) of every run to make, as they finish."""
        line = CaseLines(self.label, len(todo))
        if self.isolation == "pool" and todo:
            with ProcessPoolExecutor(max(1, int(getattr(args, "workers", 1)))) as pool:
                futures = {name: pool.submit(make_run, self.run, self.settings, self.run_file(args.out, name),
                                             cases[name], args) for name in todo}
                for name, future in futures.items():
                    record = future.result()
                    line.done(name)
                    yield name, record
            return
        for name in todo:
            line.start(name)
            if self.isolation == "inline":
                yield name, self._make(name, cases[name], args)
                continue
            done = subprocess.run([sys.executable, str(self.script), *argv, "--case", name])
            record = kept_run(self.run_file(args.out, name), self.settings(cases[name], args))
            yield name, record if done.returncode == 0 else None


def make_run(run, settings, path: Path, case, args) -> dict:
    """The case's run, kept at `path` with its settings."""
    return keep_run(path, settings(case, args), run(case, args))


class CaseLines:
    """'[time] label k/n: case' as each run starts (or ends, in a pool), with an ETA from the runs so far."""

    def __init__(self, label: str, n_runs: int, stream=None):
        self.label, self.n_runs, self.stream = label, n_runs, stream
        self.begun, self.position = time.perf_counter(), 0

    def _eta(self, finished: int) -> str:
        if not finished:
            return ""
        left = (self.n_runs - finished) * (time.perf_counter() - self.begun) / finished
        return f", ETA {left / 60:.0f} min"

    def start(self, name: str) -> None:
        self.position += 1
        self._print(f"{name}{self._eta(self.position - 1)}")

    def done(self, name: str) -> None:
        self.position += 1
        self._print(f"{name} done{self._eta(self.position)}")

    def _print(self, text: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {self.label} {self.position}/{self.n_runs}: {text}",
              file=self.stream or sys.stderr, flush=True)
