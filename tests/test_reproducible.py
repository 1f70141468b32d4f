"""The same seed gives the same bytes on this machine, and the same numbers within REL_TOL elsewhere."""
import numpy as np

from gfid_moo.problems.definition import ProblemDefinition
from gfid_moo.problems.pipeline import build_problem
from gfid_moo.search.identify import identify
from gfid_moo.search.settings import SearchSettings

from conftest import tiny_problem

# the tiny problem, NSGA-II, seed 3, 600 evaluations, population 20, as measured on x86_64 (Python 3.11.7, the
# pinned packages): the front's errors (eq. 11) and the chosen model's test error per joint [%]
REFERENCE_FRONT_ERRORS = [136.76594259423837, 137.05733527035315]
REFERENCE_TEST_PERCENT = [25.343974415702398, 28.15299713078113, 53.42938920737759, 27.55955651403407]
REL_TOL = 1e-6


def chosen(folder):
    built = build_problem(ProblemDefinition.from_toml(tiny_problem(folder)))
    result = identify(built, SearchSettings("nsga2", 3, 600, 20))
    return result.model.predict(built.test), np.sort(result.F[:, 0]), result.chosen_errors()["test"]


def test_the_same_seed_gives_the_same_bytes_and_the_reference_numbers(tmp_path):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    predicted, front, errors = chosen(tmp_path / "a")
    again, front_again, _ = chosen(tmp_path / "b")
    assert np.asarray(predicted).tobytes() == np.asarray(again).tobytes() and front.tobytes() == front_again.tobytes()
    np.testing.assert_allclose(front, REFERENCE_FRONT_ERRORS, rtol=REL_TOL)
    np.testing.assert_allclose(errors, REFERENCE_TEST_PERCENT, rtol=REL_TOL)
