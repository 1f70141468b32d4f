import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo.paper import PAPER_TABLE_1
from gfid_moo.data.derivatives import derivative, filter_and_differentiate, smooth
from gfid_moo.data.excitation import FourierPath, excitation_path, random_fourier_path
from gfid_moo.data.joint_data import DataError
from gfid_moo.data.simulation import NoiseModel, pid_gains, random_test_path, simulate_pid
from gfid_moo.greybox.structure import load_structure
from gfid_moo.regression.least_squares import fit_constants
from gfid_moo.robots import load_robot

TABLE_1_CHECKED = ["D11", "D12", "D22", "D33", "D44", "D3", "f1", "f2", "f3", "f4", "D14", "D24"]


@pytest.fixture(scope="module")
def scara():
    return load_robot("scara")


# --- excitation -----------------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), width=st.floats(0.05, 6.0), centre=st.floats(-2, 2),
       speed=st.floats(0.05, 10.0), period=st.floats(2.0, 60.0), parity=st.sampled_from(["all", "even", "odd"]))
def test_fourier_path_stays_within_range_and_speed_limit(seed, width, centre, speed, period, parity):
    lower, upper = np.array([centre - width / 2, -1.0]), np.array([centre + width / 2, 1.0])
    dq_max = np.array([speed, 2.0])
    path = random_fourier_path(lower, upper, dq_max, period, np.random.default_rng(seed), parity=(parity, "all"))
    _, q, dq, _ = path.sample(8000, period / 8000)
    assert np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9)
    assert np.all(np.abs(dq) <= dq_max * (1 + 1e-9))
    # the scale is the largest allowed: the range or the speed limit is (nearly) used up
    used = np.maximum(np.ptp(q, axis=0) / (0.9 * (upper - lower)), np.abs(dq).max(axis=0) / (0.95 * dq_max))
    assert np.all(used > 0.97)


def test_fourier_path_derivatives_match_finite_differences(scara):
    path = excitation_path(scara, 20.0, np.random.default_rng(3))
    t = np.linspace(0.3, 19.7, 50)
    h = 1e-5
    q, dq, ddq = path.evaluate(t)
    q_plus, dq_plus, _ = path.evaluate(t + h)
    q_minus, dq_minus, _ = path.evaluate(t - h)
    np.testing.assert_allclose(dq, (q_plus - q_minus) / (2 * h), rtol=1e-6, atol=1e-6 * np.abs(dq).max())
    np.testing.assert_allclose(ddq, (dq_plus - dq_minus) / (2 * h), rtol=1e-5, atol=1e-5 * np.abs(ddq).max())


def test_fourier_path_fft_sampling_equals_direct_summation(scara):
    path = excitation_path(scara, 12.0, np.random.default_rng(4))
    t, q, dq, ddq = path.sample(2400, 0.005)
    for fast, direct in zip((q, dq, ddq), path.evaluate(t)):
        np.testing.assert_allclose(fast, direct, atol=1e-10 * np.abs(direct).max())


def test_even_and_odd_harmonic_joints_are_orthogonal_over_a_period():
    path = random_fourier_path([-1, -1], [1, 1], [5, 5], 10.0, np.random.default_rng(5), parity=("even", "odd"))
    _, q, dq, ddq = path.sample(4000, 10.0 / 4000)
    even_function = np.cos(q[:, 0]) * ddq[:, 0] + np.sin(q[:, 0]) * dq[:, 0] ** 2
    assert abs(np.mean(even_function * ddq[:, 1])) < 1e-12 * np.abs(even_function * ddq[:, 1]).max()
    np.testing.assert_allclose(q[:2000, 0], q[2000:, 0], atol=1e-12)  # even harmonics: period / 2


def test_fourier_path_needs_a_generator():
    with pytest.raises(TypeError, match="Generator"):
        random_fourier_path([-1], [1], [1], 10.0, 42)


def test_fourier_path_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(p, L\)"):
        FourierPath(1.0, np.zeros(2), np.zeros((3, 4)), np.zeros((3, 4)))


# --- accelerations --------------------------------------------------------

def test_savitzky_golay_is_exact_on_a_cubic():
    t = np.arange(200) * 0.005
    x = (1 + 2 * t - 3 * t**2 + 0.5 * t**3)[:, None]
    np.testing.assert_allclose(derivative(x, 0.005, 21, 3)[:, 0], 2 - 6 * t + 1.5 * t**2, atol=1e-9)
    np.testing.assert_allclose(smooth(x, 21, 3), x, atol=1e-12)


def test_savitzky_golay_acceleration_of_a_sine_is_accurate():
    dt, w = 0.005, 2 * np.pi * 1.0
    t = np.arange(2000) * dt
    dq = np.sin(w * t)[:, None]
    ddq = derivative(dq, dt, 21, 3)[:, 0]
    interior = slice(50, -50)
    assert np.abs(ddq - w * np.cos(w * t))[interior].max() < 2e-3 * w


