"""The colcon path of docs/colcon.md, run as a new user would: copy the repository into a
temporary workspace's src/, ``colcon build`` it with the test venv's colcon
(colcon-common-extensions, colcon-ros, ros-jazzy-ament-package from PyPI: the test extras),
check the install tree and run one installed executable with the workspace sourced."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PKG = "formation_guidance"
EXECUTABLES = {
    "formation",
    "formation-sim",
    "formation-guidance",
    "formation-recorder",
    "formation-player",
    "formation-viz",
}
NOT_SOURCES = (".venv", ".git", "build", "install", "log", "out", "__pycache__", "*.egg-info")


def _env() -> dict[str, str]:
    """A new user's shell: the venv's bin/ first on PATH, nothing of this test run's."""
    venv_bin = str(Path(sys.executable).parent)
    return {"HOME": os.environ.get("HOME", "/tmp"), "PATH": f"{venv_bin}:/usr/bin:/bin"}


def test_colcon_build_installs_a_working_package(tmp_path: Path) -> None:
    colcon = Path(sys.executable).parent / "colcon"
    assert colcon.exists(), "colcon missing: pip install -e '.[test]' (colcon-common-extensions)"
    ws = tmp_path / "ws"
    shutil.copytree(ROOT, ws / "src" / PKG, ignore=shutil.ignore_patterns(*NOT_SOURCES))
    build = subprocess.run(
        [str(colcon), "build", "--packages-select", PKG],
        cwd=ws,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    assert f"Finished <<< {PKG}" in build.stdout

    prefix = ws / "install" / PKG
    assert {p.name for p in (prefix / "lib" / PKG).iterdir()} >= EXECUTABLES
    assert (prefix / "share/ament_index/resource_index/packages" / PKG).is_file()
    share = prefix / "share" / PKG
    assert (share / "package.xml").read_text() == (ROOT / "package.xml").read_text()
    for sub, pattern, src in (
        ("scenarios", "*.yaml", ROOT / PKG / "scenarios"),
        ("config", "*.params.yaml", ROOT / "config"),
    ):
        want = {p.name for p in src.glob(pattern)}
        assert want and {p.name for p in (share / sub).glob(pattern)} == want, sub

    # With the workspace sourced, Python imports the installed copy, ament finds the share,
    # and the installed `formation plan` runs.
    sourced = f". {ws}/install/setup.sh && "
    where = subprocess.run(
        ["bash", "-c", sourced + "python -c 'import formation_guidance as f, "
         "ament_index_python as a; print(f.__file__); "
         f"print(a.get_package_share_directory(\"{PKG}\"))'"],
        cwd=ws, env=_env(), capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert where.returncode == 0, where.stderr
    module, share_dir = where.stdout.split()
    assert Path(module).is_relative_to(prefix) and Path(share_dir) == share
    plan = subprocess.run(
        ["bash", "-c", sourced + f"{prefix}/lib/{PKG}/formation plan canx45_ato1000_ato500"],
        cwd=ws, env=_env(), capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert plan.returncode == 0, plan.stderr
    out = json.loads(plan.stdout)
    assert out["scenario"] == "canx45_ato1000_ato500" and len(out["burns"]) == 2
