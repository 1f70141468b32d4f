import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.greybox.regressor import torques
from gfid_moo.greybox.structure import GreyBoxStructure, load_structure
from gfid_moo.regression.least_squares import fit_constants

from conftest import random_joint_data


def with_torques(data, tau):
    return JointData(data.t_s, data.q, data.dq, data.ddq, tau, source=data.source)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), magnitude=st.floats(-3, 3))
def test_least_squares_recovers_known_constants(seed, magnitude):
    rng = np.random.default_rng(seed)
    structure = load_structure("scara_paper", 4)
    data = random_joint_data(300, 4, seed)
    x = rng.normal(size=structure.n_unknowns) * 10.0 ** (magnitude + rng.uniform(-2, 2, structure.n_unknowns))
    model = fit_constants(structure, with_torques(data, torques(structure, data, x)))
    np.testing.assert_allclose(model.x_, x, rtol=1e-8, atol=1e-10 * np.abs(x).max())
    assert model.rank_ == structure.n_unknowns


def test_standard_deviations_shrink_with_more_samples():
    structure = GreyBoxStructure.generic(2)
    rng = np.random.default_rng(1)
    x = rng.normal(size=structure.n_unknowns)
    std = []
    for k in (200, 20_000):
        data = random_joint_data(k, 2, 3)
        tau = torques(structure, data, x) + 0.01 * rng.normal(size=(k, 2))
        std.append(fit_constants(structure, with_torques(data, tau)).std_)
    assert np.all(std[1] < std[0] / 5)


def test_column_scaling_lowers_the_condition_number_of_unbalanced_columns():
    structure = GreyBoxStructure.generic(2)
    data = random_joint_data(500, 2)
    data = JointData(data.t_s, data.q, 1e3 * data.dq, data.ddq, data.tau)
    model = fit_constants(structure, with_torques(data, torques(structure, data, np.ones(structure.n_unknowns))))
    assert model.cond_ < model.cond_unscaled_ / 100


def test_rank_deficient_data_names_the_inseparable_unknowns():
    structure = GreyBoxStructure.from_names(2, ["D11", "D2", "f1"])
    data = random_joint_data(100, 2)
    data = JointData(data.t_s, data.q, data.dq, np.zeros_like(data.ddq), data.tau, source="flat.csv")
    with pytest.raises(DataError, match=r"flat.csv.*\['D11'\]"):
        fit_constants(structure, data)


def test_fewer_samples_than_unknowns_is_rejected():
    with pytest.raises(DataError, match="fewer than the 15 unknowns"):
        fit_constants(load_structure("scara_paper", 4), random_joint_data(3, 4))


def test_joint_weighted_constants_equal_the_explicitly_weighted_solve():
    from gfid_moo.greybox.regressor import regressor_blocks
    from gfid_moo.regression.least_squares import joint_weights

    structure = load_structure("scara_paper", 4)
    data = random_joint_data(200, 4, 5)
    tau = np.random.default_rng(5).normal(size=(200, 4)) * [50.0, 5.0, 0.5, 0.05]
    data = with_torques(data, tau)
    weights = joint_weights(tau)
    np.testing.assert_allclose(weights, 1 / np.sqrt(np.mean(tau**2, axis=0)))
    model = fit_constants(structure, data, joint_weights=weights)
    blocks = regressor_blocks(structure, data) * weights[None, :, None]
    expected = np.linalg.lstsq(blocks.reshape(-1, structure.n_unknowns), (tau * weights).reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(model.x_, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    np.testing.assert_allclose(model.residual_rms_, np.sqrt(np.mean((tau - model.predict(data)) ** 2, axis=0)))
    for bad in ([1.0, -1.0, 1.0, 1.0], [0.0] * 4, [1.0, np.nan, 1.0, 1.0]):
        with pytest.raises(ValueError, match="joint_weights must be 4 numbers >= 0, not all 0"):
            fit_constants(structure, data, joint_weights=bad)
    # weight 0: a joint without a torque measurement; what only its equations show is then undetermined
    with pytest.raises(DataError, match=r"cannot separate the unknowns \['D22', 'D214', 'f2'\]"):
        fit_constants(structure, data, joint_weights=[1.0, 0.0, 1.0, 1.0])
    assert joint_weights(np.zeros((10, 4))).tolist() == [1.0] * 4  # an exact fit: no joint to prefer
    assert np.ptp(np.log10(joint_weights(np.array([[1.0, 0.0], [1.0, 0.0]])))) == pytest.approx(6)


def test_weighted_least_squares_divides_each_joint_by_its_plain_residual():
    from gfid_moo.regression.least_squares import fit_constants_weighted, joint_weights

    structure = load_structure("scara_paper", 4)
    rng = np.random.default_rng(2)
    data = random_joint_data(300, 4, 2)
    x = rng.normal(size=structure.n_unknowns)
    data = with_torques(data, torques(structure, data, x) + rng.normal(size=(300, 4)) * [1.0, 0.1, 0.01, 0.001])
    plain = fit_constants(structure, data)
    expected = fit_constants(structure, data, joint_weights=joint_weights(data.tau - plain.predict(data)))
    np.testing.assert_allclose(fit_constants_weighted(structure, data).x_, expected.x_)
    errors = [np.abs(m.x_ - x).max() for m in (expected, plain)]
    assert errors[0] < errors[1]  # joints of unequal noise: weighted least squares estimates better
