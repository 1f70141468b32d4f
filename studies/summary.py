"""What the main job found: results/README.md, generated from the studies' result files.

    python studies/summary.py [--results results]

Per study: what it shows, its headline figures in one table (read from the study's own tables and summaries)
and links to its tables and figures. A study whose files are missing is listed as not run. Printed, written
atomically, and quoted in the README between its markers (README_BEGIN, README_END); run by ./run.sh after the
studies.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


def _fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.{digits}g}" if isinstance(value, (float, np.floating)) else str(value)


def _table(rows: list[dict]) -> str:
    frame = pd.DataFrame(rows)
    head = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "---|" * len(frame.columns)
    body = ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def preprocessing(folder: Path) -> list[dict]:
    summary = _json(folder / "summary.json")
    table1 = pd.read_csv(folder / "table1.csv")
    return [{"samples": summary["n_samples"], "reduced to": summary["reduction"]["n_selected"],
             "cond of the reduced set": summary["reduction"]["cond"],
             "Table 1 constants": len(table1)}]


def paper_study(folder: Path) -> list[dict]:
    frame = pd.read_csv(folder / "summary.csv")
    return [{"problem": r.problem, "algorithm": r.algorithm, "runs": r.n_runs, "hypervolume (median)": r.hv_median,
             "best error (median)": r.best_error_median,
             "worst joint's test error [%] (median)": r.test_max_rel_rms_percent_median}
            for r in frame.itertuples()]


def paper_ga(folder: Path) -> list[dict]:
    summary = _json(folder / "summary.json")
    return [{"consequents": mode, "budget": summary["budgets"][mode],
             "best error (median)": summary["median_final_best_error"][mode],
             "evaluations to the target (median)": summary["median_evals_to_target"][mode],
             "worst joint's test error [%] (median)": summary["median_worst_joint_test_percent"][mode]}
            for mode in ("evolve", "lsq")]


def generalisation(folder: Path) -> list[dict]:
    frame = pd.read_csv(folder / "robots.csv")
    met = _json(folder / "summary.json")["targets_met"]
    rows = []
    for problem, part in frame.groupby("problem", sort=False):
        family = part["target_max"].iloc[0]
        rows.append({"problem": problem, "robots": len(part), "chosen model, worst joint [%]":
                     f"{part['chosen_max'].min():.3g}-{part['chosen_max'].max():.3g}",
                     "constants only [%]": f"{part['constants_max'].min():.3g}-{part['constants_max'].max():.3g}",
                     "floor [%]": f"{part['floor_max'].min():.3g}-{part['floor_max'].max():.3g}",
                     "target [%]": family})
    return rows + [{"problem": "targets met", "robots": ", ".join(f"{k}: {v}" for k, v in met.items())}]


def real_robots(folder: Path) -> list[dict]:
    rows = []
    for case in ("ur5", "panda", "panda_periodic"):
        path = folder / f"{case}_test_errors.csv"
        if not path.exists():
            continue
        frame = pd.read_csv(path, index_col=0)
        ours = next(i for i in frame.index if i.startswith("backbone + FLS terms"))
        rows.append({"case": case, "classical fit, mean [%]": frame.loc["classical: viscous, Coulomb, offset", "mean"],
                     "weighted classical, mean [%]": frame.loc["classical, weighted least squares", "mean"],
                     "backbone + FLS, mean [%]": frame.loc[ours, "mean"],
                     "noise floor, mean [%]": frame.loc["true model (noise floor)", "mean"]})
    if not rows:
        raise FileNotFoundError(f"no {folder}/CASE_test_errors.csv")
    return rows


def kinova_gen3(folder: Path) -> list[dict]:
    frame = pd.read_csv(folder / "kinova_gen3.csv", keep_default_na=False, na_values=[""])
    rows = {}
    for r in frame.to_dict(orient="records"):
        row = rows.setdefault(r["model"], {"model": r["model"]})
        row[f"{r['test']}, mean j1-6 [%]"] = r["mean j1-6"]
        row["mass matrix PD"] = r["mass matrix PD"] if isinstance(r["mass matrix PD"], str) else ""
    return [{**{k: v for k, v in row.items() if k != "mass matrix PD"}, "mass matrix PD": row["mass matrix PD"]}
            for row in rows.values()]


def excitation(folder: Path) -> list[dict]:
    summary = _json(folder / "summary.json")
    frame = pd.read_csv(folder / "errors.csv")
    rows = []
    for (arm, setting, fit), part in frame.groupby(["arm", "setting", "fit"], sort=False):
        row = {"arm": arm, "setting": setting, "fit": fit}
        for r in part.itertuples():
            row[f"{r.path} {r.seconds:g} s [%]"] = r.mean_error_percent
        target = summary["targets"].get(arm) if setting == "simulate" and fit == "viscous" else None
        row["planned 20 s at least as good as random 60 s"] = "-" if target is None else target["met"]
        rows.append(row)
    return rows


def control(folder: Path) -> list[dict]:
    frame = pd.read_csv(folder / "ratios.csv")
    frame = frame[(frame["chosen"]) & (frame["controller"] == "model")]
    return [{"robot": r.robot, "case": r.case, "noise": r.noise, "PID alone / PID + model (RMS error)": r.pid_over_model,
             "model / true model (RMS error)": r.model_over_true} for r in frame.itertuples()]


STUDIES = (  # folder, title, what it shows, headline rows, files to link
    ("preprocessing", "Preprocessing (Table 1, section 4)",
     "The paper's SCARA simulated (55,000 samples at 5 ms), its constant model by SVD least squares "
     "against Table 1, and the greedy SVD reduction of the training set.", preprocessing,
     ("table1.md", "baselines.md", "reduction_history.png", "test_errors.png")),
    ("paper_study", "The paper's GA against NSGA-II and SMS-EMOA",
     "Every algorithm and seed on the SCARA with the project's problem and the paper-faithful one.", paper_study,
     ("summary.md", "scara_fronts.png", "scara_hv.png", "scara_paper_fronts.png", "scara_tables_2_3.md")),
    ("paper_ga", "The paper's GA: evolved against least-squares consequents",
     "The multi-population GA of the paper with consequents in the chromosome (300,000 evaluations) and "
     "with consequents by least squares.", paper_ga, ("runs.md", "best_error_curves.png")),
    ("generalisation", "Generalisation to robots no setting was tuned on",
     "Drawn SCARAs and 2-link arms, the double pendulum, UR5 and Panda: worst joint's test error.",
     generalisation, ("robots.md", "test_errors.png")),
    ("real_robots", "Raw logs with a known answer",
     "UR5 and Panda with drawn Coulomb and Stribeck friction, logged as a logger writes them: mean test error.",
     real_robots, ("ur5_test_errors.md", "panda_test_errors.md", "panda_periodic_test_errors.md", "fronts.png")),
    ("real_robots", "Real logs: Kinova Gen3",
     "Six training files, two test trajectories; joints 1-6 (joint 7 has no torque sensor).", kinova_gen3,
     ("kinova_gen3.md", "kinova_gen3_torques.png")),
    ("excitation", "Planned excitation against random paths",
     "Mean test error over joints against robot time, planned trajectories and random paths (mean over the "
     "noise seeds); the target compares 20 s of plan with 60 s of random path in simulate's setting.", excitation,
     ("errors.md", "plans.md", "errors.png")),
    ("control", "Tracking with the identified model's feedforward",
     "PID alone against PID + the chosen model's feedforward on a test path.", control, ("tracking.md", "ratios.md")),
)


def summary_text(results: Path) -> str:
    parts = ["# Results of the main job", "",
             "Generated by `python studies/summary.py` from the files of each folder (`./run.sh` runs it last); "
             "do not edit by hand.", ""]
    for folder_name, title, shows, headline, files in STUDIES:
        folder = results / folder_name
        parts += [f"## {title} (`{folder_name}/`)", "", shows, ""]
        try:
            rows = headline(folder)
        except (OSError, KeyError, ValueError, StopIteration) as err:
            parts += [f"Not run yet, or its files are incomplete ({type(err).__name__}: {err}).", ""]
            continue
        parts += [_table(rows), ""]
        links = [f"[{name}]({folder_name}/{name})" for name in files if (folder / name).exists()]
        if links:
            parts += ["Files: " + ", ".join(links), ""]
    return "\n".join(parts)


README_BEGIN = "<!-- results: generated by studies/summary.py from results/README.md; do not edit -->"
README_END = "<!-- end of the generated results -->"


def quoted_in_readme(readme: str, text: str) -> str:
    """`readme` with the part between README_BEGIN and README_END replaced by the summary `text` (its title left
    out, headings one level down, links from the repository's root); ValueError without both markers."""
    if readme.count(README_BEGIN) != 1 or readme.count(README_END) != 1 \
            or readme.index(README_BEGIN) > readme.index(README_END):
        raise ValueError(f"the README needs one {README_BEGIN!r} line and, after it, one {README_END!r} line")
    body = []
    for line in text.splitlines()[2:]:
        line = "#" + line if line.startswith("## ") else line
        body.append(re.sub(r"\]\((?!https?:)", "](results/", line))
    head, rest = readme.split(README_BEGIN)
    tail = rest.split(README_END)[1]
    return head + README_BEGIN + "\n" + "\n".join(body).strip() + "\n\n" + README_END + tail


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=ROOT / "results")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md",
                        help="the README whose generated part quotes the summary")
    args = parser.parse_args(argv)
    from gfid_moo.atomic import write_text_atomic

    text = summary_text(args.results)
    write_text_atomic(args.results / "README.md", text)
    write_text_atomic(args.readme, quoted_in_readme(args.readme.read_text(), text))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
