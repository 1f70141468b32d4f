import importlib.util
import json
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def summary_module():
    spec = importlib.util.spec_from_file_location("results_summary", ROOT / "studies" / "summary.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_summary_reads_a_study_and_says_which_did_not_run(tmp_path):
    folder = tmp_path / "excitation"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(
        {"targets": {"ur5": {"planned_20_s": 0.11, "random_60_s": 0.12, "met": True}}}))
    (folder / "errors.png").write_bytes(b"")
    text = summary_module().summary_text(tmp_path)
    assert "| ur5 | 0.11 | 0.12 | True |" in text
    assert "[errors.png](excitation/errors.png)" in text and "[plans.md]" not in text
    assert text.count("Not run yet") == len(summary_module().STUDIES) - 1


def test_the_real_robots_headline_is_the_mean_of_each_model(tmp_path):
    folder = tmp_path / "real_robots"
    folder.mkdir()
    models = ["classical: viscous, Coulomb, offset", "classical, weighted least squares",
              "backbone + FLS terms (real_arm.toml)", "true model (noise floor)"]
    pd.DataFrame({"model": models, "mean": [5.0, 4.0, 2.0, 1.5]}).to_csv(folder / "ur5_test_errors.csv", index=False)
    assert "| ur5 | 5 | 4 | 2 | 1.5 |" in summary_module().summary_text(tmp_path)
