"""Checkpoints of a running identification, so that a stopped or killed `identify` resumes.

A checkpoint is a folder holding `settings.json` (what the run was started with, and their digest) and
`state.pkl`: the pymoo algorithm object, pickled between two generations, and the archive of the
non-dominated solutions so far. pymoo 0.6.2 continues a set-up algorithm where it stopped:
`minimize(problem, algorithm, copy_algorithm=False)` calls `algorithm.setup` only while
`algorithm.problem is None`, then `algorithm.run()` (pymoo/optimize.py), and the algorithm's random
generator is part of its state, so a resumed run evaluates exactly what the uninterrupted one would.

The problem itself (its data) is not pickled: it is rebuilt from the same files and put back in
place of every reference to it (pickle's persistent ids). `front.csv` beside the state holds the
archive's objectives for a reader while the run goes on.

Unpickling runs whatever code a pickle names, so the state is signed: `state.pkl` is STATE_HEADER, the
HMAC-SHA256 of the settings' digest and the pickle under a key kept outside the output folder
(key_path(): $GFID_MOO_KEY_DIR, else $XDG_CACHE_HOME/gfid_moo, else ~/.cache/gfid_moo; 32 random bytes
made once, mode 0600), then the pickle. A state whose tag does not verify is refused, never unpickled.
"""
from __future__ import annotations

import hashlib
import hmac
import importlib
import io
import json
import os
import pickle
import secrets
import shutil
import sys
import time
import types
from pathlib import Path

import numpy as np
from pymoo.core.callback import Callback

from gfid_moo.atomic import atomic_path, write_text_atomic
from gfid_moo.errors import GfidMooError, UsageError

STATE_FORMAT = "gfid_moo.identify_checkpoint/1"
EVERY_SECONDS = 10.0  # a save costs about 40 ms on the default SCARA: 0.4 % of the search
STATE_HEADER = b"gfid_moo checkpoint hmac-sha256\n"
KEY_DIR_ENV = "GFID_MOO_KEY_DIR"
KEY_BYTES = 32


class CheckpointError(GfidMooError, ValueError):
    """A checkpoint that cannot be used: other settings, or an unreadable state."""


