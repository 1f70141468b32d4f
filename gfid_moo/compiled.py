"""numba kernels compiled once and kept in numba's on-disk cache."""
from __future__ import annotations

import sys

import numba

REORDER_SUMS = {"reassoc", "contract"}   # reordering of sums only: rounding-level changes, no inf / nan shortcuts
UNCACHED = []                            # kernels compiled without the on-disk cache


def cached_njit(**options):
    """numba.njit with the on-disk cache, or without it (one line on stderr) where numba finds no writable
    cache location (read-only package directory and no writable HOME; NUMBA_CACHE_DIR sets one)."""
    def wrap(function):
        try:
            return numba.njit(cache=True, **options)(function)
        except RuntimeError as err:      # "cannot cache function ...: no locator available"
            if not UNCACHED:
                print(f"gfid_moo: numba cannot cache its kernels ({err}); compiling them for this process only "
                      "(set NUMBA_CACHE_DIR to a writable folder to keep them)", file=sys.stderr)
            UNCACHED.append(function.__name__)
            return numba.njit(**options)(function)
    return wrap
