"""Comparison studies: study files, hypervolume, statistics, resume after a kill, serial == Dask."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gfid_moo.fuzzy import TSKLayout, TSKPopulation
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout, FuzzyGreyBoxModel
from gfid_moo.greybox.model_file import model_to_dict
from gfid_moo.greybox.structure import GreyBoxStructure, load_structure
from gfid_moo.study.analysis import (Normaliser, analyse, evals_to_target, hypervolume, paper_table_2, paper_table_3,
                                     rank_tests, write_tables)
from gfid_moo.study.figures import membership_functions, write_figures
from gfid_moo.study.definition import StudyDefinition, StudyFileError, load_study
from gfid_moo.study.runner import RunConflictError, read_run, run_study, scan_runs

from conftest import tiny_problem


def write_study(folder: Path, text: str, name: str = "study.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


ZDT_STUDY = """
label = "zdt"
problems = ["pymoo:zdt1"]
algorithms = ["mpga", "nsga2"]
seeds = {seeds}
n_evals = {n_evals}
pop_size = 20
"""


def files_state(folder: Path) -> dict:
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(folder.glob("*.json"))}


# ---- hypervolume and measures ------------------------------------------------------------------
def test_hypervolume_of_a_known_front_uses_log_error_and_one_normalisation():
    a = np.array([[1.0, 0.0, 0.5], [100.0, 0.5, 0.0]])
    b = np.array([[10.0, 0.25, 0.25]])
    norm = Normaliser.from_fronts([a, b], log_columns=[0])
    # log10 error 0..2, mfs 0..0.5, rules 0..0.5 -> a = (0,0,1), (1,1,0); b = (0.5,0.5,0.5); ref 1.1
    np.testing.assert_allclose(norm(a), [[0, 0, 1], [1, 1, 0]])
    assert hypervolume(a, norm) == pytest.approx(1.1 * 1.1 * 0.1 + 0.1 * 0.1 * 1.1 - 0.1**3)
    assert hypervolume(b, norm) == pytest.approx(0.6**3)


def test_hypervolume_ignores_points_beyond_the_reference_and_empty_fronts():
    norm = Normaliser(np.zeros(2), np.ones(2))
    assert hypervolume(np.array([[0.0, 0.0], [2.0, 0.0]]), norm) == pytest.approx(1.21)
    assert hypervolume(np.empty((0, 2)), norm) == 0.0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=8),
       st.tuples(st.floats(0, 1), st.floats(0, 1)))
def test_adding_a_point_never_lowers_the_hypervolume(points, extra):
    norm = Normaliser(np.zeros(2), np.ones(2))
    front = np.array(points)
    assert hypervolume(np.vstack([front, extra]), norm) >= hypervolume(front, norm) - 1e-12


def test_evals_to_within_one_percent_is_the_first_generation_reaching_it():
    history = [(100, None), (200, np.array([[5.0, 0.1]])), (300, np.array([[2.02, 0.3], [9.0, 0.0]])),
               (400, np.array([[2.0, 0.3]]))]
    assert evals_to_target(history, 2.0 * 1.01) == 300
    assert evals_to_target(history, 2.0) == 400
    assert evals_to_target(history, 1.0) == np.inf


def test_rank_sum_table_has_one_row_per_problem_metric_and_pair():
    rows = [{"problem": p, "algorithm": a, "final_hv": hv + s, "best_error": 1 / (1 + hv + s)}
            for p in ("p1", "p2") for a, hv in (("mpga", 0.0), ("nsga2", 10.0), ("agemoea2", 20.0))
            for s in range(5)]
    table = rank_tests(pd.DataFrame(rows), {"final_hv": "max", "best_error": "min"}, ["mpga", "nsga2", "agemoea2"])
    assert table.shape == (2 * 2 * 3, 14)
    first = table.iloc[0]
    assert (first.problem, first.metric, first.algorithm_a, first.algorithm_b) == ("p1", "final_hv", "mpga", "nsga2")
    assert first.A12 == 0.0 and first.p_mannwhitney < 0.01
    assert table.loc[table.metric == "best_error", "A12"].eq(1.0).all()


# ---- study files -------------------------------------------------------------------------------
def test_a_seed_count_means_seeds_zero_to_count_minus_one_and_quick_overrides(tmp_path):
    path = write_study(tmp_path, ZDT_STUDY.format(seeds=3, n_evals=400) + "[quick]\nseeds = [7]\nn_evals = 100\n")
    study = load_study(path)
    assert study.seeds == (0, 1, 2) and study.label == "zdt" and len(study.runs()) == 6
    quick = load_study(path, quick=True)
    assert quick.seeds == (7,) and quick.n_evals == 100 and quick.label == "zdt_quick"
    assert [r.name for r in quick.runs()] == ["zdt1__mpga__seed7", "zdt1__nsga2__seed7"]


@pytest.mark.parametrize("text, words", [
    (ZDT_STUDY.format(seeds=2, n_evals=400) + "budget = 3\n", ["unknown key", "budget"]),
    (ZDT_STUDY.format(seeds=2, n_evals=400) + "[quick]\nproblems = []\n", ["unknown key", "quick.", "problems"]),
    (ZDT_STUDY.format(seeds=2, n_evals=400).replace('"nsga2"', '"nsga3"'), ["algorithms", "unknown algorithm", "nsga3"]),
    (ZDT_STUDY.format(seeds=2, n_evals=400).replace("pymoo:zdt1", "missing.toml"), ["problems", "missing.toml", "not found"]),
    (ZDT_STUDY.format(seeds=0, n_evals=400), ["seeds", ">= 1"]),
    (ZDT_STUDY.format(seeds="[1, -2]", n_evals=400), ["seeds"]),
    (ZDT_STUDY.format(seeds=2, n_evals='"many"'), ["n_evals", "must be int"]),
    (ZDT_STUDY.format(seeds=2, n_evals=400).replace("pop_size = 20", "pop_size = 22"), ["pop_size", "mpga"]),
    (ZDT_STUDY.format(seeds=2, n_evals=400).replace("seeds = 2", ""), ["missing key", "seeds"]),
])
def test_invalid_study_files_are_rejected_naming_the_file_and_key(tmp_path, text, words):
    path = write_study(tmp_path, text)
    with pytest.raises(StudyFileError) as info:
        load_study(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message


def test_the_budget_may_be_given_per_problem(tmp_path):
    text = ZDT_STUDY.format(seeds=1, n_evals="{ zdt1 = 300, zdt2 = 500 }")
    text = text.replace('"pymoo:zdt1"]', '"pymoo:zdt1", "pymoo:zdt2"]')
    study = load_study(write_study(tmp_path, text))
    assert {r.problem.key: r.search.n_evals for r in study.runs()} == {"zdt1": 300, "zdt2": 500}
    with pytest.raises(StudyFileError, match="n_evals must give a budget for each problem"):
        load_study(write_study(tmp_path, text.replace("zdt2 = 500", "zdt3 = 500")))


def test_problem_paths_are_relative_to_the_study_file(tmp_path):
    (tmp_path / "problems").mkdir()
    (tmp_path / "problems" / "arm.toml").write_text('label = "arm"\n')
    path = write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=400).replace("pymoo:zdt1", "problems/arm.toml"))
    study = load_study(path)
    assert study.problems[0].key == "arm" and Path(study.problems[0].source) == tmp_path / "problems" / "arm.toml"


# ---- running -----------------------------------------------------------------------------------
def test_serial_and_dask_give_identical_run_files(tmp_path):
    tiny_problem(tmp_path)
    text = ZDT_STUDY.format(seeds=2, n_evals=200).replace('["pymoo:zdt1"]', '["pymoo:zdt1", "tiny.toml"]')
    study = load_study(write_study(tmp_path, text))
    serial = run_study(study, tmp_path / "serial", scheduler="serial", progress=False)
    dask = run_study(study, tmp_path / "dask", scheduler="local", n_workers=2, progress=False)
    assert serial.complete and dask.complete and len(serial.ran) == len(dask.ran) == 8
    a, b = files_state(tmp_path / "serial" / "runs"), files_state(tmp_path / "dask" / "runs")
    assert a.keys() == b.keys() and all(a[k][0] == b[k][0] for k in a)


def test_a_study_killed_part_way_keeps_finished_runs_and_completes_on_restart(tmp_path):
    path = write_study(tmp_path, ZDT_STUDY.format(seeds=3, n_evals=2000))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "gfid_moo.cli", "study", str(path), "--scheduler", "serial", "--out", str(out)]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 30
    while not list((out / "runs").glob("*.json")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    before = files_state(out / "runs")
    assert 1 <= len(before) < 6, "the kill should come after the first run and before the last"
    for name in before:
        read_run(out / "runs" / name)  # every file left behind is complete
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    after = files_state(out / "runs")
    assert len(after) == 6 and all(after[name] == before[name] for name in before)
    assert f"{len(before)} already done, {6 - len(before)} to run" in done.stderr
    assert not list((out / "runs").glob(".*.tmp"))
    assert (out / "summary.md").exists() and (out / "zdt1_hv.png").exists()


def test_a_corrupt_run_file_is_reported_and_redone(tmp_path):
    study = load_study(write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=100)))
    run_study(study, tmp_path, scheduler="serial", progress=False)
    path = tmp_path / "runs" / "zdt1__nsga2__seed0.json"
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 2])
    again = run_study(study, tmp_path, scheduler="serial", progress=False)
    assert [p for p, _ in again.corrupt] == [path] and again.ran == ["zdt1__nsga2__seed0"]
    assert again.kept == ["zdt1__mpga__seed0"] and path.read_bytes() == good


def test_run_files_of_other_settings_stop_the_study(tmp_path):
    run_study(load_study(write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=100))), tmp_path,
              scheduler="serial", progress=False)
    other = load_study(write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=200)))
    with pytest.raises(RunConflictError, match="n_evals 100 != 200"):
        scan_runs(other, tmp_path)


def test_a_resumed_study_rewrites_no_result_file_and_reports_the_invocation_apart(tmp_path):
    from gfid_moo.cli import main

    path = write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=100))
    out = tmp_path / "out"
    assert main(["study", str(path), "--scheduler", "serial", "--out", str(out)]) == 0
    first = {f: f.read_bytes() for f in out.rglob("*") if f.is_file() and f.suffix in (".json", ".csv", ".md")}
    assert main(["study", str(path), "--scheduler", "serial", "--out", str(out)]) == 0
    changed = [f.name for f, data in first.items() if f.read_bytes() != data]
    assert changed == ["last_invocation.json"]
    assert json.loads((out / "last_invocation.json").read_text())["n_kept"] == 2


def test_run_files_of_another_results_version_are_redone(tmp_path, monkeypatch):
    from gfid_moo.study import definition

    study = load_study(write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=100)))
    run_study(study, tmp_path, scheduler="serial", progress=False)
    monkeypatch.setattr(definition, "RESULTS_VERSION", definition.RESULTS_VERSION + 1)
    again = scan_runs(study, tmp_path)
    assert not again.done and [spec.name for spec in again.todo] == ["zdt1__mpga__seed0", "zdt1__nsga2__seed0"]


# ---- a grey-box problem end to end ----------------------------------------------------------------
def test_a_greybox_study_writes_the_best_model_and_the_papers_tables(tmp_path):
    tiny_problem(tmp_path)
    study = StudyDefinition.from_dict({"problems": ["tiny.toml"], "algorithms": ["mpga", "nsga2"], "seeds": 2,
                                       "n_evals": 200, "pop_size": 20}, source=tmp_path / "s.toml")
    run_study(study, tmp_path / "out", scheduler="serial", progress=False)
    record = read_run(tmp_path / "out" / "runs" / "tiny__mpga__seed0.json")
    assert len(record["test"]["rel_rms_percent"]) == 4 and record["model"] is not None
    analysis = analyse(study, tmp_path / "out")
    write_tables(analysis, tmp_path / "out")
    assert (tmp_path / "out" / "tiny_model.json").exists() and (tmp_path / "out" / "tiny_tables_2_3.md").exists()
    assert tmp_path / "out" / "tiny_mfs.png" in write_figures(analysis, tmp_path / "out")
    table = paper_table_2(analysis.problems["tiny"].best_run.record["model"])
    assert list(table.index) == [f"# MFs for q{j}" for j in range(1, 5)]
    assert table.loc[["# MFs for q1", "# MFs for q3"]].eq(0).all().all()
    assert analysis.runs.shape[0] == 4 and analysis.tests.shape[0] == 2


def two_input_model() -> FuzzyGreyBoxModel:
    """D11 an FLS of q2 and q4 (of 4 joints, q ranges [0, 2] and [10, 20]), 2 MFs each, every rule on."""
    structure = load_structure("scara_paper", 4)
    tsk = TSKLayout((2, 2), -np.ones(2), np.ones(2))
    layout = FuzzyGreyBoxLayout(structure, (structure.index("D11"),), (1, 3), np.array([-100.0, 0.0, 5.0, 10.0]),
                                np.array([100.0, 2.0, 6.0, 20.0]), tsk)
    fls = TSKPopulation(tsk, np.array([[[0.5, -0.5], [1.0, -1.0]]]), np.array([[[0.25, 0.5], [0.3, 0.2]]]),
                        np.ones((1, 2, 2), bool), np.ones((1, 4)), np.ones((1, 4, 3)))
    return FuzzyGreyBoxModel(layout, np.zeros(structure.n_unknowns), fls, np.ones(1, bool))


def velocity_input_model() -> FuzzyGreyBoxModel:
    """The offset D1 an FLS of dq1 (range [-2, 2]), 2 MFs."""
    structure = GreyBoxStructure.from_names(1, ["D11", "D1", "f1"])
    tsk = TSKLayout((2,), -np.ones(1), np.ones(1))
    layout = FuzzyGreyBoxLayout(structure, (1,), (0,), np.array([-1.0]), np.array([1.0]), tsk,
                                candidate_inputs=((1,),), dq_lower=np.array([-2.0]), dq_upper=np.array([2.0]))
    fls = TSKPopulation(tsk, np.array([[[-0.5, 0.5]]]), np.array([[[0.5, 0.25]]]), np.ones((1, 1, 2), bool),
                        np.ones((1, 2)), np.ones((1, 2, 2)))
    return FuzzyGreyBoxModel(layout, np.zeros(3), fls, np.ones(1, bool))


def test_table_3_gives_the_mfs_in_the_units_of_their_own_input():
    table = paper_table_3(model_to_dict(two_input_model())).set_index("entry")
    assert table.loc["q2 MF1", ["centre_q", "spread_q"]].tolist() == pytest.approx([1.5, 0.25])
    assert table.loc["q4 MF2", ["centre_q", "spread_q"]].tolist() == pytest.approx([10.0, 1.0])
    table = paper_table_3(model_to_dict(velocity_input_model())).set_index("entry")
    assert table.loc["dq1 MF2", ["centre_q", "spread_q"]].tolist() == pytest.approx([1.0, 0.5])


@pytest.mark.parametrize("make", [two_input_model, velocity_input_model])
def test_the_mf_figure_draws_any_model(tmp_path, make):
    best_run = SimpleNamespace(name="run", record={"model": model_to_dict(make())})
    analysis = SimpleNamespace(problem="p", best_run=best_run)
    assert membership_functions(analysis, tmp_path / "mfs.png").stat().st_size > 0


# ---- run files with valid keys but bad contents ------------------------------
BAD_CONTENTS = {
    "a string in history": ("history", [[100, [["a", "b"]]]], "key 'history[0][1][0][0]' must be a number"),
    "history not pairs": ("history", [1, 2], "history[0]"),
    "strings in F": ("F", [["x", "y"]], "key 'F[0][0]' must be a number"),
    "booleans in F": ("F", [[True, False]], "key 'F[0][0]' must be a number"),
    "F of the wrong width": ("F", [[1.0, 2.0, 3.0]], "F must be a (n, 2)"),
    "chosen a string": ("chosen", "0", "chosen"),
    "n_eval a float": ("n_eval", 1.5, "n_eval"),
    "objectives a string": ("objectives", "f1", "objectives"),
    "log_objectives out of range": ("log_objectives", [5], "log_objectives"),
    "settings a list": ("settings", [], "settings"),
    "test of strings": ("test", {"rel_rms_percent": ["a"], "t_s": [0.0], "tau": [[1.0]], "predicted": [[1.0]]},
                        "test.rel_rms_percent"),
    "a broken model": ("model", {"format": "gfid_moo.model/1", "structure": 3}, "model"),
}


@pytest.mark.parametrize("case", list(BAD_CONTENTS))
def test_a_run_file_with_bad_contents_is_refused_naming_file_and_key(tmp_path, case):
    import json

    from gfid_moo.study.runner import RunFileError

    study = load_study(write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=100).replace('"mpga", ', "")))
    run_study(study, tmp_path, scheduler="serial", progress=False)
    path = tmp_path / "runs" / "zdt1__nsga2__seed0.json"
    key, value, words = BAD_CONTENTS[case]
    record = json.loads(path.read_text())
    record[key] = value
    path.write_text(json.dumps(record))
    with pytest.raises(RunFileError) as error:
        read_run(path)
    assert str(path) in str(error.value) and words in str(error.value)


def test_a_run_file_with_a_string_in_history_is_redone_and_the_analysis_does_not_fail(tmp_path):
    import json

    study = load_study(write_study(tmp_path, ZDT_STUDY.format(seeds=1, n_evals=100)))
    run_study(study, tmp_path, scheduler="serial", progress=False)
    path = tmp_path / "runs" / "zdt1__nsga2__seed0.json"
    good = path.read_bytes()
    record = json.loads(good)
    record["history"][0][1][0][0] = "not a number"
    path.write_text(json.dumps(record))
    analysis = analyse(study, tmp_path)  # the bad file is left out, not an error
    assert analysis.missing == ["zdt1__nsga2__seed0"] and len(analysis.runs) == 1
    again = run_study(study, tmp_path, scheduler="serial", progress=False)
    assert [p for p, _ in again.corrupt] == [path] and "history[0][1][0][0]" in again.corrupt[0][1]
    assert again.ran == ["zdt1__nsga2__seed0"] and path.read_bytes() == good
