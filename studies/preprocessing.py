"""Section 4 of the paper on the SCARA: Table 1, the training-set reduction and its baselines.

Writes to results/preprocessing/: table1.{csv,md}, reduction.{csv,md}, reduction_history.csv,
baselines.{csv,md}, summary.json and the figures reduction_history.png, test_errors.png.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gfid_moo.progress import Progress
from gfid_moo.paper import PAPER_TABLE_1
from gfid_moo.atomic import write_text_atomic
from gfid_moo.data.files import write_table
from gfid_moo.data.simulation import random_test_path, simulate_pid
from gfid_moo.greybox.regressor import regressor_blocks
from gfid_moo.greybox.structure import load_structure
from gfid_moo.regression.base_parameters import fit_base_parameters
from gfid_moo.regression.design import greedy_d_optimal, random_subset
from gfid_moo.regression.least_squares import fit_constants, relative_rms_error
from gfid_moo.regression.reduction import DEFAULT_SN, DEFAULT_TOL, reduce_training_set, warm_up
from gfid_moo.robots import load_robot
from gfid_moo.study.analysis import write_frame
from gfid_moo.study.figures import save_figure

RESULTS = Path(__file__).resolve().parents[1] / "results" / "preprocessing"


def log(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def table_1(data, structures) -> pd.DataFrame:
    columns = {}
    conds = {}
    for name in structures:
        model = fit_constants(load_structure(name, data.n_joints), data)
        columns[name] = pd.Series(model.x_, index=model.structure.names)
        conds[name] = model.cond_unscaled_
    order = list(dict.fromkeys(name for series in columns.values() for name in series.index))
    frame = pd.DataFrame(columns).reindex(order)
    frame.insert(0, "paper", pd.Series(PAPER_TABLE_1).reindex(order))
    frame["ratio_to_paper"] = frame[structures[0]] / frame["paper"]
    frame.index.name = "unknown"
    frame.loc["cond (eq. 8, raw columns)"] = [np.nan] + [conds[s] for s in structures] + [np.nan]
    return frame


def baselines(robot, data, test, structure, n_selected: int, reduction, seed: int) -> pd.DataFrame:
    blocks = regressor_blocks(structure, data)
    rng = np.random.default_rng(seed)
    subsets = {
        f"reduced (section 4, {n_selected} samples)": reduction.selected_,
        f"random subset ({n_selected} samples)": random_subset(data.n_samples, n_selected, rng),
        f"greedy D-optimal ({n_selected} samples)": greedy_d_optimal(blocks, n_selected),
        f"full data ({data.n_samples} samples)": np.arange(data.n_samples),
    }
    rows = {}
    for label, rows_selected in subsets.items():
        model = fit_constants(structure, data.subset(np.sort(rows_selected)))
        error = relative_rms_error(model.predict(test), test.tau)
        rows[f"{structure.label} constants, {label}"] = list(error) + [model.cond_, len(rows_selected)]
    floor = fit_base_parameters(robot.name, data)
    rows["base-parameter LSQ (Pinocchio regressor), full data"] = (
        list(relative_rms_error(floor.predict(test), test.tau)) + [floor.cond_, data.n_samples]
    )
    columns = [f"rel_rms_tau{j + 1}" for j in range(data.n_joints)] + ["cond_scaled", "n_samples"]
    frame = pd.DataFrame.from_dict(rows, orient="index", columns=columns)
    frame.index.name = "model"
    return frame


def plot_history(history: pd.DataFrame, sn: float, path: Path) -> None:
    fig, (ax_cond, ax_sigma) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax_cond.semilogy(history["n_blocks"], history["cond"], "o-", ms=3)
    ax_cond.axhline(sn, color="k", ls="--", lw=1, label=f"S_n = {sn:g}")
    ax_cond.set_ylabel("cond of selection (scaled columns)")
    ax_cond.legend()
    ax_sigma.semilogy(history["n_blocks"], history["sigma_max"], "o-", ms=3, label="sigma_max / sqrt(m)")
    ax_sigma.semilogy(history["n_blocks"], history["sigma_min"], "o-", ms=3, label="sigma_min / sqrt(m)")
    ax_sigma.set_xlabel("number of selected samples m")
    ax_sigma.set_ylabel("normalised singular values")
    ax_sigma.legend()
    fig.suptitle("Greedy SVD reduction of the SCARA training set (section 4)")
    fig.tight_layout()
    save_figure(fig, path)


def plot_errors(frame: pd.DataFrame, path: Path) -> None:
    errors = frame[[c for c in frame.columns if c.startswith("rel_rms")]] * 100
    fig, ax = plt.subplots(figsize=(9, 4.5))
    errors.T.plot.bar(ax=ax, logy=True)
    ax.set_ylabel("relative RMS torque error on the test path [%]")
    ax.set_xticklabels([f"joint {j + 1}" for j in range(errors.shape[1])], rotation=0)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=55_000)
    parser.add_argument("--test-samples", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sn", type=float, default=DEFAULT_SN)
    parser.add_argument("--tol", type=float, default=DEFAULT_TOL)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    robot = load_robot("scara")
    log(f"simulating {args.samples} samples of the SCARA under PID control (seed {args.seed})")
    t0 = time.perf_counter()
    data = simulate_pid(robot, n_samples=args.samples, seed=args.seed, progress=Progress("simulate"))
    simulate_seconds = time.perf_counter() - t0
    test = random_test_path(robot, n_samples=args.test_samples, seed=args.seed + 1)

    log("constant model by SVD least squares (Table 1)")
    table = table_1(data, ["scara_paper", "scara_coriolis", "scara_lagrangian"])
    write_frame(table, args.out / "table1", index=True)

    structure = load_structure("scara_paper", robot.n_joints)
    log(f"reducing the training set (S_n = {args.sn}, tol = {args.tol})")
    warm_up_seconds = warm_up()
    reduction = reduce_training_set(regressor_blocks(structure, data), sn=args.sn, tol=args.tol,
                                    column_names=structure.names)
    history = pd.DataFrame(reduction.history_)
    write_table(history, args.out / "reduction_history.csv")
    plot_history(history, args.sn, args.out / "reduction_history.png")
    n_selected = len(reduction.selected_)
    log(f"{data.n_samples} -> {n_selected} samples, cond {reduction.cond_:.3g}, {reduction.seconds_:.2f} s")

    log("baselines on the random test path")
    errors = baselines(robot, data, test, structure, n_selected, reduction, args.seed)
    write_frame(errors, args.out / "baselines", index=True)
    plot_errors(errors, args.out / "test_errors.png")

    summary = {
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()}",
        "n_samples": data.n_samples, "n_test_samples": test.n_samples, "seed": args.seed,
        "reduction": {"n_selected": n_selected, "cond": reduction.cond_, "cond_unscaled": reduction.cond_unscaled_,
                      "stop_reason": reduction.stop_reason_, "sn": args.sn, "tol": args.tol},
    }
    seconds = {"simulate": round(simulate_seconds, 2), "reduction": round(reduction.seconds_, 3),
               "kernel_warm_up": round(warm_up_seconds, 2), "study": round(time.perf_counter() - started, 1)}
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    write_text_atomic(args.out / "last_invocation.json", json.dumps({"seconds": seconds}, indent=2) + "\n")
    print(table.to_string(float_format=lambda v: f"{v:.5g}"))
    print(errors.to_string(float_format=lambda v: f"{v:.3g}"))
    print(json.dumps({**summary, "seconds": seconds}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
