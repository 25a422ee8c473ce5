"""The benchmarks' one timer: the median wall time of several runs (imported by the scripts
of this folder, which run with it on sys.path)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def median_time(fn: Callable[[], T], runs: int) -> tuple[float, T]:
    """(median seconds over ``runs`` calls of ``fn``, the last call's result)."""
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out
