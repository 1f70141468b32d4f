"""Honest error estimates, a fit set sized for the model, bounded memory."""
import json
import tracemalloc

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo import GreyBoxFuzzyProblem
from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.data.split import contiguous_split, evenly_spaced
from gfid_moo.search.identify import SimplestWithinTolerance, identify
from gfid_moo.search.settings import SearchSettings
from gfid_moo.problems import greybox_fuzzy
from gfid_moo.problems.definition import ProblemDefinition, ProblemFileError
from gfid_moo.problems.pipeline import build_problem

from test_greybox_fuzzy import generating_model, make_layout, uniform_data


@settings(max_examples=200, deadline=None)
@given(n=st.integers(50, 5000), fraction=st.floats(0.01, 0.5), segments=st.integers(1, 5),
       guard=st.integers(0, 10))
def test_the_validation_split_never_shares_a_sample_and_keeps_guards(n, fraction, segments, guard):
    try:
        split = contiguous_split(n, fraction, segments, guard)
    except DataError:
        return  # too short for the request: refused, not silently shrunk
    train, val = set(split.training), set(split.validation)
    assert not train & val
    assert all(abs(t - v) > guard for t in split.training[:50] for v in split.validation[:50]) or guard == 0
    distance = np.abs(split.training[:, None] - split.validation[None, :]).min() if len(val) else np.inf
    assert distance > guard
    assert abs(len(val) - fraction * n) <= segments


def test_a_split_too_short_for_its_stretches_is_refused():
    with pytest.raises(DataError, match="cannot hold 2 validation stretches"):
        contiguous_split(60, 0.2, 2, 25)


def test_evenly_spaced_picks_spread_over_all_samples():
    picked = evenly_spaced(np.arange(1001), 11)
    np.testing.assert_array_equal(picked, np.arange(0, 1001, 100))


def _lsq_problem(data, **options):
    layout = make_layout()
    return GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns), **options)


def test_a_streamed_refit_equals_the_batched_fit_on_the_same_samples():
    layout = make_layout()
    data = uniform_data(300, seed=2)
    probe = _lsq_problem(data)
    x, truth = generating_model(layout, probe, seed=4)
    rng = np.random.default_rng(1)
    noisy = JointData(data.t_s, data.q, data.dq, data.ddq, truth.predict(data) + 0.01 * rng.normal(size=(300, 4)))
    problem = _lsq_problem(noisy, ridge=1e-10, max_columns=None)
    batched, streamed = problem.model(x), problem.model(x, noisy)
    fresh = uniform_data(100, seed=5)
    np.testing.assert_allclose(streamed.predict(fresh), batched.predict(fresh), rtol=1e-6, atol=1e-8)


def test_the_chosen_model_follows_the_validation_data():
    layout = make_layout()
    data = uniform_data(200, seed=3)
    probe = _lsq_problem(data)
    _, truth = generating_model(layout, probe, seed=7)
    measured = JointData(data.t_s, data.q, data.dq, data.ddq, truth.predict(data))
    problem = _lsq_problem(measured)
    plain = identify(problem, SearchSettings(n_evals=300, pop_size=20), positive_definite=False)  # random FLSs
    assert len(plain.X) > 1
    other = next(i for i in range(len(plain.X)) if i != plain.chosen
                 and not np.allclose(plain.errors.filter(like="rel_rms").iloc[i],
                                     plain.errors.filter(like="rel_rms").iloc[plain.chosen]))
    validation = uniform_data(150, seed=11)
    validation = JointData(validation.t_s, validation.q, validation.dq, validation.ddq,
                           problem.model(plain.X[other]).predict(validation))
    steered = identify(problem, SearchSettings(n_evals=300, pop_size=20), validation=validation,
                       positive_definite=False)
    assert steered.chosen_on == "validation"
    np.testing.assert_allclose(steered.model.predict(validation), validation.tau, atol=1e-6)
    assert steered.chosen != plain.chosen


def test_population_evaluation_never_builds_a_population_by_samples_array(monkeypatch):
    data = uniform_data(400, seed=1, tau=np.random.default_rng(0).normal(size=(400, 4)))
    monkeypatch.setattr(greybox_fuzzy, "MEMORY_BUDGET_FLOATS", 2**17)  # 1 MiB of work arrays per chunk
    problem = _lsq_problem(data, n_threads=1)
    rng = np.random.default_rng(0)
    X = rng.uniform(problem.xl, problem.xu, (300, problem.n_var))
    whole = 300 * 400 * 4 * problem.max_columns * 8  # the population x samples x columns design matrix
    tracemalloc.start()
    problem.evaluate(X)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert problem.chunk_size < 300
    assert peak < whole / 20, f"peak {peak / 2**20:.1f} MiB against {whole / 2**20:.0f} MiB for one array"


