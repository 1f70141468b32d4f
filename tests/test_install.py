"""A normal (non-editable) install of a wheel finds everything a user names by name.

Slow (builds a wheel, creates a virtual environment): runs only with GFID_SLOW_TESTS=1.
"""
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from gfid_moo.greybox.structure import STRUCTURE_DIR

ROOT = Path(__file__).resolve().parents[1]
slow = pytest.mark.skipif(os.environ.get("GFID_SLOW_TESTS") != "1", reason="slow: set GFID_SLOW_TESTS=1")


def test_named_structures_live_inside_the_package():
    import gfid_moo

    assert STRUCTURE_DIR.is_relative_to(Path(gfid_moo.__file__).parent)
    assert {"scara_paper", "scara_coriolis", "scara_lagrangian"} <= {p.stem for p in STRUCTURE_DIR.glob("*.toml")}


@slow
def test_a_wheel_installed_into_a_fresh_venv_runs_simulate_reduce_and_identify(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                    "-w", str(wheels), str(ROOT)], check=True)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    # The dependencies come from this environment's site-packages, added as a plain path (a .pth
    # line does not process the .pth files there, so the editable install of gfid_moo stays invisible);
    # the other .pth files (cmeel's, for pinocchio) are copied.
    site = next((venv / "lib").glob("python*/site-packages"))
    deps = Path(sysconfig.get_paths()["purelib"])
    (site / "deps.pth").write_text(f"{deps}\n")
    for pth in deps.glob("*.pth"):
        if "gfid_moo" not in pth.name:
            (site / pth.name).write_text(pth.read_text())
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                    *map(str, wheels.glob("*.whl"))], check=True)
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)} | {"OPENBLAS_NUM_THREADS": "1"}
    where = subprocess.run([str(python), "-c", "import gfid_moo; print(gfid_moo.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout
    assert str(venv) in where and str(ROOT) not in where
    gfid = str(venv / "bin" / "gfid-moo")

    def run(*argv):
        done = subprocess.run([gfid, *argv], cwd=work, env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done

    run("simulate", "--samples", "3000", "--seed", "3", "--out", "s.csv")
    run("simulate", "--samples", "500", "--seed", "4", "--test-path", "--out", "test.csv")
    run("reduce", "s.csv", "--structure", "scara_paper", "--out", "reduced.csv")
    (work / "p.toml").write_text((ROOT / "problems" / "scara_paper.toml").read_text())
    run("identify", "s.csv", "--test", "test.csv", "--problem", "p.toml", "--evals", "200", "--pop-size", "20",
        "--quiet", "--out", "run")
    assert (work / "run" / "model.json").exists()
