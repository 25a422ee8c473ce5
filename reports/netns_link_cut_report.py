"""Issue 16 item 8 figures: the across-hosts flight (sim + recorder and guidance in two network
namespaces over a veth pair, the link cut mid-flight), run N times in a row by its test
(test/integration/test_netns_dds.py), each run's figures and duration printed against the
targets: every run green, each under 40 s.

Figures per run (from the test's ``netns figures:`` line): link down (wall s), guidance's hold
(STALE) detected after the cut (wall s; its watchdog limit is 2 s), the gap in the bag (wall s
between the last command the sim took before the cut and the first after it, and the sim
times at both ends), how soon commands were taken again after the link was back, commands in
the bag, published during the cut, arriving too late (older than the 60 s command timeout:
refused by the sim) and the states no command answered (inside the gap: commands replaced in
guidance's KEEP_LAST history before the link could deliver them), the sim's refusals and
command timeouts (thrust zeroed).

Needs root and iproute2 (the test skips otherwise). Run:
``sudo PYTHONPATH=. .venv/bin/python reports/netns_link_cut_report.py [RUNS]`` (default 3).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEST = "test/integration/test_netns_dds.py"
MAX_RUN_S = 40.0


def run_once() -> tuple[str, float, dict | None, str]:
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = [sys.executable, "-m", "pytest", "-q", "-s", "-rs", "-p", "no:cacheprovider", TEST]
    t0 = time.monotonic()
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    wall = time.monotonic() - t0
    lines = r.stdout.splitlines()
    figures = next(
        (json.loads(ln.split("netns figures:", 1)[1]) for ln in lines if "netns figures:" in ln),
        None,
    )
    outcome = "passed" if r.returncode == 0 else "FAILED"
    if any("skipped" in ln for ln in lines[-3:]) and r.returncode == 0:
        outcome = "skipped"
    return outcome, wall, figures, "\n".join(lines[-15:])


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    results = []
    for k in range(1, runs + 1):
        outcome, wall, figures, tail = run_once()
        results.append((outcome, wall))
        print(f"run {k}: {outcome} in {wall:.1f} s (target < {MAX_RUN_S:.0f} s)")
        if figures is None:
            print(tail)
            continue
        for key, value in figures.items():
            print(f"  {key:32s} {value}")
    green = all(o == "passed" for o, _ in results)
    slowest = max(w for _, w in results)
    print(
        f"{sum(o == 'passed' for o, _ in results)}/{runs} runs green in a row "
        f"(target {runs}/{runs}): {'met' if green else 'NOT met'}; slowest {slowest:.1f} s "
        f"(target < {MAX_RUN_S:.0f} s): {'met' if slowest < MAX_RUN_S else 'NOT met'}"
    )
    return 0 if green and slowest < MAX_RUN_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
