"""``formation demo``: sim, guidance and recorder as three processes over DDS, then a summary.

A shell, like the nodes: it starts processes, shows progress from /clock, and reads the
bag back (with an rclpy-independent decoder) to judge the flight. The sim, guidance and
recorder run as managed nodes (``managed`` true): the demo is their supervisor, configuring
every one and then activating them, recorder and guidance before the sim, through the
standard lifecycle services (msgs_py/lifecycle_client.py).
"""

from __future__ import annotations

import os
import shutil
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formation_guidance import methods, taylor_kernel
from formation_guidance.errors import ScenarioError
from formation_guidance.flight_summary import PAPER_FIGURES, FlightResult, summary_table
from formation_guidance.problem import within_tolerance
from formation_guidance.scenario import Scenario, load_scenario
from formation_guidance.state_gate import same_time
from msgs_py import qos, topics
from msgs_py.lifecycle_client import LifecycleError
from msgs_py.node_common import take_pending
from msgs_py.processes import STOP_TIMEOUT_S, NodeProcess, start_node
from msgs_py.ros_env import ensure_localhost_discovery

SIM_STEP_S = 10.0
# Sim pace (sim s per wall s). As fast as possible, the propagator now does a 10 s step in
# ~1 ms, and on a loaded machine a guidance node that falls ~15 ms behind saw its deputy
# state "stale" (130 s old > stale_after_s 60) and cancelled the schedule (1 demo in 5);
# 1000x is about the pace of the old scipy-based sim (~8 ms per step).
SIM_REAL_TIME_FACTOR = 1000.0
PROCESS_TIMEOUT_S = 600.0
# Continuous methods close the loop over DDS every step: the sim is paced so each command
# (computed from the step's states) arrives before the sim integrates the next step.
CONTINUOUS_WALL_PER_STEP_S = 0.05


@dataclass(frozen=True)
class FlightSummary:
    """What the bag says about the flight of one deputy."""

    deputy: str
    dv_used_mps: float
    pos_err_m: np.ndarray
    vel_err_mps: np.ndarray
    t_final_s: float
    met: bool
    guidance_status: dict


class _ClockWatcher:
    """Subscribes to /clock in a thread and draws a progress bar in sim time."""

    def __init__(self, t_end_s: float) -> None:
        self.t_end = t_end_s
        self.t = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> _ClockWatcher:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rosgraph_msgs.msg import Clock

        from msgs_py.convert import seconds_from_clock

        ctx = Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node("formation_demo_monitor", context=ctx)

        def on_clock(msg: Clock) -> None:
            self.t = seconds_from_clock(msg)

        # Only the latest sim time matters: a depth-1 best-effort reader, taken 10 times a
        # second (node_common.take_pending), costs next to nothing however fast the sim runs.
        latest = topics.QosSpec(depth=1, reliability="best_effort")
        sub = node.create_subscription(Clock, topics.CLOCK, on_clock, qos.requested_qos(latest))
        try:
            while not self._stop.is_set():
                take_pending([sub])
                self._stop.wait(0.1)
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)

    def draw(self, final: bool = False) -> None:
        frac = min(max(self.t / self.t_end, 0.0), 1.0) if self.t_end > 0 else 1.0
        width = 40
        filled = round(width * frac)
        bar = "#" * filled + "." * (width - filled)
        line = f"  sim [{bar}] {100 * frac:5.1f}%  t = {self.t:7.1f} / {self.t_end:.1f} s"
        if sys.stderr.isatty():
            sys.stderr.write("\r" + line + ("\n" if final else ""))
        elif final:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()


