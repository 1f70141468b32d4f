"""Bad input, bad paths and signals at the edges of the command line."""
import json
import os
import stat
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gfid_moo.cli import main
from gfid_moo.data.files import joint_data_frame, read_joint_data, write_joint_data
from gfid_moo.data.joint_data import DataError

from conftest import random_joint_data


def good_frame(n=30, p=2):
    return joint_data_frame(random_joint_data(n, p, seed=1))


def write(frame, path):
    if path.suffix == ".csv":
        frame.to_csv(path, index=False)
    else:
        frame.to_parquet(path, index=False)
    return path


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


# ---- item 1, 2: booleans and datetimes are not numbers -----------------------------------------

@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_boolean_column_is_refused_naming_file_and_column(tmp_path, suffix):
    frame = good_frame()
    frame["dq1"] = frame["dq1"] > 0
    path = write(frame, tmp_path / f"bool{suffix}")
    with pytest.raises(DataError, match="column 'dq1'.*boolean") as error:
        read_joint_data(path)
    assert path.name in str(error.value)


def test_a_datetime_time_column_is_refused_naming_file_and_column(tmp_path):
    frame = good_frame()
    frame["t"] = pd.Timestamp("2026-01-01") + pd.to_timedelta(frame["t"], unit="s")
    path = write(frame, tmp_path / "dates.parquet")
    with pytest.raises(DataError, match="column 't' holds datetime64") as error:
        read_joint_data(path)
    assert "dates.parquet" in str(error.value)


# ---- item 3, 4: overflow and NaN constants -----------------------------------------------------

@pytest.mark.parametrize("column", ["tau2", "q1", "dq2", "ddq1"])
def test_a_huge_value_is_refused_naming_file_column_and_row(tmp_path, column):
    frame = good_frame()
    frame.loc[11, column] = 1e300
    path = write(frame, tmp_path / "huge.csv")
    with pytest.raises(DataError, match=f"column '{column}' row 11: 1e\\+300 is out of range") as error:
        read_joint_data(path)
    assert "huge.csv" in str(error.value)


def scara_like_file(tmp_path, name="train.csv", n=300, seed=3, tau=True):
    """Random 4-joint data whose torque is exactly a constant model of scara_paper."""
    from gfid_moo.greybox.regressor import torques
    from gfid_moo.greybox.structure import load_structure

    data = random_joint_data(n, 4, seed=seed)
    structure = load_structure("scara_paper", 4)
    x = np.linspace(1.0, 2.0, structure.n_unknowns)
    frame = joint_data_frame(data)
    for j, column in enumerate(torques(structure, data, x).T):
        frame[f"tau{j + 1}"] = column
    if not tau:
        frame = frame.drop(columns=[f"tau{j + 1}" for j in range(4)])
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path, x


def test_lsq_json_is_refused_for_huge_torques_and_never_prints_infinity(tmp_path, capsys):
    path, _ = scara_like_file(tmp_path)
    frame = pd.read_csv(path)
    frame.loc[30, "tau2"] = 1e300
    frame.to_csv(path, index=False)
    err = one_line_error(capsys, ["lsq", str(path), "--structure", "scara_paper", "--json"])
    assert "train.csv" in err and "'tau2' row 30" in err
    from gfid_moo.cli import _json

    assert json.loads(_json({"cond": float("inf"), "x": [np.float64("nan"), 1.0]})) == {"cond": None,
                                                                                        "x": [None, 1.0]}


def test_a_nan_constant_in_a_model_file_is_refused_naming_file_and_key(tmp_path, capsys):
    path, _ = scara_like_file(tmp_path)
    model = tmp_path / "model.json"
    assert main(["lsq", str(path), "--structure", "scara_paper", "--out", str(model)]) == 0
    text = model.read_text()
    spec = json.loads(text)
    spec["functions"]["D12"]["constant"] = float("nan")
    model.write_text(json.dumps(spec))
    capsys.readouterr()
    err = one_line_error(capsys, ["predict", str(model), str(path), "--out", str(tmp_path / "p.csv")])
    assert "model.json" in err and "functions.D12.constant" in err
    assert not (tmp_path / "p.csv").exists()


# ---- item 10: file names in decoding and size errors -------------------------------------------

def test_a_non_utf8_model_file_is_refused_naming_the_file(tmp_path, capsys):
    path, _ = scara_like_file(tmp_path)
    model = tmp_path / "latin.json"
    model.write_bytes(b'{"format": "caf\xe9"}')
    err = one_line_error(capsys, ["predict", str(model), str(path), "--out", str(tmp_path / "p.csv")])
    assert "latin.json" in err and "UTF-8" in err


