"""Requests that gave a wrong or lost result: each is refused in one line with status 2, its inputs kept."""
import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gfid_moo.search.identify as search_identify
from gfid_moo.cli import main
from gfid_moo.data.files import joint_data_frame, write_joint_data
from gfid_moo.data.joint_data import JointData
from gfid_moo.data.preparation import Segment, resample
from gfid_moo.robots.urdf import example_robot_path
from gfid_moo.search.checkpoint import STATE_HEADER

from conftest import random_joint_data, tiny_problem
from test_identify_checkpoint import identify_argv, interrupt_identify


def one_line_error(capsys, argv) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def scara_file(folder: Path, name="train.csv", n=300) -> Path:
    """4-joint random data whose torque is a constant model of scara_paper."""
    from gfid_moo.greybox.regressor import torques
    from gfid_moo.greybox.structure import load_structure

    data = random_joint_data(n, 4, seed=3)
    structure = load_structure("scara_paper", 4)
    tau = torques(structure, data, np.linspace(1.0, 2.0, structure.n_unknowns))
    return write_joint_data(JointData(data.t_s, data.q, data.dq, data.ddq, tau), folder / name)


@pytest.fixture
def scara_model(tmp_path):
    """(data file, its constant model file)."""
    data = scara_file(tmp_path)
    assert main(["lsq", str(data), "--structure", "scara_paper", "--out", str(tmp_path / "model.json")]) == 0
    return data, tmp_path / "model.json"


@pytest.fixture(scope="module")
def pendulum_model(tmp_path_factory):
    """(data file, the classical fit's model file) of the double pendulum."""
    folder = tmp_path_factory.mktemp("pendulum")
    assert main(["simulate", "--robot", "double_pendulum", "--samples", "300", "--out", str(folder / "d.csv")]) == 0
    assert main(["baseline", str(folder / "d.csv"), "--urdf", "double_pendulum", "--out", str(folder / "fit")]) == 0
    return folder / "d.csv", folder / "fit" / "model.json"


def no_search(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the search started before the output path was checked")

    monkeypatch.setattr(search_identify, "identify", refuse)


# ---- 1: an output onto an input -----------------------------------------------------------------

def aliases(path: Path, folder: Path) -> dict:
    """Other names of the file `path`: relative, through a symlink, a hard link."""
    (folder / "link.csv").symlink_to(path)
    os.link(path, folder / "hard.csv")
    return {"same": path, "relative": Path(os.path.relpath(path)), "symlink": folder / "link.csv",
            "hard link": folder / "hard.csv"}


@pytest.mark.parametrize("alias", ["same", "relative", "symlink", "hard link"])
@pytest.mark.parametrize("command", ["predict", "reduce"])
def test_an_output_onto_the_data_file_is_refused_and_the_data_kept(tmp_path, capsys, scara_model, alias, command):
    data, model = scara_model
    before = data.read_bytes()
    out = aliases(data, tmp_path)[alias]
    argv = {"predict": ["predict", str(model), str(data), "--out", str(out)],
            "reduce": ["reduce", str(data), "--structure", "scara_paper", "--out", str(out)]}[command]
    err = one_line_error(capsys, argv)
    assert f"is the input file {data}" in err
    assert data.read_bytes() == before


def test_lsq_out_onto_the_data_or_not_json_is_refused(tmp_path, capsys, scara_model):
    data, _ = scara_model
    before = data.read_bytes()
    assert "is the input file" in one_line_error(capsys, ["lsq", str(data), "--structure", "scara_paper",
                                                          "--out", str(data)])
    err = one_line_error(capsys, ["lsq", str(data), "--structure", "scara_paper", "--out", str(tmp_path / "m.csv")])
    assert "m.csv" in err and ".json" in err
    assert data.read_bytes() == before and not (tmp_path / "m.csv").exists()


def test_an_output_folder_whose_files_are_inputs_is_refused(tmp_path, capsys, monkeypatch, pendulum_model):
    no_search(monkeypatch)
    problem = tiny_problem(tmp_path)
    (tmp_path / "run").mkdir()
    shutil.copy(tmp_path / "train.csv", tmp_path / "run" / "pareto.csv")
    err = one_line_error(capsys, ["identify", str(tmp_path / "run" / "pareto.csv"), "--problem", str(problem),
                                  "--out", str(tmp_path / "run")])
    assert "pareto.csv: is the input file" in err
    (tmp_path / "run" / "checkpoint").mkdir()
    shutil.copy(tmp_path / "train.csv", tmp_path / "run" / "checkpoint" / "train.csv")
    err = one_line_error(capsys, ["identify", str(tmp_path / "run" / "checkpoint" / "train.csv"),
                                  "--problem", str(problem), "--out", str(tmp_path / "run")])
    assert "checkpoint: holds the input file" in err
    _, model = pendulum_model
    shutil.copy(model, tmp_path / "run" / "tracking.json")
    err = one_line_error(capsys, ["control", str(tmp_path / "run" / "tracking.json"), "--robot", "double_pendulum",
                                  "--duration", "0.1", "--out", str(tmp_path / "run")])
    assert "tracking.json: is the input file" in err
    assert (tmp_path / "run" / "tracking.json").read_bytes() == model.read_bytes()


# ---- 2: dangling symlinks -----------------------------------------------------------------------

def test_a_dangling_symlink_as_out_is_refused_and_left_alone(tmp_path, capsys, scara_model):
    data, model = scara_model
    out = tmp_path / "pred.csv"
    out.symlink_to(tmp_path / "missing" / "pred.csv")
    err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(out)])
    assert f"{out}: is a dangling symlink" in err
    assert out.is_symlink() and not out.exists()
    (tmp_path / "gone").symlink_to(tmp_path / "nothing")
    err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(tmp_path / "gone" / "p.csv")])
    assert f"{tmp_path / 'gone'} is a dangling symlink" in err


