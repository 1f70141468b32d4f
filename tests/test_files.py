import numpy as np
import pandas as pd
import pytest

from gfid_moo.cli import main
from gfid_moo.data.files import joint_data_frame, read_joint_data, write_joint_data
from gfid_moo.data.joint_data import DataError, JointData

from conftest import random_joint_data


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_data_files_round_trip_exactly(tmp_path, suffix):
    data = random_joint_data(50, 3, seed=2)
    path = write_joint_data(data, tmp_path / f"data{suffix}")
    loaded = read_joint_data(path)
    for name in ("t_s", "q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(data, name))


def test_missing_accelerations_are_estimated_from_the_velocity(tmp_path):
    t = np.arange(400) * 0.005
    q = np.column_stack([np.sin(t), 0.5 * np.cos(2 * t)])
    dq = np.column_stack([np.cos(t), -np.sin(2 * t)])
    frame = joint_data_frame(JointData(t, q, dq, np.zeros_like(q), q.copy()))
    frame.drop(columns=["ddq1", "ddq2"]).to_csv(tmp_path / "no_ddq.csv", index=False)
    loaded = read_joint_data(tmp_path / "no_ddq.csv")
    expected = np.column_stack([-np.sin(t), -2 * np.cos(2 * t)])[10:-10]  # the filter's edges left out
    np.testing.assert_allclose(loaded.t_s, t[10:-10])
    np.testing.assert_allclose(loaded.ddq[10:-10], expected[10:-10], atol=1e-5)
    assert loaded.meta["accelerations"] == "estimated"


def write_frame(tmp_path, frame, name="bad.csv"):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def good_frame(n=30, p=2):
    return joint_data_frame(random_joint_data(n, p, seed=1))


@pytest.mark.parametrize("damage, message", [
    (lambda f: f.drop(columns=["tau2"]), "missing column 'tau2'"),
    (lambda f: f.drop(columns=["t"]), "missing column 't'"),
    (lambda f: f.drop(columns=["q1", "q2"]), "missing column 'q1'"),
    (lambda f: f.assign(dq3=0.0), "column 'dq3' beyond q1..q2"),
    (lambda f: f.assign(q2=f["q2"].where(f.index != 7, np.nan)), "column 'q2' row 7: 'nan'"),
    (lambda f: f.assign(tau1=f["tau1"].where(f.index != 4, np.inf)), "column 'tau1' row 4"),
    (lambda f: f.assign(dq1=f["dq1"].astype(object).where(f.index != 3, "oops")), "column 'dq1' row 3: 'oops'"),
    (lambda f: f.assign(t=f["t"].where(f.index != 5, f["t"][4])), "column 't' row 5: time does not increase"),
    (lambda f: f.assign(t=f["t"] + np.where(f.index >= 10, 0.001, 0.0)).drop(columns=["ddq1", "ddq2"]),
     "column 't' row 10: non-uniform"),
])
def test_bad_files_name_the_file_column_and_row(tmp_path, damage, message):
    path = write_frame(tmp_path, damage(good_frame()))
    with pytest.raises(DataError, match=message) as error:
        read_joint_data(path)
    assert "bad.csv" in str(error.value)


def test_mismatched_joint_count_is_rejected(tmp_path):
    path = write_frame(tmp_path, good_frame(p=3))
    with pytest.raises(DataError, match="has 3 joints, expected 4"):
        read_joint_data(path, n_joints=4)


@pytest.mark.parametrize("content, message", [
    (b"\x00\x01garbage", "cannot read as parquet"),
    (b"", "cannot read as parquet"),
])
def test_corrupt_parquet_files_are_rejected(tmp_path, content, message):
    path = tmp_path / "broken.parquet"
    path.write_bytes(content)
    with pytest.raises(DataError, match=message):
        read_joint_data(path)


def test_unknown_file_type_and_missing_file_are_rejected(tmp_path):
    with pytest.raises(DataError, match="unknown file type '.xlsx'"):
        read_joint_data(tmp_path / "data.xlsx")
    with pytest.raises(DataError, match="no such file"):
        read_joint_data(tmp_path / "absent.csv")


def test_cli_reports_bad_input_with_exit_code_2(tmp_path, capsys):
    path = write_frame(tmp_path, good_frame().drop(columns=["dq1"]))
    assert main(["lsq", str(path)]) == 2
    assert "missing column 'dq1'" in capsys.readouterr().err


def test_cli_lsq_and_reduce_print_json(tmp_path, capsys):
    data = random_joint_data(400, 2, seed=3)
    rng = np.random.default_rng(0)
    data = JointData(data.t_s, data.q, data.dq, data.ddq, rng.normal(size=data.tau.shape))
    path = write_joint_data(data, tmp_path / "data.parquet")
    assert main(["lsq", str(path), "--json"]) == 0
    assert '"cond"' in capsys.readouterr().out
    assert main(["reduce", str(path), "--json", "--out", str(tmp_path / "reduced.csv")]) == 0
    summary = pd.read_json(__import__("io").StringIO(capsys.readouterr().out), typ="series")
    assert summary["n_samples_in"] == 400 and 0 < summary["n_selected"] <= 400
    assert len(read_joint_data(tmp_path / "reduced.csv").t_s) == summary["n_selected"]