def test_a_non_utf8_toml_file_is_refused_naming_the_file(tmp_path, capsys):
    path, _ = scara_like_file(tmp_path)
    structure = tmp_path / "latin.toml"
    structure.write_bytes(b'label = "caf\xe9"\nn_joints = 4\nunknowns = "generic"\n')
    err = one_line_error(capsys, ["lsq", str(path), "--structure", str(structure)])
    assert "latin.toml" in err and "UTF-8" in err


def test_reduce_on_too_few_samples_names_the_file(tmp_path, capsys):
    path, _ = scara_like_file(tmp_path, name="tiny.csv", n=2)
    err = one_line_error(capsys, ["reduce", str(path), "--structure", "scara_paper"])
    assert "tiny.csv" in err and "K*p = 8 equations" in err


# ---- item 18: lsq --out writes a constant model for predict -------------------------------------

def test_lsq_out_writes_a_constant_model_that_predict_uses(tmp_path, capsys):
    path, x = scara_like_file(tmp_path)
    model = tmp_path / "const.json"
    assert main(["lsq", str(path), "--structure", "scara_paper", "--out", str(model)]) == 0
    spec = json.loads(model.read_text())
    np.testing.assert_allclose([spec["functions"][n]["constant"] for n in spec["structure"]["unknowns"]], x,
                               rtol=1e-8)
    assert main(["predict", str(model), str(path), "--out", str(tmp_path / "pred.csv")]) == 0
    predicted = pd.read_csv(tmp_path / "pred.csv")
    measured = pd.read_csv(path)
    np.testing.assert_allclose(predicted[["tau1", "tau2", "tau3", "tau4"]], measured[["tau1", "tau2", "tau3", "tau4"]],
                               rtol=1e-7, atol=1e-8)


# ---- item 16: predict without measured torques --------------------------------------------------

def test_predict_accepts_a_file_without_tau_and_compares_only_where_tau_is_given(tmp_path, capsys):
    path, _ = scara_like_file(tmp_path)
    model = tmp_path / "const.json"
    assert main(["lsq", str(path), "--structure", "scara_paper", "--out", str(model)]) == 0
    no_tau, _ = scara_like_file(tmp_path, name="path.csv", tau=False)
    capsys.readouterr()
    assert main(["predict", str(model), str(no_tau), "--out", str(tmp_path / "pred.csv")]) == 0
    out = capsys.readouterr().out
    assert "relative RMS" not in out
    expected = pd.read_csv(path)[["tau1", "tau2", "tau3", "tau4"]]
    np.testing.assert_allclose(pd.read_csv(tmp_path / "pred.csv")[expected.columns], expected, rtol=1e-7, atol=1e-8)
    assert main(["predict", str(model), str(path), "--out", str(tmp_path / "pred2.csv")]) == 0
    assert "relative RMS error" in capsys.readouterr().out


def test_a_file_without_tau_is_still_refused_where_torque_is_required(tmp_path):
    no_tau, _ = scara_like_file(tmp_path, name="path.csv", tau=False)
    with pytest.raises(DataError, match="path.csv: missing column 'tau1'"):
        read_joint_data(no_tau)


# ---- item 8: output paths are checked before the work -------------------------------------------

def bad_outputs(tmp_path):
    (tmp_path / "folder.csv").mkdir()
    (tmp_path / "plain.txt").write_text("x")
    return {"directory": (tmp_path / "folder.csv", "is a directory"),
            "parent is a file": (tmp_path / "plain.txt" / "out.csv", "plain.txt is not a directory")}


def commands(tmp_path, data, model, out):
    return {"simulate": ["simulate", "--samples", "100000", "--out", str(out)],
            "lsq": ["lsq", str(data), "--structure", "scara_paper", "--out", str(out)],
            "reduce": ["reduce", str(data), "--structure", "scara_paper", "--out", str(out)],
            "predict": ["predict", str(model), str(data), "--out", str(out)]}


@pytest.mark.parametrize("command", ["simulate", "lsq", "reduce", "predict"])
@pytest.mark.parametrize("case", ["directory", "parent is a file"])
def test_a_bad_output_path_is_refused_before_the_work(tmp_path, capsys, monkeypatch, command, case):
    data, _ = scara_like_file(tmp_path)
    model = tmp_path / "const.json"
    assert main(["lsq", str(data), "--structure", "scara_paper", "--out", str(model)]) == 0
    out, message = bad_outputs(tmp_path)[case]

    def no_work(*args, **kwargs):
        raise AssertionError("the work started before the output path was checked")

    import gfid_moo.data.files
    import gfid_moo.robots

    monkeypatch.setattr(gfid_moo.robots, "load_robot", no_work)
    monkeypatch.setattr(gfid_moo.data.files, "read_joint_data", no_work)
    capsys.readouterr()
    err = one_line_error(capsys, commands(tmp_path, data, model, out)[command])
    assert str(out) in err and message in err


