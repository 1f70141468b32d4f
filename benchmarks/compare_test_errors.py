"""Test errors of the default SCARA identification (problems/scara.toml, 10,000 evaluations) over many seeds,
for a baseline revision and this code's revision, each from its own git worktree; the GA takes another path
from the same seed in each version, so the two are compared as samples of seeds.

    python benchmarks/compare_test_errors.py --seeds 100-199 [--baseline 897e767] [--code HEAD] [--jobs 2]
        [--csv test_errors.csv]

Every finished run is appended to the CSV (seed, version, worst joint's test error, per-joint errors) and a run
already in it is not made again, so the script resumes. Printed: per version the median, mean and quartiles of
the worst joint's test error; the ratio of the medians (this code over baseline) with a 95 % bootstrap interval
(10,000 resamples of each version's seeds, generator seed 0) and the one-sided 95 % upper bound; the
Mann-Whitney p value.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("seed", "version", "worst_test_percent", "test_percent")


def seed_list(text: str) -> list[int]:
    """'100-199' or '1,5,9' or '3'."""
    seeds = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        seeds += list(range(int(first), int(last or first) + 1))
    return seeds


def identify(code: Path, seed: int, evals: int, out: Path) -> list[float]:
    env = dict(os.environ, PYTHONPATH=str(code), OPENBLAS_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-m", "gfid_moo.cli", "identify", "--problem", "problems/scara.toml",
                           "--evals", str(evals), "--seed", str(seed), "--out", str(out), "--quiet"],
                          env=env, cwd=code, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{code} seed {seed}: identify failed:\n{done.stderr[-2000:]}")
    return json.loads((out / "summary.json").read_text())["chosen"]["test_rel_rms_percent"]


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [row for row in csv.DictReader(f)]


def median_ratio_interval(this: np.ndarray, base: np.ndarray, rng: np.random.Generator, n: int = 10_000):
    ratios = np.array([np.median(rng.choice(this, len(this))) / np.median(rng.choice(base, len(base)))
                       for _ in range(n)])
    return np.percentile(ratios, [2.5, 97.5]), np.percentile(ratios, 95)


def report(rows: list[dict], versions: dict[str, str]) -> None:
    from scipy.stats import mannwhitneyu
    worst = {name: np.array([float(r["worst_test_percent"]) for r in rows if r["version"] == name])
             for name in versions}
    for name, values in worst.items():
        if len(values):
            q1, q3 = np.percentile(values, [25, 75])
            print(f"{name:28s} {len(values):4d} runs: worst joint's test error median {np.median(values):.4g} %, "
                  f"mean {values.mean():.4g} %, quartiles {q1:.4g}-{q3:.4g} %")
    base, this = worst.values()
    if len(base) < 2 or len(this) < 2:
        return
    (low, high), upper = median_ratio_interval(this, base, np.random.default_rng(0))
    p = mannwhitneyu(this, base).pvalue
    print(f"ratio of the medians (this code / baseline) {np.median(this) / np.median(base):.3f}, 95 % bootstrap "
          f"interval {low:.3f}-{high:.3f}, one-sided 95 % upper bound {upper:.3f}; Mann-Whitney p = {p:.3g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=seed_list, required=True)
    parser.add_argument("--baseline", default="897e767")
    parser.add_argument("--code", default="HEAD")
    parser.add_argument("--evals", type=int, default=10_000)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--csv", type=Path, default=Path("test_errors.csv"))
    args = parser.parse_args()
    revisions = {name: subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, check=True,
                                      capture_output=True, text=True).stdout.strip()
                 for name, rev in (("baseline", args.baseline), ("code", args.code))}
    versions = {f"baseline {revisions['baseline']}": revisions["baseline"], f"code {revisions['code']}": revisions["code"]}
    done = {(int(r["seed"]), r["version"]) for r in read_rows(args.csv)}
    todo = [(seed, name) for seed in args.seeds for name in versions if (seed, name) not in done]
    print(f"{len(todo)} runs to make, {len(done)} in {args.csv}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees = {}
        try:
            for name, rev in versions.items():
                trees[name] = tmp / rev
                subprocess.run(["git", "worktree", "add", "--detach", str(trees[name]), rev], cwd=ROOT, check=True,
                               capture_output=True)
                identify(trees[name], 0, 200, tmp / f"warm-up-{rev}")  # numba compiles and caches its kernels

            def one(job):
                seed, name = job
                errors = identify(trees[name], seed, args.evals, tmp / f"{versions[name]}-{seed}")
                return {"seed": seed, "version": name, "worst_test_percent": max(errors),
                        "test_percent": " ".join(f"{e:.6g}" for e in errors)}

            new_file = not args.csv.exists()
            with args.csv.open("a", newline="") as f, ThreadPoolExecutor(args.jobs) as pool:
                writer = csv.DictWriter(f, FIELDS)
                if new_file:
                    writer.writeheader()
                for k, row in enumerate(pool.map(one, todo), 1):
                    writer.writerow(row)
                    f.flush()
                    print(f"[{k}/{len(todo)}] seed {row['seed']} {row['version']}: {row['worst_test_percent']:.4g} %",
                          flush=True)
        finally:
            for tree in trees.values():
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, capture_output=True)
    report([r for r in read_rows(args.csv) if int(r["seed"]) in set(args.seeds)], versions)


if __name__ == "__main__":
    main()
