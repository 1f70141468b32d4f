"""One error family: the command line prints the user's mistakes in one line and lets a bug's traceback through."""
import importlib
import inspect
import pkgutil

import pytest

import gfid_moo
from gfid_moo.errors import GfidMooError


def package_error_classes():
    for info in pkgutil.walk_packages(gfid_moo.__path__, "gfid_moo."):
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if inspect.isclass(value) and issubclass(value, Exception) and value.__module__ == module.__name__:
                yield value


def test_every_error_of_the_package_belongs_to_the_family():
    classes = set(package_error_classes())
    assert len(classes) >= 12
    assert all(issubclass(c, GfidMooError) for c in classes), \
        [c.__name__ for c in classes if not issubclass(c, GfidMooError)]


def test_a_bad_request_is_one_line_and_a_bug_is_a_traceback(monkeypatch, capsys):
    from gfid_moo import cli

    assert cli.main(["simulate", "--robot", "nowhere", "--out", "x.csv"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1

    def broken(args):
        raise KeyError("a bug")

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    parser._subparsers._group_actions[0].choices["simulate"].set_defaults(run=broken)
    with pytest.raises(KeyError, match="a bug"):
        cli.main(["simulate", "--out", "x.csv"])
