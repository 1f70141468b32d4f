"""Training-data reduction (section 4 Steps 1-4, section 6) and the baseline designs."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gfid_moo.regression.design import greedy_d_optimal, log_det_information, random_subset
from gfid_moo.regression.reduction import (
    HISTORY_DTYPE,
    ReductionResult,
    block_conditions,
    reduce_training_set,
    step2_order,
)


def scara_like_blocks(k, seed=0):
    """(k, 4, 15) SCARA-like regressor along random smooth trajectories; column RMS spans > 1e3."""
    rng = np.random.default_rng(seed)
    t = np.arange(k) * 0.005
    ranges = np.array([2.5, 2.2, 0.1, 3.0])
    q, qd, qdd = (np.zeros((k, 4)) for _ in range(3))
    for i in range(4):
        w = 2 * np.pi * rng.uniform(0.05, 2.0, 5)
        a = rng.normal(size=5)
        a *= ranges[i] / np.abs(a).sum()
        arg = np.outer(t, w) + rng.uniform(0, 2 * np.pi, 5)
        q[:, i], qd[:, i], qdd[:, i] = np.sin(arg) @ a, (np.cos(arg) * w) @ a, -(np.sin(arg) * w**2) @ a
    qdd += 0.02 * rng.normal(size=qdd.shape) * qdd.std(axis=0)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    b = np.zeros((k, 4, 15))
    b[:, 0, 0] = qdd[:, 0]
    b[:, 0, 1], b[:, 1, 1] = qdd[:, 1], qdd[:, 0]
    b[:, 1, 2] = qdd[:, 1]
    b[:, 0, 3], b[:, 3, 3] = 1e-2 * qdd[:, 3], 1e-2 * qdd[:, 0]
    b[:, 1, 4], b[:, 3, 4] = qdd[:, 3], qdd[:, 1]
    b[:, 2, 5] = qdd[:, 2]
    b[:, 3, 6] = qdd[:, 3]
    b[:, 0, 7] = 2 * c2 * qdd[:, 0] + c2 * qdd[:, 1] - s2 * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2)
    b[:, 1, 7] = c2 * qdd[:, 0] + s2 * qd[:, 0] ** 2
    b[:, 0, 8] = qd[:, 0] * qd[:, 1]
    b[:, 1, 9] = qd[:, 0] * qd[:, 3]
    b[:, 2, 10] = 1.0
    for i in range(4):
        b[:, i, 11 + i] = qd[:, i] * (1e3 if i == 2 else 1.0)
    return b


def random_blocks(k, p, n, seed, collinear=0.0):
    """Random regressor-like blocks: structural zeros, column scales over six decades, repeated samples.

    collinear > 0 makes the last column nearly 3 x the first (ill-conditioned, cond ~ 1 / collinear).
    """
    rng = np.random.default_rng(seed)
    mask = rng.random((p, n)) < 0.6
    mask[rng.integers(0, p, n), np.arange(n)] = True
    b = rng.normal(size=(k, p, n)) * mask * 10.0 ** rng.uniform(-3, 3, n)
    if collinear:
        b[:, :, -1] = 3.0 * b[:, :, 0] + collinear * np.abs(b[:, :, 0]).mean() * rng.normal(size=(k, p))
    b[rng.integers(0, k, k // 10)] = b[rng.integers(0, k, k // 10)]   # exact duplicates: ties
    return b


SCARA = scara_like_blocks(1200, seed=3)


@pytest.fixture(scope="module")
def scara_result():
    return reduce_training_set(SCARA)


def test_result_is_a_small_object_with_fitted_attributes(scara_result):
    r = scara_result
    assert isinstance(r, ReductionResult)
    assert r.history_.dtype == HISTORY_DTYPE
    assert r.column_scale_.shape == (15,)
    assert r.seconds_ > 0 and r.method_ == "fast"
    assert r.stop_reason_ == "converged"


def test_reduction_stops_below_sn_with_a_subset_without_duplicates(scara_result):
    r = scara_result
    assert r.cond_ < 4.0
    assert r.history_["cond"][-1] < 4.0
    assert np.unique(r.selected_).size == r.selected_.size
    assert r.selected_.min() >= 0 and r.selected_.max() < len(SCARA)
    assert r.n_blocks_ < len(SCARA) // 2


def test_stop_criterion_singular_values_settled(scara_result):
    h = scara_result.history_
    assert abs(h["sigma_max"][-1] / h["sigma_max"][-2] - 1) <= 5e-4
    assert abs(h["sigma_min"][-1] / h["sigma_min"][-2] - 1) <= 5e-4


def test_unscaled_condition_is_dominated_by_column_magnitudes(scara_result):
    assert scara_result.cond_unscaled_ > 100 * scara_result.cond_


def test_history_counts_blocks_one_by_one_and_rank_never_drops(scara_result):
    h = scara_result.history_
    np.testing.assert_array_equal(h["n_blocks"], np.arange(1, len(h) + 1))
    assert np.all(np.diff(h["rank"]) >= 0)
    assert h["rank"][-1] == 15
    assert len(h) == scara_result.n_blocks_


def test_starts_from_the_best_single_block():
    cond, rank = block_conditions(SCARA / np.sqrt(np.mean(SCARA**2, axis=(0, 1))))
    r = reduce_training_set(SCARA, max_blocks=1)
    assert r.selected_[0] == step2_order(cond, rank)[0]
    assert rank[r.selected_[0]] == 4


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    k=st.integers(300, 700),
    p=st.integers(1, 5),
    n=st.integers(3, 12),
    collinear=st.sampled_from([0.0, 0.0, 1e-4]),
)
def test_fast_selects_the_same_blocks_as_the_exact_scan(seed, k, p, n, collinear):
    blocks = random_blocks(k, p, n, seed, collinear)
    kwargs = dict(sn=4.0, tol=2e-3, max_blocks=40)
    fast = reduce_training_set(blocks, method="fast", **kwargs)
    exact = reduce_training_set(blocks, method="exact", **kwargs)
    np.testing.assert_array_equal(fast.selected_, exact.selected_)
    assert fast.stop_reason_ == exact.stop_reason_
    assert fast.n_exact_evaluations_ <= exact.n_exact_evaluations_


@pytest.mark.parametrize("seed", [0, 1])
def test_fast_equals_exact_on_scara_like_data(seed):
    blocks = scara_like_blocks(1500, seed=seed)
    fast = reduce_training_set(blocks, tol=1e-3, max_blocks=60)
    exact = reduce_training_set(blocks, tol=1e-3, max_blocks=60, method="exact")
    np.testing.assert_array_equal(fast.selected_, exact.selected_)
    assert fast.cond_ == exact.cond_


def test_threads_split_the_scan_without_changing_the_selection():
    blocks = scara_like_blocks(5000, seed=4)                  # above the size that is split between threads
    kwargs = dict(tol=1e-3, max_blocks=25)
    one = reduce_training_set(blocks, n_threads=1, **kwargs)
    two = reduce_training_set(blocks, n_threads=2, **kwargs)
    exact = reduce_training_set(blocks, method="exact", **kwargs)
    np.testing.assert_array_equal(one.selected_, exact.selected_)
    np.testing.assert_array_equal(two.selected_, exact.selected_)


def test_ties_go_to_the_earliest_block_in_step2_order():
    blocks = np.concatenate([SCARA[:300], SCARA[:300]])     # block j + 300 is a copy of block j
    r = reduce_training_set(blocks, max_blocks=25)
    cond, rank = block_conditions(blocks / np.sqrt(np.mean(blocks**2, axis=(0, 1))))
    position = np.empty(len(blocks), int)
    position[step2_order(cond, rank)] = np.arange(len(blocks))
    assert np.all(position[:300] < position[300:])
    order = list(r.selected_)
    for j in order:                                           # a copy only after its original
        if j >= 300:
            assert j - 300 in order[: order.index(j)]


def test_selection_is_invariant_to_column_units():
    scaled = SCARA.copy()
    scaled[:, :, 5] *= 1e3
    a = reduce_training_set(SCARA, max_blocks=40)
    b = reduce_training_set(scaled, max_blocks=40)
    np.testing.assert_array_equal(a.selected_, b.selected_)
    assert b.column_scale_[5] == pytest.approx(1e3 * a.column_scale_[5])


def test_without_scaling_the_scale_is_one_and_the_cond_unscaled():
    r = reduce_training_set(SCARA, scale_columns=False, max_blocks=30)
    np.testing.assert_array_equal(r.column_scale_, np.ones(15))
    assert r.cond_ == pytest.approx(r.cond_unscaled_)
    assert r.stop_reason_ == "max_blocks" and r.n_blocks_ == 30


def test_max_blocks_stops_the_selection():
    r = reduce_training_set(SCARA, sn=1.0001, max_blocks=12)
    assert r.stop_reason_ == "max_blocks" and r.n_blocks_ == 12


def test_all_blocks_selected_reports_exhausted():
    r = reduce_training_set(SCARA[:8], sn=1.0001, max_blocks=8)
    assert r.stop_reason_ == "exhausted"
    np.testing.assert_array_equal(np.sort(r.selected_), np.arange(8))


def test_an_sn_the_whole_record_does_not_meet_is_refused_before_the_scan():
    with pytest.raises(ValueError, match="whole record's condition number .* >= S_n = 1.0001"):
        reduce_training_set(SCARA[:8], sn=1.0001)


def test_two_threads_cope_with_a_part_whose_candidates_are_all_selected(monkeypatch):
    import gfid_moo.regression.reduction as reduction

    monkeypatch.setattr(reduction, "_SPLIT_MIN", 4)
    first = reduce_training_set(SCARA[:12], sn=1.0001, max_blocks=12, n_threads=1)
    second = reduce_training_set(SCARA[:12], sn=1.0001, max_blocks=12, n_threads=2)
    np.testing.assert_array_equal(first.selected_, second.selected_)


NAMES = ["D11", "D12", "D22", "D14", "D24", "D33", "D44", "beta", "D112", "D214", "D3", "f1", "f2", "f3", "f4"]


def test_zero_column_raises_naming_it():
    blocks = SCARA.copy()
    blocks[:, :, 3] = 0.0
    with pytest.raises(ValueError, match=r"\[3\].*'D14'.*zero"):
        reduce_training_set(blocks, column_names=NAMES)


def test_collinear_columns_raise_naming_both():
    blocks = SCARA.copy()
    blocks[:, :, 12] = -2.5 * blocks[:, :, 4]
    with pytest.raises(ValueError, match=r"rank deficient.*\[4, 12\].*'D24', 'f2'"):
        reduce_training_set(blocks, column_names=NAMES)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(sn=1.0), "sn must be"),
        (dict(sn=float("nan")), "sn must be"),
        (dict(tol=-1e-3), "tol must be"),
        (dict(tol=float("nan")), "tol must be"),
        (dict(max_blocks=0), "max_blocks must be"),
        (dict(max_blocks=10**6), "max_blocks must be"),
        (dict(max_blocks=2.5), "max_blocks must be"),
        (dict(method="greedy"), "method must be"),
        (dict(n_threads=0), "n_threads must be"),
        (dict(n_threads=1.5), "n_threads must be"),
        (dict(scale_columns="yes"), "scale_columns must be"),
        (dict(column_names=["a", "b"]), "column_names must name the 15"),
    ],
)
def test_invalid_settings_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        reduce_training_set(SCARA[:100], **kwargs)


@pytest.mark.parametrize(
    "blocks, message",
    [
        (np.ones((10, 15)), "3-D array"),
        (np.ones((2, 4, 15)), r"K\*p = 2\*4 = 8 rows, fewer than its n = 15"),
        (np.array([[["a"]]]), "real numbers"),
    ],
)
def test_invalid_blocks_raise(blocks, message):
    with pytest.raises(ValueError, match=message):
        reduce_training_set(blocks)


def test_non_finite_blocks_raise_with_position():
    blocks = SCARA[:50].copy()
    blocks[7, 2, 9] = np.nan
    with pytest.raises(ValueError, match=r"finite.*\[7, 2, 9\]"):
        reduce_training_set(blocks)


def test_random_subset_is_distinct_reproducible_and_validated():
    a = random_subset(1000, 50, np.random.default_rng(5))
    b = random_subset(1000, 50, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert np.unique(a).size == 50 and a.min() >= 0 and a.max() < 1000
    with pytest.raises(ValueError, match="size must be"):
        random_subset(10, 11, np.random.default_rng(0))
    with pytest.raises(ValueError, match="Generator"):
        random_subset(10, 3, 42)


def test_d_optimal_returns_distinct_indices_and_beats_random_log_det():
    size = 30
    design = greedy_d_optimal(SCARA, size)
    assert design.shape == (size,) and np.unique(design).size == size
    rng = np.random.default_rng(0)
    random_logdet = [log_det_information(SCARA, random_subset(len(SCARA), size, rng)) for _ in range(20)]
    assert log_det_information(SCARA, design) > np.mean(random_logdet)
    with pytest.raises(ValueError, match="size must be"):
        greedy_d_optimal(SCARA, 0)


@pytest.mark.parametrize("n_threads", [1, 2])
def test_the_fast_method_picks_what_the_exact_scan_picks_with_a_0_1_velocity_column(n_threads):
    """Every candidate stays rank-deficient, so nothing may be pruned by an infinite bound."""
    from gfid_moo.data.joint_data import JointData
    from gfid_moo.data.simulation import simulate_pid
    from gfid_moo.greybox.regressor import regressor_blocks
    from gfid_moo.greybox.structure import load_structure
    from gfid_moo.robots import load_robot

    data = simulate_pid(load_robot("scara"), n_samples=600, seed=3)
    dq = data.dq.copy()
    dq[:, 0] = (dq[:, 0] > 0).astype(float)
    blocks = regressor_blocks(load_structure("scara_paper", 4), JointData(data.t_s, data.q, dq, data.ddq, data.tau))
    exact = reduce_training_set(blocks, method="exact")
    fast = reduce_training_set(blocks, n_threads=n_threads)
    np.testing.assert_array_equal(fast.selected_, exact.selected_)
