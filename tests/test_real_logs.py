"""Real logs as they come: stale rows, jitter, gaps, zero-phase low-pass, decimation, several
files, a test window; and the simulated logs (jitter, stale rows, nonlinear friction) that test them."""
import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo.cli import build_parser, data_arguments, main
from gfid_moo.data.derivatives import DEFAULT_WINDOW, filter_and_differentiate
from gfid_moo.data.files import joint_data_frame, read_experiments, read_joint_data, write_joint_data
from gfid_moo.data.joint_data import DataError, JointData, RawLog
from gfid_moo.data.preparation import LogOptions, Segment, butterworth, lowpass, stale_rows
from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_log, simulate_pid
from gfid_moo.problems.definition import ProblemDefinition, ProblemFileError
from gfid_moo.problems.pipeline import build_problem
from gfid_moo.robots import RobotError, load_robot

from conftest import tiny_problem

DT = 0.001


@pytest.fixture(scope="module")
def scara():
    return load_robot("scara")


def sine_log(n=3000, dt=DT, p=2, t0=0.0):
    """A smooth raw log (no ddq): q = sin, dq = cos, tau = q + dq of a few Hz."""
    t = t0 + np.arange(n) * dt
    w = 2 * np.pi * np.array([1.0, 2.5])[:p]
    q = np.sin(np.outer(t, w))
    dq = w * np.cos(np.outer(t, w))
    return RawLog(t, q, dq, q + 0.1 * dq)


def write_raw(tmp_path, log, name="log.csv"):
    return write_joint_data(log, tmp_path / name)


def take_rows(log: RawLog, rows) -> RawLog:
    return RawLog(log.t_s[rows], log.q[rows], log.dq[rows], log.tau[rows])


NO_TRIM = LogOptions(trim_edges=False)  # the preparation's mechanics, exactly: no edge left out


# --- defaults unchanged -------------------------------------------------------

def test_a_uniform_file_reads_as_its_whole_filter_without_the_edges_with_the_default_settings(tmp_path):
    log = sine_log(500, dt=0.005)
    path = write_raw(tmp_path, log)
    data = read_joint_data(path)
    expected = filter_and_differentiate(log.t_s, log.q, log.dq, log.tau)
    edge = DEFAULT_WINDOW // 2  # the Savitzky-Golay window's half at each end: not estimated
    for name in ("q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(data, name), expected[name][edge:-edge])
    assert data.meta["notes"] == [f"{path}: {2 * edge} samples at the ends of 1 segment(s) left out (the filter's edges)"]
    assert data.segment is None
    same, test = read_experiments([path])
    assert test is None and same.segment is None
    np.testing.assert_array_equal(same.ddq, data.ddq)
    untrimmed = read_joint_data(path, options=LogOptions(trim_edges=False))
    np.testing.assert_array_equal(untrimmed.ddq, expected["ddq"])
    assert "notes" not in untrimmed.meta


def test_the_command_line_defaults_are_the_problem_file_defaults():
    args = build_parser().parse_args(["lsq", "data.csv"])
    assert LogOptions(**data_arguments(args)) == LogOptions() == ProblemDefinition().log_options()


# --- stale rows ------------------------------------------------------------------

@pytest.mark.parametrize("fresh_time", [False, True])
def test_stale_rows_are_dropped_and_counted(tmp_path, fresh_time):
    log = sine_log(1000)
    rows = np.sort(np.concatenate([np.arange(1000), np.arange(10, 1000, 37)]))
    stale = take_rows(log, rows)
    if fresh_time:  # the logger stamps the stale row with its own time: that row's time is the next one
        t = stale.t_s.copy()
        repeat = np.flatnonzero(np.diff(rows) == 0) + 1
        t[repeat] += 0.5 * DT
        stale = RawLog(t, stale.q, stale.dq, stale.tau)
    path = write_raw(tmp_path, stale)
    data = read_joint_data(path, options=LogOptions(drop_stale=True, resample="linear" if fresh_time else "off"))
    assert data.meta["stale_rows_dropped"] == len(range(10, 1000, 37))
    assert any("27 stale rows dropped" in note for note in data.meta["notes"])
    np.testing.assert_allclose(data.q, read_joint_data(write_raw(tmp_path, log, "clean.csv")).q, atol=1e-12)


def test_a_stale_row_is_named_when_stale_rows_are_kept(tmp_path):
    log = sine_log(100)
    path = write_raw(tmp_path, take_rows(log, np.r_[0:41, 40:100]))
    with pytest.raises(DataError, match=r"log.csv: column 't' row 41: time does not increase .* repeats row 40 "
                                        r"exactly \(a stale row: drop_stale"):
        read_joint_data(path)


@settings(max_examples=50, deadline=None)
@given(n=st.integers(2, 200), repeats=st.lists(st.integers(0, 3), min_size=200, max_size=200), seed=st.integers(0, 99))
def test_dropping_stale_rows_recovers_the_log_without_them(n, repeats, seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5, 1.5, n))
    signals = {"q": rng.normal(size=(n, 2)), "tau": rng.normal(size=(n, 2))}
    rows = np.repeat(np.arange(n), 1 + np.asarray(repeats[:n]))
    stale = stale_rows(t[rows], {k: v[rows] for k, v in signals.items()})
    assert stale.sum() == len(rows) - n
    np.testing.assert_array_equal(rows[~stale], np.arange(n))


