import importlib.util
import json
from pathlib import Path

import pandas as pd
import pytest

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
    pd.DataFrame({"arm": "ur5", "setting": "simulate", "fit": "viscous", "path": ["planned", "random"],
                  "seconds": [20.0, 60.0], "mean_error_percent": [0.11, 0.12]}).to_csv(folder / "errors.csv",
                                                                                       index=False)
    (folder / "errors.png").write_bytes(b"")
    text = summary_module().summary_text(tmp_path)
    assert "| arm | setting | fit | planned 20 s [%] | random 60 s [%] |" in text
    assert "| ur5 | simulate | viscous | 0.11 | 0.12 | True |" in text
    assert "[errors.png](excitation/errors.png)" in text and "[plans.md]" not in text
    assert text.count("Not run yet") == len(summary_module().STUDIES) - 1


def test_the_real_robots_headline_is_the_mean_of_each_model(tmp_path):
    folder = tmp_path / "real_robots"
    folder.mkdir()
    models = ["classical: viscous, Coulomb, offset", "classical, weighted least squares",
              "backbone + FLS terms (real_arm.toml)", "true model (noise floor)"]
    pd.DataFrame({"model": models, "mean": [5.0, 4.0, 2.0, 1.5]}).to_csv(folder / "ur5_test_errors.csv", index=False)
    assert "| ur5 | 5 | 4 | 2 | 1.5 |" in summary_module().summary_text(tmp_path)


def test_the_readme_quotes_the_summary_between_its_markers_and_keeps_the_rest():
    module = summary_module()
    text = "# Results of the main job\n\nGenerated.\n## A study (`a/`)\n\n| x |\n\nFiles: [f.md](a/f.md)\n"
    readme = f"# gfid_moo\nbefore\n{module.README_BEGIN}\nold numbers\n{module.README_END}\nafter\n"
    quoted = module.quoted_in_readme(readme, text)
    assert quoted.startswith("# gfid_moo\nbefore\n") and quoted.endswith(f"{module.README_END}\nafter\n")
    assert "old numbers" not in quoted and "### A study (`a/`)" in quoted and "[f.md](results/a/f.md)" in quoted
    assert module.quoted_in_readme(quoted, text) == quoted

    with pytest.raises(ValueError, match="needs one"):
        module.quoted_in_readme("# no markers\n", text)


def test_the_committed_readme_quotes_the_committed_summary():
    module = summary_module()
    readme = (ROOT / "README.md").read_text()
    assert module.quoted_in_readme(readme, (ROOT / "results" / "README.md").read_text()) == readme