def summarize_bag(bag: Path, scenario: Scenario) -> list[FlightSummary]:
    """Judge each guided deputy from the bag: last relative state vs target, dv from schedule."""
    from formation_guidance.frames import relative_state
    from msgs_py.bag import read_messages
    from msgs_py.convert import burns_from_schedule, state_from_odometry, status_from_diagnostics

    wanted = {topics.DIAGNOSTICS}
    for name in scenario.spacecraft_names:
        wanted |= {topics.state_topic(name), topics.state_truth_topic(name)}
    for d in scenario.deputies:
        wanted.add(topics.burn_schedule_topic(d.name))
    wanted.discard(topics.DIAGNOSTICS)
    for d in scenario.deputies:
        wanted.discard(topics.burn_schedule_topic(d.name))
    last_state: dict[str, tuple[float, np.ndarray]] = {}
    last_truth: dict[str, tuple[float, np.ndarray]] = {}
    schedules: dict[str, list] = {}
    statuses: dict[str, dict] = {}
    # The last of each: read backwards, and only until every one is found (the flight's
    # thousands of states and statuses are not decoded: issue 15, the demo's wall time).
    names = set(scenario.spacecraft_names)
    guided = [d.name for d in scenario.deputies if d.target is not None]
    status_names = {"formation_sim"} | {f"formation_guidance/{name}" for name in guided}
    schedule_topics = sorted(topics.burn_schedule_topic(d.name) for d in scenario.deputies)
    for _topic, _type, _t, _tp, msg in read_messages(bag, topics=schedule_topics, reverse=True):
        deputy, _t0, burns = burns_from_schedule(msg)
        schedules.setdefault(deputy, burns)
        if len(schedules) == len(schedule_topics):
            break
    latest = read_messages(bag, topics=sorted(wanted | {topics.DIAGNOSTICS}), reverse=True)
    for topic, _type, _t, _tp, msg in latest:
        if topic.endswith(("/state", "/state_truth")):
            s = state_from_odometry(msg)
            into = last_truth if topic.endswith("/state_truth") else last_state
            into.setdefault(s.name, (s.t_s, s.vector))
        elif topic == topics.DIAGNOSTICS:
            for st in status_from_diagnostics(msg):
                statuses.setdefault(st["name"], st["values"] | {"message": st["message"]})
        if (
            names <= last_state.keys()
            and names <= last_truth.keys()
            and status_names <= statuses.keys()
        ):
            break
    # Judge the truth; bags recorded before /<sc>/state_truth existed have only the states.
    last_state = last_truth or last_state
    out = []
    tc, xc = last_state[scenario.chief_name]
    continuous = methods.is_continuous(scenario.maneuver.method)
    for d in scenario.deputies:
        if d.target is None or d.name not in last_state:
            continue
        td, xd = last_state[d.name]
        rel = relative_state(xc, xd, scenario.gravity)
        if continuous:
            target = _desired_lvlh(scenario, d.name, xc, td)
        elif scenario.maneuver.method == "gauss_impulsive":  # the PCO about the chief at t_f
            from formation_guidance.gauss_impulsive import pco_target_lvlh

            target = pco_target_lvlh(xc, d.target, scenario.gravity)
        elif d.target.type in ("pco_elements", "elements_delta"):  # vadali_multi_impulse
            target = _mean_target_lvlh(scenario, d.name, xc, td)
        else:
            target = d.target.lvlh_state(scenario.mean_motion, td)
        err = rel - target
        dv = 0.0
        sched = schedules.get(d.name)
        if continuous:
            # The sim's ledger: the commands as it applied them (held, saturated, timed out).
            dv = float(statuses.get("formation_sim", {}).get(f"{d.name}.dv_used_mps", "nan"))
        elif sched is not None:
            dv = sum(b.dv_mps for b in sched)
        m = scenario.maneuver
        met = bool(
            within_tolerance(err, m.pos_tol_m, m.vel_tol_mps)
            and same_time(td, scenario.t_final_s)
            and same_time(tc, td)
        )
        status = statuses.get(f"formation_guidance/{d.name}", {})
        out.append(FlightSummary(d.name, dv, err[:3], err[3:], td, met, status))
    return out


def final_truth(bag: Path, scenario: Scenario) -> dict[str, tuple[float, np.ndarray]]:
    """Last true ECI state (t, [r, v]) of every spacecraft in the bag."""
    from msgs_py.bag import read_messages
    from msgs_py.convert import state_from_odometry

    wanted = [topics.state_truth_topic(n) for n in scenario.spacecraft_names]
    last: dict[str, tuple[float, np.ndarray]] = {}
    for _topic, _type, _t, _tp, msg in read_messages(bag, topics=wanted):
        s = state_from_odometry(msg)
        last[s.name] = (s.t_s, s.vector)
    return last


