"""Time and peak memory of `gfid-moo identify` on the default SCARA (55,000 samples), against a baseline
revision of the code measured in the same run (a git worktree of BASELINE), each in its own process.

    python benchmarks/bench_identification.py [--baseline dbca56d] [--evals 10000] [--skip-baseline]

Rows: the default problem (problems/scara.toml) with the baseline's code and problem file, then this
code's; then this code with every training sample in the GA's fit set (training.fit_set = "all", a few
hundred evaluations) to show that memory stays bounded when the fit set grows 70-fold.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "dbca56d"  # the last revision before the validation split and the sized fit set
RUNNER = ("import resource, sys\nfrom gfid_moo.cli import main\nrc = main(sys.argv[1:])\n"
          "print('PEAK_KIB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\nsys.exit(rc)\n")


def run(code_root: Path, args: list[str], out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code_root), OPENBLAS_NUM_THREADS="1")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", RUNNER, *args, "--out", str(out), "--quiet"],
                          env=env, cwd=code_root, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{code_root}: identify failed:\n{done.stderr[-2000:]}")
    peak = [line for line in done.stderr.splitlines() if line.startswith("PEAK_KIB")][-1]
    summary = json.loads((out / "summary.json").read_text())
    test = summary["chosen"].get("test_rel_rms_percent")
    return {"seconds": seconds, "peak_mib": int(peak.split()[1]) / 1024, "test": test,
            "fit": summary.get("samples", {}).get("fit", summary.get("n_training_samples"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", default=BASELINE)
    parser.add_argument("--evals", type=int, default=10_000)
    parser.add_argument("--all-evals", type=int, default=300, help="evaluations of the fit_set = 'all' row")
    parser.add_argument("--skip-baseline", action="store_true")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        budget = ["--evals", str(args.evals), "--seed", "0"]
        if not args.skip_baseline:
            worktree = tmp / "baseline"
            subprocess.run(["git", "worktree", "add", "--detach", str(worktree), args.baseline], cwd=ROOT,
                           check=True, capture_output=True)
            try:
                rows.append((f"baseline {args.baseline}", run(worktree, ["identify", "--problem",
                             "problems/scara.toml", *budget], tmp / "old")))
            finally:
                subprocess.run(["git", "worktree", "remove", "--force", str(worktree)], cwd=ROOT, check=True)
        rows.append(("this code", run(ROOT, ["identify", "--problem", "problems/scara.toml", *budget], tmp / "new")))
        everything = tmp / "all.toml"
        text = (ROOT / "problems" / "scara.toml").read_text().replace('fit_set = "sized"', 'fit_set = "all"')
        everything.write_text(text)
        rows.append((f"this code, fit_set = all, {args.all_evals} evaluations",
                     run(ROOT, ["identify", "--problem", str(everything), "--evals", str(args.all_evals)], tmp / "all")))
    print(f"{'run':48s} {'fit set':>8s} {'seconds':>8s} {'peak MiB':>9s}  test error per joint [%]")
    for name, row in rows:
        test = " / ".join(f"{e:.3g}" for e in row["test"]) if row["test"] else "-"
        print(f"{name:48s} {row['fit']:>8d} {row['seconds']:8.1f} {row['peak_mib']:9.0f}  {test}")


if __name__ == "__main__":
    main()