def test_chunked_evaluation_gives_the_same_objectives_and_threads_the_same_bits():
    data = uniform_data(120, seed=1, tau=np.random.default_rng(0).normal(size=(120, 4)))
    problem = _lsq_problem(data, n_threads=1)
    X = np.random.default_rng(2).uniform(problem.xl, problem.xu, (40, problem.n_var))
    whole = problem.evaluate(X, return_as_dictionary=True)
    problem.chunk_size = 3
    chunked = problem.evaluate(X, return_as_dictionary=True)
    np.testing.assert_allclose(whole["F"], chunked["F"], rtol=1e-12)
    np.testing.assert_array_equal(whole["G"], chunked["G"])
    problem.n_threads = 2
    threaded = problem.evaluate(X, return_as_dictionary=True)
    np.testing.assert_array_equal(threaded["F"], chunked["F"])


@pytest.mark.parametrize("text, message", [
    ("[validation]\nfraction = 1.5\n", "validation.fraction must be in"),
    ("[validation]\nsegmnts = 2\n", "unknown key 'validation.segmnts'"),
    ("[training]\nfit_set = 'most'\n", "training.fit_set must be one of"),
    ("[training]\nequations_per_column = 0.5\n", "training.equations_per_column must be >= 1"),
    ("[training]\nfit_set = 'reduced'\n[reduction]\nenabled = false\n", "needs reduction.enabled"),
    ("[identification]\nridge = -1.0\n", "identification.ridge must be >= 0"),
    ("[identification]\nridge = nan\n", "identification.ridge must be finite"),
    ("[reduction]\nsn = inf\n", "reduction.sn must be finite"),
    ("[fuzzy]\nspread = ['a', 'b']\n", "fuzzy.spread must be"),
    ("training = 3\n", r"\[training\] must be a table"),
    ("[trainig]\nfit_set = 'all'\n", r"unknown table \[trainig\]"),
])
def test_invalid_settings_name_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ProblemFileError, match=message) as raised:
        ProblemDefinition.from_toml(path)
    assert str(path) in str(raised.value)