def test_identify_refuses_a_dangling_symlink_before_the_search(tmp_path, capsys, monkeypatch):
    no_search(monkeypatch)
    problem = tiny_problem(tmp_path)
    (tmp_path / "run").symlink_to(tmp_path / "elsewhere")
    err = one_line_error(capsys, identify_argv(problem, tmp_path / "run"))
    assert "run: is a dangling symlink" in err
    (tmp_path / "kept").mkdir()
    (tmp_path / "kept" / "model.json").symlink_to(tmp_path / "no" / "model.json")
    err = one_line_error(capsys, identify_argv(problem, tmp_path / "kept"))
    assert "model.json: is a dangling symlink" in err


def test_a_symlink_to_an_unwritable_place_is_refused(tmp_path, capsys, monkeypatch, scara_model):
    data, model = scara_model
    locked = tmp_path / "locked"
    locked.mkdir()
    (locked / "pred.csv").write_text("old")
    (tmp_path / "pred.csv").symlink_to(locked / "pred.csv")
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == locked else real_access(p, mode))
    err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(tmp_path / "pred.csv")])
    assert "a symlink to" in err and "locked is not writable" in err


def test_a_symlink_to_a_file_is_written_through(tmp_path, scara_model):
    data, model = scara_model
    (tmp_path / "target.csv").write_text("old")
    (tmp_path / "pred.csv").symlink_to(tmp_path / "target.csv")
    assert main(["predict", str(model), str(data), "--out", str(tmp_path / "pred.csv")]) == 0
    assert (tmp_path / "pred.csv").is_symlink()
    assert list(pd.read_csv(tmp_path / "target.csv").columns) == ["t", "tau1", "tau2", "tau3", "tau4"]


def test_study_checks_its_output_folder_before_the_runs(tmp_path, capsys, monkeypatch):
    import gfid_moo.study.runner as runner
    from test_study import ZDT_STUDY, write_study

    monkeypatch.setattr(runner, "run_and_report", lambda *args, **kwargs: pytest.fail("the runs started"))
    study = write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=200))
    (tmp_path / "out").symlink_to(tmp_path / "nowhere")
    assert "out: is a dangling symlink" in one_line_error(capsys, ["study", str(study), "--out", str(tmp_path / "out")])
    assert "exists and is not a directory" in one_line_error(capsys, ["study", str(study), "--out", str(study)])


