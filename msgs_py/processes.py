"""Start and stop node processes: the one way the demo and the tests run our nodes.

A node runs as ``python -m <module> --ros-args ...`` with DDS discovery on loopback and, when
given, its own ROS_DOMAIN_ID (DESIGN.md "DDS: loopback only"). Waits are bounded; a stop is
SIGINT (the node's clean shutdown) and a kill only after a timeout.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

from formation_guidance.errors import FormationError
from msgs_py.ros_env import ensure_localhost_discovery

STOP_TIMEOUT_S = 15.0


class NodeProcessError(FormationError):
    """A node process exited or did not get ready in time; the message ends with its log."""


def ros_env(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a node process: discovery on loopback unless the user chose otherwise,
    unbuffered output, and ``domain_id`` (else the inherited ROS_DOMAIN_ID)."""
    env = ensure_localhost_discovery(dict(os.environ if base is None else base))
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _param_value(value: object) -> str:
    """A ``-p name:=value`` value in the YAML ROS parses (strings in lists quoted)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(f"'{x}'" if isinstance(x, str) else str(x) for x in value) + "]"
    return str(value)


def node_command(
    module: str,
    params: Mapping[str, object] | None = None,
    params_file: str | Path | None = None,
    node_name: str | None = None,
) -> list[str]:
    """``python -m module --ros-args [-r __node:=NAME] [--params-file F] -p k:=v ...``."""
    args = [sys.executable, "-m", module, "--ros-args"]
    if node_name is not None:
        args += ["-r", f"__node:={node_name}"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    for key, value in (params or {}).items():
        args += ["-p", f"{key}:={_param_value(value)}"]
    return args


class NodeProcess:
    """One running node; stdout and stderr go to ``log_path``."""

    def __init__(self, name: str, popen: subprocess.Popen, log_path: Path) -> None:
        self.name = name
        self.popen = popen
        self.log_path = log_path

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def poll(self) -> int | None:
        """The exit code, or None while running (as ``Popen.poll``)."""
        return self.popen.poll()

    def running(self) -> bool:
        return self.popen.poll() is None

    def log_tail(self, chars: int = 3000) -> str:
        """The end of the process's output, headed by its name."""
        text = self.log_path.read_text(errors="replace") if self.log_path.exists() else ""
        return f"--- {self.name}\n{text[-chars:]}"

    def last_error_line(self) -> str:
        """The last line of output that says error (else the last line), for one-line reports."""
        text = self.log_path.read_text(errors="replace") if self.log_path.exists() else ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        errors = [ln for ln in lines if "error" in ln.lower()]
        return (errors or lines or [""])[-1]

    def wait_ready(self, ready: Callable[[], object], timeout_s: float, poll_s: float = 0.02):
        """Poll ``ready`` until truthy and return its value; NodeProcessError if the process
        exits first or ``timeout_s`` (wall) passes."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = ready()
            if value:
                return value
            if not self.running():
                raise NodeProcessError(
                    f"{self.name} exited with {self.returncode}\n{self.log_tail()}"
                )
            if time.monotonic() >= deadline:
                raise NodeProcessError(
                    f"{self.name} not ready within {timeout_s} s\n{self.log_tail()}"
                )
            time.sleep(poll_s)

    def wait(self, timeout_s: float) -> int | None:
        """The exit code once the process ends, or None after ``timeout_s``."""
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> bool:
        """SIGINT, then kill after ``timeout_s``. True when it was not running or ended on
        SIGINT; the exit code is then ``returncode``."""
        if not self.running():
            return True
        self.popen.send_signal(signal.SIGINT)
        if self.wait(timeout_s) is not None:
            return True
        self.popen.kill()
        self.popen.wait(timeout=10)
        return False


def start_node(
    name: str,
    module: str,
    params: Mapping[str, object] | None = None,
    *,
    log_path: str | Path,
    params_file: str | Path | None = None,
    domain_id: int | None = None,
    env: Mapping[str, str] | None = None,
    node_name: str | None = None,
) -> NodeProcess:
    """Start ``module`` as a node process (see ``node_command``, ``ros_env``); ``node_name``
    renames its node (two guidance nodes in one graph)."""
    log_path = Path(log_path)
    with log_path.open("w") as log:  # the child keeps its own descriptor
        popen = subprocess.Popen(
            node_command(module, params, params_file, node_name),
            env=ros_env(domain_id, env),
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    return NodeProcess(name, popen, log_path)
