"""`identify --out DIR` checkpoints as it goes and resumes."""
import functools
import json

import pytest
from pymoo.core.callback import Callback

import gfid_moo.search.checkpoint as search_checkpoint
import gfid_moo.search.identify as search_identify
from gfid_moo.cli import main

from conftest import tiny_problem


class StopAt(Callback):
    """Ctrl-C after `generations` generations."""

    def __init__(self, generations):
        super().__init__()
        self.generations, self.seen = generations, 0

    def notify(self, algorithm):
        self.seen += 1
        if self.seen == self.generations:
            raise KeyboardInterrupt


def interrupt_identify(monkeypatch, generations):
    """Let the next `identify` stop after `generations` generations, with a checkpoint every 10 generations;
    returns a function that undoes it and makes the following run count its generations (in the returned
    callback's `seen`)."""
    real = search_identify.identify
    monkeypatch.setattr(search_checkpoint, "Checkpoint",
                        functools.partial(search_checkpoint.Checkpoint, every_generations=10))
    monkeypatch.setattr(search_identify, "identify",
                        lambda *args, **kwargs: real(*args, callback=StopAt(generations), **kwargs))
    counter = StopAt(None)

    def restore():
        monkeypatch.setattr(search_identify, "identify",
                            lambda *args, **kwargs: real(*args, callback=counter, **kwargs))
        return counter

    return restore


def identify_argv(problem, out, algorithm="nsga2", seed=0, evals=400):
    return ["identify", "--problem", str(problem), "--algorithm", algorithm, "--seed", str(seed),
            "--evals", str(evals), "--pop-size", "20", "--out", str(out), "--quiet"]


@pytest.mark.parametrize("algorithm", ["nsga2", "mpga", "smsemoa", "agemoea2"])
def test_an_interrupted_identify_resumes_to_the_same_model_file(tmp_path, monkeypatch, capsys, algorithm):
    problem = tiny_problem(tmp_path, n_test=200)
    assert main(identify_argv(problem, tmp_path / "whole", algorithm)) == 0
    assert not (tmp_path / "whole" / "checkpoint").exists()  # removed once the outputs are written
    restore = interrupt_identify(monkeypatch, generations=15)  # 20 generations; a checkpoint at 10
    assert main(identify_argv(problem, tmp_path / "parts", algorithm)) == 130
    checkpoint = tmp_path / "parts" / "checkpoint"
    assert (checkpoint / "state.pkl").exists() and (checkpoint / "front.csv").exists()
    assert json.loads((checkpoint / "settings.json").read_text())["settings"]["algorithm"] == algorithm
    assert not (tmp_path / "parts" / "model.json").exists()
    counter = restore()
    capsys.readouterr()
    assert main(identify_argv(problem, tmp_path / "parts", algorithm)) == 0
    assert counter.seen == 10  # generations 11 to 20: it went on from the checkpoint
    assert f"resuming from the checkpoint in {checkpoint}" in capsys.readouterr().err
    assert (tmp_path / "parts" / "model.json").read_bytes() == (tmp_path / "whole" / "model.json").read_bytes()
    assert (tmp_path / "parts" / "pareto.csv").read_bytes() == (tmp_path / "whole" / "pareto.csv").read_bytes()
    assert not checkpoint.exists()


def test_a_checkpoint_of_other_settings_is_refused_naming_the_folder_unless_restart(tmp_path, monkeypatch, capsys):
    problem = tiny_problem(tmp_path, n_test=200)
    restore = interrupt_identify(monkeypatch, generations=12)
    assert main(identify_argv(problem, tmp_path / "out", seed=0)) == 130
    restore()
    capsys.readouterr()
    assert main(identify_argv(problem, tmp_path / "out", seed=1)) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(tmp_path / "out" / "checkpoint") in err and "seed 0 != 1" in err
    assert main(identify_argv(problem, tmp_path / "out", seed=1) + ["--restart"]) == 0
    assert not (tmp_path / "out" / "checkpoint").exists()
    assert main(identify_argv(problem, tmp_path / "fresh", seed=1)) == 0
    assert (tmp_path / "out" / "model.json").read_bytes() == (tmp_path / "fresh" / "model.json").read_bytes()


def test_a_changed_data_file_is_refused_when_resuming(tmp_path, monkeypatch, capsys):
    problem = tiny_problem(tmp_path, n_test=200)
    restore = interrupt_identify(monkeypatch, generations=12)
    assert main(identify_argv(problem, tmp_path / "out")) == 130
    restore()
    train = tmp_path / "train.csv"
    train.write_text(train.read_text().replace("0.0", "0.00", 1))
    capsys.readouterr()
    assert main(identify_argv(problem, tmp_path / "out")) == 2
    err = capsys.readouterr().err
    assert "checkpoint" in err and "problem data.file sha256" in err


def test_the_heartbeat_reports_evaluations_at_most_every_interval():
    import io
    from types import SimpleNamespace

    from gfid_moo.search.identify import Heartbeat

    stream = io.StringIO()
    beat = Heartbeat("case", 1000, every_s=0.0, stream=stream)
    beat.notify(SimpleNamespace(evaluator=SimpleNamespace(n_eval=200)))
    quiet = Heartbeat("case", 1000, every_s=3600.0, stream=stream)
    quiet.notify(SimpleNamespace(evaluator=SimpleNamespace(n_eval=300)))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "case: 200/1000 evaluations" in lines[0]


def test_checkpoints_come_by_time_unless_a_generation_count_is_given():
    class Saves:
        def __init__(self, every_generations, every_seconds):
            self.every_generations, self.every_seconds, self.saved = every_generations, every_seconds, 0

        def save(self, *args):
            self.saved += 1

    for every_generations, every_seconds, saved in ((None, 3600.0, 0), (None, 0.0, 25), (10, 3600.0, 2)):
        checkpoint = Saves(every_generations, every_seconds)
        callback = search_checkpoint.CheckpointCallback(checkpoint, archive=None, problems={})
        for _ in range(25):
            callback.notify(algorithm=None)
        assert checkpoint.saved == saved
