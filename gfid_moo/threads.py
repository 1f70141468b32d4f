"""gfid_moo's own threads: pools kept for the process, and one BLAS thread while they run.

threadpoolctl's `threadpool_limits` searches the loaded shared libraries at every call (1.7 ms here); the
search calls it once per generation, so the controller is made once, at the first call, after the imports
that load numpy's and scipy's BLAS."""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

from threadpoolctl import ThreadpoolController

WORKER_PREFIX = "gfid_moo-worker"


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def one_blas_thread():
    """A context in which the BLAS libraries use one thread each (`threadpool_limits(limits=1)`)."""
    return _controller().limit(limits=1)


def thread_pool(n_threads: int) -> ThreadPoolExecutor:
    """The process's pool of n_threads worker threads, made at the first call (a forked child, whose copy of
    its parent's pool has no threads, makes its own)."""
    return _pool(n_threads, os.getpid())


@lru_cache(maxsize=None)
def _pool(n_threads: int, process: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(n_threads, thread_name_prefix=f"{WORKER_PREFIX}-{n_threads}")


def thread_map(function, items, n_threads: int):
    """function(item) for each item, in order (an iterator), on the process's pool of n_threads with one BLAS
    thread; in the calling thread where n_threads is 1 or the caller is a worker itself (a nested map on a
    busy pool would wait for itself)."""
    if n_threads <= 1 or threading.current_thread().name.startswith(WORKER_PREFIX):
        yield from map(function, items)
        return
    with one_blas_thread():
        yield from thread_pool(n_threads).map(function, items)