def test_parallel_filtering_applies_the_same_low_pass_to_every_signal(rng):
    t = np.arange(500) * 0.005
    x = rng.normal(size=(500, 2))
    out = filter_and_differentiate(t, x, x, x, 15, 3)
    np.testing.assert_array_equal(out["q"], out["dq"])
    np.testing.assert_array_equal(out["q"], out["tau"])
    np.testing.assert_allclose(out["ddq"], derivative(x, 0.005, 15, 3))


def test_filter_rejects_an_even_window():
    t = np.arange(50) * 0.01
    with pytest.raises(DataError, match="odd"):
        filter_and_differentiate(t, np.zeros((50, 1)), np.zeros((50, 1)), np.zeros((50, 1)), window=20)


# --- closed-loop simulation -----------------------------------------------

def test_the_same_seed_reproduces_simulate_pid_bit_for_bit(scara):
    first, second = simulate_pid(scara, n_samples=400, seed=7), simulate_pid(scara, n_samples=400, seed=7)
    for name in ("q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


def test_another_seed_gives_another_run(scara):
    first, second = simulate_pid(scara, n_samples=400, seed=7), simulate_pid(scara, n_samples=400, seed=8)
    assert not np.allclose(first.q, second.q)


def test_noise_has_its_own_stream(scara):
    clean = simulate_pid(scara, n_samples=400, seed=7, noise=NoiseModel.none())
    noisy = simulate_pid(scara, n_samples=400, seed=7)
    assert 0 < np.abs(clean.q - noisy.q).max() < 1e-3  # the same path, different measurements


@pytest.mark.parametrize("name", ["scara", "ur5", "panda", "double_pendulum"])
def test_pid_tracks_the_path_also_under_gravity(name):
    robot = load_robot(name)
    data = simulate_pid(robot, n_samples=2000)
    rms = np.asarray(data.meta["tracking_rms"])
    assert np.all(rms < 2e-3 * (robot.q_upper - robot.q_lower)), rms


def test_simulated_data_stay_within_the_joint_ranges(scara):
    data = simulate_pid(scara, n_samples=2000, noise=NoiseModel.none())
    assert np.all(data.q >= scara.q_lower) and np.all(data.q <= scara.q_upper)


def test_meta_records_robot_seed_noise_and_filter(scara):
    meta = simulate_pid(scara, n_samples=300, seed=3, filter_window=15).meta
    assert meta["robot"] == "scara" and meta["seed"] == 3
    assert meta["filter"] == {"kind": "savgol", "window": 15, "order": 3, "acceleration_from": "velocity"}
    assert meta["noise"]["velocity_std"][2] < meta["noise"]["velocity_std"][0]  # prismatic default


def test_progress_reports_increasing_fractions_up_to_one(scara):
    seen = []
    simulate_pid(scara, n_samples=1000, progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) > 10


def test_control_rate_must_divide_the_logging_period(scara):
    with pytest.raises(ValueError, match="whole number"):
        simulate_pid(scara, n_samples=100, dt_s=0.005, control_rate_hz=300.0)


def test_noise_model_validates_and_resolves_defaults():
    with pytest.raises(ValueError, match="velocity_std"):
        NoiseModel(velocity_std=-1.0)
    q_std, dq_std, tau_std = NoiseModel().stds([False, True])
    assert q_std[1] < q_std[0] and dq_std[1] < dq_std[0] and tau_std[1] > tau_std[0]
    assert NoiseModel.none().is_none and not NoiseModel().is_none
    np.testing.assert_array_equal(NoiseModel(torque_std=(0.1, 0.2)).stds([False, False])[2], [0.1, 0.2])


def test_pid_gains_place_a_triple_pole(scara):
    gains = pid_gains(scara, [np.zeros(4)], bandwidth_rad_s=10.0)
    m = np.diag(scara.mass_matrix(np.zeros(4)))
    np.testing.assert_allclose([gains.kp, gains.kd, gains.ki], [300 * m, 30 * m, 1000 * m])


# --- test path --------------------------------------------------------------

def test_random_test_path_torques_are_exactly_rnea_plus_friction(scara):
    data = random_test_path(scara, n_samples=500)
    np.testing.assert_allclose(data.tau, scara.true_torque(data.q, data.dq, data.ddq), atol=1e-12)
    assert data.meta["noise"] is None


def test_random_test_path_differs_from_the_training_path(scara):
    test = random_test_path(scara, n_samples=400, seed=0)
    train = simulate_pid(scara, n_samples=400, seed=0, noise=NoiseModel.none())
    assert np.abs(test.q - train.q).max() > 0.1


# --- the paper's Table 1 ----------------------------------------------------

def test_table_1_magnitudes_are_reproduced_within_ten_percent(scara):
    data = simulate_pid(scara, n_samples=20_000)
    model = fit_constants(load_structure("scara_paper", 4), data)
    values = dict(zip(model.structure.names, model.x_))
    ratios = {name: values[name] / PAPER_TABLE_1[name] for name in TABLE_1_CHECKED}
    assert all(0.9 < r < 1.1 for r in ratios.values()), ratios