# --- jittered logs: resampling -----------------------------------------------------

def test_resampling_a_jittered_simulated_log_reproduces_the_uniform_log(tmp_path, scara):
    # the same noise-free run logged at k dt and at k dt + U(-0.4, 0.4) ms; error bound: the
    # module docstring's figures (UR5, 20,000 samples) times 10
    uniform = simulate_log(scara, 4000, seed=2, dt_s=DT, noise=NoiseModel.none())
    jittered = simulate_log(scara, 4000, seed=2, dt_s=DT, noise=NoiseModel.none(), jitter_s=0.8e-3)
    assert 0.15e-3 < np.diff(jittered.t_s).min() and np.diff(jittered.t_s).max() < 1.85e-3
    for method in ("linear", "cubic"):
        options = LogOptions(resample=method, resample_s=DT)
        got = read_joint_data(write_raw(tmp_path, jittered, "jittered.csv"), options=options)
        ref = read_joint_data(write_raw(tmp_path, uniform, "uniform.csv"), options=options)
        k_got, k_ref = np.round(got.t_s / DT).astype(int), np.round(ref.t_s / DT).astype(int)
        np.testing.assert_allclose(got.t_s, k_got * DT, atol=1e-12)
        _, a, b = np.intersect1d(k_got, k_ref, return_indices=True)
        a, b = a[50:-50], b[50:-50]
        for name in ("q", "dq", "tau"):
            x, y = getattr(got, name)[a], getattr(ref, name)[b]
            error = np.sqrt(np.mean((x - y) ** 2, axis=0) / np.mean(y ** 2, axis=0))
            assert np.all(error < 1e-4), (method, name, error)


def test_without_resampling_a_jittered_log_is_refused_as_before(tmp_path, scara):
    path = write_raw(tmp_path, simulate_log(scara, 300, dt_s=DT, jitter_s=0.5e-3))
    with pytest.raises(DataError, match=r"column 't' row \d+: non-uniform sampling"):
        read_joint_data(path)


def test_a_gap_splits_the_log_and_nothing_is_filtered_across_it(tmp_path):
    log = sine_log(2000)
    keep = np.r_[0:900, 920:2000]  # a gap of 21 steps at row 900 of the file
    path = write_raw(tmp_path, take_rows(log, keep))
    data = read_joint_data(path, options=LogOptions(trim_edges=False, resample="linear", resample_s=DT))
    assert data.n_segments == 2 and list(np.bincount(data.segment)) == [900, 1080]
    assert any("split at 1 gap(s)" in n and "row(s) 900" in n for n in data.meta["notes"])
    before = read_joint_data(write_raw(tmp_path, take_rows(log, np.r_[0:900]), "a.csv"), options=NO_TRIM)
    after = read_joint_data(write_raw(tmp_path, take_rows(log, np.r_[920:2000]), "b.csv"), options=NO_TRIM)
    np.testing.assert_allclose(data.ddq, np.vstack([before.ddq, after.ddq]), atol=1e-9)
    trimmed = read_joint_data(path, options=LogOptions(resample="linear", resample_s=DT))
    assert list(np.bincount(trimmed.segment)) == [880, 1060]  # the filter's edges at both gaps' sides and ends
    assert any("40 samples at the ends of 2 segment(s) left out" in n for n in trimmed.meta["notes"])


