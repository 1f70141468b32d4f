"""Time and peak memory of `gfid-moo identify` on the default SCARA (55,000 samples), against a baseline
revision of the code measured in the same run (a git worktree of BASELINE), each in its own process.

    python benchmarks/bench_identification.py [--baseline 897e767] [--evals 10000] [--seeds 0 1 2] [--skip-baseline]

Rows: the default problem (problems/scara.toml) with the baseline's code and problem file, then this
code's, for every seed, and the medians; the two versions run alternately, seed by seed, after one short
warm-up run each (numba's kernels compiled and cached), and the line after the table gives each seed's ratio
of the baseline's time to this code's; then this code with every training sample in the GA's fit set
(training.fit_set = "all", a few hundred evaluations) to show that memory stays bounded when the fit set
grows 70-fold. Evaluations per second are those of the search alone; "limit" is the time 10,000 least-squares
solves of the fit set's rows by the column limit would take at 50 GFLOP/s (rows x columns^2 flop each).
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "897e767"  # the last revision before the compiled design columns and PRESS kernels
LIMIT_FLOPS = 50e9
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
            "search": summary.get("seconds", {}).get("search"),
            "fit": summary.get("samples", {}).get("fit", summary.get("n_training_samples"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", default=BASELINE)
    parser.add_argument("--evals", type=int, default=10_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--all-evals", type=int, default=300, help="evaluations of the fit_set = 'all' row")
    parser.add_argument("--skip-baseline", action="store_true")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        codes = [("this code", ROOT)]
        if not args.skip_baseline:
            worktree = tmp / "baseline"
            subprocess.run(["git", "worktree", "add", "--detach", str(worktree), args.baseline], cwd=ROOT,
                           check=True, capture_output=True)
            codes.insert(0, (f"baseline {args.baseline}", worktree))
        try:
            for name, code in codes:  # numba compiles and caches its kernels at a version's first run
                run(code, ["identify", "--problem", "problems/scara.toml", "--evals", "200"],
                    tmp / f"warm-up-{name}".replace(" ", "_"))
            runs = {name: [] for name, _ in codes}
            for seed in args.seeds:  # the versions alternate, so that a slower spell of the machine meets both
                for name, code in codes:
                    runs[name].append(run(code, ["identify", "--problem", "problems/scara.toml", "--evals",
                                                 str(args.evals), "--seed", str(seed)],
                                          tmp / f"{name}-{seed}".replace(" ", "_")))
            for name, _ in codes:
                rows += [(f"{name}, seed {seed}", row) for seed, row in zip(args.seeds, runs[name])]
                rows.append((f"{name}, median of {len(args.seeds)}", median_row(runs[name])))
        finally:
            if not args.skip_baseline:
                subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "baseline")], cwd=ROOT, check=True)
        everything = tmp / "all.toml"
        text = (ROOT / "problems" / "scara.toml").read_text().replace('fit_set = "sized"', 'fit_set = "all"')
        everything.write_text(text)
        rows.append((f"this code, fit_set = all, {args.all_evals} evaluations",
                     run(ROOT, ["identify", "--problem", str(everything), "--evals", str(args.all_evals)], tmp / "all")))
    print(f"{'run':48s} {'fit set':>8s} {'seconds':>8s} {'search':>7s} {'evals/s':>8s} {'peak MiB':>9s}  "
          "test error per joint [%]")
    for name, row in rows:
        test = " / ".join(f"{e:.3g}" for e in row["test"]) if row["test"] else "-"
        evals = args.all_evals if "fit_set = all" in name else args.evals
        rate = f"{evals / row['search']:8.0f}" if row.get("search") else f"{'-':>8s}"
        search = f"{row['search']:7.1f}" if row.get("search") else f"{'-':>7s}"
        print(f"{name:48s} {row['fit']:>8d} {row['seconds']:8.1f} {search} {rate} {row['peak_mib']:9.0f}  {test}")
    if not args.skip_baseline:
        ratios = [b["seconds"] / t["seconds"] for b, t in zip(*runs.values())]
        search = [b["search"] / t["search"] for b, t in zip(*runs.values()) if b["search"] and t["search"]]
        print(f"baseline / this code, seed by seed: whole command {' '.join(f'{r:.2f}' for r in ratios)} "
              f"(median {np.median(ratios):.2f}); search {' '.join(f'{r:.2f}' for r in search)}"
              + (f" (median {np.median(search):.2f})" if search else ""))
    fit = rows[-2][1]["fit"]
    limit = args.evals * 4 * fit * 120**2 / LIMIT_FLOPS
    print(f"least-squares limit for {args.evals:,} evaluations of {fit} x 4 rows by 120 columns at 50 GFLOP/s: "
          f"{limit:.1f} s")


def median_row(runs: list[dict]) -> dict:
    """Each figure's median over the runs (test errors joint by joint)."""
    tests = [r["test"] for r in runs if r["test"]]
    return {"seconds": float(np.median([r["seconds"] for r in runs])),
            "search": float(np.median([r["search"] for r in runs])) if all(r.get("search") for r in runs) else None,
            "peak_mib": float(np.median([r["peak_mib"] for r in runs])), "fit": runs[0]["fit"],
            "test": list(np.median(np.array(tests), axis=0)) if tests else None}


if __name__ == "__main__":
    main()