def test_too_large_a_model_for_the_data_is_refused_before_any_work(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text("[validation]\nfraction = 0\n[reduction]\nenabled = false\n[training]\nfit_set = 'all'\n")
    definition = ProblemDefinition.from_toml(path)
    data = uniform_data(30)  # 120 equations: 12 columns at 10 per column, fewer than the 12 + 22 unknowns
    with pytest.raises(ProblemFileError, match="allows 12 columns"):
        build_problem(definition, data, None)


def test_the_choice_refuses_a_bad_tolerance_and_skips_non_finite_errors():
    F = np.array([[np.nan, 0.0, 0.0], [2.0, 0.1, 0.1], [np.inf, 0.0, 0.0]])
    assert SimplestWithinTolerance(0.05).do(F) == 1
    with pytest.raises(ValueError, match="tolerance"):
        SimplestWithinTolerance(-1)
    with pytest.raises(ValueError, match="finite error"):
        SimplestWithinTolerance(0.05).do(F[[0, 2]])


@pytest.mark.parametrize("extra, problem_text, message", [
    (["--evals", "0"], "", "--evals must be >= 1"),
    (["--evals", "-5"], "", "--evals must be >= 1"),
    (["--pop-size", "0"], "", "--pop-size must be >= 2"),
    (["--tolerance", "-1"], "", "--tolerance must be a finite number"),
    ([], "[fuzzy]\nmfs_per_input = 1000\n", "fuzzy.mfs_per_input must be integers in"),
    ([], "[fuzzy]\nspread = ['a', 'b']\n", "fuzzy.spread must be"),
])
def test_identify_refuses_bad_requests_before_any_work(tmp_path, capsys, extra, problem_text, message):
    from gfid_moo.cli import main

    problem = tmp_path / "p.toml"
    problem.write_text(problem_text)
    assert main(["identify", "--problem", str(problem), "--out", str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_identify_refuses_an_output_path_that_is_a_file(tmp_path, capsys):
    from gfid_moo.cli import main

    (tmp_path / "p.toml").write_text("")
    (tmp_path / "taken").write_text("x")
    assert main(["identify", "--problem", str(tmp_path / "p.toml"), "--out", str(tmp_path / "taken")]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err


def test_identify_reports_training_validation_and_test_errors_and_repeats_its_model_file(tmp_path):
    from gfid_moo.cli import main
    from gfid_moo.data.files import write_joint_data
    from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_pid
    from gfid_moo.robots import load_robot

    robot = load_robot("scara")
    write_joint_data(simulate_pid(robot, n_samples=3000, seed=4, noise=NoiseModel()), tmp_path / "train.csv")
    write_joint_data(random_test_path(robot, n_samples=500, seed=5), tmp_path / "test.csv")
    (tmp_path / "p.toml").write_text('[structure]\nname = "scara_lagrangian"\n[validation]\nguard = 10\n'
                                     '[training]\nmax_columns = 40\n[fuzzy]\nmfs_per_input = 2\n')
    runs = []
    for name in ("a", "b"):
        args = ["identify", str(tmp_path / "train.csv"), "--test", str(tmp_path / "test.csv"), "--problem",
                str(tmp_path / "p.toml"), "--evals", "200", "--pop-size", "20", "--out", str(tmp_path / name),
                "--quiet"]
        assert main(args) == 0
        runs.append(tmp_path / name)
    summary = json.loads((runs[0] / "summary.json").read_text())
    for part in ("training", "validation", "test"):
        assert len(summary["chosen"][f"{part}_rel_rms_percent"]) == 4
        assert len(summary["constants_only"][f"{part}_rel_rms_percent"]) == 4
    assert summary["samples"]["training"] + summary["samples"]["validation"] < 3000  # guards belong to neither
    assert summary["peak_memory_mib"] > 0 and "search" in summary["seconds"]
    pareto = pd.read_csv(runs[0] / "pareto.csv")
    assert {"validation_rel_rms_tau1_percent", "test_rel_rms_tau4_percent", "chosen"} <= set(pareto.columns)
    assert (runs[0] / "model.json").read_bytes() == (runs[1] / "model.json").read_bytes()


def test_grid_sampling_stays_in_bounds_repeats_with_its_seed_and_starts_from_the_constants():
    from gfid_moo.operators.sampling import GridSampling, grid_genes

    problem = _lsq_problem(uniform_data(60))
    first = GridSampling().do(problem, 40, random_state=np.random.default_rng(3)).get("X")
    again = GridSampling().do(problem, 40, random_state=np.random.default_rng(3)).get("X")
    np.testing.assert_array_equal(first, again)
    assert np.all(first >= problem.xl) and np.all(first <= problem.xu)
    genes = grid_genes(problem, 30, np.random.default_rng(0))
    decoded = problem.decode(genes)
    assert not decoded.fls_on[0].any()  # individual 0: the constants-only model
    used = decoded.fls_on[2:] & ~decoded.fls.is_constant.reshape(decoded.fls_on.shape)[2:]
    assert used.any()
    relevant = decoded.fls.input_relevant.reshape(30, -1, problem.layout.tsk.n_inputs)[2:][used]
    assert relevant.sum(axis=1).max() <= 2  # one or two inputs per grid FLS


def test_grid_sampling_seeds_the_full_grid_as_individual_one():
    from gfid_moo.operators.sampling import grid_genes

    problem = _lsq_problem(uniform_data(60))
    tsk = problem.layout.tsk
    decoded = problem.decode(grid_genes(problem, 5, np.random.default_rng(0))[1:2])
    assert decoded.fls_on.all()
    assert decoded.fls.mf_on.sum(axis=(1, 2)).tolist() == [sum(tsk.n_mfs)] * len(problem.layout.candidates)
    assert decoded.fls.rule_active.all()


def test_a_fit_set_too_long_for_one_individual_is_fitted_in_sample_chunks_with_the_same_objectives(monkeypatch):
    data = uniform_data(300, seed=1, tau=np.random.default_rng(0).normal(size=(300, 4)))
    X = None
    results = []
    for budget in (2**24, 2**12):  # whole fit set at once, then a budget below one individual's arrays
        monkeypatch.setattr(greybox_fuzzy, "MEMORY_BUDGET_FLOATS", budget)
        problem = _lsq_problem(data, n_threads=1)
        if X is None:
            X = np.random.default_rng(2).uniform(problem.xl, problem.xu, (12, problem.n_var))
        results.append((problem.chunk_samples, problem.evaluate(X, return_as_dictionary=True)))
    (whole, at_once), (chunk, chunked) = results
    assert whole is None and chunk is not None and chunk < 300
    np.testing.assert_allclose(chunked["F"], at_once["F"], rtol=1e-9)
    np.testing.assert_array_equal(chunked["G"], at_once["G"])


def test_grid_sampling_on_a_gray_coded_problem_gives_bit_strings_starting_from_the_constants():
    from gfid_moo.algorithms.factory import make_algorithm
    from gfid_moo.operators.sampling import GridSampling

    problem = _lsq_problem(uniform_data(60), consequents="evolve", encoding="binary", n_bits=8, fls_switch=False)
    X = GridSampling().do(problem, 20, random_state=np.random.default_rng(0)).get("X")
    assert X.dtype == bool and X.shape == (20, problem.n_var)
    decoded = problem.decode(X[:1])
    assert not (decoded.fls_on & ~decoded.fls.is_constant.reshape(decoded.fls_on.shape)).any()  # the constants
    for name in ("mpga", "nsga2"):
        assert isinstance(make_algorithm(name, problem, pop_size=40).initialization.sampling, GridSampling)