def _coast_report(bag: Path, scenario: Scenario) -> tuple[bool, float]:
    """Method none: every spacecraft reached the end; prints each deputy's final range."""
    from formation_guidance.frames import relative_state

    last = final_truth(bag, scenario)
    t_end = scenario.t_final_s
    ok = all(n in last and abs(last[n][0] - t_end) < 1e-6 for n in scenario.spacecraft_names)
    if scenario.chief_name in last:
        xc = last[scenario.chief_name][1]
        for d in scenario.deputies:
            if d.name in last:
                rel = relative_state(xc, last[d.name][1], scenario.gravity)
                print(f"  {d.name:16s}  coasted, final range {np.linalg.norm(rel[:3]):.3f} m")
    print(
        f"  coast             {len(last)}/{len(scenario.spacecraft_names)} spacecraft at the end"
    )
    return ok, max((t for t, _ in last.values()), default=0.0)


def _desired_lvlh(scenario: Scenario, deputy: str, chief_x: np.ndarray, t_s: float) -> np.ndarray:
    """The desired relative state at t_s, built as the guidance node builds it (from the
    scenario's initial chief state, the sim's start) and propagated in the truth model."""
    from formation_guidance.continuous_guidance import ContinuousConfig, desired_trajectory
    from formation_guidance.frames import relative_state

    spec = scenario.guidance_spec(deputy)
    x0 = scenario.initial_states()[0]
    x_des = desired_trajectory(spec, ContinuousConfig.from_spec(spec), 0.0, x0).state(t_s)
    return relative_state(chief_x, x_des, scenario.gravity)


def _mean_target_lvlh(scenario: Scenario, deputy: str, chief_x: np.ndarray, t_s: float):
    """A mean-element target's desired relative state at t_s: its natural motion from the
    scenario's start (``formation_design.desired_initial``), propagated in the truth model."""
    from formation_guidance.formation_design import DesiredTrajectory, desired_initial
    from formation_guidance.frames import relative_state

    spec = scenario.guidance_spec(deputy)
    mean0, x0 = desired_initial(scenario.initial_states()[0], spec.target, 0.0, spec.gravity)
    x_des = DesiredTrajectory(mean0, 0.0, spec.gravity, "truth", x0).state(t_s)
    return relative_state(chief_x, x_des, scenario.gravity)


def preflight(scenario: Scenario) -> list[str]:
    """The deputies the demo guides, once the scenario's method is one the guidance node
    flies (methods.py, node=True) or ``none`` (coast: no guidance node) and each guided
    deputy's task is one that method accepts; ScenarioError naming the key otherwise. Run
    before any process starts, so a bad choice costs one line, not a flight."""
    method = scenario.maneuver.method
    kind = methods.METHODS[method].kind
    if kind == "coast":
        return []
    if not methods.METHODS[method].node:
        flies = ", ".join(methods.names(node=True))
        raise ScenarioError(
            f"maneuver.method: the guidance node cannot fly '{method}' (it flies {flies}); "
            f"try `formation plan` or `formation simulate` for it"
        )
    if kind == "formation":  # the demo judges each deputy against its own target
        raise ScenarioError(
            f"maneuver.method: the demo does not fly '{method}' yet; try `formation plan` or "
            f"`formation simulate` for it"
        )
    guided = [d.name for d in scenario.deputies if d.target is not None]
    for dep in guided:
        spec = scenario.guidance_spec(dep)
        if kind == "continuous":
            # What the continuous guidance node builds first (ContinuousGuidanceNode).
            from formation_guidance.continuous_guidance import ContinuousConfig

            ContinuousConfig.from_spec(spec)
        else:
            from formation_guidance.planning import check_spec

            check_spec(spec)
    return guided


LIFECYCLE_TIMEOUT_S = 60.0  # wall s for a node process to start and answer a transition
PROBE_MIN_S = 1.0  # wall s the supervisor looks for another sim at least (_Supervisor.refusal)


