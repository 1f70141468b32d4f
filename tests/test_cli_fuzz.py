"""Fuzz test of the command line: malformed data, problem and model files give status 2 and
one line on stderr naming the file, never a traceback."""
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gfid_moo.cli import main
from gfid_moo.data.files import joint_data_frame

from conftest import random_joint_data

FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
N_ROWS, N_JOINTS = 60, 2
COLUMNS = list(joint_data_frame(random_joint_data(2, N_JOINTS)).drop(columns=["ddq1", "ddq2"]).columns)
BAD_CELLS = ["abc", "", "nan", "inf", "-inf", "1e300", "-1e300", "True", "1,5", "0x10", "1e15.5", "\u00e9"]


def good_frame():
    data = random_joint_data(N_ROWS, N_JOINTS, seed=4)
    frame = joint_data_frame(data).drop(columns=["ddq1", "ddq2"])
    for j in range(N_JOINTS):
        frame[f"tau{j + 1}"] = 2 * data.ddq[:, j] + data.dq[:, j]
    return frame


def one_line_status_2(capsys, argv, *names) -> str:
    capsys.readouterr()
    status = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert status == 2, (status, err)
    assert err and "\n" not in err and "Traceback" not in err, err
    assert any(str(name) in err for name in names), err
    return err


# ---- malformed data files -------------------------------------------------------------------------

@st.composite
def malformed_data(draw):
    """(bytes of a CSV or Parquet file that no command may accept, suffix)."""
    kind = draw(st.sampled_from(["drop", "extra", "cell", "header", "empty", "header only", "garbage"]))
    frame = good_frame()
    if kind == "garbage":
        return draw(st.binary(min_size=1, max_size=300)), draw(st.sampled_from([".csv", ".parquet"]))
    if kind == "empty":
        return b"", draw(st.sampled_from([".csv", ".parquet"]))
    if kind == "drop":  # t, q or dq: required by every command, tau included
        frame = frame.drop(columns=draw(st.lists(st.sampled_from(COLUMNS[:1 + 2 * N_JOINTS]), min_size=1,
                                                 unique=True)))
    elif kind == "extra":  # a joint beyond q1..qp, or accelerations of some joints only
        column = draw(st.sampled_from(["q3", "dq3", "tau3", "ddq1", "ddq2"]))
        frame[column] = 0.0
    elif kind == "cell":
        for _ in range(draw(st.integers(1, 3))):
            row, column = draw(st.integers(0, N_ROWS - 1)), draw(st.sampled_from(COLUMNS))
            frame[column] = frame[column].astype(object)
            frame.loc[row, column] = draw(st.sampled_from(BAD_CELLS))
    elif kind == "header":
        old = draw(st.sampled_from(COLUMNS[:1 + 2 * N_JOINTS]))
        new = draw(st.text(min_size=1, max_size=6).filter(lambda s: s not in COLUMNS))
        frame = frame.rename(columns={old: new})
    elif kind == "header only":
        frame = frame.iloc[:0]
    suffix = draw(st.sampled_from([".csv", ".parquet"]))
    if suffix == ".parquet" and kind == "cell":  # a column of mixed types: written as strings
        frame = frame.astype({c: str for c in frame.columns if frame[c].dtype == object})
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"x{suffix}"
        frame.to_csv(path, index=False) if suffix == ".csv" else frame.to_parquet(path, index=False)
        return path.read_bytes(), suffix


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("model")
    good_frame().to_csv(folder / "good.csv", index=False)
    assert main(["lsq", str(folder / "good.csv"), "--out", str(folder / "model.json")]) == 0
    return folder / "model.json"


def test_the_unmutated_data_file_is_accepted(tmp_path, model_file):
    good_frame().to_csv(tmp_path / "good.csv", index=False)
    for argv in (["lsq", str(tmp_path / "good.csv")], ["reduce", str(tmp_path / "good.csv")],
                 ["predict", str(model_file), str(tmp_path / "good.csv"), "--out", str(tmp_path / "p.csv")]):
        assert main(argv) == 0


@FUZZ
@given(malformed_data(), st.sampled_from(["lsq", "reduce", "predict"]))
def test_a_malformed_data_file_gives_status_2_and_one_line_naming_it(capsys, model_file, data, command):
    content, suffix = data
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"bad{suffix}"
        path.write_bytes(content)
        argv = {"lsq": ["lsq", str(path)], "reduce": ["reduce", str(path)],
                "predict": ["predict", str(model_file), str(path), "--out", str(Path(folder) / "p.csv")]}[command]
        one_line_status_2(capsys, argv, path)
        assert not (Path(folder) / "p.csv").exists()


# ---- malformed problem files ------------------------------------------------------------------------