def file_digest(path) -> str:
    """sha256 of a file's bytes (read in chunks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def key_path() -> Path:
    """The file of the key that signs checkpoint states (see the module's docstring)."""
    folder = os.environ.get(KEY_DIR_ENV)
    if not folder:
        folder = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "gfid_moo"
    return Path(folder) / "checkpoint.key"


def checkpoint_key(create: bool = False) -> bytes | None:
    """The signing key (made once with `create`; None if there is none); refused if others may read it."""
    path = key_path()
    if create and not path.exists():
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            with open(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "wb") as handle:
                handle.write(secrets.token_bytes(KEY_BYTES))
            os.link(tmp, path)  # whole or not at all; a key another process made first is kept
        except FileExistsError:
            pass
        except OSError as err:
            raise CheckpointError(f"{path}: cannot make the checkpoint key ({err}); set {KEY_DIR_ENV} to a "
                                  "writable folder") from err
        finally:
            tmp.unlink(missing_ok=True)
    try:
        status, key = path.stat(), path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as err:
        raise CheckpointError(f"{path}: cannot read the checkpoint key: {err}") from err
    if status.st_mode & 0o077 or status.st_uid != os.getuid() or len(key) < KEY_BYTES:
        raise CheckpointError(f"{path}: the checkpoint key must be {KEY_BYTES} bytes or more, yours, mode 0600 "
                              f"(found {len(key)} bytes, mode {status.st_mode & 0o777:o}): remove it to make a new one")
    return key


def _tag(key: bytes, digest: str, payload: bytes) -> bytes:
    return hmac.new(key, digest.encode() + payload, hashlib.sha256).digest()


def _module_attribute(module: str, name: str):
    return getattr(importlib.import_module(module), name)


class _Pickler(pickle.Pickler):
    def __init__(self, file, problems):
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.problems = problems

    def persistent_id(self, obj):
        for name, problem in self.problems.items():
            if obj is problem:
                return name
        return None

    def reducer_override(self, obj):
        """A module-level function decorated without functools.wraps (pymoo's `default_random_state`, e.g.
        SMS-EMOA's `cv_and_dom_tournament`) is named `...<locals>.wrapper` and cannot be pickled by name:
        pickle it as the module attribute it is, found by the name of the function it wraps."""
        if isinstance(obj, types.FunctionType) and "<locals>" in obj.__qualname__:
            for cell in obj.__closure__ or ():
                inner = cell.cell_contents
                if isinstance(inner, types.FunctionType) and "<locals>" not in inner.__qualname__:
                    module = sys.modules.get(inner.__module__)
                    if module is not None and getattr(module, inner.__qualname__, None) is obj:
                        return _module_attribute, (inner.__module__, inner.__qualname__)
        return NotImplemented


class _Unpickler(pickle.Unpickler):
    def __init__(self, file, problems):
        super().__init__(file)
        self.problems = problems

    def persistent_load(self, pid):
        return self.problems[pid]


def search_key(algorithm: str, seed: int, n_evals: int, pop_size: int) -> dict:
    """The search's settings a resumed run must share (identify adds them; the CLI checks them before any work)."""
    return {"algorithm": str(algorithm), "seed": int(seed), "n_evals": int(n_evals), "pop_size": int(pop_size)}


class Checkpoint:
    """The checkpoint folder of one identification run and the settings that must match to resume.

    `settings` are JSON values (the caller's: e.g. digests of the problem and data files); `identify`
    adds its own (algorithm, seed, budget, population size) before it loads or saves."""

    def __init__(self, folder, settings: dict | None = None, every_generations: int | None = None,
                 every_seconds: float = EVERY_SECONDS):
        self.folder = Path(folder)
        self.settings = dict(settings or {})
        self.every_generations, self.every_seconds = every_generations, every_seconds

    @property
    def state_path(self) -> Path:
        return self.folder / "state.pkl"

    @property
    def settings_path(self) -> Path:
        return self.folder / "settings.json"

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.settings, sort_keys=True).encode()).hexdigest()

    def exists(self) -> bool:
        return self.state_path.exists()

    def check(self) -> None:
        """Raise CheckpointError (naming the folder) if a saved state was made with other settings or is not
        signed with the checkpoint key."""
        checkpoint_key(create=True)  # the key a save needs: made, or refused, before the work
        if not self.exists():
            return
        try:
            saved = json.loads(self.settings_path.read_text())
            saved_settings, saved_digest = saved["settings"], saved["digest"]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
            raise CheckpointError(f"{self.folder}: unreadable checkpoint settings ({err}); start afresh with "
                                  "--restart or remove the folder") from err
        if saved_digest != self.digest():
            differ = [f"{k} {saved_settings.get(k)!r} != {v!r}" for k, v in self.settings.items()
                      if saved_settings.get(k) != v] or ["its digest differs"]
            raise CheckpointError(f"{self.folder}: a checkpoint of a run with other settings ({', '.join(differ)}); "
                                  "start afresh with --restart or choose another output folder")
        self._verified_payload()

    def load(self, problems: dict):
        """(algorithm, archive) of the saved state, the problems put back, or None without a state."""
        self.check()
        if not self.exists():
            return None
        payload = self._verified_payload()
        try:
            state = _Unpickler(io.BytesIO(payload), problems).load()
            if state["format"] != STATE_FORMAT or state["digest"] != self.digest():
                raise UsageError("the state does not belong to settings.json")
        except Exception as err:  # a pickle can fail in many ways; all mean: this state is unusable
            raise CheckpointError(f"{self.folder}: unusable checkpoint state ({type(err).__name__}: {err}); start "
                                  "afresh with --restart or remove the folder") from err
        return state["algorithm"], state["archive"]

    def _verified_payload(self) -> bytes:
        """The pickle of state.pkl once its tag verifies; CheckpointError otherwise (it is not unpickled)."""
        try:
            blob = self.state_path.read_bytes()
        except OSError as err:
            raise CheckpointError(f"{self.folder}: cannot read the checkpoint state: {err}") from err
        key, size = checkpoint_key(), len(STATE_HEADER) + hashlib.sha256().digest_size
        payload = blob[size:]
        if (key is None or not blob.startswith(STATE_HEADER)
                or not hmac.compare_digest(blob[len(STATE_HEADER):size], _tag(key, self.digest(), payload))):
            raise CheckpointError(f"{self.state_path}: not signed with the checkpoint key {key_path()} (written "
                                  "elsewhere or altered), so not loaded: start afresh with --restart or remove the "
                                  "folder")
        return payload

    def save(self, algorithm, archive, problems: dict) -> None:
        """Write settings.json (first) and state.pkl atomically; the state is the algorithm as it will be
        when the current generation's `advance` returns."""
        if not self.settings_path.exists():
            write_text_atomic(self.settings_path, json.dumps({"digest": self.digest(), "settings": self.settings},
                                                             indent=2, sort_keys=True) + "\n")
        callback = algorithm.callback
        algorithm.callback = None  # the callbacks of the resumed run are its own
        algorithm.n_iter += 1  # pymoo increments it right after the callbacks (Algorithm._post_advance)
        try:
            buffer = io.BytesIO()
            _Pickler(buffer, problems).dump({"format": STATE_FORMAT, "digest": self.digest(),
                                             "n_eval": int(algorithm.evaluator.n_eval),
                                             "algorithm": algorithm, "archive": archive})
        finally:
            algorithm.n_iter -= 1
            algorithm.callback = callback
        payload = buffer.getvalue()
        with atomic_path(self.state_path) as tmp:
            tmp.write_bytes(STATE_HEADER + _tag(checkpoint_key(create=True), self.digest(), payload) + payload)
        if archive.F is not None:
            header = ",".join(f"f{i + 1}" for i in range(archive.F.shape[1]))
            text = io.StringIO()
            np.savetxt(text, archive.F, delimiter=",", header=header, comments="", fmt="%.17g")
            write_text_atomic(self.folder / "front.csv", text.getvalue())

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


class CheckpointCallback(Callback):
    """Saves a checkpoint every `every_seconds` seconds, and every `every_generations` generations if given."""

    def __init__(self, checkpoint: Checkpoint, archive, problems: dict):
        super().__init__()
        self.checkpoint, self.archive, self.problems = checkpoint, archive, problems
        self.generations, self.last = 0, time.monotonic()

    def notify(self, algorithm):
        self.generations += 1
        every_generations = self.checkpoint.every_generations
        if ((every_generations is not None and self.generations >= every_generations)
                or time.monotonic() - self.last >= self.checkpoint.every_seconds):
            self.checkpoint.save(algorithm, self.archive, self.problems)
            self.generations, self.last = 0, time.monotonic()
