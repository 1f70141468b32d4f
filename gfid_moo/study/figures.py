"""Figures of a study (PNG, each written atomically into the folder given). Figures are made with
matplotlib's object API (`Figure`, no pyplot), so importing this module sets no global backend."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gfid_moo.atomic import atomic_path
from gfid_moo.fuzzy import memberships
from gfid_moo.greybox.model_file import model_from_dict
from gfid_moo.study.analysis import ProblemAnalysis, StudyAnalysis, mf_in_signal_units, signal_range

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
    """Per FLS (rows) and input (columns) of the best run's chosen model, its MFs in the input's units."""
    run = pa.best_run
    if run is None or run.record["model"] is None:
        return None
    model = model_from_dict(run.record["model"], source=run.name)
    layout, fls = model.layout, model.fls
    rows = sorted(np.flatnonzero(model.fls_on), key=lambda c: layout.candidates[c])  # the structure's order
    names = {}  # signal (index into [q, dq]) -> name, of every input with an MF on, in input order
    for c in rows:
        for i, signal in enumerate(layout.signals(c)):
            if fls.mf_on[c, i].any():
                names.setdefault(signal, layout.input_names(c)[i])
    if not names:
        fig, ax = subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "the chosen model has no FLS: every function is a constant", ha="center", va="center")
        ax.set_axis_off()
        return save_figure(fig, path)
    fig, axes = subplots(len(rows), len(names), figsize=(3.2 * len(names) + 0.5, 2.2 * len(rows) + 0.6),
                         squeeze=False)
    for col, (signal, name) in enumerate(names.items()):
        lower, upper = signal_range(layout, signal)
        grid = np.linspace(lower, upper, 300)
        x = layout.normalise(*_signals_along(layout, signal, grid))
        for row, c in enumerate(rows):
            ax = axes[row, col]
            if signal in layout.signals(c):
                i = layout.signals(c).index(signal)
                mu = memberships(fls[int(c)], x if x.ndim == 2 else x[c])[0]
                for k in np.flatnonzero(fls.mf_on[c, i]):
                    ax.plot(grid, mu[:, layout.tsk.mf_flat_index[i, k]], label=f"MF{k + 1}")
                    centre, _ = mf_in_signal_units(layout, signal, fls.centres[c, i, k], fls.spreads[c, i, k])
                    ax.axvline(centre, color="0.7", lw=0.6)
            ax.set_xlim(lower, upper)
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
            if row == len(rows) - 1:
                ax.set_xlabel(f"{name} [joint units{'/s' if name.startswith('dq') else ''}]")
            if col == 0:
                ax.set_ylabel(f"{layout.candidate_names[c]}: mu")
            if ax.lines:
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, "no MF", ha="center", va="center", transform=ax.transAxes, color="0.5")
    fig.suptitle(f"{pa.problem}: membership functions of the chosen model ({run.name})")
    fig.tight_layout()
    return save_figure(fig, path)


def _signals_along(layout, signal: int, values: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(q, dq) (K, p) sweeping input `signal` (an index into [q, dq]) through `values`, the rest at their lower end."""
    p = layout.structure.n_joints
    q = np.tile(layout.q_lower, (len(values), 1))
    dq = None if layout.dq_lower is None else np.tile(layout.dq_lower, (len(values), 1))
    (q if signal < p else dq)[:, signal % p] = values
    return q, dq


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
