"""Tables and statistics of a study, from its run files.

Hypervolume (one reference per problem): every objective is normalised over the final fronts
of all runs of that problem (all algorithms and seeds), after log10 of the objectives a run
file marks as spanning decades (the error); f' = (f - min) / (max - min), an objective with
max == min gets range 1. The reference point is 1.1 in every objective; points beyond it add
nothing. Computed with pymoo.indicators.hv.HV on the normalised fronts.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from pymoo.indicators.hv import HV
from scipy import stats

from gfid_moo.atomic import write_text_atomic
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout
from gfid_moo.greybox.model_file import model_from_dict, save_model
from gfid_moo.paper import PAPER_TABLE_2, PAPER_TABLE_3, PAPER_TEST_ERROR_PERCENT
from gfid_moo.study.definition import StudyDefinition
from gfid_moo.study.run_file import RunFileError, read_run, run_path, timing_path
from gfid_moo.errors import UsageError

REF = 1.1
WITHIN = 0.01  # evaluations needed to come within 1% of the best error found by any run
N_GRID = 41  # evaluation grid of the hypervolume curves



# ---- measures on arrays ----------------------------------------------------------------------
@dataclass(frozen=True)
class Normaliser:
    """f -> (g(f) - lower) / (upper - lower), g = log10 on `log_columns`; reference point REF."""

    lower: np.ndarray
    upper: np.ndarray
    log_columns: tuple[int, ...] = ()

    @classmethod
    def from_fronts(cls, fronts, log_columns=()) -> "Normaliser":
        log_columns = tuple(log_columns)
        stacked = np.concatenate([np.atleast_2d(np.asarray(F, float)) for F in fronts])
        g = _transform(stacked, log_columns)
        lower, upper = g.min(axis=0), g.max(axis=0)
        upper = np.where(upper > lower, upper, lower + 1.0)
        return cls(lower, upper, log_columns)

    def __call__(self, F) -> np.ndarray:
        return (_transform(np.atleast_2d(np.asarray(F, float)), self.log_columns) - self.lower) / (self.upper - self.lower)

    @property
    def ref_point(self) -> np.ndarray:
        return np.full(len(self.lower), REF)


def _transform(F: np.ndarray, log_columns) -> np.ndarray:
    g = F.astype(float).copy()
    for j in log_columns:
        if np.any(g[:, j] <= 0):
            raise UsageError(f"objective {j} must be > 0 to take log10, got min {g[:, j].min()}")
        g[:, j] = np.log10(g[:, j])
    return g


def hypervolume(F, normaliser: Normaliser) -> float:
    """HV of front F after normalisation, reference point REF per objective (0 for an empty front)."""
    if F is None or len(F) == 0:
        return 0.0
    return float(HV(ref_point=normaliser.ref_point).do(normaliser(F)))


def evals_to_target(history, target: float) -> float:
    """The first n_eval at which the front's best error (objective 0) is <= target; inf if never."""
    for n_eval, front in history:
        if front is not None and len(front) and np.min(np.asarray(front)[:, 0]) <= target:
            return float(n_eval)
    return np.inf


def front_at(history, n_eval: float):
    """The archive front after `n_eval` evaluations (None before the first feasible one)."""
    front = None
    for n, F in history:
        if n > n_eval:
            break
        front = F
    return front


def hv_curve(history, normaliser: Normaliser, grid) -> np.ndarray:
    """HV of the archive front at each number of evaluations of `grid`."""
    cache = {}
    values = []
    for n in grid:
        front = front_at(history, n)
        key = id(front)
        if key not in cache:
            cache[key] = hypervolume(None if front is None else np.asarray(front), normaliser)
        values.append(cache[key])
    return np.array(values)


def best_error_by_size(F, sizes_grid, size) -> np.ndarray:
    """For each s of sizes_grid, the best error among the front's points of size <= s (inf if none)."""
    F = np.asarray(F, float)
    out = np.full(len(sizes_grid), np.inf)
    for i, s in enumerate(sizes_grid):
        ok = size <= s + 1e-9
        if ok.any():
            out[i] = F[ok, 0].min()
    return out


def structure_size(F, structure_max: dict | None) -> np.ndarray:
    """The number of active rules of each point when the problem counts rules (F = [error, mfs_ratio,
    rules_ratio]), else the binned complexity round(sum of the other objectives, 2)."""
    F = np.asarray(F, float)
    if structure_max is not None:
        return np.rint(F[:, 2] * structure_max["rules"])
    return np.round(F[:, 1:].sum(axis=1), 2)


