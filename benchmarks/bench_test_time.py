"""Wall time of the test suite here against a base commit, per test file and in total.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/bench_test_time.py [--base main] [PATH ...]

Runs ``pytest -q`` on PATHs (default: the whole suite, as ``make test`` does) twice, one
after the other: on the base commit's files (``git archive`` into a temporary folder, no
worktree) and on this tree, both with this venv, then prints each test file's seconds (sum
of its tests' setup, call and teardown, from pytest's JUnit XML) for the files that differ
between the two, the totals, and the figures against their targets: at least 120 s less
pytest time, and ``make test`` (pip install and lint included, about 40 s) within about
600 s. On a loaded machine every figure is inflated: compare the two runs of one call.
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_SAVED_S = 120.0
TARGET_MAKE_TEST_S = 600.0
INSTALL_AND_LINT_S = 40.0  # last session's fresh clone: pip install about 40 s, ruff ~1 s


def run_pytest(tree: Path, paths: list[str], xml: Path) -> tuple[float, str]:
    """(wall seconds, pytest's last line) of ``pytest -q PATHS`` in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    t = time.perf_counter()
    p = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         f"--junitxml={xml}", *paths],
        cwd=tree, env=env, capture_output=True, text=True,
    )  # fmt: skip
    wall = time.perf_counter() - t
    lines = p.stdout.strip().splitlines()
    return wall, lines[-1] if lines else p.stderr.strip()[-200:]


def per_file(xml: Path, tree: Path) -> dict[str, float]:
    """Seconds per test file (its tests' times summed) from a JUnit XML report of ``tree``."""
    out: dict[str, float] = collections.defaultdict(float)
    for case in ET.parse(xml).iter("testcase"):
        parts = case.get("classname", "").split(".")  # test.pkg.test_file[.Class]
        name = "/".join(parts)
        for k in range(len(parts), 0, -1):
            if (tree / ("/".join(parts[:k]) + ".py")).exists():
                name = "/".join(parts[:k])
                break
        out[f"{name}.py"] += float(case.get("time", 0.0))
    return dict(out)


def changed_tests(base: str) -> set[str]:
    p = subprocess.run(
        ["git", "diff", "--name-only", base, "--", "test/"],
        cwd=REPO, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return set(p.stdout.split())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="main", help="commit to compare with (default: main)")
    ap.add_argument("paths", nargs="*", default=[], help="pytest paths (default: all)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_test_time_") as tmp:
        base_tree = Path(tmp) / "base"
        base_tree.mkdir()
        archive = subprocess.run(
            ["git", "archive", args.base], cwd=REPO, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(base_tree)], input=archive, check=True)
        base_wall, base_last = run_pytest(base_tree, args.paths, Path(tmp) / "base.xml")
        print(f"base {args.base}: {base_wall:.1f} s wall; {base_last}", flush=True)
        here_wall, here_last = run_pytest(REPO, args.paths, Path(tmp) / "here.xml")
        print(f"this tree: {here_wall:.1f} s wall; {here_last}", flush=True)
        before = per_file(Path(tmp) / "base.xml", base_tree)
        after = per_file(Path(tmp) / "here.xml", REPO)
    shown = sorted(changed_tests(args.base) & (before.keys() | after.keys()))
    print(f"\n{'test file (changed)':58s} {'base s':>8s} {'here s':>8s} {'saved':>8s}")
    for f in shown:
        b, a = before.get(f, 0.0), after.get(f, 0.0)
        print(f"{f:58s} {b:8.1f} {a:8.1f} {b - a:8.1f}")
    b, a = sum(before.values()), sum(after.values())
    print(f"{'all files (sum of test times)':58s} {b:8.1f} {a:8.1f} {b - a:8.1f}")
    saved = base_wall - here_wall
    ok = "met" if saved >= TARGET_SAVED_S else "not met"
    print(f"\npytest wall saved: {saved:.1f} s (target >= {TARGET_SAVED_S:.0f} s): {ok}")
    if not args.paths:
        make = here_wall + INSTALL_AND_LINT_S
        ok = "met" if make <= TARGET_MAKE_TEST_S else "not met"
        print(
            f"make test estimate: {here_wall:.1f} s pytest + {INSTALL_AND_LINT_S:.0f} s "
            f"install and lint = {make:.1f} s (target <= ~{TARGET_MAKE_TEST_S:.0f} s): {ok}"
        )


if __name__ == "__main__":
    main()
