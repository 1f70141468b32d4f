"""Compare the paper's multi-population GA with pymoo's MOEAs on a study file.

    python studies/compare_algorithms.py studies/paper_study.toml [--scheduler serial|local|ADDRESS]
                                         [--out DIR] [--quick]

Runs every (problem, algorithm, seed) missing from OUT/runs (default results/<study label>/),
then writes the tables, figures, best models and the paper's Tables 2 and 3 into OUT.
"""
from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from gfid_moo.study.definition import StudyFileError  # noqa: E402
from gfid_moo.study.runner import RunConflictError, add_study_arguments, cmd_study  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_study_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cmd_study(args)
    except (StudyFileError, RunConflictError) as err:
        print(f"compare_algorithms: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
