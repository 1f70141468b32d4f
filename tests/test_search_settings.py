"""One schema of the search settings: identify(), `gfid-moo identify`'s options and the study files take their
names, defaults, bounds and help from gfid_moo.search.settings."""
from dataclasses import fields

import numpy as np
import pytest
from pymoo.algorithms.moo.nsga2 import NSGA2

from gfid_moo.cli import build_parser
from gfid_moo.errors import UsageError
from gfid_moo.problems.definition import ProblemDefinition
from gfid_moo.problems.pipeline import build_problem
from gfid_moo.search.identify import identify
from gfid_moo.search.settings import SearchSettings
from gfid_moo.study.definition import StudyDefinition, StudyFileError

from conftest import tiny_problem

BAD = {"algorithm": "ga", "seed": -1, "n_evals": 0, "pop_size": 1, "rel_tol": 1.0}


def identify_options() -> dict:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command" or getattr(a, "choices", None) and "identify"
               in a.choices)
    return {a.dest: a for a in sub.choices["identify"]._actions}


def test_every_setting_is_an_identify_option_with_the_schemas_default_and_help():
    options = identify_options()
    for f in fields(SearchSettings):
        option = options[f.name]
        assert option.option_strings == [f.metadata["flag"]]
        assert option.default == f.default and option.help == f.metadata["doc"]


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_value_outside_the_schema_is_refused_by_name_in_code_on_the_command_line_and_in_a_study(
        name, tmp_path, capsys):
    from gfid_moo.cli import main

    with pytest.raises(UsageError, match=f"^{name} must be"):
        SearchSettings(**{name: BAD[name]})
    flag = next(f.metadata["flag"] for f in fields(SearchSettings) if f.name == name)
    problem = tmp_path / "p.toml"
    problem.write_text("")
    assert main(["identify", "--problem", str(problem), "--out", str(tmp_path / "out"), flag, str(BAD[name])]) == 2
    assert f"{flag} must be" in capsys.readouterr().err and not (tmp_path / "out").exists()
    if name in ("pop_size", "rel_tol"):
        spec = {"problems": ["pymoo:zdt1"], "algorithms": ["nsga2"], "seeds": 1, "n_evals": 100, "pop_size": 10,
                name: BAD[name]}
        with pytest.raises(StudyFileError, match=f"{name} must be"):
            StudyDefinition.from_dict(spec)


def test_a_study_and_identify_share_the_default_tolerance():
    spec = {"problems": ["pymoo:zdt1"], "algorithms": ["nsga2"], "seeds": 1, "n_evals": 100, "pop_size": 10}
    assert StudyDefinition.from_dict(spec).rel_tol == SearchSettings().rel_tol


def test_identify_takes_a_built_problem_and_a_pymoo_algorithm(tmp_path):
    built = build_problem(ProblemDefinition.from_toml(tiny_problem(tmp_path)))
    settings = SearchSettings(n_evals=100, pop_size=10)
    by_parts = identify(built.problem, settings, **built.parts())
    by_built = identify(built, settings)
    assert np.array_equal(by_parts.F, by_built.F) and by_built.model_test_errors == by_parts.model_test_errors
    own = identify(built, settings, algorithm=NSGA2(pop_size=12))
    assert own.algorithm == "nsga2" and own.n_eval >= 100 and own.model is not None
    with pytest.raises(UsageError, match="pymoo Algorithm"):
        identify(built, settings, algorithm="nsga2")
    with pytest.raises(UsageError, match="SearchSettings"):
        identify(built, {"n_evals": 100})
