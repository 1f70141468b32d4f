"""A few bad samples (spikes, a start transient) must not set the model: robust weights and faults to test them."""
import numpy as np
import pytest

from gfid_moo.cli import main
from gfid_moo.data.faults import with_spikes
from gfid_moo.data.files import read_joint_data
from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_pid
from gfid_moo.greybox.regressor import torques
from gfid_moo.greybox.structure import load_structure
from gfid_moo.regression.least_squares import fit_constants, relative_rms_error
from gfid_moo.regression.robust import tukey_weights, with_robust_weights
from gfid_moo.robots import load_robot


@pytest.fixture(scope="module")
def arm():
    return load_robot("vertical_arm")


def test_spikes_are_drawn_at_recorded_rows_and_repeat_with_the_seed(arm):
    data = random_test_path(arm, n_samples=2000, seed=0)
    spiked = with_spikes(data, 0.01, seed=3)
    rows = spiked.meta["spike_rows"]
    assert len(rows) == 20 and rows == with_spikes(data, 0.01, seed=3).meta["spike_rows"]
    changed = np.flatnonzero(np.any(spiked.tau != data.tau, axis=1))
    np.testing.assert_array_equal(changed, rows)
    rms = np.sqrt(np.mean(data.tau**2, axis=0))
    np.testing.assert_allclose(np.abs(spiked.tau[rows] - data.tau[rows]), np.broadcast_to(10 * rms, (20, 2)))
    with pytest.raises(ValueError, match="spike fraction"):
        with_spikes(data, 1.5)


def test_a_start_transient_makes_the_first_samples_disagree_with_the_dynamics(arm):
    residual = {}
    for transient in (False, True):
        data = simulate_pid(arm, n_samples=600, seed=1, noise=NoiseModel.none(), start_transient=transient)
        residual[transient] = np.abs(data.tau - arm.true_torque(data.q, data.dq, data.ddq)).max(axis=1)
    interior = residual[False][50:].max()
    assert residual[True][:5].max() > 100 * interior  # the torque steps at t = 0
    assert residual[False][:5].max() < 10 * interior


def test_robust_weights_leave_out_the_spikes_and_nothing_of_a_clean_log(arm):
    data = simulate_pid(arm, n_samples=3000, seed=2)
    structure = load_structure("rigid_body", 2, "vertical_arm")
    clean = with_robust_weights(structure, data)
    assert clean.meta["robust"]["left_out"] == 0
    spiked = with_spikes(data, 0.002, seed=1)
    weighted = with_robust_weights(structure, spiked)
    left_out = np.flatnonzero((weighted.weight == 0).any(axis=1))
    np.testing.assert_array_equal(left_out, spiked.meta["spike_rows"])


def test_the_weighted_fit_of_a_spiked_log_is_the_clean_fit(arm):
    data = simulate_pid(arm, n_samples=3000, seed=2)
    test = random_test_path(arm, n_samples=1000, seed=3)
    structure = load_structure("rigid_body", 2, "vertical_arm")
    spiked = with_spikes(data, 0.002, seed=1)
    error = {name: relative_rms_error(torques(structure, test, fit_constants(structure, d).x_), test.tau).max()
             for name, d in (("clean", data), ("spiked", spiked),
                             ("weighted", with_robust_weights(structure, spiked)))}
    assert error["spiked"] > 10 * error["clean"]
    assert error["weighted"] < 1.05 * error["clean"]


def test_tukey_weights_are_one_in_the_bulk_and_zero_far_out():
    rng = np.random.default_rng(0)
    residual = rng.normal(size=(1000, 2))
    residual[10, 0] = 50.0
    weight = tukey_weights(residual)
    assert weight[10, 0] == 0 and weight[10, 1] > 0 and np.median(weight) > 0.9
    assert np.all(tukey_weights(residual, measured=[False, True])[:, 0] == 1)


def test_outlier_weights_keep_the_whole_bulk_at_full_weight():
    from gfid_moo.regression.robust import outlier_weights

    rng = np.random.default_rng(1)
    residual = rng.normal(size=(2000, 2))
    residual[5, 1] = 40.0
    weight = outlier_weights(residual)
    assert set(np.unique(weight)) == {0.0, 1.0}
    assert weight[5, 1] == 0 and weight.sum() == weight.size - 1
    assert tukey_weights(residual, c=8.0).mean() < 1 - 1e-3  # the biweight weighs the bulk down too


def test_the_robust_loss_setting_names_its_choices(tmp_path):
    from gfid_moo.problems.definition import ProblemDefinition

    assert ProblemDefinition().robust == "reject"
    path = tmp_path / "p.toml"
    path.write_text('[identification]\nrobust = "biweight"\n')
    with pytest.raises(ValueError, match="robust"):
        ProblemDefinition.from_toml(path)


def test_simulate_writes_spikes_and_a_start_transient(tmp_path, capsys):
    out = tmp_path / "faulty.csv"
    assert main(["simulate", "--robot", "vertical_arm", "--samples", "800", "--spikes", "0.01",
                 "--start-transient", "--out", str(out)]) == 0
    data = read_joint_data(out)
    assert data.n_samples > 700
    assert main(["simulate", "--robot", "vertical_arm", "--samples", "300", "--test-path", "--spikes", "0.01",
                 "--out", str(tmp_path / "t.csv")]) == 2
    assert "--test-path is exact" in capsys.readouterr().err