# ---- 3, 4: sizes set by a number are bounded before anything is allocated ------------------------

def run_limited(argv, cwd, limit_gib=4):
    """gfid-moo argv in a process whose address space is limited (a request beyond it fails at once)."""
    code = ("import resource, sys\n"
            f"resource.setrlimit(resource.RLIMIT_AS, ({limit_gib} << 30, resource.RLIM_INFINITY))\n"
            "from gfid_moo.cli import main\n"
            f"sys.exit(main({argv!r}))\n")
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


@pytest.mark.parametrize("argv, setting", [
    (["control", "MODEL", "--robot", "double_pendulum", "--duration", "1e9", "--out", "c"], "duration = 1e+09 s"),
    (["control", "MODEL", "--robot", "double_pendulum", "--duration", "1e5", "--out", "c"], "duration = 100000 s"),
    (["simulate", "--robot", "double_pendulum", "--samples", "1000000000", "--out", "s.csv"], "samples = 1000000000"),
    (["simulate", "--samples", "100000000", "--test-path", "--out", "s.csv"], "samples = 100000000"),
    (["simulate", "--samples", "300", "--log-rate-hz", "1e-6", "--out", "s.csv"], "samples = 300 every 1e+06 s"),
])
def test_a_duration_or_sample_count_beyond_the_memory_budget_is_refused(tmp_path, pendulum_model, argv, setting):
    argv = [str(pendulum_model[1]) if a == "MODEL" else a for a in argv]
    done = run_limited(argv, tmp_path)
    assert done.returncode == 2, done.stderr[-2000:]
    err = done.stderr.strip()
    assert "\n" not in err and setting in err and "GiB, beyond the memory budget of 2 GiB" in err
    assert list(tmp_path.iterdir()) == []


def test_a_population_beyond_the_memory_budget_is_refused_before_the_search(tmp_path):
    problem = tiny_problem(tmp_path)
    done = run_limited(["identify", "--problem", str(problem), "--pop-size", "100000000", "--evals", "200000000",
                        "--out", "run"], tmp_path)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stderr.strip().splitlines()[-1].startswith("gfid-moo identify: error: pop_size = 100000000")
    assert not (tmp_path / "run").exists()


def test_resampling_across_a_huge_gap_is_refused_naming_the_settings(tmp_path):
    frame = joint_data_frame(random_joint_data(200, 2, seed=4)).drop(columns=["ddq1", "ddq2"])
    frame[["tau1", "tau2"]] = np.random.default_rng(4).normal(size=(200, 2))  # a log with torques to fit
    frame.loc[100:, "t"] += 1e9
    frame.to_csv(tmp_path / "gap.csv", index=False)
    done = run_limited(["lsq", "gap.csv", "--resample", "linear", "--max-gap-steps", "1e15"], tmp_path)
    assert done.returncode == 2, done.stderr[-2000:]
    err = done.stderr.strip()
    assert "\n" not in err and "gap.csv: resampling" in err and "max_gap_steps = 1e+15" in err
    assert "resample_s = 0.005 s" in err and "memory budget" in err


# ---- 5: the checkpoint knows the backbone's URDF --------------------------------------------------

