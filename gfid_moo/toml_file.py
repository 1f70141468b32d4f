"""Reading the project's TOML files (structures, problems, studies) with errors that name the file."""
from __future__ import annotations

import tomllib
from pathlib import Path


def read_toml(path, error: type[Exception], what: str) -> dict:
    """The parsed file; `error` (naming the file) when it cannot be read or is not valid TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{path}: cannot read {what} file: {err}") from err
    except UnicodeDecodeError as err:
        raise error(f"{path}: {what} file is not UTF-8 text: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: not valid TOML: {err}") from err
