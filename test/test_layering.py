"""Layering (DESIGN.md "Functional core, thin shells"): the cores import no ROS.

Checked on the source with ``ast``, so an import anywhere in a file (module level, function
body, ``importlib.import_module("rclpy")``) counts, whether or not that code path runs.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHELLS = {"guidance_node.py", "demo.py", "bag_cli.py", "viz_node.py"}  # shells may use msgs_py
CORE_FILES = sorted(
    [p for p in (ROOT / "formation_guidance").glob("*.py") if p.name not in SHELLS]
    + [ROOT / "formation_sim" / "propagator.py", ROOT / "formation_sim" / "simulator.py"]
)


def is_forbidden(module: str) -> bool:
    """rclpy, any ``*_msgs`` / ``*_interfaces`` ROS interface package, or msgs_py."""
    top = module.split(".")[0]
    return (
        top in {"rclpy", "builtin_interfaces", "msgs_py", "rosidl_runtime_py", "rosbag2_py"}
        or top.endswith("_msgs")
        or top.endswith("_srvs")
    )


def imported_modules(source: str) -> list[tuple[int, str]]:
    """(line, module) of every import in the source, including dynamic imports by name."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Call) and node.args:
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            arg = node.args[0]
            if name in {"import_module", "__import__"} and isinstance(arg, ast.Constant):
                if isinstance(arg.value, str):
                    found.append((node.lineno, arg.value))
    return found


def test_core_file_list_is_what_we_think():
    names = {p.relative_to(ROOT).as_posix() for p in CORE_FILES}
    for expected in (
        "formation_guidance/kepler.py",
        "formation_guidance/frames.py",
        "formation_guidance/planning.py",
        "formation_guidance/scenario.py",
        "formation_guidance/cli.py",
        "formation_sim/propagator.py",
        "formation_sim/simulator.py",
    ):
        assert expected in names
    assert not names & {"formation_guidance/guidance_node.py", "formation_guidance/demo.py"}
    assert all(p.is_file() for p in CORE_FILES)


@pytest.mark.parametrize("path", CORE_FILES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_core_module_imports_no_ros(path):
    bad = [
        f"{path.name}:{line}: {module}"
        for line, module in imported_modules(path.read_text())
        if is_forbidden(module)
    ]
    assert not bad, "ROS imports in a core module: " + ", ".join(bad)


@pytest.mark.parametrize(
    "snippet",
    [
        "import rclpy",
        "import rclpy.node as n",
        "from rclpy.node import Node",
        "from geometry_msgs.msg import Vector3",
        "import builtin_interfaces.msg",
        "from msgs_py import convert",
        "import msgs_py.topics",
        "def f():\n    from std_msgs.msg import Header\n",
        "class A:\n    def m(self):\n        if True:\n            import rclpy\n",
        "import importlib\nimportlib.import_module('rclpy')",
        "__import__('nav_msgs.msg')",
    ],
)
def test_checker_catches(snippet):
    """The checker is not vacuous: each of these would fail test_core_module_imports_no_ros."""
    assert any(is_forbidden(m) for _, m in imported_modules(snippet))


@pytest.mark.parametrize(
    "snippet",
    [
        "import numpy",
        "from formation_guidance.frames import dcm_lvlh_eci",
        "from . import msgs_py",  # relative: a sibling named msgs_py, not the package
        "import yaml, json",
        "from formation_sim.propagator import propagate",
    ],
)
def test_checker_allows(snippet):
    assert not any(is_forbidden(m) for _, m in imported_modules(snippet))


def test_importing_the_cores_loads_no_ros_module():
    """Transitively at import time too: a fresh interpreter imports every core module."""
    modules = [
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in CORE_FILES
        if p.name != "__init__.py"
    ]
    code = (
        "import sys\n"
        f"for m in {modules!r}:\n"
        "    __import__(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "{'rclpy', 'builtin_interfaces', 'msgs_py'} or m.split('.')[0].endswith('_msgs'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"ROS modules loaded by the cores: {out.stdout}"
