"""Tracking with an identified model (gfid_moo.control, gfid-moo control)."""
import json

import numpy as np
import pytest

from gfid_moo.cli import main
from gfid_moo.control import ControlError, TrackingTask, compare_controllers, tracking_path, true_feedforward
from gfid_moo.data.simulation import NoiseModel, random_test_path
from gfid_moo.greybox.model_file import constant_model, save_model
from gfid_moo.greybox.structure import load_structure
from gfid_moo.robots import load_robot


@pytest.fixture(scope="module")
def pendulum():
    return load_robot("double_pendulum")


@pytest.fixture(scope="module")
def scara_constants(tmp_path_factory):
    """A constants-only SCARA model fitted by `gfid-moo lsq` on a short PID run."""
    folder = tmp_path_factory.mktemp("control")
    assert main(["simulate", "--robot", "scara", "--samples", "3000", "--seed", "0",
                 "--out", str(folder / "train.parquet")]) == 0
    assert main(["lsq", str(folder / "train.parquet"), "--structure", "scara_paper",
                 "--out", str(folder / "constants.json")]) == 0
    return folder / "constants.json"


def noise_free_task(robot, rate_hz, duration_s=3.0):
    return TrackingTask(robot, tracking_path(robot, "test", duration_s, 3), duration_s, rate_hz, NoiseModel.none())


def test_the_true_model_tracks_to_the_integrators_accuracy(pendulum):
    task = noise_free_task(pendulum, 1000.0)
    pid = task.run("pid").rms_error
    true = task.run("true", true_feedforward(pendulum)).rms_error
    assert np.all(true < 1e-3 * pid)


def test_the_true_models_error_shrinks_with_the_control_period_squared(pendulum):
    coarse = noise_free_task(pendulum, 500.0).run("true", true_feedforward(pendulum)).rms_error
    fine = noise_free_task(pendulum, 2000.0).run("true", true_feedforward(pendulum)).rms_error
    assert np.all(coarse / fine > 10)  # O(h^2): 16 for a 4 times shorter step


def test_the_pid_alone_does_not_improve_with_the_control_rate(pendulum):
    coarse, fine = (noise_free_task(pendulum, rate).run("pid").rms_error for rate in (500.0, 2000.0))
    np.testing.assert_allclose(coarse, fine, rtol=0.05)


def test_the_test_path_is_random_test_paths(pendulum):
    path = tracking_path(pendulum, "test", 5.0, 7)
    np.testing.assert_allclose(path.sample(1000, 0.005)[1], random_test_path(pendulum, 1000, 7).q, atol=1e-12)


def test_the_fourier_path_is_another_path(pendulum):
    test, fourier = (tracking_path(pendulum, kind, 5.0, 7) for kind in ("test", "fourier"))
    assert not np.allclose(test.sin_coef, fourier.sin_coef)


def test_a_model_of_another_joint_count_is_refused(pendulum):
    structure = load_structure("scara_paper", 4)
    model = constant_model(structure, np.ones(structure.n_unknowns), -np.ones(4), np.ones(4))
    with pytest.raises(ControlError, match="4 joints but robot 'double_pendulum' has 2"):
        compare_controllers(noise_free_task(pendulum, 1000.0), {"scara": model})


@pytest.mark.parametrize("kind, duration, match", [("random", 2.0, "path must be one of"),
                                                   ("test", 0.0, "duration must be a positive"),
                                                   ("test", float("nan"), "duration must be a positive")])
def test_a_bad_path_or_duration_is_refused(pendulum, kind, duration, match):
    with pytest.raises(ControlError, match=match):
        tracking_path(pendulum, kind, duration, 0)


def test_control_writes_errors_torques_and_a_figure(scara_constants, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["control", str(scara_constants), "--robot", "scara", "--constants", str(scara_constants),
            "--duration", "2", "--out", str(out)]
    assert main(argv) == 0
    assert "1000 Hz" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["tracking.csv", "tracking.json", "tracking.png"]
    report = json.loads((out / "tracking.json").read_text())
    assert list(report["controllers"]) == ["pid", "model", "constants", "true"]
    assert report["control"]["rate_hz"] == 1000.0 and report["units"]["error"] == ["rad", "rad", "m", "rad"]
    pid, model, true = (np.array(report["controllers"][c]["rms_error"]) for c in ("pid", "model", "true"))
    assert np.all(true < model) and np.all(model < pid)
    assert report["ratios"]["model"]["worst_pid_over_model"] == pytest.approx((pid / model).min())
    first = (out / "tracking.json").read_bytes()
    assert main(argv) == 0 and (out / "tracking.json").read_bytes() == first  # seeded: the same file


@pytest.mark.parametrize("change, message", [
    ({"--robot": "double_pendulum"}, "is a model of 4 joints but robot 'double_pendulum' has 2"),
    ({"--robot": "no_such_robot"}, "unknown robot 'no_such_robot'"),
    ({"model": "missing.json"}, "missing.json: cannot read"),
    ({"--duration": "-1"}, "duration must be a positive"),
])
def test_control_errors_are_clear_and_write_nothing(scara_constants, tmp_path, capsys, change, message):
    options = {"model": str(scara_constants), "--robot": "scara", "--duration": "2", **change}
    if change.get("model") == "missing.json":
        options["model"] = str(tmp_path / "missing.json")
    argv = ["control", options.pop("model")] + [v for item in options.items() for v in item] + ["--out",
                                                                                                 str(tmp_path / "out")]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_control_refuses_an_unknown_path_kind(scara_constants, tmp_path):
    with pytest.raises(SystemExit):
        main(["control", str(scara_constants), "--robot", "scara", "--path", "spiral", "--out", str(tmp_path)])


def test_a_model_named_like_a_reference_controller_is_refused(pendulum):
    structure = load_structure("generic", 2)
    model = constant_model(structure, np.ones(structure.n_unknowns), -np.ones(2), np.ones(2))
    with pytest.raises(ControlError, match="name the models otherwise"):
        compare_controllers(noise_free_task(pendulum, 1000.0), {"true": model})
