"""What the study scripts (studies/*.py) share: their common options, progress lines and case processes."""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from gfid_moo.search.settings import SearchSettings


def study_parser(description: str, out: Path, evals: int | None = SearchSettings.n_evals) -> argparse.ArgumentParser:
    """A study script's parser with --out (default `out`), --evals (the budget of every search; None: no such
    option) and --fresh (make every run again, kept or not)."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=out, help="output folder (default: %(default)s)")
    if evals is not None:
        parser.add_argument("--evals", type=int, default=evals, help="budget of every search (default: %(default)s)")
    parser.add_argument("--fresh", action="store_true", help="make every run again, kept or not")
    return parser


class CaseProgress:
    """'[time] label k/n: case' before each case a study runs, with an ETA from the cases run so far."""

    def __init__(self, label: str, n_cases: int, stream=None):
        self.label, self.n_cases, self.stream = label, n_cases, stream
        self.started, self.seconds = None, []

    def start(self, position: int, name: str) -> None:
        now = time.perf_counter()
        if self.started is not None:
            self.seconds.append(now - self.started)
        self.started = now
        left = self.n_cases - position + 1
        eta = f", ETA {left * sum(self.seconds) / len(self.seconds) / 60:.0f} min" if self.seconds else ""
        print(f"[{time.strftime('%H:%M:%S')}] {self.label} {position}/{self.n_cases}: {name}{eta}",
              file=self.stream or sys.stderr, flush=True)


def run_case_process(script, name: str, options: list[str]) -> bool:
    """`python script --case name *options` in a process of its own (each case's memory freed when it ends);
    False if it failed, said on stderr."""
    done = subprocess.run([sys.executable, str(script), "--case", name, *options])
    if done.returncode != 0:
        print(f"{Path(script).stem}: case {name} failed (status {done.returncode})", file=sys.stderr)
    return done.returncode == 0
