from gfid_moo.study.definition import _code_of, code_digest


def test_comments_docstrings_and_blank_lines_leave_the_code_unchanged():
    documented = 'def f(x):\n    """What f does."""\n    # a comment\n    return x + 1\n'
    bare = "def f(x):\n\n    return x + 1  # another comment\n"
    assert _code_of(documented) == _code_of(bare)


def test_a_changed_statement_changes_the_code():
    assert _code_of("def f(x):\n    return x + 1\n") != _code_of("def f(x):\n    return x + 2\n")


def test_a_function_of_only_a_docstring_stays_valid_code():
    assert _code_of('def f():\n    """Nothing."""\n') == _code_of("def f():\n    pass\n")


def test_the_package_digest_is_stable():
    assert code_digest() == code_digest() and len(code_digest()) == 16


def test_a_script_digest_covers_the_modules_it_reaches_and_only_those(tmp_path):
    from pathlib import Path

    from gfid_moo.study.definition import _imported_modules, _package_modules

    modules = _package_modules(Path(code_digest.__code__.co_filename).resolve().parents[1])
    script = tmp_path / "study.py"
    script.write_text("def run():\n    from gfid_moo.robots.limits import JointLimits\n")
    reached = _imported_modules(script, modules)
    assert {"gfid_moo", "gfid_moo.robots", "gfid_moo.robots.limits"} <= reached
    assert "gfid_moo.problems.excitation" not in reached and "gfid_moo.cli" not in reached
    other = tmp_path / "other.py"
    other.write_text("import gfid_moo.cli\n")
    assert code_digest(script) != code_digest(other) and "gfid_moo.problems.excitation" in _imported_modules(
        other, modules)
