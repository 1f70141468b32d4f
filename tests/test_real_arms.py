"""Real arms' logs as users have them: their column names, dead sensors, one short file, models that travel."""
import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from gfid_moo.cli import main
from gfid_moo.data.files import read_experiments, read_joint_data, write_joint_data
from gfid_moo.data.joint_data import DataError
from gfid_moo.data.preparation import LogOptions
from gfid_moo.data.simulation import random_test_path
from gfid_moo.greybox.model_file import load_model
from gfid_moo.robots import load_robot
from gfid_moo.robots.urdf import example_robot_path

KINOVA_COLUMNS = "t=Time,q=Position{i},dq=Velocity{i},tau=Torque{i}"


def kinova_style_log(path, n_samples=600, seed=0, robot="ur5", dead_joint=None):
    """A log named as the Kinova's: Time in ms, Position/Velocity/Torque{i}, other columns beside."""
    data = random_test_path(load_robot(robot), n_samples=n_samples, seed=seed, dt_s=0.001)
    frame = pd.DataFrame({"Time": np.arange(n_samples)})
    for j in range(data.n_joints):
        frame[f"Position{j + 1}"] = data.q[:, j]
        frame[f"Velocity{j + 1}"] = data.dq[:, j]
        frame[f"Torque{j + 1}"] = 0.0 if j == dead_joint else data.tau[:, j]
        frame[f"Temp{j + 1}"] = 30.0
    frame.to_csv(path, index=False)
    return data


def test_a_column_map_and_a_time_unit_read_a_log_as_it_is_named(tmp_path):
    data = kinova_style_log(tmp_path / "log.csv")
    options = LogOptions(columns=KINOVA_COLUMNS, time_scale=0.001, trim_edges=False)
    read, _ = read_experiments([tmp_path / "log.csv"], options)
    np.testing.assert_allclose(read.t_s, np.arange(600) * 0.001)
    np.testing.assert_allclose(read.q, data.q, atol=1e-5)  # the Savitzky-Golay filter of the estimated ddq
    assert any("6 other column(s) ignored" in n for n in read.meta["notes"])


