"""Long work reports as it goes: the search's evaluations and, after it, the front's refits and checks."""
import io
import re

from gfid_moo.problems.definition import ProblemDefinition
from gfid_moo.problems.pipeline import build_problem
from gfid_moo.search.identify import Heartbeat, identify, parallel_map
from gfid_moo.search.settings import SearchSettings

from conftest import tiny_problem


def test_a_heartbeat_names_the_evaluations_and_every_stage_after_the_search(tmp_path):
    stream = io.StringIO()
    built = build_problem(ProblemDefinition.from_toml(tiny_problem(tmp_path)))
    result = identify(built, SearchSettings(n_evals=100, pop_size=10), callback=Heartbeat("tiny", 100, 0.0, stream))
    lines = stream.getvalue().splitlines()
    assert any(re.search(r"tiny: \d+/100 evaluations", line) for line in lines)
    stages = [line for line in lines if "front members" in line or "mass matrices" in line]
    n = len(result.X)
    assert stages and all(re.search(rf"\d+/{n}, \d+ s$", line) for line in stages)
    assert any(f" {n}/{n}, " in line for line in stages)


def test_parallel_map_reports_every_item_in_order_and_keeps_the_results():
    seen = []
    assert parallel_map(lambda x: x * x, range(5), 2, lambda done, total: seen.append((done, total))) == [
        0, 1, 4, 9, 16]
    assert seen == [(k, 5) for k in range(1, 6)]


def test_a_studys_case_lines_count_the_runs_and_give_an_eta_once_one_is_done():
    from gfid_moo.study.cases import CaseLines

    stream = io.StringIO()
    lines = CaseLines("study", 3, stream)
    for name in ("a", "b", "c"):
        lines.start(name)
    first, second, third = stream.getvalue().splitlines()
    assert first.endswith("study 1/3: a") and re.search(r"study 2/3: b, ETA \d+ min$", second)
    assert "3/3: c, ETA" in third


def main_job_with(monkeypatch, tmp_path, scripts: dict[str, str]):
    """studies/main_job.py with its steps replaced by the given Python snippets."""
    import importlib.util
    import sys
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("main_job", Path(__file__).parents[1] / "studies" / "main_job.py")
    job = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(job)
    monkeypatch.setattr(job, "STEPS", list(scripts))
    monkeypatch.setattr(job, "command", lambda step, fresh: [sys.executable, "-c", scripts[step]])
    monkeypatch.setattr(job, "TIMES", tmp_path / "last_job.json")
    monkeypatch.setattr(sys, "argv", ["main_job"])
    return job


def test_the_main_job_prints_each_step_s_lines_and_records_the_step_times(monkeypatch, tmp_path, capsys):
    import json

    progress = "import sys\nprint('first')\nprint('\\rhalf', end='', file=sys.stderr)\nprint('\\rdone', file=sys.stderr)"
    job = main_job_with(monkeypatch, tmp_path, {"one": progress, "two": "print('second')"})
    assert job.main() == 0
    out = capsys.readouterr()
    assert out.out.splitlines() == ["first", "done", "second"]
    assert "[main job] done" in out.err
    assert set(json.loads((tmp_path / "last_job.json").read_text())["kept"]) == {"one", "two"}


def test_a_failing_step_stops_the_main_job_with_its_status(monkeypatch, tmp_path, capsys):
    job = main_job_with(monkeypatch, tmp_path, {"one": "import sys; sys.exit(3)", "two": "print('never')"})
    assert job.main() == 3
    out = capsys.readouterr()
    assert "never" not in out.out and "one failed (status 3)" in out.err
    assert not (tmp_path / "last_job.json").exists()