def test_a_checkpoint_is_refused_when_resumed_with_another_urdf(tmp_path, capsys, monkeypatch):
    assert main(["simulate", "--robot", "double_pendulum", "--samples", "300",
                 "--out", str(tmp_path / "train.csv")]) == 0
    assert main(["simulate", "--robot", "double_pendulum", "--samples", "100", "--seed", "1", "--test-path",
                 "--out", str(tmp_path / "test.csv")]) == 0
    urdf = example_robot_path("double_pendulum").read_text()
    (tmp_path / "a.urdf").write_text(urdf)
    (tmp_path / "b.urdf").write_text(urdf + "<!-- another arm -->\n")
    problem = tmp_path / "arm.toml"
    problem.write_text('[data]\nfile = "train.csv"\ntest_file = "test.csv"\n[validation]\nguard = 2\n'
                       '[structure]\nname = "rigid_body"\n[reduction]\nenabled = false\n')
    shutil.copy(tmp_path / "a.urdf", tmp_path / "copy of a.urdf")
    argv, original = identify_argv(problem, tmp_path / "out"), search_identify.identify
    for resumed, code in (("copy of a.urdf", 0), ("b.urdf", 2)):
        monkeypatch.setattr(search_identify, "identify", original)
        restore = interrupt_identify(monkeypatch, generations=12)
        assert main(argv + ["--urdf", str(tmp_path / "a.urdf")]) == 130
        restore()
        capsys.readouterr()
        assert main(argv + ["--urdf", str(tmp_path / resumed)]) == code
        err = capsys.readouterr().err
        assert ("resuming from the checkpoint" in err) == (code == 0)
    assert "checkpoint" in err and "structure.robot" in err and len(err.strip().splitlines()) == 1
    assert main(argv + ["--urdf", str(tmp_path / "b.urdf"), "--restart"]) == 0


# ---- 6: model files are type-checked --------------------------------------------------------------

@pytest.mark.parametrize("change, key", [
    (lambda s: s["functions"]["D12"].update(constant=True), "functions.D12.constant"),
    (lambda s: s["functions"]["D12"].update(constant="5.43"), "functions.D12.constant"),
    (lambda s: s["structure"].update(n_joints="4"), "structure.n_joints"),
    (lambda s: s["inputs"].update(q_lower=[str(v) for v in s["inputs"]["q_lower"]]), "inputs.q_lower[0]"),
    (lambda s: s["inputs"].update(mfs_per_input=[True]), "inputs.mfs_per_input[0]"),
    (lambda s: s["structure"].update(label=3), "structure.label"),
])
def test_a_model_file_value_of_the_wrong_type_is_refused_naming_the_key(tmp_path, capsys, scara_model, change, key):
    data, model = scara_model
    spec = json.loads(model.read_text())
    change(spec)
    model.write_text(json.dumps(spec))
    err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(tmp_path / "p.csv")])
    assert "model.json" in err and repr(key) in err
    assert not (tmp_path / "p.csv").exists()


def test_a_prediction_beyond_any_torque_is_refused_in_one_line(tmp_path, capsys, scara_model):
    data, model = scara_model  # the fuzz test's find: its error's squares overflowed, with a warning
    spec = json.loads(model.read_text())
    spec["functions"]["f1"]["constant"] = 4.6e153
    model.write_text(json.dumps(spec))
    err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(tmp_path / "p.csv")])
    assert "predicts a non-finite tau1 or one beyond 1e+15" in err


def with_fls(spec: dict, inputs: list, joints=("q1",)) -> dict:
    """The constant model's D11 as an FLS with one MF on q1 and one rule; `inputs` as its "inputs"."""
    spec["inputs"].update(joints=list(joints), mfs_per_input=[1] * len(joints))
    spec["functions"]["D11"]["fls"] = {
        "scale": 1.0, "inputs": inputs, "mfs": [{"input": "q1", "mf": 1, "centre": 0.0, "spread": 0.5}],
        "rules": [{"if": {"q1": 1}, "weight": 1.0, "then": {"bias": 0.1, "q1": 0.2}}]}
    return spec


def test_fls_inputs_that_contradict_its_mfs_are_refused(tmp_path, capsys, scara_model):
    data, model = scara_model
    spec = json.loads(model.read_text())
    model.write_text(json.dumps(with_fls(spec, ["q1"])))
    assert main(["predict", str(model), str(data), "--out", str(tmp_path / "p.csv")]) == 0
    for inputs, joints in (([], ("q1",)), (["q1", "q2"], ("q1", "q2"))):
        model.write_text(json.dumps(with_fls(json.loads(model.read_text()), inputs, joints)))
        err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(tmp_path / "q.csv")])
        assert "'functions.D11.fls.inputs'" in err and "not the inputs of its MFs" in err
    spec = with_fls(json.loads(model.read_text()), ["q1"])
    spec["functions"]["D11"]["fls"]["rules"][0]["then"] = {"bias": 0.1}
    model.write_text(json.dumps(spec))
    err = one_line_error(capsys, ["predict", str(model), str(data), "--out", str(tmp_path / "q.csv")])
    assert "'functions.D11.fls.rules[0].then'" in err