@pytest.mark.parametrize("columns, scale, message", [
    ("t=Time,q=Pos{i},dq=Velocity{i},tau=Torque{i}", 0.001, "missing column 'Pos1'"),
    ("t=Time,q=Position{j}", 0.001, r"unknown placeholder \{j\}"),
    ("t=Time,q=Position", 0.001, r"needs the placeholder \{i\}"),
    ("t=Clock,q=Position{i},dq=Velocity{i},tau=Torque{i}", 0.001, "missing column 'Clock'"),
    ("x=Time", 0.001, "unknown key 'x'"),
    (KINOVA_COLUMNS, 0.0, "time_scale must be a finite number > 0"),
    (KINOVA_COLUMNS, -1.0, "time_scale must be a finite number > 0"),
])
def test_bad_column_maps_get_one_line_errors(tmp_path, capsys, columns, scale, message):
    kinova_style_log(tmp_path / "log.csv", n_samples=200)
    assert main(["lsq", str(tmp_path / "log.csv"), "--columns", columns, "--time-scale", str(scale)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert re.search(message, err)


def test_a_problem_file_takes_the_column_map_as_a_table(tmp_path):
    from gfid_moo.problems.definition import ProblemDefinition

    kinova_style_log(tmp_path / "log.csv")
    (tmp_path / "p.toml").write_text('[data]\nfile = "log.csv"\ntime_scale = 0.001\n'
                                     'columns = { t = "Time", q = "Position{i}", dq = "Velocity{i}", tau = "Torque{i}" }\n')
    data, _ = ProblemDefinition.from_toml(tmp_path / "p.toml").load_data()
    assert data.n_joints == 6 and data.t_s[-1] == pytest.approx(0.599 - 0.010)  # the filter's edge left out


def test_a_file_whose_torques_are_all_constant_is_refused_for_training_naming_it(tmp_path):
    data = random_test_path(load_robot("vertical_arm"), n_samples=200, seed=0)
    frame = pd.DataFrame({"t": data.t_s, "q1": data.q[:, 0], "q2": data.q[:, 1], "dq1": data.dq[:, 0],
                          "dq2": data.dq[:, 1], "tau1": 0.0, "tau2": 0.0})
    frame.to_csv(tmp_path / "no_torque.csv", index=False)
    with pytest.raises(DataError, match="no_torque.csv: every torque column is constant"):
        read_experiments([tmp_path / "no_torque.csv"])
    assert read_joint_data(tmp_path / "no_torque.csv", require_torque=False).meta["torque"] == "constant"


def test_a_dead_torque_sensor_is_reported_as_no_measurement_never_a_percentage(tmp_path, capsys):
    kinova_style_log(tmp_path / "train.csv", n_samples=3000, seed=1, dead_joint=5)
    kinova_style_log(tmp_path / "test.csv", n_samples=800, seed=2, dead_joint=5)
    assert main(["baseline", str(tmp_path / "train.csv"), "--urdf", "ur5", "--columns", KINOVA_COLUMNS,
                 "--time-scale", "0.001", "--test", str(tmp_path / "test.csv"), "--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["unmeasured_torques"] == ["tau6"]
    assert "tau6: no torque measurement" in captured.err
    for row in summary["models"].values():
        assert row["test_rel_rms_percent"][5] is None and row["training_rel_rms_percent"][5] is None
        assert all(v is not None for v in row["test_rel_rms_percent"][:5])


def test_one_file_that_cannot_separate_the_unknowns_still_gets_a_model_and_a_list_of_what_it_lacks(tmp_path, capsys):
    robot = load_robot("vertical_arm")
    data = random_test_path(robot, n_samples=2000, seed=0)
    one_way = data.__class__(data.t_s, data.q, np.abs(data.dq) + 0.05, data.ddq, data.tau, source="one way")
    write_joint_data(one_way, tmp_path / "one_way.csv")
    assert main(["baseline", str(tmp_path / "one_way.csv"), "--urdf", "vertical_arm", "--json",
                 "--out", str(tmp_path / "out")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rank"] < len(summary["consistent"]["relative_std"])  # the classical fit: minimum norm
    assert summary["consistent"]["undetermined"]
    assert (tmp_path / "out" / "model.json").exists() and (tmp_path / "out" / "classical_model.json").exists()


def test_a_model_on_a_urdf_backbone_predicts_from_any_folder_without_the_urdf(tmp_path, monkeypatch, capsys):
    urdf = tmp_path / "arm" / "robot.urdf"
    urdf.parent.mkdir()
    shutil.copy(example_robot_path("ur5"), urdf)
    data = random_test_path(load_robot(str(urdf)), n_samples=1500, seed=0)
    write_joint_data(data, tmp_path / "train.csv")
    monkeypatch.chdir(tmp_path / "arm")
    assert main(["baseline", "../train.csv", "--urdf", "robot.urdf", "--out", str(tmp_path / "fit")]) == 0
    before = load_model(tmp_path / "fit" / "model.json").predict(data)
    shutil.rmtree(tmp_path / "arm")
    monkeypatch.chdir(tmp_path)
    assert main(["predict", str(tmp_path / "fit" / "model.json"), "train.csv", "--out", "pred.csv"]) == 0
    np.testing.assert_allclose(pd.read_csv(tmp_path / "pred.csv")[[f"tau{j + 1}" for j in range(6)]].to_numpy(),
                               before, rtol=1e-12, atol=1e-12)
    spec = json.loads((tmp_path / "fit" / "model.json").read_text())
    spec["structure"]["rigid_body"]["urdf"]["text"] += " "
    (tmp_path / "changed.json").write_text(json.dumps(spec))
    assert main(["predict", str(tmp_path / "changed.json"), "train.csv", "--out", "pred2.csv"]) == 2
    assert "does not match its sha256" in capsys.readouterr().err


def test_identify_chooses_a_model_with_a_positive_definite_mass_matrix_and_says_so(tmp_path):
    robot = load_robot("vertical_arm")
    write_joint_data(random_test_path(robot, n_samples=2400, seed=0), tmp_path / "train.csv")
    (tmp_path / "p.toml").write_text('[data]\nfile = "train.csv"\n[structure]\nname = "rigid_body"\n'
                                     'robot = "vertical_arm"\n[reduction]\nenabled = false\n'
                                     '[fuzzy]\ncandidates = "all"\ninputs = "own"\nmfs_per_input = [1, 3]\n')
    assert main(["identify", "--problem", str(tmp_path / "p.toml"), "--evals", "60", "--pop-size", "10",
                 "--quiet", "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["chosen"]["mass_matrix"]["positive_definite"]
    assert summary["chosen"]["cv_error_percent"] >= 0 and "undetermined" in summary["backbone"]
    assert "physical_parameters" in summary["chosen"]
