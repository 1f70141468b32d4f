"""Atomic file writes: a reader sees the old file or the whole new one, never half of it.

Also the checks of output paths that commands run before their work (so a bad --out fails at once,
not after the work), and SIGTERM as an exception, so that the temporary file goes on SIGTERM as on
Ctrl-C.
"""
from __future__ import annotations

import os
import signal
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be written, naming the path and why."""


class Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt (a BaseException, so `except Exception` lets it through)."""


def raise_terminated(signum, frame):
    raise Terminated(signum)


def _existing_ancestor(path: Path) -> Path:
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _check_writable_parent(path: Path, what: str) -> None:
    ancestor = _existing_ancestor(path)
    if not ancestor.is_dir():
        raise OutputPathError(f"{path}: cannot write the {what}: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputPathError(f"{path}: cannot write the {what}: directory {ancestor} is not writable")


def check_output_file(path) -> Path:
    """Raise OutputPathError (naming `path`) unless a file can be written there; call before the work."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{path}: is a directory; give a file name")
    _check_writable_parent(path, "file")
    return path


def check_output_dir(path) -> Path:
    """Raise OutputPathError (naming `path`) unless `path` is or can become a writable directory."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise OutputPathError(f"{path}: exists and is not a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputPathError(f"{path}: directory is not writable")
        return path
    _check_writable_parent(path, "directory")
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def _sigterm_raises():
    """While writing, SIGTERM raises Terminated (if nobody else handles it), so `finally` cleans up."""
    install = (threading.current_thread() is threading.main_thread()
               and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)
    if install:
        signal.signal(signal.SIGTERM, raise_terminated)
    try:
        yield
    finally:
        if install:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside `path`; on success fsync it and move it into place.

    The file gets the mode of any newly created file (0666 minus the umask), not mkstemp's 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _sigterm_raises():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            os.fchmod(fd, 0o666 & ~_umask())
            os.close(fd)
            yield Path(tmp)
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def write_text_atomic(path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def json_text(value, indent: int | None = None) -> str:
    """JSON with non-finite numbers as null (json.dumps would print Infinity/NaN, which is not JSON) and numpy
    scalars and arrays as numbers and lists."""
    import json

    import numpy as np

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple, np.ndarray)):
            return [clean(x) for x in v]
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, (int, np.integer)):
            return int(v)
        if isinstance(v, (float, np.floating)):
            return float(v) if np.isfinite(v) else None
        return v

    return json.dumps(clean(value), allow_nan=False, indent=indent)
