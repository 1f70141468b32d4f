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


def check_type(value, types, where: str, error: type[Exception]):
    """`value` if it is of `types` (a type or a tuple of them; an int where float is allowed comes back as
    float, a bool passes only where bool is listed); otherwise `error` "{where} must be {types}, got ..."."""
    types = types if isinstance(types, tuple) else (types,)
    if float in types and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, types) or (bool not in types and isinstance(value, bool)):
        raise error(f"{where} must be {' or '.join(t.__name__ for t in types)}, got {value!r}")
    return value
