"""The memory budget of sizes that a user's number sets (samples, durations, resampling grids): a request
whose arrays would exceed it is refused before anything is allocated, naming the setting and what it needs.

The budget is BUDGET_FRACTION of the machine's physical memory, or of the process's address-space or data
limit (ulimit -v, ulimit -d) when lower. The estimates of the callers are upper bounds measured with
tracemalloc (their constants say what they count).
"""
from __future__ import annotations

import os
import resource

from gfid_moo.errors import UsageError

BUDGET_FRACTION = 0.5
GIB = 2 ** 30


def memory_budget_bytes() -> float:
    """BUDGET_FRACTION of the least of physical memory and the soft limits RLIMIT_AS, RLIMIT_DATA [bytes]."""
    limits = [os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")]
    for kind in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
        soft, _ = resource.getrlimit(kind)
        if soft != resource.RLIM_INFINITY:
            limits.append(soft)
    return BUDGET_FRACTION * min(limits)


def check_memory(n_bytes: float, request: str, error=UsageError) -> None:
    """Raise `error` naming `request` (the setting and the size it sets) if n_bytes exceed the budget."""
    budget = memory_budget_bytes()
    if n_bytes > budget:
        raise error(f"{request} needs about {n_bytes / GIB:.3g} GiB, beyond the memory budget of {budget / GIB:.3g} "
                    f"GiB ({BUDGET_FRACTION:.0%} of the machine's memory or of its ulimit)")


def peak_memory_mib() -> float:
    """Peak resident memory of this process so far [MiB] (Linux ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
