"""Figures of a study (PNG, each written atomically into the folder given). Figures are made with
matplotlib's object API (`Figure`, no pyplot), so importing this module sets no global backend."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gfid_moo.atomic import atomic_path
from gfid_moo.study.analysis import ProblemAnalysis, StudyAnalysis

DPI = 120


def subplots(*args, **kwargs):
    """(figure, axes) like pyplot.subplots, without pyplot's global state."""
    fig = Figure(figsize=kwargs.pop("figsize", None))
    return fig, fig.subplots(*args, **kwargs)


def save_figure(fig, path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return Path(path)


def nondominated_2d(error: np.ndarray, complexity: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in (error, complexity), sorted by complexity."""
    order = np.lexsort((error, complexity))
    keep, best = [], np.inf
    for i in order:
        if error[i] < best:
            keep.append(i)
            best = error[i]
    return np.array(keep, dtype=int)


def pareto_fronts(pa: ProblemAnalysis, algorithms, path) -> Path:
    """All runs' merged fronts per algorithm, error against complexity (sum of the structure objectives)."""
    fig, ax = subplots(figsize=(7, 4.5))
    objectives = pa.runs[0].record["objectives"]
    styles = itertools.cycle([("o", "-", 7), ("s", "--", 5), ("^", ":", 4), ("D", "-.", 3)])
    for algorithm, (marker, ls, ms) in zip(algorithms, styles):  # distinct marks: fronts may coincide
        fronts = [r.F for r in pa.runs if r.algorithm == algorithm]
        if not fronts:
            continue
        F = np.concatenate(fronts)
        complexity = F[:, 1:].sum(axis=1)
        keep = nondominated_2d(F[:, 0], complexity)
        ax.step(complexity[keep], F[keep, 0], where="post", marker=marker, ls=ls, ms=ms, mfc="none",
                label=f"{algorithm} ({len(fronts)} runs merged)")
    if 0 in pa.normaliser.log_columns:
        ax.set_yscale("log")
    ax.set_xlabel(" + ".join(objectives[1:]) + " (structure complexity)")
    ax.set_ylabel(f"{objectives[0]} (training)")
    ax.set_title(f"{pa.problem}: non-dominated fronts of all runs")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def hv_against_evaluations(analysis: StudyAnalysis, problem: str, path) -> Path:
    curves = analysis.hv_curves[analysis.hv_curves.problem == problem]
    fig, ax = subplots(figsize=(7, 4.5))
    for algorithm, group in curves.groupby("algorithm", sort=False):
        line, = ax.plot(group.n_eval, group.hv_median, label=f"{algorithm} (median of {group.n_runs.iloc[0]})")
        ax.fill_between(group.n_eval, group.hv_q25, group.hv_q75, color=line.get_color(), alpha=0.25, lw=0)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("hypervolume (normalised, ref 1.1)")
    ax.set_title(f"{problem}: hypervolume of the archive front (median, IQR)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def test_torques(pa: ProblemAnalysis, path) -> Path | None:
    """The best run's chosen model: predicted against measured torques on the start of the test path."""
    run = pa.best_run
    if run is None or run.record["test"] is None:
        return None
    test = run.record["test"]
    t, tau, pred = np.asarray(test["t_s"]), np.asarray(test["tau"]), np.asarray(test["predicted"])
    p = tau.shape[1]
    fig, axes = subplots(p, 1, figsize=(8, 1.9 * p + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t, tau[:, j], color="k", lw=1.2, label="measured")
        ax.plot(t, pred[:, j], color="C1", lw=1.0, ls="--", label="model")
        ax.set_ylabel(f"tau{j + 1} [N m | N]")
        ax.text(0.99, 0.9, f"rel. RMS {test['rel_rms_percent'][j]:.3g}% (whole path)", transform=ax.transAxes,
                ha="right", va="top", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{pa.problem}: chosen model of {run.name} on the test path")
    fig.tight_layout()
    return save_figure(fig, path)


def membership_functions(pa: ProblemAnalysis, path) -> Path | None:
    """Per FLS (rows) and input (columns) of the best run's chosen model, its MFs in joint units q."""
    run = pa.best_run
    if run is None or run.record["model"] is None:
        return None
    model = run.record["model"]
    fls = {name: entry["fls"] for name, entry in model["functions"].items() if entry["fls"] is not None}
    joints = model["inputs"]["joints"]
    lower = dict(zip(joints, model["inputs"]["q_lower"]))
    upper = dict(zip(joints, model["inputs"]["q_upper"]))
    used = [q for q in joints if any(mf["input"] == q for f in fls.values() for mf in f["mfs"])]
    if not fls or not used:
        fig, ax = subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "the chosen model has no FLS: every function is a constant", ha="center", va="center")
        ax.set_axis_off()
        return save_figure(fig, path)
    fig, axes = subplots(len(fls), len(used), figsize=(3.2 * len(used) + 0.5, 2.2 * len(fls) + 0.6),
                             squeeze=False)
    for row, (name, entry) in enumerate(fls.items()):
        for col, q in enumerate(used):
            ax = axes[row, col]
            half = (upper[q] - lower[q]) / 2
            grid = np.linspace(lower[q], upper[q], 300)
            x = 2 * (grid - lower[q]) / (upper[q] - lower[q]) - 1
            for mf in (m for m in entry["mfs"] if m["input"] == q):
                ax.plot(grid, np.exp(-((x - mf["centre"]) / mf["spread"]) ** 2), label=f"MF{mf['mf']}")
                ax.axvline(lower[q] + (mf["centre"] + 1) * half, color="0.7", lw=0.6)
            ax.set_xlim(lower[q], upper[q])
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
            if row == len(fls) - 1:
                ax.set_xlabel(f"{q} [joint units]")
            if col == 0:
                ax.set_ylabel(f"{name}: mu")
            if ax.lines:
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, "no MF", ha="center", va="center", transform=ax.transAxes, color="0.5")
    fig.suptitle(f"{pa.problem}: membership functions of the chosen model ({run.name})")
    fig.tight_layout()
    return save_figure(fig, path)


def write_figures(analysis: StudyAnalysis, out) -> list[Path]:
    out = Path(out)
    written = []
    for key, pa in analysis.problems.items():
        written.append(pareto_fronts(pa, analysis.study.algorithms, out / f"{key}_fronts.png"))
        written.append(hv_against_evaluations(analysis, key, out / f"{key}_hv.png"))
        for make, name in ((test_torques, "test_torques"), (membership_functions, "mfs")):
            path = make(pa, out / f"{key}_{name}.png")
            if path is not None:
                written.append(path)
    return written