def rank_tests(values: pd.DataFrame, metrics: dict[str, str], algorithms) -> pd.DataFrame:
    """Mann-Whitney U and Wilcoxon rank-sum tests (two-sided) between each pair of algorithms on
    each metric, per problem. `metrics` maps a column of `values` to "max" or "min" (better)."""
    rows = []
    for problem, group in values.groupby("problem", sort=False):
        for metric, better in metrics.items():
            for a, b in itertools.combinations(algorithms, 2):
                x = group.loc[group.algorithm == a, metric].to_numpy(float)
                y = group.loc[group.algorithm == b, metric].to_numpy(float)
                row = {"problem": problem, "metric": metric, "better": better, "algorithm_a": a, "algorithm_b": b,
                       "n_a": len(x), "n_b": len(y), "median_a": _median(x), "median_b": _median(y)}
                if len(x) and len(y) and np.isfinite(np.concatenate([x, y])).any():
                    u = stats.mannwhitneyu(x, y, alternative="two-sided")
                    r = stats.ranksums(x, y)
                    row.update(U=float(u.statistic), p_mannwhitney=float(u.pvalue), z_ranksums=float(r.statistic),
                               p_ranksums=float(r.pvalue), A12=float(u.statistic) / (len(x) * len(y)))
                else:
                    row.update(U=np.nan, p_mannwhitney=np.nan, z_ranksums=np.nan, p_ranksums=np.nan, A12=np.nan)
                rows.append(row)
    return pd.DataFrame(rows, columns=["problem", "metric", "better", "algorithm_a", "algorithm_b", "n_a", "n_b",
                                       "median_a", "median_b", "U", "p_mannwhitney", "z_ranksums", "p_ranksums",
                                       "A12"])


def _median(x) -> float:
    return float(np.median(x)) if len(x) else np.nan


# ---- the study -------------------------------------------------------------------------------
@dataclass
class RunResult:
    name: str
    problem: str
    algorithm: str
    seed: int
    record: dict
    seconds: float  # the run's wall-clock time
    build_seconds: float = np.nan  # building the problem before it (0 when the worker had it cached)

    @property
    def F(self) -> np.ndarray:
        return np.asarray(self.record["F"], float)

    @property
    def history(self) -> list:
        return [(n, np.asarray(F, float)) for n, F in self.record["history"]]


def load_runs(study: StudyDefinition, out) -> tuple[list[RunResult], list[str]]:
    """(the study's valid run files in OUT, the names of runs without one)."""
    runs, missing = [], []
    for spec in study.runs():
        path = run_path(out, spec)
        try:
            record = read_run(path)
        except RunFileError:
            missing.append(spec.name)
            continue
        if record["settings"] != spec.settings():  # made by another study: not this run
            missing.append(spec.name)
            continue
        seconds = build_seconds = np.nan
        try:
            timing = read_json(timing_path(out, spec))
            seconds, build_seconds = float(timing["seconds"]), float(timing.get("build_seconds", np.nan))
        except (OSError, ValueError, KeyError, TypeError, AttributeError):  # timing is optional
            pass
        runs.append(RunResult(spec.name, spec.problem.key, spec.search.algorithm, spec.search.seed, record, seconds, build_seconds))
    return runs, missing


def read_json(path) -> dict:
    import json

    return json.loads(Path(path).read_text())


@dataclass
class ProblemAnalysis:
    problem: str
    runs: list[RunResult]
    normaliser: Normaliser
    best_error: float
    grid: np.ndarray
    curves: dict[str, np.ndarray]  # run name -> HV at grid
    best_run: RunResult | None  # the run whose chosen model has the lowest training error
    by_size: pd.DataFrame


@dataclass
class StudyAnalysis:
    study: StudyDefinition
    problems: dict[str, ProblemAnalysis]
    runs: pd.DataFrame  # one row per run
    summary: pd.DataFrame  # per problem and algorithm
    tests: pd.DataFrame  # rank-sum tests
    hv_curves: pd.DataFrame  # median and IQR per problem, algorithm, n_eval
    normalisation: pd.DataFrame
    missing: list[str] = field(default_factory=list)


