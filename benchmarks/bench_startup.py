"""Start-up cost of the package's entry points (issue 14 item 5): median wall and CPU time of
importing each in a fresh interpreter, and which heavy modules it loads.

Every DDS test and the demo start the node processes, and every `formation` command starts
an interpreter: what they import at module level is paid on each start. ``--tree PATH``
measures another checkout (e.g. the main branch) for comparison; the interpreter runs from
a temporary folder so that only PYTHONPATH decides which copy is imported.

Run: ``.venv/bin/python benchmarks/bench_startup.py [--runs 7] [--tree /path/to/checkout]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HEAVY = ("scipy", "scipy.integrate", "scipy.optimize", "matplotlib", "pyarrow", "dask", "heyoka")
ENTRY_POINTS = [
    ("python + numpy (floor)", "import numpy"),
    (
        "formation simulate / plan modules",
        "import formation_guidance.cli, formation_guidance.offline, formation_sim.offline",
    ),
    ("guidance node", "import formation_guidance.guidance_node"),
    ("sim node", "import formation_sim.sim_node"),
]
CHILD = """
import json, sys, time
t, c = time.perf_counter(), time.process_time()
exec(sys.argv[1])
wall, cpu = time.perf_counter() - t, time.process_time() - c
print(json.dumps({"wall": wall, "cpu": cpu, "heavy": [m for m in HEAVY if m in sys.modules]}))
"""


def measure(code: str, tree: Path, runs: int) -> tuple[float, float, list[str]]:
    """(median wall s, median CPU s, heavy modules loaded) of ``code`` in fresh interpreters."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    child = f"HEAVY = {HEAVY!r}\n{CHILD}"
    out = []
    with tempfile.TemporaryDirectory() as cwd:
        for _ in range(runs):
            run = subprocess.run(
                [sys.executable, "-c", child, code],
                env=env,
                cwd=cwd,
                check=True,
                capture_output=True,
                text=True,
            )
            out.append(json.loads(run.stdout.strip().splitlines()[-1]))
    wall = statistics.median(r["wall"] for r in out)
    cpu = statistics.median(r["cpu"] for r in out)
    return wall, cpu, out[-1]["heavy"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="fresh interpreters per entry (median)")
    ap.add_argument("--tree", type=Path, default=None, help="also measure this checkout")
    args = ap.parse_args()
    trees = [("this tree", Path(__file__).resolve().parents[1])]
    if args.tree is not None:
        trees.append((str(args.tree), args.tree.resolve()))
    print(f"import cost in a fresh interpreter (median of {args.runs}; wall / CPU seconds)")
    for label, code in ENTRY_POINTS:
        for name, tree in trees:
            wall, cpu, heavy = measure(code, tree, args.runs)
            loaded = ", ".join(heavy) or "none"
            print(f"  {label:34s} {name:20s} {wall:6.3f} / {cpu:6.3f}   heavy: {loaded}")


if __name__ == "__main__":
    main()
