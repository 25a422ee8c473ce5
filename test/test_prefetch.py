"""test/prefetch.py: the jobs a module lists in PREFETCH give its fixture, in their order, the
values the same functions give in this process, whether workers or this process ran them."""

from __future__ import annotations

import math
import sys
from types import SimpleNamespace

import prefetch
import pytest

PREFETCH = {"factorials": [(math.factorial, (n,)) for n in range(8)]}
EXPECTED = [math.factorial(n) for n in range(8)]


@pytest.fixture(scope="module")
def factorials(request: pytest.FixtureRequest) -> list[int]:
    return prefetch.results(request)


def test_results_come_in_job_order_and_equal_the_functions_here(factorials) -> None:
    assert factorials == EXPECTED


def test_without_a_pool_every_job_runs_here() -> None:
    request = SimpleNamespace(
        module=sys.modules[__name__], fixturename="factorials", config=SimpleNamespace(stash={})
    )
    assert prefetch.results(request) == EXPECTED
