"""A mission flown by the real nodes over DDS (issue 16 item 7, the soak): formation-sim,
formation-guidance and formation-recorder as three processes (msgs_py/processes.py), the sim
in lockstep with the guidance, as fast as possible; each process's resident memory sampled
(/proc/<pid>/status VmRSS) through the flight; then the bag read back to judge it.

A shell (it starts node processes and reads what they wrote); benchmarks/bench_soak_dds.py
flies the full CanX-4&5 campaign with it, test/integration/test_mission_dds.py a shortened one.

What is judged, all from the bag and the processes (nothing from inside the nodes):
- each reconfiguration's errors at t_f against its tolerances, from the guidance node's last
  status (values ``phase<k>.*`` of formation_guidance/mission.py);
- the bag is complete: every sim step's stamp (t = 0, step_s, ..., the run's end) on /clock,
  every state, true state and relative state topic and /lockstep/ack, and the bag checks;
- memory: per process, RSS at warm-up (the first sample once /clock passed the end of the
  first reconfiguration, mapped to wall time by the bag's receive times) against the largest
  RSS sampled after it and the last one.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from formation_guidance.scenario import Scenario, load_scenario
from msgs_py import bag_check, convert, topics
from msgs_py.bag import read_messages
from msgs_py.processes import NodeProcess, start_node

GUIDANCE_STATUS = "formation_guidance/{deputy}"
SIM_STATUS = "formation_sim"


def rss_kib(pid: int) -> int | None:
    """Resident set size of a running process (KiB, /proc/<pid>/status VmRSS); None once it
    is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return None


@dataclass
class MemoryTrace:
    """One process's RSS samples: (wall ns since the Unix epoch, KiB)."""

    name: str
    samples: list[tuple[int, int]] = field(default_factory=list)

    def after(self, wall_ns: int) -> list[int]:
        return [kib for t, kib in self.samples if t >= wall_ns]

    def growth(self, warm_ns: int) -> tuple[int, int, int, float]:
        """(RSS at warm-up, largest after it, last, growth of the largest) in KiB; growth NaN
        without a sample after warm-up."""
        later = self.after(warm_ns)
        if not later:
            return 0, 0, 0, math.nan
        return later[0], max(later), later[-1], max(later) / later[0] - 1.0


@dataclass
class TopicCheck:
    """A per-step topic in the bag: messages, distinct stamps, expected stamps, gaps."""

    topic: str
    messages: int
    stamps: int
    expected: int
    largest_gap_s: float

    @property
    def complete(self) -> bool:
        return self.stamps == self.expected


@dataclass
class MissionFlight:
    """What a flight over DDS left: exit codes, memory, the bag's verdicts."""

    scenario: Scenario
    step_s: float
    bag: Path
    wall_s: float
    codes: dict[str, int | None]
    memory: list[MemoryTrace]
    warm_wall_ns: int | None  # when /clock passed the end of the first reconfiguration
    topics: list[TopicCheck]
    bag_ok: bool
    bag_problems: list[str]
    guidance_status: dict[str, object]  # the guidance node's last status (values as str)
    sim_status: dict[str, object]  # the sim's last status (values as str)
    total_messages: int
    flight_wall_s: float  # receive times of the first and last sim time on /clock

    @property
    def steps(self) -> int:
        return expected_stamps(self.scenario.t_final_s, self.step_s) - 1

    def phases(self) -> list[dict[str, object]]:
        """Each reconfiguration the guidance reported, from its last status: scenario, t0_s,
        t_final_s, dv_planned_mps, achieved_Ex_m, achieved_Ev_mps (floats), met (bool)."""
        v = self.guidance_status.get("values", {})
        out = []
        for k in range(1, len(self.scenario.mission.phases) + 1):
            p = f"phase{k}."
            if p + "scenario" not in v:
                break
            row: dict[str, object] = {"scenario": v[p + "scenario"]}
            for key in ("t0_s", "t_final_s", "dv_planned_mps", "achieved_Ex_m", "achieved_Ev_mps"):
                row[key] = float(v[p + key])
            row["met"] = v[p + "constraints_met"] == "True"
            out.append(row)
        return out

    @property
    def all_met(self) -> bool:
        ph = self.phases()
        return len(ph) == len(self.scenario.mission.phases) and all(p["met"] for p in ph)

    @property
    def bag_complete(self) -> bool:
        return self.bag_ok and all(t.complete for t in self.topics)

    def memory_growth(self) -> dict[str, float]:
        """Growth of the largest RSS after warm-up over the warm-up RSS, per process."""
        if self.warm_wall_ns is None:
            return {m.name: math.nan for m in self.memory}
        return {m.name: m.growth(self.warm_wall_ns)[3] for m in self.memory}

    def dv_delivered_mps(self) -> float:
        """The delta-v the sim delivered to the deputy over the run (its last status)."""
        key = f"{self.scenario.deputies[0].name}.dv_used_mps"
        return float(self.sim_status.get("values", {}).get(key, math.nan))

    @property
    def clean_exit(self) -> bool:
        return all(c == 0 for c in self.codes.values())


def expected_stamps(t_end_s: float, step_s: float) -> int:
    """How many sim times the sim publishes: 0, step_s, ... and the run's end (last step
    shortened), as formation-sim steps."""
    return math.ceil(t_end_s / step_s - 1e-9) + 1


