"""The tracking comparison of model files, as `gfid-moo control` and the control study run it: the PID alone,
with each model's feedforward and with the true model's, on a path none was trained on; the report written to
tracking.csv, tracking.json and tracking.png."""
from __future__ import annotations

import time
from dataclasses import dataclass

import pandas as pd

from gfid_moo.atomic import check_output_dir, json_text, write_text_atomic
from gfid_moo.control.report import summary, tracking_figure, tracking_table
from gfid_moo.control.tracking import TrackingTask, check_model, check_model_robot, compare_controllers, tracking_path
from gfid_moo.data.files import write_table
from gfid_moo.data.simulation import NoiseModel
from gfid_moo.greybox.model_file import load_model, recorded_robot
from gfid_moo.robots import load_robot

OUTPUTS = ("tracking.csv", "tracking.json", "tracking.png")


@dataclass(frozen=True)
class Comparison:
    task: TrackingTask
    table: pd.DataFrame
    report: dict
    seconds: float


def compare_model_files(robot: str, files: dict[str, str], out, path: str, seed: int, duration_s: float,
                        noise: bool = True, progress=None) -> Comparison:
    """Tracks `path` (a kind of tracking_path) with the robot (name or URDF file) under the models of `files`
    ({"model": file, "constants": file}) and writes OUTPUTS to `out`; `noise`: the data generation's sensor
    noise, else none."""
    out = check_output_dir(out, inputs=[*files.values(), robot], files=OUTPUTS)
    arm = load_robot(robot)
    models = {name: load_model(file) for name, file in files.items()}
    for name, model in models.items():
        label = f"{files[name]} (--{name})" if name == "constants" else files[name]
        check_model(model, arm, label)
        check_model_robot(recorded_robot(files[name]), robot, label)
    task = TrackingTask(arm, tracking_path(arm, path, duration_s, seed), duration_s,
                        noise=NoiseModel() if noise else NoiseModel.none(), seed=seed)
    start = time.perf_counter()
    runs = compare_controllers(task, models, progress)
    seconds = time.perf_counter() - start
    table = tracking_table(runs, task)
    report = summary(runs, task, {"models": dict(files), "path": {"kind": path, "seed": seed}})
    out.mkdir(parents=True, exist_ok=True)
    write_table(table, out / "tracking.csv")
    write_text_atomic(out / "tracking.json", json_text(report) + "\n")
    tracking_figure(runs, task, out / "tracking.png")
    return Comparison(task, table, report, seconds)
