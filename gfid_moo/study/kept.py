"""Kept runs of the study scripts: a run's record is reused while the settings that made it are unchanged.

A kept run is OUT/runs/NAME.json holding {"settings": ..., ...}; the settings name everything the run depends
on: the study's own constants, the digests of the input files (problem files, data) and RESULTS_VERSION, which
stands for the package's numbers: a refactor keeps them, and tests/test_results_version.py fails when they move.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from gfid_moo.atomic import json_text, write_text_atomic

RESULTS_VERSION = 2  # bump when the package's numbers change; tests/test_results_version.py says when


def file_digest(path) -> str:
    """The first 16 hex digits of the file's sha256."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def run_settings(inputs=(), **settings) -> dict:
    """`settings` with the digests of the input files (by file name) and the package's RESULTS_VERSION."""
    return {**settings, "inputs": {Path(p).name: file_digest(p) for p in inputs}, "results_version": RESULTS_VERSION}


def kept_run(path, settings: dict, fresh: bool = False) -> dict | None:
    """The record kept at `path` if it was made with these settings (JSON-normalised), else None."""
    path = Path(path)
    if fresh or not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return record if record.get("settings") == json.loads(json.dumps(settings)) else None


def keep_run(path, settings: dict, record: dict) -> dict:
    """Writes {"settings": settings, **record} to `path` atomically (non-finite numbers as null); returns it as
    read back."""
    text = json_text({"settings": settings, **record}, indent=1) + "\n"
    write_text_atomic(Path(path), text)
    return json.loads(text)
