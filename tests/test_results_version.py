"""Kept study runs are keyed on RESULTS_VERSION: the package's numbers on small cases of every kind of run are
the ones recorded for it (tests/results_fingerprint.py), so a change of the numbers cannot keep older runs."""
import json

from gfid_moo.study.kept import RESULTS_VERSION

from results_fingerprint import RECORD, differences, fingerprint


def test_the_recorded_numbers_are_of_this_results_version():
    assert json.loads(RECORD.read_text())["results_version"] == RESULTS_VERSION, (
        "RESULTS_VERSION was bumped: record its numbers with `python tests/results_fingerprint.py --write`")


def test_this_code_gives_the_numbers_recorded_for_its_results_version():
    changed = differences(json.loads(RECORD.read_text())["numbers"], fingerprint())
    assert not changed, ("the package's numbers changed: bump RESULTS_VERSION in gfid_moo/study/kept.py, run "
                         "`python tests/results_fingerprint.py --write` and rerun the studies (./run.sh --fresh):\n"
                         + "\n".join(changed))


def test_a_changed_number_is_named():
    recorded = {"probe": {"quantity": [1.0, 2.0]}}
    assert differences(recorded, {"probe": {"quantity": [1.0, 2.0 * (1 + 1e-12)]}}) == []
    assert differences(recorded, {"probe": {"quantity": [1.0, 2.0 * (1 + 1e-8)]}})[0].startswith("probe.quantity")
    assert differences(recorded, {"probe": {}}) and differences(recorded, {"probe": {"quantity": [1.0]}})