# ---- 7: a model controls only its own robot ------------------------------------------------------

def control_argv(model, robot, out):
    return ["control", str(model), "--robot", str(robot), "--duration", "0.1", "--no-noise", "--out", str(out)]


def test_control_refuses_a_model_of_another_robot(tmp_path, capsys, pendulum_model):
    data, model = pendulum_model
    err = one_line_error(capsys, control_argv(model, "asr_twodof", tmp_path / "c"))
    assert "model of robot 'double_pendulum' (meta.robot), not of 'asr_twodof'" in err
    assert not (tmp_path / "c").exists()
    assert main(["lsq", str(data), "--structure", "rigid_body", "--urdf", "double_pendulum",
                 "--out", str(tmp_path / "lsq.json")]) == 0  # no meta.robot: the backbone's robot
    err = one_line_error(capsys, control_argv(tmp_path / "lsq.json", "asr_twodof", tmp_path / "c"))
    assert "model of robot 'double_pendulum' (structure.rigid_body.robot)" in err
    shutil.copy(example_robot_path("double_pendulum"), tmp_path / "same.urdf")  # the same robot: by its contents
    assert main(control_argv(model, tmp_path / "same.urdf", tmp_path / "c")) == 0


def test_the_robot_a_model_was_identified_on_comes_before_its_backbone(tmp_path, capsys, pendulum_model):
    _, model = pendulum_model  # e.g. a drawn robot identified on a nominal backbone
    (tmp_path / "drawn.urdf").write_text(example_robot_path("double_pendulum").read_text() + "<!-- drawn -->\n")
    spec = json.loads(model.read_text())
    spec["meta"]["robot"] = str(tmp_path / "drawn.urdf")
    (tmp_path / "model.json").write_text(json.dumps(spec))
    assert main(control_argv(tmp_path / "model.json", tmp_path / "drawn.urdf", tmp_path / "c")) == 0
    err = one_line_error(capsys, control_argv(tmp_path / "model.json", "double_pendulum", tmp_path / "d"))
    assert "drawn.urdf' (meta.robot), not of 'double_pendulum'" in err


def test_identify_records_a_simulated_robot_that_control_checks(tmp_path, capsys):
    problem = tmp_path / "arm.toml"
    problem.write_text('[data]\nrobot = "vertical_arm"\nsamples = 300\ntest_samples = 100\n'
                       '[validation]\nguard = 2\n[reduction]\nenabled = false\n')
    assert main(["identify", "--problem", str(problem), "--evals", "40", "--pop-size", "10", "--quiet",
                 "--out", str(tmp_path / "run")]) == 0
    assert json.loads((tmp_path / "run" / "model.json").read_text())["meta"]["robot"] == "vertical_arm"
    err = one_line_error(capsys, ["control", str(tmp_path / "run" / "model.json"), "--robot", "random_vertical_arm:1",
                                  "--duration", "0.1", "--out", str(tmp_path / "c")])
    assert "model of robot 'vertical_arm' (meta.robot)" in err


# ---- 8: --urdf only where a structure uses it ----------------------------------------------------

@pytest.mark.parametrize("command", ["lsq", "reduce"])
def test_urdf_is_refused_for_a_structure_without_a_backbone(tmp_path, capsys, command):
    data = scara_file(tmp_path)
    err = one_line_error(capsys, [command, str(data), "--urdf", "/nonexistent.urdf"])
    assert "--urdf" in err and "'generic_lagrangian'" in err
    err = one_line_error(capsys, [command, str(data), "--structure", "scara_paper", "--urdf", "ur5"])
    assert "'scara_paper' has no rigid-body backbone" in err


