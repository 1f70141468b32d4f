"""What a tracking comparison reports: per-joint errors and torques, ratios against the PID alone and the true model,
a figure."""
from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from gfid_moo.atomic import atomic_path
from gfid_moo.control.tracking import Tracking, TrackingTask

ENVELOPE_S = 0.1  # the figure draws max |e| over windows of this length
BASELINE, REFERENCE = "pid", "true"


def units(task: TrackingTask) -> tuple[list[str], list[str]]:
    """(error, torque) unit per joint."""
    prismatic = task.robot.prismatic
    return ["m" if p else "rad" for p in prismatic], ["N" if p else "N m" for p in prismatic]


def tracking_table(runs: list[Tracking], task: TrackingTask) -> pd.DataFrame:
    """One row per controller and joint: RMS and max |q - q_d|, RMS torque."""
    error_unit, torque_unit = units(task)
    rows = []
    for run in runs:
        for j in range(task.robot.n_joints):
            rows.append({"controller": run.controller, "joint": j + 1, "rms_error": run.rms_error[j],
                         "max_error": run.max_error[j], "error_unit": error_unit[j],
                         "rms_torque": run.rms_torque[j], "torque_unit": torque_unit[j]})
    return pd.DataFrame(rows)


def ratios(runs: list[Tracking]) -> dict[str, dict]:
    """Per model: RMS error of the PID alone over the model's, and the model's over the true model's, per joint
    and for the worst joint."""
    by_name = {run.controller: run for run in runs}
    out = {}
    for run in runs:
        if run.controller in (BASELINE, REFERENCE):
            continue
        lower = by_name[BASELINE].rms_error / run.rms_error
        above_true = run.rms_error / by_name[REFERENCE].rms_error
        out[run.controller] = {"pid_over_model": lower.tolist(), "model_over_true": above_true.tolist(),
                               "worst_pid_over_model": float(lower.min()),
                               "worst_model_over_true": float(above_true.max())}
    return out


def summary(runs: list[Tracking], task: TrackingTask, settings: dict) -> dict:
    """Settings, per-controller figures and ratios, as one JSON-ready dict (no timing: the same run gives the
    same file)."""
    gains = task.gains()
    error_unit, torque_unit = units(task)
    q_std, dq_std, _ = task.noise.stds(task.robot.prismatic)
    return {
        "robot": task.robot.name, "n_joints": task.robot.n_joints, **settings,
        "path": {**settings.get("path", {}), "duration_s": task.duration_s, "period_s": task.path.period_s,
                 "n_harmonics": task.path.n_harmonics},
        "control": {"rate_hz": task.control_rate_hz, "integrator": "explicit midpoint, one step per control period",
                    "hold": "zero-order", "warmup_s": task.n_warmup * task.h_s,
                    "feedforward": "the model's tau(q_d, dq_d, ddq_d) at the middle of each control period",
                    "pid": {"bandwidth_rad_s": task.bandwidth_rad_s, "kp": gains.kp.tolist(),
                            "kd": gains.kd.tolist(), "ki": gains.ki.tolist()}},
        "noise": None if task.noise.is_none else {"position_std": q_std.tolist(), "velocity_std": dq_std.tolist(),
                                                  "seed": task.seed},
        "units": {"error": error_unit, "torque": torque_unit},
        "controllers": {run.controller: {"rms_error": run.rms_error.tolist(), "max_error": run.max_error.tolist(),
                                         "rms_torque": run.rms_torque.tolist()} for run in runs},
        "ratios": ratios(runs),
    }


def tracking_figure(runs: list[Tracking], task: TrackingTask, path) -> None:
    """|q - q_d| over time per joint (max over ENVELOPE_S windows, log scale), every controller; written atomically."""
    p = task.robot.n_joints
    error_unit, _ = units(task)
    window = max(1, int(round(ENVELOPE_S * task.control_rate_hz)))
    fig = Figure(figsize=(9, 1.6 + 1.5 * p))
    axes = np.atleast_1d(fig.subplots(p, 1, sharex=True))
    for run in runs:
        n = len(run.t_s) // window * window
        envelope = np.abs(run.error[:n]).reshape(-1, window, p).max(axis=1)
        t = run.t_s[:n:window]
        for j, ax in enumerate(axes):
            ax.plot(t, np.maximum(envelope[:, j], 1e-12), lw=0.7, label=run.controller)
    for j, ax in enumerate(axes):
        ax.set_yscale("log")
        ax.set_ylabel(f"|e{j + 1}| [{error_unit[j]}]")
        ax.grid(True, which="major", lw=0.3)
    axes[0].legend(fontsize=8, ncol=len(runs), loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False)
    axes[-1].set_xlabel("t [s]")
    noise = "noise-free" if task.noise.is_none else "the data generation's sensor noise"
    fig.suptitle(f"{task.robot.name}: tracking error at {task.control_rate_hz:g} Hz, {noise} "
                 f"(max over {1000 * window / task.control_rate_hz:g} ms)", fontsize=10, x=0.02, ha="left")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
