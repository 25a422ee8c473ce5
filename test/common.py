"""Shared test helpers: polling waits, node processes (msgs_py.processes) and a loopback-only
ROS environment per test run."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from msgs_py.processes import NodeProcess, ros_env, start_node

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


def ros_test_env(domain_id: int = TEST_DOMAIN_ID) -> dict[str, str]:
    """Environment for a ROS child process: this run's domain, discovery on loopback only."""
    env = ros_env(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE  # even if the caller set another
    env.pop("ROS_STATIC_PEERS", None)
    return env


def start_test_node(
    name: str,
    module: str,
    params: dict[str, object] | None = None,
    *,
    log_dir: Path,
    params_file: str | Path | None = None,
) -> NodeProcess:
    """Start a node process of this test run (its domain, loopback), logging to
    ``log_dir/<name>.log``; stop it with ``NodeProcess.stop``."""
    return start_node(
        name,
        module,
        params,
        log_path=Path(log_dir) / f"{name}.log",
        params_file=params_file,
        env=ros_test_env(),
    )


def stop_process(proc: NodeProcess | None, timeout: float = 15.0) -> bool:
    """``NodeProcess.stop`` of a process that may not have started (None). True if it was
    not running or exited on SIGINT."""
    return True if proc is None else proc.stop(timeout)


def init_test_context(domain_id: int = TEST_DOMAIN_ID) -> Any:
    """A fresh rclpy Context for the test process, initialised on loopback in our domain."""
    # rcl reads the discovery range from the environment at init, so set it first.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context


class StatusListener:
    """A node in the test process that keeps every /diagnostics status named ``status_name``
    and spins until a condition holds (bounded), naming what failed with the processes'
    logs."""

    def __init__(self, node_name: str, status_name: str, processes: Callable[[], list]) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from msgs_py import convert, topics

        self.context = init_test_context()
        self.node = rclpy.create_node(node_name, context=self.context)
        self.statuses: list[dict] = []
        self._processes = processes
        self.subscribe(
            topics.TopicIndex.of("chief", []).get(topics.Role.DIAGNOSTICS),
            lambda m: self.statuses.extend(
                s for s in convert.status_from_diagnostics(m) if s["name"] == status_name
            ),
        )
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)

    def subscribe(self, spec: Any, callback: Callable[[Any], None]) -> None:
        """Subscribe to one topic-table row with its QoS."""
        from msgs_py import qos

        self.node.create_subscription(spec.msg_class, spec.name, callback, qos.rclpy_qos(spec.qos))

    def logs(self) -> str:
        return "\n".join(p.log_tail() for p in self._processes() if p is not None)

    def spin_until(self, condition: Callable[[], T], timeout: float, what: str) -> T:
        def step() -> T:
            self.ex.spin_once(timeout_sec=0.05)
            return condition()

        return wait_for(step, timeout, message=lambda: f"{what}\n{self.logs()}")

    def close(self) -> None:
        import rclpy

        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def run_demo(scenario: Path, bag: Path, cwd: Path, *extra: str, timeout: float = 180.0):
    """``formation demo --scenario S --bag B [extra]`` as a user runs it, in this test run's
    ROS domain; the CompletedProcess with its text output."""
    return subprocess.run(
        [sys.executable, "-m", "formation_guidance.cli", "demo", "--scenario", str(scenario),
         "--bag", str(bag), *extra],
        env=ros_test_env(),
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )  # fmt: skip