def test_a_read_only_output_directory_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    import os

    from gfid_moo.atomic import OutputPathError, check_output_dir, check_output_file

    data, _ = scara_like_file(tmp_path)
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == locked else real_access(p, mode))
    with pytest.raises(OutputPathError, match="locked is not writable"):
        check_output_file(locked / "a" / "reduced.csv")
    with pytest.raises(OutputPathError, match="locked: directory is not writable"):
        check_output_dir(locked)
    with pytest.raises(OutputPathError, match="plain.txt: exists and is not a directory"):
        (tmp_path / "plain.txt").write_text("x")
        check_output_dir(tmp_path / "plain.txt")
    err = one_line_error(capsys, ["reduce", str(data), "--structure", "scara_paper",
                                  "--out", str(locked / "reduced.csv")])
    assert "reduced.csv" in err and "not writable" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_a_chmod_read_only_directory_is_refused(tmp_path):
    from gfid_moo.atomic import OutputPathError, check_output_file

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        with pytest.raises(OutputPathError, match="not writable"):
            check_output_file(locked / "x.csv")
    finally:
        locked.chmod(0o755)


# ---- item 13: the atomic writer honours the umask -----------------------------------------------

@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomically_written_files_honour_the_umask(tmp_path, umask):
    from gfid_moo.atomic import write_text_atomic

    old = os.umask(umask)
    try:
        path = write_text_atomic(tmp_path / "model.json", "{}")
        write_joint_data(random_joint_data(5, 1), tmp_path / "d.parquet")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert stat.S_IMODE((tmp_path / "d.parquet").stat().st_mode) == 0o666 & ~umask


# ---- item 9: SIGINT and SIGTERM -----------------------------------------------------------------

def run_python(code: str, cwd):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


def test_sigint_during_simulate_gives_one_line_and_status_130(tmp_path):
    done = run_python(
        "import os, signal, sys\n"
        "import gfid_moo.cli as cli\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"  # a background job inherits SIGINT ignored
        "cli.Progress.__call__ = lambda self, fraction: os.kill(os.getpid(), signal.SIGINT)\n"
        "sys.exit(cli.main(['simulate', '--samples', '2000', '--out', 'x.csv']))\n", tmp_path)
    assert done.returncode == 130
    assert done.stderr.strip() == "gfid-moo simulate: interrupted (SIGINT)"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_sigterm_during_a_write_removes_the_temporary_file_and_gives_status_143(tmp_path, suffix):
    done = run_python(
        "import os, signal, sys\n"
        "import pandas as pd\n"
        "import gfid_moo.cli as cli\n"
        "def killed(self, path, *args, **kwargs):\n"
        "    open(path, 'w').write('half a file')\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "pd.DataFrame.to_csv = pd.DataFrame.to_parquet = killed\n"
        f"sys.exit(cli.main(['simulate', '--samples', '300', '--test-path', '--out', 'x{suffix}']))\n", tmp_path)
    assert done.returncode == 143
    assert done.stderr.strip() == "gfid-moo simulate: terminated (SIGTERM)"
    assert list(tmp_path.iterdir()) == []


def test_sigterm_inside_the_atomic_writer_removes_its_file_without_the_cli(tmp_path):
    done = run_python(
        "import os, signal\n"
        "from gfid_moo.atomic import atomic_path\n"
        "with atomic_path('model.json') as tmp:\n"
        "    tmp.write_text('half')\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n", tmp_path)
    assert done.returncode != 0
    assert list(tmp_path.iterdir()) == []


# ---- item 14: no writable numba cache -----------------------------------------------------------

def test_without_a_writable_numba_cache_the_kernels_run_uncached_with_one_line_of_warning(tmp_path):
    done = run_python(
        "import numba.core.caching as caching\n"
        "caching.CacheImpl._locator_classes = []   # what numba finds with a read-only package and no HOME\n"
        "import numpy as np\n"
        "from gfid_moo.regression.reduction import reduce_training_set, warm_up\n"
        "warm_up()\n"
        "blocks = np.random.default_rng(0).normal(size=(300, 2, 5))\n"
        "print(len(reduce_training_set(blocks).selected_))\n", tmp_path)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "numba cannot cache" in lines[0]
