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
