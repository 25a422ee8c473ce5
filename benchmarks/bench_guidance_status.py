"""Does the guidance node keep reporting while it plans? Sim + guidance over DDS (loopback).

The sim holds at t = 0 until the plan arrives; the guidance (autostart) plans in its worker
thread with a 0.2 s wall heartbeat. Prints, per run, the planning wall time (first planning
status to first execution status) and the largest wall gap between statuses meanwhile.

    .venv/bin/python benchmarks/bench_guidance_status.py [--scenario S] [--method M] [--runs N]
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import subprocess
import sys
import time

from msgs_py import convert, qos, topics
from msgs_py.ros_env import ensure_localhost_discovery

HEARTBEAT_S = 0.2


def one_run(scenario: str, method: str, domain: int) -> tuple[float, float, int]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    base = [sys.executable, "-m"]
    args = ["--ros-args", "-p", f"scenario:={scenario}"]
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_guidance_status", context=ctx)
    seen: list[tuple[float, str]] = []

    def on_diag(msg) -> None:
        for s in convert.status_from_diagnostics(msg):
            if s["name"].startswith("formation_guidance/"):
                seen.append((time.monotonic(), str(s["values"].get("stage"))))

    spec = next(s for s in topics.topic_table("chief", []) if s.name == topics.DIAGNOSTICS)
    node.create_subscription(spec.msg_class, spec.name, on_diag, qos.rclpy_qos(spec.qos))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    guidance = subprocess.Popen(
        [*base, "formation_guidance.guidance_node", *args, "-p", f"method:={method}",
         "-p", f"status_wall_period_s:={HEARTBEAT_S}"],
        **quiet,
    )  # fmt: skip
    sim = None
    deadline = time.monotonic() + 180.0
    try:
        # Start the sim (and so the planning) once this listener hears the guidance.
        while not seen and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        sim = subprocess.Popen(
            [*base, "formation_sim.sim_node", *args, "-p", "min_subscribers:=1",
             "-p", "hold_until_schedule:=true", "-p", "t_end_s:=100.0",
             "-p", "hold_timeout_s:=120.0"],
            **quiet,
        )  # fmt: skip
        while sim.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p in (sim, guidance):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    planning = [t for t, st in seen if st == "planning"]
    after = [(t, st) for t, st in seen if st not in ("idle", "planning")]
    if not planning or not after or after[0][1] == "failed":
        stages = sorted({st for _, st in seen})
        raise SystemExit(f"error: no planning then execution status; stages seen {stages}")
    after = [t for t, _ in after]
    stamps = [*planning, after[0]]
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    return after[0] - planning[0], max(gaps), len(planning)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="canx45_ato1000_ato500")
    ap.add_argument("--method", default="stm")
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    ensure_localhost_discovery()
    domain = os.getpid() % 30 + 200  # not the tests' 100-199
    rows = [one_run(a.scenario, a.method, domain) for _ in range(a.runs)]
    print(f"{a.scenario} ({a.method}), heartbeat {HEARTBEAT_S} s, {a.runs} runs")
    for k, (plan_s, gap_s, n) in enumerate(rows, start=1):
        print(f"  run {k}: planning {plan_s:5.2f} s wall, {n:3d} statuses, max gap {gap_s:.2f} s")
    print(
        f"  median: planning {statistics.median(r[0] for r in rows):.2f} s, "
        f"max gap {statistics.median(r[1] for r in rows):.2f} s"
    )


if __name__ == "__main__":
    main()