TABLES = {"data": ["robot", "file", "test_file", "samples", "test_samples", "seed", "noise"],
          "validation": ["fraction", "segments", "guard"], "structure": ["name"],
          "reduction": ["enabled", "sn", "tol"], "training": ["fit_set", "equations_per_column", "max_columns"],
          "fuzzy": ["candidates", "inputs", "mfs_per_input", "spread", "consequent_range", "fls_switch"],
          "encoding": ["type", "bits"], "identification": ["consequents", "error", "ridge", "error_estimate"]}
scalars = st.one_of(st.text(max_size=8), st.integers(-10**6, 10**6), st.floats(allow_nan=True), st.booleans())
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.dictionaries(st.sampled_from(["a", "b"]), scalars,
                                                                           max_size=2))
keys = st.one_of(st.sampled_from(sorted({k for ks in TABLES.values() for k in ks} | {"label"})),
                 st.from_regex(r"[a-z_]{1,8}", fullmatch=True))


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"


@st.composite
def problem_files(draw):
    """Text of a problem file: random tables, keys and values of any type, or garbage."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.one_of(st.text(max_size=60), st.binary(max_size=60).map(lambda b: b.decode("latin-1"))))
    lines = [f"label = {toml_value(draw(values))}"] if draw(st.booleans()) else []
    for table in draw(st.lists(st.one_of(st.sampled_from(sorted(TABLES)), st.from_regex(r"[a-z]{1,6}", fullmatch=True)),
                               max_size=4, unique=True)):
        lines.append(f"[{table}]")
        for key in draw(st.lists(keys, max_size=3, unique=True)):
            lines.append(f"{key} = {toml_value(draw(values))}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(problem_files(), st.binary(min_size=0, max_size=50))
def test_a_malformed_problem_file_gives_status_2_and_one_line_naming_it(capsys, text, data):
    with tempfile.TemporaryDirectory() as folder:
        problem, bad_data = Path(folder) / "p.toml", Path(folder) / "d.csv"
        problem.write_text(text, encoding="utf-8", errors="surrogateescape")
        bad_data.write_bytes(data + b"\x00not,a,data,file")
        one_line_status_2(capsys, ["identify", str(bad_data), "--problem", str(problem), "--evals", "40",
                                   "--pop-size", "4", "--out", str(Path(folder) / "out"), "--quiet"],
                          problem, bad_data)


# ---- malformed model files --------------------------------------------------------------------------

def paths(spec, prefix=()):
    if isinstance(spec, dict):
        for key, value in spec.items():
            yield from paths(value, prefix + (key,))
    elif isinstance(spec, list):
        for i, value in enumerate(spec):
            yield from paths(value, prefix + (i,))
    yield prefix


@FUZZ
@given(st.data())
def test_a_mutated_model_file_is_used_or_refused_in_one_line(capsys, tmp_path, model_file, data):
    spec = json.loads(model_file.read_text())
    where = data.draw(st.sampled_from([p for p in paths(spec) if p and p[0] != "meta"]))
    replacement = data.draw(values)
    target = spec
    for key in where[:-1]:
        target = target[key]
    target[where[-1]] = replacement
    path = tmp_path / "mutated.json"
    path.write_text(json.dumps(spec))
    good_frame().to_csv(tmp_path / "good.csv", index=False)
    capsys.readouterr()
    status = main(["predict", str(path), str(tmp_path / "good.csv"), "--out", str(tmp_path / "p.csv")])
    err = capsys.readouterr().err.strip()
    assert status in (0, 2) and "\n" not in err and "Traceback" not in err, err
    if status == 2:
        assert "mutated.json" in err or "good.csv" in err, err


@pytest.mark.parametrize("where, value, key", [
    (("fls_candidates",), "", "fls_candidates"),  # found by the fuzz test: a reshape error naming no file
    (("structure", "unknowns", 0), 0, "structure.unknowns"),  # found by the fuzz test: AttributeError traceback
    (("inputs", "mfs_per_input"), [10**6], "inputs.mfs_per_input"),
    (("inputs", "joints"), ["q9"], "inputs.joints"),
    (("inputs", "q_upper"), [-100.0, -100.0], "inputs.q_upper"),
])
def test_model_files_found_bad_by_the_fuzz_test_are_refused_naming_file_and_key(tmp_path, capsys, model_file,
                                                                               where, value, key):
    spec = json.loads(model_file.read_text())
    target = spec
    for part in where[:-1]:
        target = target[part]
    target[where[-1]] = value
    (tmp_path / "bad.json").write_text(json.dumps(spec))
    good_frame().to_csv(tmp_path / "good.csv", index=False)
    err = one_line_status_2(capsys, ["predict", str(tmp_path / "bad.json"), str(tmp_path / "good.csv"), "--out",
                                     str(tmp_path / "p.csv")], tmp_path / "bad.json")
    assert key in err
