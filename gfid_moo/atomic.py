"""Atomic file writes: a reader sees the old file or the whole new one, never half of it.

Also the checks of output paths that commands run before their work (so a bad --out fails at once,
not after the work: a dangling symlink, an input file by any name), and SIGTERM as an exception, so
that the temporary file goes on SIGTERM as on Ctrl-C. A symlink to a file is written through: its
target is replaced, the link stays.
"""
from __future__ import annotations

import os
import signal
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

from gfid_moo.errors import GfidMooError


class OutputPathError(GfidMooError, ValueError):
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


def _check_writable_parent(path: Path, what: str, shown=None) -> None:
    ancestor = _existing_ancestor(path)
    if not ancestor.is_dir():
        raise OutputPathError(f"{shown or path}: cannot write the {what}: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputPathError(f"{shown or path}: cannot write the {what}: directory {ancestor} is not writable")


def _check_not_dangling(path: Path) -> None:
    """Refuses `path` if it or a folder above it is a symlink to nothing (mkdir and replace trip on it)."""
    for part in (path, *path.parents):
        if part.is_symlink() and not part.exists():
            which = "is" if part == path else f"{part} is"
            raise OutputPathError(f"{path}: {which} a dangling symlink (to {os.readlink(part)}); "
                                  "remove it or give another path")


def _check_not_input(path: Path, inputs) -> None:
    """Refuses an output that is one of the input files by any name (relative path, symlink, hard link)."""
    for source in inputs:
        if source is None or not os.path.isfile(source):
            continue
        same = os.path.realpath(path) == os.path.realpath(source)
        if same or (os.path.exists(path) and os.path.samefile(path, source)):
            raise OutputPathError(f"{path}: is the input file {source}; writing it would destroy the "
                                  "input: give another output path")


def check_output_file(path, inputs=()) -> Path:
    """Raise OutputPathError (naming `path`) unless a file can be written there without overwriting one of
    the files `inputs` (paths or None); call before the work."""
    path = Path(path)
    _check_not_dangling(path)
    if path.is_dir():
        raise OutputPathError(f"{path}: is a directory; give a file name")
    if path.is_symlink():  # written through: the target's folder must take it
        target = Path(os.path.realpath(path))
        _check_writable_parent(target, "file", f"{path} (a symlink to {target})")
    else:
        _check_writable_parent(path, "file")
    _check_not_input(path, inputs)
    return path


def check_output_dir(path, inputs=(), files=()) -> Path:
    """Raise OutputPathError (naming `path`) unless `path` is or can become a writable directory in which
    the command's `files` (names, e.g. "model.json", "checkpoint/state.pkl") can be written without
    overwriting one of the files `inputs` (paths or None)."""
    path = Path(path)
    _check_not_dangling(path)
    if path.exists():
        if not path.is_dir():
            raise OutputPathError(f"{path}: exists and is not a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputPathError(f"{path}: directory is not writable")
    else:
        _check_writable_parent(path, "directory")
    for name in files:
        check_output_file(path / name, inputs)
    for folder in {Path(name).parts[0] for name in files if len(Path(name).parts) > 1}:  # the command's own
        inside = [s for s in inputs if s is not None and os.path.isfile(s)
                  and Path(os.path.realpath(s)).is_relative_to(os.path.realpath(path / folder))]
        if inside:
            raise OutputPathError(f"{path / folder}: holds the input file {inside[0]}, and the command writes "
                                  "(and removes) this folder: give another output path")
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
    path = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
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
