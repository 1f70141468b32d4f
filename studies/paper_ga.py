"""The paper's GA finds its FLSs, and what the hybrid buys.

    python studies/paper_ga.py [--out results/paper_ga] [--seeds 11] [--evolve-evals 300000] [--lsq-evals 5000]

The paper's multi-population GA (mpga, 4 subpopulations of 10) on the paper's structure and section-4 training
set, 11 seeds, in two modes that minimise the same objective (eq. 11 on the fit set, plus the structure ratios):
  evolve  problems/scara_paper.toml: Gray-coded consequents as genes (the paper), bit flips on the expressed bits,
          an input switched on born with all its MFs (a new FLS at its constant; gfid_moo.operators.mutation)
  lsq     problems/scara_paper_lsq.toml: premises and structure as genes, consequents by least squares
Per run: the best error after every generation, the chosen model (simplest within 5 % of the best validation
error, refitted on training + validation), its FLSs and their inputs, and its relative RMS error per joint on the
test path (another random path, true torques). Then: the median and IQR curves of the best error against
evaluations, the evaluations each run needs to reach the evolve mode's median final best error, and
its targets in summary.json. Runs are kept in OUT/runs/ (--fresh runs them again).
"""
from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
MODES = {"evolve": "scara_paper.toml", "lsq": "scara_paper_lsq.toml"}
POP_SIZE = 40
PAPER_FLS = ("D11", "D12")  # the paper's FLSs on q2 that matter most (D112 is small)
Q2 = 1  # input index of q2


def run_one(mode: str, seed: int, n_evals: int) -> dict:
    from threadpoolctl import threadpool_limits

    from gfid_moo.problems.pipeline import load_problem
    from gfid_moo.search.identify import identify
    from gfid_moo.search.settings import SearchSettings

    built = load_problem(ROOT / "problems" / MODES[mode])
    problem = built.problem
    problem.n_threads = 1  # one process per run
    with threadpool_limits(limits=1):
        result = identify(built, SearchSettings("mpga", seed, n_evals, POP_SIZE))
    model, names = result.model, problem.layout.candidate_names
    relevant = model.fls.input_relevant
    used = model.fls_on & ~model.fls.is_constant
    best = [[int(n), float(np.min(F[:, 0]))] for n, F in result.history if F is not None]
    return {
        "mode": mode, "seed": seed, "n_evals": n_evals, "seconds": result.seconds,
        "best_error_history": best,
        "chosen_fls": {names[c]: [f"q{i + 1}" for i in np.flatnonzero(relevant[c])] for c in np.flatnonzero(used)},
        "test_percent": result.model_test_errors,
        "validation_percent": result.chosen_errors().get("validation"),
    }


def run_key(mode: str, seed: int, n_evals: int) -> dict:
    """What a kept run must agree on: the problem file, the mode, seed and budget, and the package's numbers."""
    from gfid_moo.study.kept import run_settings

    return run_settings([ROOT / "problems" / MODES[mode]], mode=mode, seed=seed, n_evals=n_evals, pop_size=POP_SIZE)


def budget(args) -> dict[str, int]:
    return {"evolve": args.evolve_evals, "lsq": args.lsq_evals}


def mode_seeds(args) -> dict[str, tuple[str, int]]:
    return {f"{mode}_seed{seed}": (mode, seed) for mode in MODES for seed in range(args.seeds)}


def case_settings(case: tuple[str, int], args) -> dict:
    return run_key(*case, budget(args)[case[0]])


def run_case(case: tuple[str, int], args) -> dict:
    mode, seed = case
    run = run_one(mode, seed, budget(args)[mode])
    print(f"{mode} seed {seed}: best error {run['best_error_history'][-1][1]:.4g}, chosen "
          f"{run['chosen_fls'] or 'constants only'}, worst test {max(run['test_percent']):.3g} % "
          f"({run['seconds']:.0f} s)", flush=True)
    return run


def best_at(history, grid) -> np.ndarray:
    """Best error after each grid number of evaluations (nan before the first generation)."""
    n, best = np.array(history, float).T
    at = np.searchsorted(n, grid, side="right") - 1
    return np.where(at >= 0, best[np.maximum(at, 0)], np.nan)


def evals_to_reach(history, target: float) -> float:
    for n, best in history:
        if best <= target:
            return float(n)
    return np.inf


