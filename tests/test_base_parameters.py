import numpy as np
import pytest

from gfid_moo.data.joint_data import DataError
from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_pid
from gfid_moo.regression.base_parameters import (
    base_columns, column_names, fit_base_parameters, full_regressor, true_parameters,
)
from gfid_moo.regression.least_squares import relative_rms_error
from gfid_moo.robots import load_robot


@pytest.fixture(scope="module")
def scara():
    return load_robot("scara")


@pytest.mark.parametrize("name", ["scara", "panda"])
def test_regressor_times_true_parameters_is_the_true_torque(name):
    robot = load_robot(name)
    data = random_test_path(robot, n_samples=200)
    y = full_regressor(robot, data.q, data.dq, data.ddq)
    assert y.shape == (200, robot.n_joints, len(column_names(robot)))
    np.testing.assert_allclose(y @ true_parameters(robot), data.tau, atol=1e-9 * np.abs(data.tau).max())


def test_scara_has_15_base_parameters_of_48_columns(scara):
    data = random_test_path(scara, n_samples=3000)
    columns = base_columns(full_regressor(scara, data.q, data.dq, data.ddq))
    assert len(column_names(scara)) == 48 and len(columns) == 15


def test_base_parameters_recover_the_test_path_torque_from_noise_free_data(scara):
    model = fit_base_parameters("scara", random_test_path(scara, n_samples=3000, seed=5))
    test = random_test_path(scara, n_samples=2000, seed=1)
    assert np.all(relative_rms_error(model.predict(test), test.tau) < 1e-6)


def test_noise_free_pid_data_are_consistent_with_the_true_dynamics(scara):
    model = fit_base_parameters("scara", simulate_pid(scara, n_samples=4000, noise=NoiseModel.none()))
    test = random_test_path(scara, n_samples=2000)
    assert np.all(relative_rms_error(model.predict(test), test.tau) < 2e-4)


def test_predict_rejects_data_of_another_robot(scara):
    model = fit_base_parameters("scara", random_test_path(scara, n_samples=3000))
    with pytest.raises(DataError, match="joints"):
        model.predict(random_test_path(load_robot("double_pendulum"), n_samples=10))


def test_the_fit_has_the_data_s_base_parameters_and_refuses_data_that_cannot_separate_them(scara):
    data = random_test_path(scara, n_samples=3000)
    model = fit_base_parameters("scara", data)
    assert model.rank_ == len(base_columns(full_regressor(scara, data.q, data.dq, data.ddq)))
    with pytest.raises(DataError, match="cannot separate"):
        fit_base_parameters("scara", random_test_path(scara, n_samples=300, seed=1))
