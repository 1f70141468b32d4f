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
