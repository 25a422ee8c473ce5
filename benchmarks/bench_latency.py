"""Closed-loop latency over DDS in lockstep: formation-sim and formation-guidance as processes.

Two figures, p50 and p99 over every step, measured by a listener in this process (one clock,
the rmw receive time of each message):
- state-to-command latency: receive time of ``/<dep>/accel_cmd`` stamped t_k minus that of
  ``/<dep>/state`` stamped t_k (the sim published the states of step k, guidance answered);
- lockstep step cost: wall time between consecutive ``/clock`` messages (one sim step of
  ``step_s`` including propagation, publishing, the guidance's work and the ack round trip).
Also the whole flight's wall time, from the first to the last /clock, and the CPU time
(user + system, from /proc) that the sim and the guidance processes spend per step, which
other load on the machine disturbs far less than the wall times.

``--executor`` and ``--sim-executor`` pick the rclpy executor of guidance and sim (node
parameter ``executor``: single | multi | events) where the code under test has it; run the
script with PYTHONPATH pointing at another checkout to measure that checkout (``--legacy``
for one without the ``executor`` parameter).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/bench_latency.py [--scenario S] [--orbits N]
        [--executor single|multi|events] [--sim-executor single|multi|events] [--parts|--demo]

``--parts`` instead times, without DDS, the pieces of one lockstep step that are not ROS:
the sim's propagation of a 10 s step with a held command, building its six messages, and
the guidance executive's control step. ``--demo`` instead times ``formation demo
--scenario S --lockstep --no-plots`` (sim, guidance, recorder and viz processes, the bag read
back) and prints the wall time the demo reports, the whole command's and each process's CPU.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from formation_guidance import taylor_kernel
from formation_guidance.scenario import load_scenario
from msgs_py import topics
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


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a live process (Linux /proc), None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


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
    clock_rx: list[tuple[int, int]] = []  # (stamp ns, receive ns)
    subs = []

    def stamp_ns(header) -> int:
        return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec

    def listen(spec, into) -> None:
        def cb(msg, info) -> None:
            into(msg, info["received_timestamp"] or time.time_ns())

        # Keep all: this listener may fall behind on a loaded machine, and must not drop.
        # Built here (not msgs_py.qos) so the script also measures older checkouts.
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        keep_all = QoSProfile(
            history=HistoryPolicy.KEEP_ALL, depth=1000, reliability=ReliabilityPolicy.RELIABLE
        )
        subs.append(node.create_subscription(spec.msg_class, spec.name, cb, keep_all))

    listen(
        table.get(topics.Role.STATE, deputy),
        lambda m, rx: state_rx.setdefault(stamp_ns(m.header), rx),
    )
    listen(
        table.get(topics.Role.ACCEL_CMD, deputy),
        lambda m, rx: cmd_rx.setdefault(stamp_ns(m.header), rx),
    )
    listen(
        table.get(topics.Role.CLOCK),
        lambda m, rx: clock_rx.append((m.clock.sec * 1_000_000_000 + m.clock.nanosec, rx)),
    )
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
        s_params["integrator"] = args.integrator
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
    samples: list[tuple[int, float, float]] = []  # (clocks so far, sim cpu s, guidance cpu s)
    try:
        deadline = time.monotonic() + args.timeout_s
        next_sample = 0.0
        matched_ns = None  # when every reader of this listener had its publisher
        while sim.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if matched_ns is None and all(sub.get_publisher_count() > 0 for sub in subs):
                matched_ns = time.time_ns()
            if time.monotonic() >= next_sample and len(clock_rx) > 2:
                c = (cpu_s(sim.popen.pid), cpu_s(guidance.popen.pid))
                if None not in c:
                    samples.append((len(clock_rx), *c))
                next_sample = time.monotonic() + 0.2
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
    # Warm-up: a reader of this listener that matched its writer late gets the samples sent
    # before by repair, ~100 ms apart (seen: the first 3-25 "steps" of ~107 ms each while
    # the sim's own waits were 1-3 ms). Counted are only the steps stamped after every
    # sample this listener received before all its readers matched, + 0.5 s.
    mark = (matched_ns or 0) + 500_000_000
    seen = [st for st, rx in clock_rx if rx < mark] + [
        st for st, rx in state_rx.items() if rx < mark
    ]
    warm = max(seen, default=-1)
    lat = [(cmd_rx[k] - state_rx[k]) * 1e-9 for k in sorted(state_rx) if k in cmd_rx and k > warm]
    kept = sorted((st, rx) for st, rx in clock_rx if st > warm)
    clock = np.asarray([rx for _, rx in kept], dtype=np.int64)
    # Skip the first interval: it may still include the hold at t0 (not a step).
    steps = list(np.diff(clock)[1:] * 1e-9)
    running = [rx for st, rx in clock_rx if st > 0]
    (n0, s0, g0), (n1, s1, g1) = samples[0], samples[-1]
    steps_cpu = max(n1 - n0, 1)
    return {
        "cpu_sim": (s1 - s0) / steps_cpu,
        "cpu_guidance": (g1 - g0) / steps_cpu,
        "latency": lat,
        "steps": steps,
        "n_states": len(state_rx),
        "warm_steps": sum(1 for st, _ in set(clock_rx) if 0 < st <= warm),
        # From the first step's /clock to the last one (every receipt, warm-up included).
        "flight_s": (max(running) - min(running)) * 1e-9 if len(running) > 1 else float("nan"),
    }


def _demo_processes(domain: int) -> dict[int, tuple[str, float]]:
    """pid -> (module, CPU s) of the live processes of our ROS domain (the demo's)."""
    out = {}
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if f"ROS_DOMAIN_ID={domain}\0" not in (d / "environ").read_text():
                continue
            argv = (d / "cmdline").read_text().split("\0")
        except OSError:
            continue
        module = next((a for a in argv if a.startswith(("formation", "msgs_py"))), "")
        cpu = cpu_s(int(d.name))
        if module and cpu is not None:
            out[int(d.name)] = (module, cpu)
    return out


def time_demo(args: argparse.Namespace) -> dict[str, object]:
    import subprocess

    domain = os.getpid() % 50 + 150
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "formation_guidance.cli", "demo", "--scenario",
               args.scenario, "--bag", f"{tmp}/bag", "--lockstep", "--no-plots"]  # fmt: skip
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        t0 = time.monotonic()
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)  # fmt: skip
        seen: dict[int, tuple[str, float]] = {}
        while proc.poll() is None:  # the last CPU reading of each process before it ends
            seen.update(_demo_processes(domain))
            time.sleep(0.25)
        stdout, _ = proc.communicate()
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        total = time.monotonic() - t0
    # Every process of the demo was waited for, so its CPU time is counted here.
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    lines = [ln.strip() for ln in stdout.splitlines()]
    pick = [ln for ln in lines if ln.startswith(("wall time", "sim time", "result"))]
    print(f"bench_latency --demo: {args.scenario}, code from {os.environ.get('PYTHONPATH')}")
    for ln in pick:
        print(f"  {ln}")
    print(f"  command wall time {total:.1f} s (exit {proc.returncode}), CPU {cpu:.1f} s, of it:")
    for module, c in sorted(seen.values(), key=lambda mc: -mc[1]):
        print(f"    {c:6.2f} s  {module}")
    print(f"  load average at the end    {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs)")
    wall = next((float(ln.split()[2]) for ln in pick if ln.startswith("wall time")), np.nan)
    ok = proc.returncode == 0 and any(ln.endswith("OK") for ln in pick)
    return {"demo_wall_s": wall, "command_wall_s": total, "cpu_s": cpu, "ok": ok}


