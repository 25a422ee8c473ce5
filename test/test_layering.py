"""Layering (DESIGN.md "Shape"): imports point down only.

guidance core < sim core < msgs_py adapters < shells. Checked on the source with ``ast``, so
an import anywhere in a file (module level, function body, ``importlib.import_module``)
counts, whether or not that code path runs; and in fresh interpreters, where the guidance
core plans a manoeuvre with formation_sim, msgs_py and ROS made unimportable (onboard).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# Shells may import anything: node files, the demo, the CLI.
SHELLS = {
    "formation_guidance/guidance_node.py",
    "formation_guidance/collocation_node.py",
    "formation_guidance/viz_node.py",
    "formation_guidance/demo.py",
    "formation_guidance/cli.py",
    "formation_guidance/bag_cli.py",
    "formation_sim/sim_node.py",
    "formation_sim/mission_dds.py",
    "msgs_py/recorder_node.py",
    "msgs_py/player_node.py",
}
SHELL_MODULES = {p.removesuffix(".py").replace("/", ".") for p in SHELLS}
ROS_TOPS = {"rclpy", "builtin_interfaces", "rosidl_runtime_py", "rosbag2_py", "rcl_interfaces"}


def _files(package: str) -> list[Path]:
    return sorted(
        p for p in (ROOT / package).rglob("*.py") if p.relative_to(ROOT).as_posix() not in SHELLS
    )


GUIDANCE_CORE = _files("formation_guidance")
SIM_CORE = _files("formation_sim")
ADAPTERS = _files("msgs_py")


def is_ros(module: str) -> bool:
    """rclpy or any ROS interface package (``*_msgs``, ``*_srvs``, ``*_interfaces``)."""
    top = module.split(".")[0]
    return top in ROS_TOPS or top.endswith(("_msgs", "_srvs", "_interfaces"))


def is_shell(module: str) -> bool:
    return any(module == s or module.startswith(s + ".") for s in SHELL_MODULES)


def guidance_core_forbids(module: str) -> bool:
    top = module.split(".")[0]
    return is_ros(module) or top in {"formation_sim", "msgs_py"} or is_shell(module)


def sim_core_forbids(module: str) -> bool:
    return is_ros(module) or module.split(".")[0] == "msgs_py" or is_shell(module)


def adapter_forbids(module: str) -> bool:
    return module.split(".")[0] == "formation_sim" or is_shell(module)


def imported_modules(source: str) -> list[tuple[int, str]]:
    """(line, module) of every import in the source, including dynamic imports by name.

    ``from pkg import name`` also yields ``pkg.name`` (it may be a submodule)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
        elif isinstance(node, ast.Call) and node.args:
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            arg = node.args[0]
            if name in {"import_module", "__import__"} and isinstance(arg, ast.Constant):
                if isinstance(arg.value, str):
                    found.append((node.lineno, arg.value))
    return found


def _violations(path: Path, forbids) -> list[str]:
    return [
        f"{path.relative_to(ROOT).as_posix()}:{line}: {module}"
        for line, module in imported_modules(path.read_text())
        if forbids(module)
    ]


def test_layer_file_lists_are_what_we_think():
    names = {p.relative_to(ROOT).as_posix() for p in GUIDANCE_CORE + SIM_CORE + ADAPTERS}
    for expected in (
        "formation_guidance/kepler.py",
        "formation_guidance/frames.py",
        "formation_guidance/propagator.py",
        "formation_guidance/planning.py",
        "formation_guidance/scenario.py",
        "formation_sim/simulator.py",
        "formation_sim/closed_loop.py",
        "msgs_py/convert.py",
        "msgs_py/topics.py",
    ):
        assert expected in names
    assert not names & SHELLS
    assert all((ROOT / s).is_file() for s in SHELLS), "a listed shell no longer exists"