def analyse(study: StudyDefinition, out) -> StudyAnalysis:
    runs, missing = load_runs(study, out)
    problems, rows, curve_rows, norm_rows = {}, [], [], []
    for ref in study.problems:
        mine = [r for r in runs if r.problem == ref.key]
        if not mine:
            continue
        pa = _analyse_problem(ref.key, mine, study)
        problems[ref.key] = pa
        for j, name in enumerate(mine[0].record["objectives"]):
            norm_rows.append({"problem": ref.key, "objective": name,
                              "transform": "log10" if j in pa.normaliser.log_columns else "none",
                              "lower": pa.normaliser.lower[j], "upper": pa.normaliser.upper[j], "ref_point": REF})
        target = pa.best_error * (1 + WITHIN)
        for r in mine:
            F = r.F
            chosen = F[r.record["chosen"]]
            row = {"problem": r.problem, "algorithm": r.algorithm, "seed": r.seed, "n_eval": r.record["n_eval"],
                   "final_hv": hypervolume(F, pa.normaliser), "best_error": F[:, 0].min(), "n_front": len(F),
                   "evals_to_1pct": evals_to_target(r.history, target)}
            row.update({f"chosen_{name}": v for name, v in zip(r.record["objectives"], chosen)})
            test = r.record["test"]
            if test is not None:
                for j, e in enumerate(test["rel_rms_percent"]):
                    row[f"test_rel_rms_tau{j + 1}_percent"] = e
                row["test_max_rel_rms_percent"] = max(test["rel_rms_percent"])
            row["seconds"], row["build_seconds"] = r.seconds, r.build_seconds
            rows.append(row)
        for algorithm in study.algorithms:
            curves = np.array([pa.curves[r.name] for r in mine if r.algorithm == algorithm])
            if not len(curves):
                continue
            q25, q50, q75 = np.percentile(curves, [25, 50, 75], axis=0)
            for n, a, b, c in zip(pa.grid, q25, q50, q75):
                curve_rows.append({"problem": ref.key, "algorithm": algorithm, "n_eval": int(n), "hv_q25": a,
                                   "hv_median": b, "hv_q75": c, "n_runs": len(curves)})
    frame = pd.DataFrame(rows)
    tests = rank_tests(frame, {"final_hv": "max", "best_error": "min"}, study.algorithms) if len(frame) else pd.DataFrame()
    return StudyAnalysis(study, problems, frame, _summary(frame), tests, pd.DataFrame(curve_rows),
                         pd.DataFrame(norm_rows), missing)


def _analyse_problem(key: str, runs: list[RunResult], study: StudyDefinition) -> ProblemAnalysis:
    log_columns = runs[0].record["log_objectives"]
    normaliser = Normaliser.from_fronts([r.F for r in runs], log_columns)
    best_error = min(r.F[:, 0].min() for r in runs)
    grid = np.unique(np.rint(np.linspace(study.pop_size, study.budget(key), N_GRID)))
    curves = {r.name: hv_curve(r.history, normaliser, grid) for r in runs}
    with_model = [r for r in runs if r.record["model"] is not None]
    best_run = None
    if with_model:
        order = {a: i for i, a in enumerate(study.algorithms)}
        best_run = min(with_model, key=lambda r: (r.F[r.record["chosen"], 0], r.F[r.record["chosen"], 1:].sum(),
                                                  order[r.algorithm], r.seed))
    structure_max = runs[0].record["structure_max"]
    sizes = {r.name: structure_size(r.F, structure_max) for r in runs}
    grid_sizes = np.unique(np.concatenate(list(sizes.values())))
    size_name = "n_rules" if structure_max is not None else "complexity"
    rows = []
    for algorithm in study.algorithms:
        mine = [r for r in runs if r.algorithm == algorithm]
        if not mine:
            continue
        best = np.array([best_error_by_size(r.F, grid_sizes, sizes[r.name]) for r in mine])
        for i, s in enumerate(grid_sizes):
            column = best[:, i]
            rows.append({"problem": key, "algorithm": algorithm, size_name: s,
                         "median_best_error": float(np.median(column)), "min_best_error": float(column.min()),
                         "n_runs_reaching": int(np.isfinite(column).sum()), "n_runs": len(mine)})
    return ProblemAnalysis(key, runs, normaliser, best_error, grid, curves, best_run, pd.DataFrame(rows))


