"""Shared test helpers: polling waits, stopping node processes, and a loopback-only ROS
environment per test run."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")

# One domain per pytest process so parallel runs (and other suites) do not see each other.
TEST_DOMAIN_ID = os.getpid() % 100 + 100
DISCOVERY_RANGE = "LOCALHOST"


def wait_for(
    condition: Callable[[], T],
    timeout: float,
    interval: float = 0.02,
    message: str | Callable[[], str] = "",
) -> T:
    """Poll ``condition`` until it returns a truthy value; return it, or fail after ``timeout``.

    ``message`` (a string or a callable giving one, e.g. a subprocess's log) explains the
    failure.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            text = message() if callable(message) else message
            raise TimeoutError(f"condition not met within {timeout} s. {text}".rstrip())
        time.sleep(interval)


def stop_process(proc: subprocess.Popen | None, timeout: float = 15.0) -> bool:
    """Stop a node process as ``formation demo`` does (SIGINT), killing it if it ignores
    that for ``timeout`` s. True if it was not running or exited on SIGINT."""
    if proc is None or proc.poll() is not None:
        return True
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
        return True
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)
        return False


def ros_test_env(domain_id: int = TEST_DOMAIN_ID) -> dict[str, str]:
    """Environment for a ROS child process: this run's domain, discovery on loopback only."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def init_test_context(domain_id: int = TEST_DOMAIN_ID) -> Any:
    """A fresh rclpy Context for the test process, initialised on loopback in our domain."""
    # rcl reads the discovery range from the environment at init, so set it first.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context
