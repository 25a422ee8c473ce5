"""Expensive pure computations of a test session, started early on a spare core.

A test module lists, in ``PREFETCH = {fixture_name: [(function, args), ...]}``, the jobs whose
results a module-scoped fixture of that name returns: product functions of constant
arguments (a solved shooting, planned and re-flown cases). Once the session's tests are
collected (``start``, a hook in test/conftest.py) the jobs of every such fixture a selected
test uses go to a pool of spawned worker processes, one core fewer than the machine has (at
most 3), so they run while the tests before them do. The fixture calls ``results``: it takes
what the workers computed and computes here, from the end of the list, every job no worker
has begun, so this process helps instead of waiting. The same function on the same arguments
gives the same value in either process; only the wall time changes. On one core there is no
pool and every job runs here, when its fixture is first used.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import pytest

_POOL = pytest.StashKey[ProcessPoolExecutor | None]()
_FUTURES = pytest.StashKey[dict[tuple[str, str], list[Future]]]()
MAX_WORKERS = 3


def _workers() -> int:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(0, min((cores or 1) - 1, MAX_WORKERS))


def start(session: pytest.Session) -> None:
    """Submit the jobs of every PREFETCH fixture a selected test uses."""
    wanted: dict[tuple[str, str], list] = {}
    for item in session.items:
        module = getattr(item, "module", None)
        table = getattr(module, "PREFETCH", None)
        for name in getattr(item, "fixturenames", ()) if table else ():
            if name in table:
                wanted.setdefault((module.__name__, name), table[name])
    workers = 0 if session.config.option.collectonly else _workers()
    pool = None
    if wanted and workers:
        # Spawned, not forked: this process may hold DDS and BLAS threads.
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    session.config.stash[_POOL] = pool
    futures: dict[tuple[str, str], list[Future]] = {}
    # Single jobs first (in test order): their fixture can only wait for them, while that of
    # a list computes here whatever no worker has begun.
    for key, jobs in sorted(wanted.items(), key=lambda kv: len(kv[1]) > 1):
        futures[key] = [pool.submit(fn, *args) for fn, args in jobs] if pool else []
    session.config.stash[_FUTURES] = futures if pool else {}


def stop(session: pytest.Session) -> None:
    """End the pool without waiting for jobs nobody needs any more (a run cut short)."""
    pool = session.config.stash.get(_POOL, None)
    if pool is None:
        return
    # No public way to end busy workers before Python 3.14 (terminate_workers); shutdown
    # forgets them, so take them first.
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()


def results(request: pytest.FixtureRequest) -> list[Any]:
    """The results of the requesting fixture's PREFETCH jobs, in their order."""
    module, name = request.module, request.fixturename
    jobs = module.PREFETCH[name]
    futures = request.config.stash.get(_FUTURES, {}).get((module.__name__, name))
    if futures is None:  # no pool (one core) or not started (the fixture used otherwise)
        return [fn(*args) for fn, args in jobs]
    out: list[Any] = [None] * len(jobs)
    done = [False] * len(jobs)
    for k in reversed(range(len(jobs))):  # the workers take jobs from the front
        if futures[k].cancel():
            fn, args = jobs[k]
            out[k], done[k] = fn(*args), True
    return [out[k] if done[k] else futures[k].result() for k in range(len(jobs))]