def _summary(frame: pd.DataFrame) -> pd.DataFrame:
    if not len(frame):
        return pd.DataFrame()
    q = lambda p: (lambda s: s.quantile(p))  # noqa: E731
    spec = {"n_runs": ("seed", "count"), "hv_median": ("final_hv", "median"), "hv_q25": ("final_hv", q(0.25)),
            "hv_q75": ("final_hv", q(0.75)), "best_error_median": ("best_error", "median"),
            "best_error_min": ("best_error", "min"), "evals_to_1pct_median": ("evals_to_1pct", "median"),
            "n_reached_1pct": ("evals_to_1pct", lambda s: int(np.isfinite(s).sum())),
            "seconds_median": ("seconds", "median")}
    if "test_max_rel_rms_percent" in frame:
        spec["test_max_rel_rms_percent_median"] = ("test_max_rel_rms_percent", "median")
    return frame.groupby(["problem", "algorithm"], sort=False).agg(**spec).reset_index()


# ---- the paper's Tables 2 and 3 from a model ----------------------------------------------------
def paper_table_2(model: dict) -> pd.DataFrame:
    """# MFs per joint input (rows q1..qp) of each FLS of a model dict (model_to_dict)."""
    n_joints = model["structure"]["n_joints"]
    columns = {}
    for name, entry in model["functions"].items():
        if entry["fls"] is None:
            continue
        inputs = [mf["input"] for mf in entry["fls"]["mfs"]]
        columns[name] = [inputs.count(f"q{j}") for j in range(1, n_joints + 1)]
    return pd.DataFrame(columns, index=[f"# MFs for q{j}" for j in range(1, n_joints + 1)], dtype=int)


def signal_range(layout: FuzzyGreyBoxLayout, signal: int) -> tuple[float, float]:
    """The range of FLS input `signal` (an index into [q, dq], as layout.signals) that layout.normalise maps
    onto x in [-1, 1]."""
    p = layout.structure.n_joints
    if signal < p:
        return float(layout.q_lower[signal]), float(layout.q_upper[signal])
    return float(layout.dq_lower[signal - p]), float(layout.dq_upper[signal - p])


def mf_in_signal_units(layout: FuzzyGreyBoxLayout, signal: int, centre: float, spread: float) -> tuple[float, float]:
    """(centre, spread) of an MF given in x, in the units of its input `signal` (q_j or dq_j)."""
    lower, upper = signal_range(layout, signal)
    half = (upper - lower) / 2
    return lower + (centre + 1) * half, spread * half


def paper_table_3(model: dict) -> pd.DataFrame:
    """Per FLS: its constant, MFs (centre, spread in x and in joint units) and rules (consequents in
    the function's units, D = constant + scale * sum_l wbar_l (bias + sum_i a_i x_i), and weights)."""
    layout = model_from_dict(model).layout
    rows = []
    for name, entry in model["functions"].items():
        fls = entry["fls"]
        if fls is None:
            continue
        scale = fls["scale"]
        rows.append({"function": name, "entry": "constant", "value": entry["constant"]})
        c = layout.candidate_names.index(name)
        for mf in fls["mfs"]:
            signal = layout.signals(c)[layout.input_names(c).index(mf["input"])]
            centre_q, spread_q = mf_in_signal_units(layout, signal, mf["centre"], mf["spread"])
            rows.append({"function": name, "entry": f"{mf['input']} MF{mf['mf']}", "centre_x": mf["centre"],
                         "spread_x": mf["spread"], "centre_q": centre_q, "spread_q": spread_q})
        for k, rule in enumerate(fls["rules"], 1):
            premise = " and ".join(f"{q} is MF{j}" for q, j in rule["if"].items()) or "always"
            then = " ".join([f"{scale * rule['then']['bias']:+.6g}"]
                            + [f"{scale * v:+.6g} x_{q}" for q, v in rule["then"].items() if q != "bias"])
            rows.append({"function": name, "entry": f"rule {k}: if {premise}", "consequent": then,
                         "weight": rule["weight"]})
    return pd.DataFrame(rows, columns=["function", "entry", "value", "centre_x", "spread_x", "centre_q", "spread_q",
                                       "consequent", "weight"])