def test_a_gap_with_resampling_off_is_refused_naming_row_and_time(tmp_path):
    log = sine_log(200)
    path = write_raw(tmp_path, take_rows(log, np.r_[0:120, 130:200]))
    with pytest.raises(DataError, match=r"log.csv: column 't' row 120: a gap of 0.011 s \(11 median steps .* "
                                        r"from t = 0.119 s"):
        read_joint_data(path)


def test_max_gap_steps_sets_what_a_gap_is(tmp_path):
    log = sine_log(1000)
    path = write_raw(tmp_path, take_rows(log, np.r_[0:500, 503:1000]))  # a step of 4 median steps
    assert read_joint_data(path, options=LogOptions(resample="linear")).n_segments == 1
    assert read_joint_data(path, options=LogOptions(resample="linear", max_gap_steps=3)).n_segments == 2


# --- zero-phase low-pass, accelerations, decimation -----------------------------

def test_the_butterworth_filtfilt_has_zero_phase():
    t = np.arange(4000) * DT
    x = np.sin(2 * np.pi * 2.0 * t)[:, None]
    y = lowpass(x, butterworth(15.0, 4, DT, "sine"))
    np.testing.assert_allclose(y[500:-500], x[500:-500], atol=2e-4)  # no lag, no attenuation at 2 Hz
    lags = np.arange(-20, 21)
    best = lags[np.argmax([np.dot(np.roll(y[:, 0], lag)[500:-500], x[500:-500, 0]) for lag in lags])]
    assert best == 0
    fast = np.sin(2 * np.pi * 100.0 * t)[:, None]
    assert np.abs(lowpass(fast, butterworth(15.0, 4, DT, "sine"))[500:-500]).max() < 1e-6


def test_the_low_pass_acts_alike_on_q_dq_and_tau_and_ddq_is_the_central_difference(tmp_path):
    log = sine_log(3000)
    same = RawLog(log.t_s, log.q, log.q.copy(), log.q.copy())
    data = read_joint_data(write_raw(tmp_path, same), options=LogOptions(trim_edges=False, lowpass_hz=15.0))
    np.testing.assert_array_equal(data.q, data.dq)
    np.testing.assert_array_equal(data.q, data.tau)
    np.testing.assert_allclose(data.ddq, np.gradient(data.dq, DT, axis=0, edge_order=2), rtol=1e-12)
    smooth = read_joint_data(write_raw(tmp_path, log, "sine.csv"), options=LogOptions(trim_edges=False, lowpass_hz=15.0))
    w = 2 * np.pi * np.array([1.0, 2.5])
    np.testing.assert_allclose(smooth.ddq[300:-300], -w ** 2 * np.sin(np.outer(log.t_s, w))[300:-300], rtol=0,
                               atol=2e-3 * w.max() ** 2)


