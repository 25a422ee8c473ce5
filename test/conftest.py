"""Session hooks: the PREFETCH jobs of the selected tests start once they are collected
(test/prefetch.py)."""

from __future__ import annotations

import prefetch
import pytest


def pytest_collection_finish(session: pytest.Session) -> None:
    prefetch.start(session)


def pytest_sessionfinish(session: pytest.Session) -> None:
    prefetch.stop(session)