# ---- writing ---------------------------------------------------------------------------------
def write_frame(frame: pd.DataFrame, stem, index: bool = False, title: str | None = None) -> None:
    """stem.csv and stem.md, each atomically."""
    stem = Path(stem)
    write_text_atomic(stem.with_suffix(".csv"), frame.to_csv(index=index, float_format="%.10g"))
    md = frame.to_markdown(index=index, floatfmt=".4g") if len(frame) else "(empty)"
    write_text_atomic(stem.with_suffix(".md"), (f"# {title}\n\n" if title else "") + md + "\n")


def _blank(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.astype(object).where(frame.notna(), None)


def write_tables(analysis: StudyAnalysis, out) -> list[Path]:
    """Tables into OUT; per problem with models also <problem>_model.json and the paper's Tables 2, 3."""
    out = Path(out)
    written = []
    tables = {"runs": (analysis.runs, "Every run: final hypervolume, best error, evaluations to within 1% of "
                                      "the best error of any run, the chosen model"),
              "summary": (analysis.summary, "Per problem and algorithm (medians over seeds)"),
              "rank_tests": (analysis.tests, "Two-sided Mann-Whitney U and Wilcoxon rank-sum tests; A12 = P(a > b)"),
              "hv_curves": (analysis.hv_curves, "Hypervolume against evaluations: median and quartiles"),
              "normalisation": (analysis.normalisation, "Hypervolume normalisation per problem: bounds of the transformed "
                                                        "objective over all final fronts "
                                                        f"(reference point {REF} per normalised objective)")}
    for name, (frame, title) in tables.items():
        write_frame(frame, out / name, title=title)
        written.append(out / f"{name}.csv")
    for key, pa in analysis.problems.items():
        size_name = "n_rules" if "n_rules" in pa.by_size else "complexity"
        write_frame(pa.by_size, out / f"{key}_best_error_by_size",
                    title=f"{key}: best training error among front points with {size_name} <= s")
        pivot = pa.by_size.pivot(index=size_name, columns="algorithm", values="median_best_error")
        write_text_atomic(out / f"{key}_best_error_by_size_median.md",
                          f"# {key}: median over seeds of the best error with {size_name} <= s\n\n"
                          + pivot.to_markdown(floatfmt=".4g") + "\n")
        best = pa.best_run
        if best is None:
            continue
        record = best.record
        meta = {"run": best.name, "algorithm": best.algorithm, "seed": best.seed,
                "F": record["F"][record["chosen"]], "objectives": record["objectives"],
                "test_rel_rms_percent": None if record["test"] is None else record["test"]["rel_rms_percent"],
                "chosen_by": "lowest training error of the runs' chosen models"}
        save_model(model_from_dict(record["model"], source=best.name), out / f"{key}_model.json", meta=meta)
        written.append(out / f"{key}_model.json")
        table_2 = paper_table_2(record["model"])
        write_frame(table_2, out / f"{key}_table2", index=True)
        table_3 = paper_table_3(record["model"])
        write_frame(table_3, out / f"{key}_table3")
        errors = record["test"]["rel_rms_percent"] if record["test"] is not None else []
        error_table = pd.DataFrame({"test_rel_rms_percent": errors},
                                   index=[f"tau{j + 1}" for j in range(len(errors))])
        error_table["paper_bound_percent"] = PAPER_TEST_ERROR_PERCENT
        table_3_md = _blank(table_3).to_markdown(index=False, floatfmt=".5g", missingval="")
        text = (f"# {key}: the best run's chosen model ({best.name})\n\n"
                f"## Table 2: number of MFs per input of each FLS\n\nThis study:\n\n{table_2.to_markdown()}\n\n"
                f"The paper:\n\n{PAPER_TABLE_2.to_markdown()}\n\n"
                f"## Table 3: the FLSs' MFs and rules\n\nThis study (x = 2 (q - q_lower) / (q_upper - q_lower) - 1;"
                f" consequents in the function's units):\n\n{table_3_md}\n\n"
                f"The paper (MF: centre, spread; rule: consequents; weight):\n\n{PAPER_TABLE_3.to_markdown()}\n\n"
                f"## Test-path error (relative RMS per joint) against the paper's < {PAPER_TEST_ERROR_PERCENT}%\n\n"
                f"{error_table.to_markdown(floatfmt='.4g')}\n")
        write_text_atomic(out / f"{key}_tables_2_3.md", text)
        written.append(out / f"{key}_tables_2_3.md")
    return written