def analyse(runs: list[dict], out: Path) -> dict:
    from gfid_moo.atomic import write_text_atomic

    final = {m: np.array([r["best_error_history"][-1][1] for r in runs if r["mode"] == m]) for m in MODES}
    target = float(np.median(final["evolve"]))
    rows = []
    for r in runs:
        fls = r["chosen_fls"]
        rows.append({"mode": r["mode"], "seed": r["seed"], "final_best_error": r["best_error_history"][-1][1],
                     "evals_to_evolve_median": evals_to_reach(r["best_error_history"], target),
                     "paper_fls_on_q2": all("q2" in fls.get(n, []) for n in PAPER_FLS),
                     "chosen_fls": "; ".join(f"{n}({','.join(i)})" for n, i in fls.items()) or "-",
                     **{f"test_tau{j + 1}_percent": e for j, e in enumerate(r["test_percent"])},
                     "worst_test_percent": max(r["test_percent"]), "seconds": r["seconds"]})
    table = pd.DataFrame(rows).sort_values(["mode", "seed"])
    write_text_atomic(out / "runs.csv", table.to_csv(index=False, float_format="%.6g"))
    write_text_atomic(out / "runs.md", "# The paper's GA, evolved against least-squares consequents\n\n"
                      + table.to_markdown(index=False, floatfmt=".4g") + "\n")
    per_mode = table.groupby("mode")
    median_evals = per_mode["evals_to_evolve_median"].median()
    worst = per_mode["worst_test_percent"].median()
    summary = {
        "target_error": target,
        "median_final_best_error": per_mode["final_best_error"].median().to_dict(),
        "median_evals_to_target": median_evals.to_dict(),
        "evals_ratio_evolve_over_lsq": float(median_evals["evolve"] / median_evals["lsq"]),
        "median_worst_joint_test_percent": worst.to_dict(),
        "paper_fls_on_q2_share": per_mode["paper_fls_on_q2"].mean().to_dict(),
        "budgets": {m: runs_budget(runs, m) for m in MODES},
        "targets": {
            "lsq_at_least_10x_fewer_evals": bool(median_evals["evolve"] >= 10 * median_evals["lsq"]),
            "evolve_chooses_D11_D12_on_q2_in_most_seeds": bool(per_mode["paper_fls_on_q2"].mean()["evolve"] > 0.5),
            "evolve_within_1.5x_of_lsq_worst_joint_test": bool(worst["evolve"] <= 1.5 * worst["lsq"]),
        },
        "machine": f"{platform.machine()}, {platform.python_version()}",
    }
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    figure(runs, target, out / "best_error_curves.png")
    return summary


def runs_budget(runs: list[dict], mode: str) -> int:
    return max(r["n_evals"] for r in runs if r["mode"] == mode)


def figure(runs: list[dict], target: float, path: Path) -> None:
    from gfid_moo.study.figures import save_figure, subplots

    fig, ax = subplots(figsize=(7, 4.5))
    top = max(r["best_error_history"][-1][0] for r in runs)
    grid = np.unique(np.geomspace(POP_SIZE, top, 200).astype(int))
    for mode, colour in zip(MODES, ("tab:red", "tab:blue")):
        curves = np.array([best_at(r["best_error_history"], grid) for r in runs if r["mode"] == mode])
        last = max(r["best_error_history"][-1][0] for r in runs if r["mode"] == mode)
        reached = ~np.isnan(curves).any(axis=0) & (grid <= last)
        q25, q50, q75 = np.nanpercentile(curves[:, reached], [25, 50, 75], axis=0)
        ax.fill_between(grid[reached], q25, q75, color=colour, alpha=0.25)
        ax.plot(grid[reached], q50, color=colour, label=f"{mode} consequents (median, IQR; {len(curves)} seeds)")
    ax.axhline(target, color="k", ls=":", lw=1, label="evolve mode's median final best error")
    ax.set(xscale="log", yscale="log", xlabel="evaluations", ylabel="best error, eq. (11) on the fit set",
           title="mpga on the paper's SCARA structure: evolved vs least-squares consequents")
    ax.legend(fontsize=8, loc="lower left")
    save_figure(fig, path)


def report(runs: dict[str, dict], args) -> None:
    print(json.dumps(analyse(list(runs.values()), args.out), indent=2))


def options(parser) -> None:
    parser.add_argument("--seeds", type=int, default=11)
    parser.add_argument("--evolve-evals", type=int, default=300_000)
    parser.add_argument("--lsq-evals", type=int, default=5_000)
    parser.add_argument("--workers", type=int, default=2)


def study():
    from gfid_moo.study.cases import CaseStudy

    return CaseStudy("paper_ga", __doc__, ROOT / "results" / "paper_ga", cases=mode_seeds, settings=case_settings,
                     run=run_case, report=report, evals=None, options=options, isolation="pool")


if __name__ == "__main__":
    sys.exit(study().main())