def time_parts(args: argparse.Namespace, n: int = 300) -> None:
    from formation_guidance.continuous_guidance import (
        ContinuousConfig,
        ContinuousGuidanceExecutive,
    )
    from formation_guidance.frames import relative_state
    from formation_sim.simulator import NavigationError, SimSettings, Simulator
    from msgs_py import convert

    sc = load_scenario(args.scenario)
    dep = sc.deputies[0].name
    settings = SimSettings(step_s=args.step_s, cmd_timeout_s=2 * args.step_s)
    if not args.legacy:  # the sim node's integrator parameter
        from formation_sim.simulator import SIM_INTEGRATORS

        settings = SimSettings(
            step_s=args.step_s,
            cmd_timeout_s=2 * args.step_s,
            integrator=SIM_INTEGRATORS[args.integrator],
        )
    sim = Simulator(sc, settings)
    sim.step(args.step_s)  # the first step builds a compiled integrator: not timed
    nav = NavigationError.from_scenario(sc)
    u = np.array([1e-4, 0.0, 0.0])

    def per_call_ms(fn) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        return (time.perf_counter() - t0) / n * 1e3

    def sim_step() -> None:
        sim.set_command(dep, sim.t_s, u, "eci")
        sim.step(args.step_s)

    def messages() -> None:
        truth = sim.states
        meas = nav.measure(sim.t_s, truth)
        for k, name in enumerate(sim.names):
            convert.odometry_from_state(sim.t_s, name, truth[k][:3], truth[k][3:])
            convert.odometry_from_state(sim.t_s, name, meas[k][:3], meas[k][3:])
        rel = relative_state(meas[0], meas[1], sc.gravity)
        convert.odometry_from_state(sim.t_s, dep, rel[:3], rel[3:], "chief_lvlh")
        convert.clock_from_seconds(sim.t_s)

    spec = sc.guidance_spec(dep)
    ex = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec))
    x0 = sc.initial_states()
    k = iter(range(10**9))

    def control() -> None:
        t = next(k) * args.step_s
        ex.on_state(sc.chief_name, t, x0[0])
        ex.on_state(dep, t, x0[1])
        ex.step(t)

    integ = "default" if args.legacy else args.integrator
    print(f"bench_latency --parts: {args.scenario}, step {args.step_s} s, {n} calls each")
    print(f"  sim: propagate one step ({integ:>7})    {per_call_ms(sim_step):6.2f} ms")
    print(f"  sim: build the step's 6 messages        {per_call_ms(messages):6.2f} ms")
    print(f"  guidance: executive control step        {per_call_ms(control):6.2f} ms")
    print(f"  load average at the end    {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs)")