def test_identify_refuses_urdf_for_a_structure_without_a_backbone(tmp_path, capsys, monkeypatch):
    no_search(monkeypatch)
    err = one_line_error(capsys, identify_argv(tiny_problem(tmp_path), tmp_path / "out") + ["--urdf", "ur5"])
    assert "--urdf" in err and "'scara_paper'" in err


# ---- 9: epoch timestamps --------------------------------------------------------------------------

def test_epoch_timestamps_resample_and_decimate_as_a_log_from_zero(tmp_path, capsys):
    log = tmp_path / "zero.csv"
    assert main(["simulate", "--robot", "double_pendulum", "--samples", "600", "--raw", "--no-noise",
                 "--out", str(log)]) == 0
    frame = pd.read_csv(log)
    frame["t"] += 1.7e9
    frame.to_csv(tmp_path / "epoch.csv", index=False, float_format="%.17g")
    constants = []
    for name in ("zero.csv", "epoch.csv"):
        capsys.readouterr()
        assert main(["lsq", str(tmp_path / name), "--structure", "rigid_body", "--urdf", "double_pendulum",
                     "--resample", "linear", "--resample-s", "0.005", "--period-s", "0.01", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["n_samples"] == 290  # 300 at 10 ms, the Savitzky-Golay filter's 2 x 5 edge samples left out
        constants.append(np.array(list(out["constants"].values())))
    np.testing.assert_allclose(constants[1], constants[0], rtol=1e-4, atol=1e-6 * np.abs(constants[0]).max())


def test_the_grid_of_epoch_times_is_computed_relative_to_its_anchor():
    dt = 2.0 ** -8  # 1.7e9 + k dt is exact in float64
    k = np.arange(1000)
    t = 1.7e9 + k * dt + 0.3 * dt
    segment = Segment(t, {"q": (t - 1.7e9)[:, None]}, k)
    grid = resample(segment, dt, "linear", t0=1.7e9)
    np.testing.assert_array_equal(grid.t, 1.7e9 + k[1:] * dt)
    np.testing.assert_allclose(grid.signals["q"][:, 0], k[1:] * dt, rtol=0, atol=1e-12)


# ---- 10: a checkpoint is read only if it was signed here -----------------------------------------

class Crafted:
    """A pickle that creates a file when it is loaded."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def test_a_crafted_checkpoint_is_refused_without_being_unpickled(tmp_path, capsys, monkeypatch):
    problem = tiny_problem(tmp_path, n_test=200)
    restore = interrupt_identify(monkeypatch, generations=12)
    assert main(identify_argv(problem, tmp_path / "out")) == 130
    restore()
    state = tmp_path / "out" / "checkpoint" / "state.pkl"
    signed = state.read_bytes()
    signature = len(STATE_HEADER) + 32  # the header and tag of the real state, before another pickle
    for i, payload in enumerate([pickle.dumps(Crafted(tmp_path / "pwned0")),
                                 signed[:signature] + pickle.dumps(Crafted(tmp_path / "pwned1"))]):
        state.write_bytes(payload)
        err = one_line_error(capsys, identify_argv(problem, tmp_path / "out"))
        assert "state.pkl: not signed with the checkpoint key" in err
        assert not (tmp_path / f"pwned{i}").exists()
    state.write_bytes(signed)
    assert main(identify_argv(problem, tmp_path / "out")) == 0


def test_the_checkpoint_key_is_made_once_with_mode_600(tmp_path, monkeypatch):
    from gfid_moo.search.checkpoint import CheckpointError, checkpoint_key, key_path

    monkeypatch.setenv("GFID_MOO_KEY_DIR", str(tmp_path / "keys"))
    assert checkpoint_key() is None
    key = checkpoint_key(create=True)
    assert len(key) == 32 and checkpoint_key(create=True) == key
    assert key_path() == tmp_path / "keys" / "checkpoint.key" and key_path().stat().st_mode & 0o777 == 0o600
    key_path().chmod(0o644)
    with pytest.raises(CheckpointError, match="mode 0600"):
        checkpoint_key()