@pytest.mark.parametrize("path", GUIDANCE_CORE, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_guidance_core_imports_nothing_above_it(path):
    bad = _violations(path, guidance_core_forbids)
    assert not bad, "the guidance core imports ROS, formation_sim, msgs_py or a shell: " + str(bad)


@pytest.mark.parametrize("path", SIM_CORE, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_sim_core_imports_nothing_above_it(path):
    bad = _violations(path, sim_core_forbids)
    assert not bad, "the sim core imports ROS, msgs_py or a shell: " + str(bad)


@pytest.mark.parametrize("path", ADAPTERS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_adapters_import_nothing_above_them(path):
    bad = _violations(path, adapter_forbids)
    assert not bad, "msgs_py adapters import formation_sim or a shell: " + str(bad)


@pytest.mark.parametrize(
    ("snippet", "forbids"),
    [
        ("import rclpy", guidance_core_forbids),
        ("import rclpy.node as n", guidance_core_forbids),
        ("from rclpy.node import Node", sim_core_forbids),
        ("from geometry_msgs.msg import Vector3", guidance_core_forbids),
        ("import builtin_interfaces.msg", sim_core_forbids),
        ("from std_srvs.srv import Trigger", guidance_core_forbids),
        ("from msgs_py import convert", guidance_core_forbids),
        ("import msgs_py.topics", sim_core_forbids),
        ("from formation_sim.simulator import Simulator", guidance_core_forbids),
        ("from formation_sim import simulator", guidance_core_forbids),
        ("from formation_sim.simulator import Simulator", adapter_forbids),
        ("from formation_guidance import demo", adapter_forbids),
        ("from formation_guidance.guidance_node import main", sim_core_forbids),
        ("import formation_sim.sim_node", adapter_forbids),
        ("def f():\n    from std_msgs.msg import Header\n", guidance_core_forbids),
        ("class A:\n    def m(self):\n        if True:\n            import formation_sim\n",
         guidance_core_forbids),
        ("import importlib\nimportlib.import_module('rclpy')", guidance_core_forbids),
        ("__import__('formation_sim.simulator')", guidance_core_forbids),
    ],
)  # fmt: skip
def test_checker_catches(snippet, forbids):
    """The checker is not vacuous: each of these would fail its layer's test."""
    assert any(forbids(m) for _, m in imported_modules(snippet))


@pytest.mark.parametrize(
    ("snippet", "forbids"),
    [
        ("import numpy", guidance_core_forbids),
        ("from formation_guidance.frames import dcm_lvlh_eci", guidance_core_forbids),
        ("from . import msgs_py", guidance_core_forbids),  # relative: a sibling module
        ("import yaml, json", guidance_core_forbids),
        ("from formation_guidance.propagator import propagate", guidance_core_forbids),
        ("from formation_guidance.scenario import Scenario", sim_core_forbids),
        ("from geometry_msgs.msg import Vector3", adapter_forbids),
        ("from formation_guidance.errors import FormationError", adapter_forbids),
    ],
)
def test_checker_allows(snippet, forbids):
    assert not any(forbids(m) for _, m in imported_modules(snippet))


def _run_blocked(code: str, blocked: set[str]) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter where the top-level packages ``blocked`` cannot be
    imported (as on a flight computer without them)."""
    prelude = (
        "import sys, importlib.abc\n"
        "class _Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.split('.')[0] in {sorted(blocked)!r}:\n"
        "            raise ModuleNotFoundError(f'{name} is not installed (blocked)')\n"
        "        return None\n"
        "sys.meta_path.insert(0, _Block())\n"
    )
    return subprocess.run(
        [sys.executable, "-c", prelude + code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("files", "blocked"),
    [
        (GUIDANCE_CORE, {"formation_sim", "msgs_py", "rclpy", "rosgraph_msgs"}),
        (SIM_CORE, {"msgs_py", "rclpy"}),
    ],
    ids=["guidance core", "sim core"],
)
def test_core_imports_without_the_layers_above(files, blocked):
    """Every module of a core imports in a fresh interpreter with the layers above absent."""
    modules = [
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in files
        if p.name != "__init__.py"
    ]
    code = f"for m in {modules!r}:\n    __import__(m)\nprint('ok')\n"
    out = _run_blocked(code, blocked)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_guidance_core_plans_onboard_without_simulator():
    """The onboard check: a two-impulse plan computed and predicted with formation_sim and
    msgs_py unimportable; the predicted final error is the nonlinear J2-J6 one."""
    code = (
        "from formation_guidance.scenario import load_scenario\n"
        "from formation_guidance.planning import plan_maneuver\n"
        "sc = load_scenario('canx45_ato1000_ato500')\n"
        "x = sc.initial_states()\n"
        "plan = plan_maneuver(sc.guidance_spec('deputy1', 'baseline'), x[0], x[1])\n"
        "print(len(plan.burns), plan.predicted.dv_total_mps)\n"
        "import sys\n"
        "assert not any(m.split('.')[0] in ('formation_sim', 'msgs_py') for m in sys.modules)\n"
    )
    out = _run_blocked(code, {"formation_sim", "msgs_py", "rclpy"})
    assert out.returncode == 0, out.stderr
    n_burns, dv = out.stdout.split()
    assert int(n_burns) >= 2
    assert 0.0 < float(dv) < 1.0


def test_offline_cli_loads_no_ros():
    """``formation plan`` and friends are offline: the CLI module imports no ROS at load."""
    code = (
        "import sys\nimport formation_guidance.cli\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "{'rclpy', 'builtin_interfaces'} or m.split('.')[0].endswith('_msgs'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"ROS modules loaded by the CLI: {out.stdout}"