TARGET_P99_MS = 5.0  # issue 15: state -> command and lockstep step p99, per step
TARGET_DEMO_S = 10.0  # issue 15: the 3-orbit Lyapunov demo in lockstep, wall


def time_lockstep(args: argparse.Namespace) -> dict[str, object]:
    domain = os.getpid() % 50 + 150
    with tempfile.TemporaryDirectory() as tmp:
        r = one_run(args, domain, Path(tmp))
    where = os.environ.get("PYTHONPATH", "(installed package)")
    print(f"bench_latency: {args.scenario}, step {args.step_s} s, code from {where}")
    if not args.legacy:
        print(
            f"  executors: guidance {args.executor}, sim {args.sim_executor}; "
            f"sim integrator {args.integrator}"
        )
    print(f"  state -> command latency   {percentiles(r['latency'])}")
    print(f"  lockstep step cost         {percentiles(r['steps'])}")
    print(
        f"  (warm-up steps not counted {r['warm_steps']}: before this listener's readers matched)"
    )
    print(f"  flight wall time           {r['flight_s']:.2f} s for {r['n_states']} states")
    print(
        f"  CPU per step               sim {1e3 * r['cpu_sim']:.2f} ms, "
        f"guidance {1e3 * r['cpu_guidance']:.2f} ms"
    )
    print(f"  load average at the end    {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs)")
    return r


def _p(x_s: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(x_s) * 1e3, q)) if x_s else float("nan")


def print_targets(r: dict[str, object], d: dict[str, object]) -> None:
    """Every figure of issue 15 item 3 against its target, in one table."""
    rows = [
        ("state -> command p99", _p(r["latency"], 99), TARGET_P99_MS, "ms"),
        ("lockstep step p99", _p(r["steps"], 99), TARGET_P99_MS, "ms"),
        ("demo wall time (its line)", d["demo_wall_s"], TARGET_DEMO_S, "s"),
    ]
    print("targets (issue 15 item 3):")
    for name, value, target, unit in rows:
        verdict = "met" if value <= target else "NOT met"
        print(f"  {name:28s} {value:8.2f} {unit:2s}  target <= {target:g} {unit}: {verdict}")
    print(
        f"  (p50: state -> command {_p(r['latency'], 50):.2f} ms, "
        f"step {_p(r['steps'], 50):.2f} ms; demo command wall {d['command_wall_s']:.1f} s, "
        f"CPU {d['cpu_s']:.1f} s, flight {'OK' if d['ok'] else 'FAILED'})"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=SCENARIO)
    ap.add_argument("--orbits", type=float, default=0.0, help="0: the scenario's length")
    ap.add_argument("--step-s", type=float, default=10.0)
    ap.add_argument("--executor", default="single", choices=("single", "multi", "events"))
    ap.add_argument("--sim-executor", default="single", choices=("single", "multi", "events"))
    ap.add_argument(
        "--integrator",
        default="taylor" if taylor_kernel.available() else "dop853",
        choices=("dop853", "taylor"),
        help="the sim's integrator parameter (default: taylor when heyoka is installed)",
    )
    ap.add_argument(
        "--legacy", action="store_true", help="code without executor/integrator parameters"
    )
    ap.add_argument("--timeout-s", type=float, default=600.0)
    ap.add_argument("--demo", action="store_true", help="time formation demo --lockstep")
    ap.add_argument("--parts", action="store_true", help="time the non-ROS parts of a step")
    ap.add_argument(
        "--all", action="store_true", help="parts, lockstep and demo, then every target"
    )
    args = ap.parse_args()
    ensure_localhost_discovery()
    # The node processes and the demo run as `python -m ...`, which puts the current
    # directory first on sys.path, before PYTHONPATH: run them from the checkout measured,
    # or a checkout on PYTHONPATH would time this directory's code.
    code = os.environ.get("PYTHONPATH", "").split(os.pathsep)[0]
    os.chdir(code or Path(__file__).resolve().parents[1])
    if args.all:
        time_parts(args)
        r = time_lockstep(args)
        d = time_demo(args)
        return print_targets(r, d)
    if args.parts:
        return time_parts(args)
    if args.demo:
        time_demo(args)
        return None
    time_lockstep(args)
    return None


if __name__ == "__main__":
    sys.exit(main())
