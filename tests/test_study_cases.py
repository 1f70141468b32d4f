"""gfid_moo.study.cases: a study's runs are kept, made where the study says, and reported in case order."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOY = '''
import json, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from gfid_moo.study.cases import CaseStudy

LOG = Path({log!r})


def settings(case, args):
    return {{"case": case, "evals": args.evals}}


def run(case, args):
    with LOG.open("a") as log:
        log.write(case + "\\n")
    if case == "bad":
        raise SystemExit(3)
    return {{"value": len(case) * args.evals}}


def report(runs, args):
    (args.out / "report.json").write_text(json.dumps({{n: r["value"] for n, r in runs.items()}}))


def cases(args):
    return {{c: c for c in args.cases}}


def options(parser):
    parser.add_argument("--cases", nargs="+", default=["a", "bb", "ccc"])


def study(isolation):
    return CaseStudy("toy", "a toy study", Path("."), cases=cases, settings=settings, run=run, report=report,
                     options=options, isolation=isolation, script=__file__)


if __name__ == "__main__":
    sys.exit(study("process").main())
'''


@pytest.fixture
def toy(tmp_path):
    script = tmp_path / "toy_study.py"
    script.write_text(TOY.format(root=str(ROOT), log=str(tmp_path / "made.log")))
    spec = importlib.util.spec_from_file_location("toy_study", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules["toy_study"] = module
    spec.loader.exec_module(module)
    yield module, tmp_path
    del sys.modules["toy_study"]


def made(tmp_path) -> list[str]:
    log = tmp_path / "made.log"
    return log.read_text().split() if log.exists() else []


@pytest.mark.parametrize("isolation", ["inline", "process", "pool"])
def test_runs_are_made_once_kept_while_their_settings_hold_and_reported_in_case_order(toy, isolation):
    module, tmp_path = toy
    out = tmp_path / "out"
    argv = ["--out", str(out), "--evals", "2", "--workers", "2"] if isolation == "pool" else \
        ["--out", str(out), "--evals", "2"]
    if isolation == "pool":
        module.options = lambda parser: (parser.add_argument("--cases", nargs="+", default=["a", "bb", "ccc"]),
                                         parser.add_argument("--workers", type=int, default=1))
    study = module.study(isolation)
    assert study.main(argv) == 0
    assert json.loads((out / "report.json").read_text()) == {"a": 2, "bb": 4, "ccc": 6}
    assert list(json.loads((out / "report.json").read_text())) == ["a", "bb", "ccc"]
    assert sorted(made(tmp_path)) == ["a", "bb", "ccc"]
    assert study.main(argv) == 0 and len(made(tmp_path)) == 3  # all kept
    assert study.main([*argv, "--fresh", "--only", "bb"]) == 0 and made(tmp_path)[3:] == ["bb"]
    assert json.loads((out / "runs" / "bb.json").read_text())["settings"] == {"case": "bb", "evals": 2}


def test_other_settings_make_the_runs_again(toy):
    module, tmp_path = toy
    study, out = module.study("inline"), tmp_path / "out"
    study.main(["--out", str(out), "--evals", "2"])
    study.main(["--out", str(out), "--evals", "3"])
    assert made(tmp_path) == ["a", "bb", "ccc"] * 2
    assert json.loads((out / "report.json").read_text()) == {"a": 3, "bb": 6, "ccc": 9}


def test_a_failed_case_process_fails_the_study_by_name_and_leaves_no_run(toy, capsys):
    module, tmp_path = toy
    out = tmp_path / "out"
    assert module.study("process").main(["--out", str(out), "--cases", "a", "bad", "ccc"]) == 1
    assert "toy: case bad failed" in capsys.readouterr().err
    assert (out / "runs" / "a.json").exists() and not (out / "runs" / "bad.json").exists()
    assert not (out / "report.json").exists()


def test_an_unknown_case_is_refused_by_name(toy, capsys):
    module, tmp_path = toy
    with pytest.raises(SystemExit):
        module.study("inline").main(["--out", str(tmp_path), "--only", "zz"])
    assert "unknown cases ['zz']" in capsys.readouterr().err