def _stamp(topic: str, msg) -> float:
    if topic == topics.CLOCK:
        return convert.seconds_from_clock(msg)
    if topic == topics.LOCKSTEP_ACK:
        return convert.time_from_ack(msg)[0]
    return convert.seconds_from_time(msg.header.stamp)


def fly_mission_dds(
    scenario_path: str | Path,
    out_dir: Path,
    step_s: float = 60.0,
    sample_period_s: float = 0.5,
    timeout_s: float = 3600.0,
    domain_id: int | None = None,
    env: dict[str, str] | None = None,
) -> MissionFlight:
    """Fly the mission scenario at ``scenario_path`` with the three nodes (logs and the bag
    in ``out_dir``), sampling their RSS every ``sample_period_s``; stops them all after the
    sim ends or ``timeout_s`` (wall), then judges the bag."""
    sc = load_scenario(scenario_path)
    if sc.mission is None:
        raise ValueError(f"scenario '{sc.name}' has no mission")
    deputy = sc.deputies[0].name
    out_dir.mkdir(parents=True, exist_ok=True)
    bag = out_dir / "bag"
    scen = str(scenario_path)
    procs: dict[str, NodeProcess] = {}

    def start(name: str, module: str, params: dict[str, object]) -> None:
        procs[name] = start_node(
            name,
            module,
            params,
            log_path=out_dir / f"{name}.log",
            domain_id=domain_id,
            env=env,
        )

    wall0 = time.monotonic()
    traces: dict[str, MemoryTrace] = {}
    try:
        start(
            "recorder",
            "msgs_py.recorder_node",
            {"bag": str(bag), "chief": sc.chief_name, "deputies": [deputy]},
        )
        # The schedule is latched; it waits (bounded) for the sim and the recorder.
        start(
            "guidance",
            "formation_guidance.guidance_node",
            {
                "scenario": scen,
                "lockstep": True,
                "min_schedule_subscribers": 2,
                "min_ack_subscribers": 2,  # the sim and the recorder: the bag has every ack
            },
        )
        start(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": scen,
                "step_s": step_s,
                "lockstep": True,
                "lockstep_timeout_s": 120.0,  # a plan in a loaded machine
                "min_subscribers": 2,  # guidance and recorder hear the first states
                "hold_timeout_s": 120.0,
                "exit_at_end": True,
            },
        )
        traces = {n: MemoryTrace(n) for n in procs}
        deadline = time.monotonic() + timeout_s
        while procs["sim"].running() and time.monotonic() < deadline:
            now = time.time_ns()
            for n, p in procs.items():
                kib = rss_kib(p.popen.pid) if p.running() else None
                if kib is not None:
                    traces[n].samples.append((now, kib))
            if any(p.poll() not in (None, 0) for p in procs.values()):
                break  # a node failed: stop the flight
            time.sleep(sample_period_s)
    finally:
        codes: dict[str, int | None] = {}
        for n in ("sim", "guidance", "recorder"):  # the recorder last: it finishes the bag
            if n in procs:
                procs[n].stop()
                codes[n] = procs[n].returncode
    wall = time.monotonic() - wall0
    return _judge(sc, step_s, bag, wall, codes, list(traces.values()))


def _judge(
    sc: Scenario,
    step_s: float,
    bag: Path,
    wall: float,
    codes: dict[str, int | None],
    memory: list[MemoryTrace],
) -> MissionFlight:
    deputy = sc.deputies[0].name
    per_step = [topics.CLOCK, topics.LOCKSTEP_ACK, topics.relative_state_topic(deputy)]
    for name in sc.spacecraft_names:
        per_step += [topics.state_topic(name), topics.state_truth_topic(name)]
    stamps: dict[str, set[int]] = {t: set() for t in per_step}
    counts = dict.fromkeys(per_step, 0)
    warm_s = sc.mission.phases[0].t_final_s
    warm_ns: int | None = None
    guidance: dict[str, object] = {}
    sim_status: dict[str, object] = {}
    total = 0
    first_ns = last_ns = None
    want_guidance = GUIDANCE_STATUS.format(deputy=deputy)
    ok, problems = False, ["no bag"]
    if bag.exists():
        for topic, _type, log_ns, _pub, msg in read_messages(bag):
            total += 1
            if topic == topics.DIAGNOSTICS:
                for st in convert.status_from_diagnostics(msg):
                    if st["name"] == want_guidance:
                        guidance = st
                    elif st["name"] == SIM_STATUS:
                        sim_status = st
                continue
            if topic not in stamps:
                continue
            t = _stamp(topic, msg)
            counts[topic] += 1
            stamps[topic].add(round(t * 1e9))
            if topic == topics.CLOCK:
                if warm_ns is None and t >= warm_s:
                    warm_ns = log_ns
                if t > 0.0 and first_ns is None:
                    first_ns = log_ns  # the first step: t = 0 is offered until answered
                last_ns = log_ns
        report = bag_check.check_bag(bag)
        ok, problems = report.ok, list(report.problems)
    expected = expected_stamps(sc.t_final_s, step_s)
    checks = []
    for t in per_step:
        ordered = sorted(stamps[t])
        gaps = [(b - a) * 1e-9 for a, b in itertools.pairwise(ordered)]
        checks.append(TopicCheck(t, counts[t], len(ordered), expected, max(gaps, default=0.0)))
    return MissionFlight(
        sc, step_s, bag, wall, codes, memory, warm_ns, checks, ok, problems, guidance,
        sim_status, total,
        (last_ns - first_ns) * 1e-9 if first_ns is not None else math.nan,
    )  # fmt: skip
