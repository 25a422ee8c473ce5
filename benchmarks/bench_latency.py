"""Closed-loop latency over DDS in lockstep: formation-sim and formation-guidance as processes.

Two figures, p50 and p99 over every step, measured by a listener in this process (one clock,
the rmw receive time of each message):
- state-to-command latency: receive time of ``/<dep>/accel_cmd`` stamped t_k minus that of
  ``/<dep>/state`` stamped t_k (the sim published the states of step k, guidance answered);
- lockstep step cost: wall time between consecutive ``/clock`` messages (one sim step of
  ``step_s`` including propagation, publishing, the guidance's work and the ack round trip).
Also the whole flight's wall time, from the first to the last /clock.

``--executor`` and ``--sim-executor`` pick the rclpy executor of guidance and sim (node
parameter ``executor``: single | multi | events) where the code under test has it; run the
script with PYTHONPATH pointing at another checkout to measure that checkout (``--legacy``
for one without the ``executor`` and ``autostart`` parameters).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/bench_latency.py [--scenario S] [--orbits N]
        [--executor single|multi|events] [--sim-executor single|multi|events]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from formation_guidance.scenario import load_scenario
from msgs_py import qos, topics
from msgs_py.processes import start_node
from msgs_py.ros_env import ensure_localhost_discovery

SCENARIO = "sengupta_lowe_pco1000_pco2000_a0_j2j6"  # Sengupta 2003 Table 5.4 case 1, 3 orbits


def percentiles(x_s: list[float]) -> str:
    a = np.asarray(x_s) * 1e3
    if not a.size:
        return "no samples"
    return (
        f"p50 {np.percentile(a, 50):6.2f} ms  p99 {np.percentile(a, 99):6.2f} ms  "
        f"max {a.max():6.2f} ms  (n={a.size})"
    )


def one_run(args: argparse.Namespace, domain: int, log_dir: Path) -> dict[str, object]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    sc = load_scenario(args.scenario)
    deputy = sc.deputies[0].name
    t_end = args.orbits * 2 * np.pi / sc.mean_motion if args.orbits > 0 else -1.0
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_latency", context=ctx)
    table = topics.TopicIndex.of(sc.chief_name, [d.name for d in sc.deputies])
    state_rx: dict[int, int] = {}
    cmd_rx: dict[int, int] = {}
    clock_rx: list[int] = []

    def stamp_ns(header) -> int:
        return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec

    def listen(spec, into) -> None:
        def cb(msg, info) -> None:
            into(msg, info["received_timestamp"] or time.time_ns())

        node.create_subscription(spec.msg_class, spec.name, cb, qos.rclpy_qos(spec.qos))

    listen(
        table.get(topics.Role.STATE, deputy),
        lambda m, rx: state_rx.setdefault(stamp_ns(m.header), rx),
    )
    listen(
        table.get(topics.Role.ACCEL_CMD, deputy),
        lambda m, rx: cmd_rx.setdefault(stamp_ns(m.header), rx),
    )
    listen(table.get(topics.Role.CLOCK), lambda m, rx: clock_rx.append(rx))
    # Subscribed so the sim's min_subscribers (on the chief's state) waits for this listener.
    listen(table.get(topics.Role.STATE, sc.chief_name), lambda m, rx: None)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    g_params: dict[str, object] = {"scenario": args.scenario, "lockstep": True}
    s_params: dict[str, object] = {
        "scenario": args.scenario,
        "lockstep": True,
        "step_s": args.step_s,
        "min_subscribers": 2,  # guidance and this listener
        "hold_until_command": True,
        "t_end_s": t_end,
    }
    if not args.legacy:
        g_params["executor"] = args.executor
        s_params["executor"] = args.sim_executor
    guidance = start_node(
        "guidance",
        "formation_guidance.guidance_node",
        g_params,
        log_path=log_dir / "guidance.log",
        env=env,
    )
    sim = start_node(
        "sim", "formation_sim.sim_node", s_params, log_path=log_dir / "sim.log", env=env
    )
    try:
        deadline = time.monotonic() + args.timeout_s
        while sim.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if sim.poll() != 0:
            raise SystemExit(f"sim ended with {sim.poll()}\n{sim.log_tail()}")
    finally:
        sim.stop()
        guidance.stop()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    lat = [(cmd_rx[k] - state_rx[k]) * 1e-9 for k in sorted(state_rx) if k in cmd_rx]
    clock = np.asarray(clock_rx, dtype=np.int64)
    # Skip the first interval: the hold at t0 (discovery, first command) is not a step.
    steps = list(np.diff(clock)[1:] * 1e-9)
    return {
        "latency": lat,
        "steps": steps,
        "n_states": len(state_rx),
        "flight_s": (clock[-1] - clock[1]) * 1e-9 if clock.size > 2 else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=SCENARIO)
    ap.add_argument("--orbits", type=float, default=0.0, help="0: the scenario's length")
    ap.add_argument("--step-s", type=float, default=10.0)
    ap.add_argument("--executor", default="single", choices=("single", "multi", "events"))
    ap.add_argument("--sim-executor", default="single", choices=("single", "multi", "events"))
    ap.add_argument("--legacy", action="store_true", help="code without executor parameters")
    ap.add_argument("--timeout-s", type=float, default=600.0)
    args = ap.parse_args()
    ensure_localhost_discovery()
    domain = os.getpid() % 50 + 150
    with tempfile.TemporaryDirectory() as tmp:
        r = one_run(args, domain, Path(tmp))
    where = os.environ.get("PYTHONPATH", "(installed package)")
    print(f"bench_latency: {args.scenario}, step {args.step_s} s, code from {where}")
    if not args.legacy:
        print(f"  executors: guidance {args.executor}, sim {args.sim_executor}")
    print(f"  state -> command latency   {percentiles(r['latency'])}")
    print(f"  lockstep step cost         {percentiles(r['steps'])}")
    print(f"  flight wall time           {r['flight_s']:.2f} s for {r['n_states']} states")


if __name__ == "__main__":
    sys.exit(main())
