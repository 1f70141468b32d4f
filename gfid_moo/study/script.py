"""What the study scripts (studies/*.py) share: their command line's common options."""
from __future__ import annotations

import argparse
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