class _Supervisor:
    """Drives the managed nodes through configure, then activate (Nav2's lifecycle manager
    in miniature), in its own rclpy context."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self._ctx = Context()
        rclpy.init(context=self._ctx)
        self._node = rclpy.create_node("formation_demo_supervisor", context=self._ctx)
        self._ex = SingleThreadedExecutor(context=self._ctx)
        self._ex.add_node(self._node)
        self._created = time.monotonic()
        self._closed = False

    def refusal(self, ours: list[str]) -> str:
        """Why this ROS domain is refused: another publisher of /clock, looked for until
        DISCOVERY_WAIT_S after this node's start, or less: until it has discovered our own
        nodes ``ours`` (started after it; a sim already on the domain answers a new
        participant at once, so it is seen well before processes that had to start up
        first), and at least PROBE_MIN_S; "" when the domain is free."""
        from msgs_py.graph import DISCOVERY_WAIT_S, clock_publishers

        def enough() -> bool:
            if time.monotonic() - self._created < PROBE_MIN_S:
                return False
            return set(ours) <= set(self._node.get_node_names())

        left = DISCOVERY_WAIT_S - (time.monotonic() - self._created)
        n = clock_publishers(max(left, 0.0), node=self._node, enough=enough)
        if not n:
            return ""
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        return (
            f"ROS domain {domain} already has {n} publisher(s) of /clock (another sim?); "
            "set ROS_DOMAIN_ID to a free domain"
        )

    def bring_up(self, managed: list[tuple[str, NodeProcess]]) -> None:
        """configure every (node name, process), then activate them in the same order;
        LifecycleError naming the node on a refusal, a timeout or an exit."""
        from msgs_py.lifecycle_client import LifecycleClient

        clients = [
            LifecycleClient(self._node, self._ex, name, alive=proc.running)
            for name, proc in managed
        ]
        for transition in ("configure", "activate"):
            for c in clients:
                c.change_state(transition, LIFECYCLE_TIMEOUT_S)

    def close(self) -> None:
        import rclpy

        if self._closed:
            return
        self._closed = True
        self._ex.shutdown()
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)


def _stop_all(procs: dict[str, NodeProcess]) -> dict[str, int | None]:
    """Stop every process, the recorder last (it finishes the bag with what the others sent):
    SIGINT to all the others at once, then wait for each (their shutdowns overlap)."""
    import signal

    others = [p for n, p in procs.items() if n != "recorder"]
    for p in others:
        if p.running():
            p.popen.send_signal(signal.SIGINT)
    for p in others:
        if p.wait(STOP_TIMEOUT_S) is None:  # one SIGINT each: a second would cut its shutdown
            p.popen.kill()
            p.popen.wait(timeout=10)
    if "recorder" in procs:
        procs["recorder"].stop()
    return {n: p.returncode for n, p in procs.items()}


def _first_failure(procs: dict[str, NodeProcess]) -> str | None:
    """The node that ended with a non-zero code on its own, if any (the sim included)."""
    return next((n for n, p in procs.items() if p.poll() not in (None, 0)), None)


def run_demo(
    scenario_name: str,
    bag: str | None,
    sim_step_s: float = SIM_STEP_S,
    plots: bool = True,
    lockstep: bool | None = None,
    real_time_factor: float = 0.0,
) -> int:
    """Fly a scenario over DDS; exit code 0 only when every manoeuvre met its constraints.

    ``lockstep``: the sim waits for every guidance node's ack each step (deterministic);
    otherwise it runs as fast as possible or at ``real_time_factor``. None: lockstep for
    continuous methods (a command every step, as fast as the loop closes) unless a
    ``real_time_factor`` is given.
    """
    if not sim_step_s > 0:
        print(f"error: --sim-step must be > 0, got {sim_step_s}", file=sys.stderr)
        return 2
    if not real_time_factor >= 0 or (lockstep and real_time_factor > 0):
        print("error: --rtf must be >= 0, and 0 with --lockstep", file=sys.stderr)
        return 2
    ensure_localhost_discovery()
    scenario = load_scenario(scenario_name)
    guided = preflight(scenario)
    if lockstep is None:
        lockstep = real_time_factor == 0 and methods.is_continuous(scenario.maneuver.method)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    bag_path = Path(bag) if bag else Path("out") / f"{scenario.name}_{stamp}"
    if bag_path.exists():
        print(f"error: {bag_path} exists; choose another --bag", file=sys.stderr)
        return 2
    # Another sim on this domain? The supervisor's node looks (discovery takes up to
    # DISCOVERY_WAIT_S) while the node processes start: they are managed and wait
    # unconfigured, so none of ours publishes /clock, writes the bag or flies before the
    # answer (_Supervisor.refusal). Made once the processes are started: they are the
    # slowest to get ready.
    supervisor: _Supervisor | None = None
    log_dir = bag_path.parent / f"{bag_path.name}_logs"
    made_log_dir = not log_dir.exists()
    bag_path.parent.mkdir(parents=True, exist_ok=True)
    log_dir.mkdir(parents=True, exist_ok=True)
    deputies = [d.name for d in scenario.deputies]
    scen_arg = str(scenario_name)
    print(
        f"formation demo: {scenario.name} ({scenario.maneuver.method}), "
        f"{len(deputies)} deput{'y' if len(deputies) == 1 else 'ies'}, "
        f"{scenario.t_final_s:.1f} s of sim time"
    )
    print(f"  bag: {bag_path}   logs: {log_dir}")
    wall0 = time.monotonic()
    procs: dict[str, NodeProcess] = {}
    lifecycle_error = ""

    managed: list[tuple[str, NodeProcess]] = []  # (node name, process), activation order

    def start(
        name: str, module: str, params: dict[str, object], node: str = "", rename: bool = False
    ) -> None:
        params = {**params, "managed": True} if node else params
        procs[name] = start_node(
            name,
            module,
            params,
            log_path=log_dir / f"{name}.log",
            node_name=node if rename else None,
        )
        if node:
            managed.append((node, procs[name]))

    continuous = methods.is_continuous(scenario.maneuver.method)
    # Continuous control without lockstep is paced so each command lands in its own step.
    if lockstep:
        pacing = 0.0
    elif real_time_factor > 0:
        pacing = real_time_factor
    else:
        pacing = sim_step_s / CONTINUOUS_WALL_PER_STEP_S if continuous else SIM_REAL_TIME_FACTOR
    try:
        start(
            "recorder",
            "msgs_py.recorder_node",
            {"bag": str(bag_path), "chief": scenario.chief_name, "deputies": deputies},
            "formation_recorder",
        )
        for dep in guided:
            params: dict[str, object] = {"scenario": scen_arg, "deputy": dep, "lockstep": lockstep}
            if lockstep:
                params["min_ack_subscribers"] = 2  # the sim and the recorder
            if continuous:
                params["min_cmd_subscribers"] = 2  # the sim and the recorder
            else:
                params["min_schedule_subscribers"] = 3  # the sim, the recorder and the viz
            # Several guidance nodes need one node name each (their lifecycle services).
            several = len(guided) > 1
            name = f"formation_guidance_{dep}" if several else "formation_guidance"
            start(f"guidance_{dep}", "formation_guidance.guidance_node", params, name, several)
        start("viz", "formation_guidance.viz_node", {"scenario": scen_arg})
        start(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": scen_arg,
                "step_s": sim_step_s,
                # recorder, viz and each guidance node must hear the first state
                "min_subscribers": 2 + len(guided),
                "hold_until_schedule": bool(guided) and not continuous,
                "hold_until_command": bool(guided) and continuous,
                "hold_timeout_s": methods.METHODS[scenario.maneuver.method].hold_s,
                "exit_at_end": True,
                "real_time_factor": pacing,
                # lockstep ids default to formation_guidance/<deputy> of each guided deputy
                "lockstep": lockstep and bool(guided),
                # The compiled Taylor kernel when installed (extra fast, in the test extras):
                # ~5x cheaper per step than the numpy DOP853, which lockstep waits for.
                "integrator": "taylor" if taylor_kernel.available() else "dop853",
            },
            "formation_sim",
        )
        supervisor = _Supervisor()
        refusal = supervisor.refusal([name for name, _ in managed] + ["formation_viz"])
        if refusal:
            _stop_all(procs)
            if made_log_dir:
                shutil.rmtree(log_dir, ignore_errors=True)  # nothing of this run is left
            print(f"error: {refusal}", file=sys.stderr)
            return 2
        try:
            supervisor.bring_up(managed)
        except LifecycleError as exc:
            failed_node = dict(managed).get(exc.target)
            lifecycle_error = str(exc)
            if failed_node is not None:
                lifecycle_error += f": {failed_node.last_error_line()}; see {failed_node.log_path}"
        finally:
            supervisor.close()
        with _ClockWatcher(scenario.t_final_s) as watch:
            deadline = time.monotonic() + PROCESS_TIMEOUT_S
            while (
                not lifecycle_error and procs["sim"].poll() is None and time.monotonic() < deadline
            ):
                watch.draw()
                if _first_failure(procs) is not None:
                    break
                time.sleep(0.2)
            watch.draw(final=True)
        # A node that failed on its own is the reason; the others are stopped below.
        first = _first_failure(procs)
        if first is None and procs["sim"].poll() is None and not lifecycle_error:
            print("error: the sim did not finish in time", file=sys.stderr)
    finally:
        if supervisor is not None:
            supervisor.close()  # idempotent
        codes = _stop_all(procs)
    wall = time.monotonic() - wall0
    failed = {n: c for n, c in codes.items() if c not in (0, None)}
    if first is not None:
        # Its own error line, not the symptoms downstream (a bag without states).
        p = procs[first]
        print(
            f"error: {first} exited with {p.returncode}: {p.last_error_line()}; see {p.log_path}",
            file=sys.stderr,
        )
        print(f"  result            FAILED ({first} exited)")
        return 1
    if lifecycle_error:
        print(f"error: {lifecycle_error}", file=sys.stderr)
        print("  result            FAILED (lifecycle)")
        return 1
    for n, c in failed.items():
        print(
            f"error: {n} exited with {c}: {procs[n].last_error_line()}; see {procs[n].log_path}",
            file=sys.stderr,
        )
    try:
        summaries = summarize_bag(bag_path, scenario)
    except Exception as exc:  # a broken bag is itself a failure to report, not a crash
        print(f"error: could not read the bag {bag_path}: {exc}", file=sys.stderr)
        return 1
    ok = not failed and bool(summaries) and all(s.met for s in summaries)
    print()
    print(f"  scenario          {scenario.name}")
    if scenario.maneuver.method == "none":
        coast_ok, t_last = _coast_report(bag_path, scenario)
        ok = not failed and coast_ok
    m = scenario.maneuver
    for s in summaries:
        pe, ve = s.pos_err_m, s.vel_err_mps
        print(f"  deputy            {s.deputy}  (method {m.method})")
        print(f"  dv used           {s.dv_used_mps:.5f} m/s")
        print(
            f"  final pos error   [{pe[0]:+.4f}, {pe[1]:+.4f}, {pe[2]:+.4f}] m LVLH  "
            f"(Ex = {np.linalg.norm(pe):.4f} m, tol {m.pos_tol_m} m)"
        )
        print(
            f"  final vel error   [{ve[0]:+.2e}, {ve[1]:+.2e}, {ve[2]:+.2e}] m/s LVLH  "
            f"(tol {m.vel_tol_mps} m/s)"
        )
        print(f"  guidance status   {s.guidance_status.get('message', 'none received')}")
        print(f"  constraints       {'met' if s.met else 'NOT met'}")
        print()
        result = FlightResult(
            s.deputy, m.method, s.dv_used_mps, pe, ve, m.pos_tol_m, m.vel_tol_mps
        )
        print(summary_table(result, PAPER_FIGURES.get(scenario.name)))
        print()
    t_sim = summaries[0].t_final_s if summaries else 0.0
    if scenario.maneuver.method == "none":
        t_sim = t_last
    print(f"  sim time          {t_sim:.1f} s")
    print(f"  wall time         {wall:.1f} s")
    print(f"  bag               {bag_path}")
    plots = _write_plots(bag_path, scenario) if plots else []
    if plots:
        print(f"  plots             {plots[0].parent}/ ({', '.join(p.name for p in plots)})")
    print(f"  result            {'OK' if ok else 'FAILED'}")
    print()
    print("  next:")
    print(f"    {_exe('formation')} bag info {bag_path}")
    print(
        f"    {_exe('formation-player')} --ros-args -p bag:={bag_path} -p rate:=10.0"
        "   # replay on DDS"
    )
    print(
        f"    Foxglove: open {next(iter(bag_path.glob('*.mcap')), bag_path)} "
        "and import the layout docs/foxglove_layout.json"
    )
    return 0 if ok else 1


def _exe(name: str) -> str:
    """How the user runs one of our executables: by name when it is on PATH, else by the
    path beside this Python (the venv's bin/ when not activated)."""
    import shutil

    if shutil.which(name):
        return name
    path = Path(sys.executable).parent / name
    if not path.exists():
        return name
    try:
        return os.path.relpath(path)
    except ValueError:
        return str(path)


def _write_plots(bag_path: Path, scenario: Scenario) -> list[Path]:
    """PNG plots beside the bag; a plotting failure is reported, not fatal to the flight."""
    from formation_guidance.viz import target_orbits
    from msgs_py.bag_plot import plot_flight

    try:
        return plot_flight(
            bag_path, bag_path.parent / f"{bag_path.name}_plots", target_orbits(scenario)
        )
    except Exception as exc:  # matplotlib/backends raise many types; the flight result stands
        print(f"  warning: plots not written: {type(exc).__name__}: {exc}", file=sys.stderr)
        return []
