import json

from gfid_moo.study.kept import keep_run, kept_run, run_settings


def test_a_kept_run_is_reused_only_with_the_same_settings(tmp_path):
    problem = tmp_path / "problem.toml"
    problem.write_text("label = 'a'\n")
    settings = run_settings([problem], evals=10, arm=("ur5", 11))
    path = tmp_path / "runs" / "case.json"
    assert kept_run(path, settings) is None
    record = keep_run(path, settings, {"errors": [1.0, float("nan")]})
    assert record["errors"] == [1.0, None] and json.loads(path.read_text()) == record
    assert kept_run(path, settings) == record
    assert kept_run(path, settings, fresh=True) is None
    assert kept_run(path, run_settings([problem], evals=11, arm=("ur5", 11))) is None
    problem.write_text("label = 'b'\n")
    assert kept_run(path, run_settings([problem], evals=10, arm=("ur5", 11))) is None


def test_a_run_of_another_results_version_is_made_again(tmp_path, monkeypatch):
    from gfid_moo.study import kept

    path = tmp_path / "case.json"
    keep_run(path, run_settings(evals=1), {"errors": [1.0]})
    assert kept_run(path, run_settings(evals=1)) is not None
    monkeypatch.setattr(kept, "RESULTS_VERSION", kept.RESULTS_VERSION + 1)
    assert kept_run(path, run_settings(evals=1)) is None


def test_a_corrupt_kept_run_is_made_again(tmp_path):
    path = tmp_path / "case.json"
    path.write_text('{"settings": ')
    assert kept_run(path, run_settings(evals=1)) is None