def test_decimation_keeps_every_nth_filtered_sample(tmp_path):
    path = write_raw(tmp_path, sine_log(3000))
    full = read_joint_data(path, options=LogOptions(trim_edges=False, lowpass_hz=15.0))
    decimated = read_joint_data(path, options=LogOptions(trim_edges=False, lowpass_hz=15.0, period_s=0.005))
    np.testing.assert_allclose(np.diff(decimated.t_s), 0.005, atol=1e-12)
    for name in ("t_s", "q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(decimated, name), getattr(full, name)[::5])


@pytest.mark.parametrize("options, message", [
    (dict(lowpass_hz=600.0), r"lowpass_hz = 600 Hz is not below the Nyquist frequency 500 Hz of the step 0.001 s"),
    (dict(period_s=0.0005), r"period_s = 0.0005 s is shorter than the step 0.001 s"),
    (dict(period_s=0.0025), r"period_s = 0.0025 s is not a whole multiple of the step 0.001 s"),
    (dict(lowpass_hz=150.0, period_s=0.005), r"lowpass_hz = 150 Hz is not below the Nyquist frequency 100 Hz of "
                                             r"period_s = 0.005 s"),
])
def test_bad_preparation_for_the_file_is_refused_naming_the_file(tmp_path, options, message):
    path = write_raw(tmp_path, sine_log(500))
    with pytest.raises(DataError, match=message) as error:
        read_joint_data(path, options=LogOptions(**options))
    assert "log.csv" in str(error.value)


@pytest.mark.parametrize("options, message", [
    (dict(resample="spline"), "resample must be one of"),
    (dict(lowpass_hz=-1.0), "lowpass_hz must be a finite number >= 0"),
    (dict(lowpass_order=0), r"lowpass_order must be an integer in \[1, 10\]"),
    (dict(max_gap_steps=1.0), "max_gap_steps must be a finite number > 1"),
    (dict(test_window=(5.0, 2.0)), "test_window must be"),
    (dict(test_fraction=(0.5, 1.5)), r"test_fraction must be .* within \[0, 1\]"),
    (dict(test_window=(1.0, 2.0), test_fraction=(0.1, 0.2)), "give one, not both"),
])
def test_bad_preparation_settings_are_refused_naming_the_setting(options, message):
    with pytest.raises(DataError, match=message):
        LogOptions(**options)


# --- several files, a test window ------------------------------------------------

def test_several_files_are_one_training_set_never_differentiated_across_files(tmp_path):
    first, second = sine_log(600), sine_log(800, t0=0.3)  # the second overlaps the first in t
    paths = [write_raw(tmp_path, first, "a.csv"), write_raw(tmp_path, second, "b.csv")]
    data, test = read_experiments(paths, NO_TRIM)
    alone = [read_joint_data(p, options=NO_TRIM) for p in paths]
    assert test is None and list(np.bincount(data.segment)) == [600, 800]
    for name in ("t_s", "q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(data, name), np.concatenate([getattr(a, name) for a in alone]))
    back = read_joint_data(write_joint_data(data, tmp_path / "both.csv"), options=NO_TRIM)  # the segment column keeps them apart
    np.testing.assert_array_equal(back.segment, data.segment)
    np.testing.assert_array_equal(back.ddq, data.ddq)


def test_files_of_different_joint_counts_are_refused(tmp_path):
    paths = [write_raw(tmp_path, sine_log(300, p=2), "a.csv"), write_raw(tmp_path, sine_log(300, p=1), "b.csv")]
    with pytest.raises(DataError, match="b.csv: the file has 1 joints, expected 2"):
        read_experiments(paths)


def test_a_test_window_is_cut_out_before_any_filter(tmp_path):
    log = sine_log(3000)
    path = write_raw(tmp_path, log)
    options = LogOptions(trim_edges=False, lowpass_hz=15.0, test_window=(1.2, 1.8))
    training, test = read_experiments([path], options)
    assert np.all((test.t_s >= 1.2) & (test.t_s < 1.8)) and test.n_samples == 600
    assert not np.any((training.t_s >= 1.2) & (training.t_s < 1.8)) and training.n_segments == 2
    changed = RawLog(log.t_s, log.q, log.dq, np.where(((log.t_s >= 1.2) & (log.t_s < 1.8))[:, None], 99.0, log.tau))
    again, _ = read_experiments([write_raw(tmp_path, changed, "changed.csv")], options)
    np.testing.assert_array_equal(again.tau, training.tau)  # nothing of the test part leaks into training
    by_fraction, test_fraction = read_experiments([path], dataclasses.replace(
        options, test_window=None, test_fraction=(1.2 / 2.999, 1.8 / 2.999)))
    np.testing.assert_array_equal(test_fraction.t_s, test.t_s)


def test_a_test_window_outside_the_log_is_refused(tmp_path):
    path = write_raw(tmp_path, sine_log(300))
    with pytest.raises(DataError, match=r"test_window \[5, 6\) s holds no sample"):
        read_experiments([path], LogOptions(test_window=(5.0, 6.0)))
    with pytest.raises(DataError, match="read it with read_experiments"):
        read_joint_data(path, options=LogOptions(test_window=(0.0, 0.1)))


# --- problem files and the command line -------------------------------------------

def test_problem_files_take_the_preparation_settings(tmp_path):
    write_raw(tmp_path, sine_log(3000), "a.csv")
    write_raw(tmp_path, sine_log(2000, t0=5.0), "b.csv")
    path = tmp_path / "p.toml"
    path.write_text('[data]\ntrim_edges = false\nfiles = ["a.csv", "b.csv"]\nlowpass_hz = 15\nperiod_s = 0.002\n'
                    'test_window = [1.0, 1.5]\n')
    definition = ProblemDefinition.from_toml(path)
    assert definition.log_options() == LogOptions(trim_edges=False, lowpass_hz=15.0, period_s=0.002, test_window=(1.0, 1.5))
    data, test = definition.load_data()
    assert test.n_samples == 250 and data.n_samples == (3000 - 500) // 2 + 1000 and data.n_segments == 3


@pytest.mark.parametrize("text, message", [
    ('[data]\ntrim_edges = false\nfile = "a.csv"\nlowpass_order = 0\n', r"p.toml: data.lowpass_order must be an integer in \[1, 10\]"),
    ('[data]\ntrim_edges = false\nfile = "a.csv"\ntest_window = [2.0, 1.0]\n', "p.toml: data.test_window must be"),
    ('[data]\ntrim_edges = false\nfile = "a.csv"\nresample = "spline"\n', "p.toml: data.resample must be one of"),
    ('[data]\ntrim_edges = false\nfiles = "a.csv"\n', "p.toml: data.files must be list"),
    ('[data]\ntrim_edges = false\nfiles = []\n', "p.toml: data.files must be a non-empty list"),
    ('[data]\ntrim_edges = false\nfile = "a.csv"\nfiles = ["a.csv"]\n', "p.toml: give data.file or data.files, not both"),
    ('[data]\ntrim_edges = false\nfile = "a.csv"\ntest_file = "a.csv"\ntest_window = [0.0, 1.0]\n', "p.toml: give data.test_file or"),
])
def test_bad_preparation_settings_in_a_problem_file_name_file_and_key(tmp_path, text, message):
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ProblemFileError, match=message):
        ProblemDefinition.from_toml(path)


def test_preparation_settings_are_refused_only_when_the_robot_is_simulated(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[data]\nrobot = "scara"\nlowpass_hz = 10\n')
    definition = ProblemDefinition.from_toml(path)  # a file for logs given to identify may set them
    with pytest.raises(ProblemFileError, match="p.toml: data.lowpass_hz prepares data files"):
        build_problem(definition)


def test_lsq_reads_raw_logs_with_the_preparation_options_and_says_what_it_did(tmp_path, capsys, scara):
    path = write_raw(tmp_path, simulate_log(scara, 3000, dt_s=DT, jitter_s=0.6e-3, stale_fraction=0.05))
    assert main(["lsq", str(path)]) == 2
    assert "time does not increase" in capsys.readouterr().err
    assert main(["lsq", str(path), str(path), "--no-trim-edges", "--drop-stale", "--resample", "linear", "--resample-s", "0.001",
                 "--lowpass-hz", "20", "--period-s", "0.005", "--test-fraction", "0.8", "1", "--json"]) == 0
    captured = capsys.readouterr()
    assert "150 stale rows dropped" in captured.err and "resampled (linear) onto t = k * 0.001 s" in captured.err
    assert '"n_samples": 960' in captured.out  # 2 files x 80 % of 3 s at 5 ms


def test_identify_takes_a_test_window_in_place_of_the_problem_file_test(tmp_path, capsys):
    problem = tiny_problem(tmp_path, n_test=200)
    argv = ["identify", "--problem", str(problem), "--evals", "60", "--pop-size", "20", "--quiet",
            "--test-fraction", "0.75", "1", "--out"]
    assert main(argv + [str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["samples"]["test"] == 30 and summary["samples"]["data"] == 90  # the last quarter of 120
    assert "test part test_fraction [0.75, 1): 30 samples" in capsys.readouterr().err
    assert main(argv + [str(tmp_path / "other"), "--test", str(tmp_path / "test.csv")]) == 2
    assert "give --test or a test window" in capsys.readouterr().err


# --- simulated logs -----------------------------------------------------------------

def test_a_log_without_jitter_is_simulate_pid_before_its_filter(tmp_path, scara):
    log = simulate_log(scara, 600, seed=4, dt_s=DT)
    data = read_joint_data(write_raw(tmp_path, log), options=NO_TRIM)
    expected = simulate_pid(scara, 600, seed=4, dt_s=DT)
    for name in ("t_s", "q", "dq", "ddq", "tau"):
        np.testing.assert_array_equal(getattr(data, name), getattr(expected, name))


def test_jitter_and_stale_rows_come_from_the_seed(scara):
    first, second = (simulate_log(scara, 500, seed=3, dt_s=DT, jitter_s=0.5e-3, stale_fraction=0.1) for _ in range(2))
    np.testing.assert_array_equal(first.t_s, second.t_s)
    np.testing.assert_array_equal(first.tau, second.tau)
    assert first.n_samples == 550 and np.abs(first.t_s - np.round(first.t_s / DT) * DT).max() <= 0.25e-3


def test_simulate_writes_jittered_logs_with_nonlinear_friction_that_the_reader_accepts(tmp_path, capsys):
    out = tmp_path / "raw.csv"
    assert main(["simulate", "--robot", "scara", "--samples", "2000", "--log-rate-hz", "1000", "--jitter-ms", "0.8",
                 "--stale-fraction", "0.02", "--coulomb", "2,1,20,0.3", "--stribeck", "1", "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    assert len(frame) == 2040 and "ddq1" not in frame.columns
    data = read_joint_data(out, options=LogOptions(trim_edges=False, drop_stale=True, resample="cubic", resample_s=DT))
    assert data.meta["stale_rows_dropped"] == 40 and data.n_samples > 1990
    assert main(["simulate", "--robot", "scara", "--samples", "300", "--test-path", "--jitter-ms", "1",
                 "--out", str(out)]) == 2
    assert "--test-path is exact" in capsys.readouterr().err


def test_coulomb_and_stribeck_friction_act_in_the_simulated_dynamics(scara):
    # eps = 0.3 rad/s: a friction curve the 5 ms Savitzky-Golay filter does not blur (at the default
    # 0.02 the filtered torque and the friction of the filtered velocity differ by up to 0.8 %)
    robot = dataclasses.replace(scara, coulomb=[2.0, 1.0, 20.0, 0.3], stribeck=[1.0, 0.5, 10.0, 0.1],
                                friction_eps=0.3)
    data = simulate_pid(robot, 3000, seed=1, noise=NoiseModel.none())
    rows = slice(50, -50)

    def error(model):
        e = data.tau[rows] - model.true_torque(data.q, data.dq, data.ddq)[rows]
        return np.sqrt(np.mean(e ** 2, axis=0) / np.mean(data.tau[rows] ** 2, axis=0))

    assert np.all(error(robot) < 2e-3) and np.all(error(scara) > 5 * error(robot))
    assert data.meta["friction"]["coulomb"] == [2.0, 1.0, 20.0, 0.3]


def test_the_test_path_torques_include_the_nonlinear_friction(scara):
    robot = dataclasses.replace(scara, coulomb=1.5, stribeck=0.5, stribeck_velocity=0.2, friction_eps=0.05)
    data = random_test_path(robot, 300)
    expected = scara.true_torque(data.q, data.dq, data.ddq) + (1.5 + 0.5 * np.exp(-(data.dq / 0.2) ** 2)) \
        * np.tanh(data.dq / 0.05)
    np.testing.assert_allclose(data.tau, expected, atol=1e-10)


def test_zero_nonlinear_friction_is_the_viscous_robot_bit_for_bit(scara):
    same = dataclasses.replace(scara, coulomb=0.0, stribeck=0.0)
    assert not same.has_nonlinear_friction and np.array_equal(same.viscous, scara.viscous)
    for name in ("q", "tau", "ddq"):
        np.testing.assert_array_equal(getattr(simulate_pid(same, 300, seed=5), name),
                                      getattr(simulate_pid(scara, 300, seed=5), name))


def test_bad_or_too_steep_friction_is_refused(scara):
    with pytest.raises(RobotError, match="coulomb must be >= 0"):
        dataclasses.replace(scara, coulomb=-1.0)
    with pytest.raises(RobotError, match=r"stribeck must have shape \(4,\)"):
        dataclasses.replace(scara, stribeck=[1.0, 2.0])
    with pytest.raises(RobotError, match="friction_eps must be > 0"):
        dataclasses.replace(scara, friction_eps=0.0)
    steep = dataclasses.replace(scara, coulomb=[0.0, 0.0, 0.0, 5.0], friction_eps=1e-3)
    with pytest.raises(ValueError, match="joint 4: .* too steep for the 1000 Hz integrator .* friction_eps >= "):
        simulate_pid(steep, 100)
