"""Guidance killed and restarted in a lockstep flight held by the guidance alone, as a user
runs it (issue 16 item 5): formation-sim (lockstep, lockstep_nodes = the guidance) and
formation-guidance (stm_corrected, the short scenario of the tests: 1000 m -> 900 m ATO in
1500 s) as separate processes; the guidance SIGKILLed after a random wall delay into the
flight and a new one started at once. Each trial ends in one of:

- ``complete``: the successor replanned from the time the sim waited at and completed with
  the constraints met, the sim finished (exit 0);
- ``refused``: the successor's new window ends after run_end_s; it says so on its status
  ("after the run ends") and the sim finishes (exit 0);
- ``not killed in flight``: the first guidance finished before the kill (a fast machine);
- ``stalled``: the sim waited out lockstep_timeout_s (exit 5) or nothing ended in time.

Prints the count of each (target: no ``stalled``) and, per trial, the sim time of the kill.
Run the same script against another checkout's nodes with its PYTHONPATH (the nodes are
child processes inheriting it), e.g. before a fix.

Run: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST PYTHONPATH=. .venv/bin/python
reports/lockstep_restart_trials.py [--trials 10] [--seed 1] [--domain N]``.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import sys
import tempfile
import time
from pathlib import Path

import yaml

from msgs_py import convert, qos, topics
from msgs_py.processes import start_node

DEPUTY = "deputy1"
NAME = f"formation_guidance/{DEPUTY}"
SCENARIO = {
    "name": "short_ato1000_ato900",
    "chief": {"perigee_alt_m": 550000, "e": 0.025, "i_deg": 97.6, "raan_deg": 99.56},
    "deputies": [
        {
            "name": DEPUTY,
            "initial": {"type": "ato", "separation_m": 1000},
            "target": {"type": "ato", "separation_m": 900},
            "thruster": {"accel_max_mps2": 0.0008475},
        }
    ],
    "maneuver": {
        "method": "stm_corrected",
        "duration_s": 1500.0,
        "t1_s": 10.0,
        "t2_s": 1100.0,
        "pos_tol_m": 2.5,
        "vel_tol_mps": 0.1,
    },
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}
RUN_END_S = 3000.0  # a new window from up to 1500 s ends within the run
STEP_S = 10.0
LOCKSTEP_TIMEOUT_S = 20.0


class Watcher:
    """/clock and /diagnostics, kept."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("restart_trials", context=self.context)
        table = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}
        self.clock: list[float] = []
        self.statuses: list[dict] = []
        for name, keep in (
            (topics.CLOCK, lambda m: self.clock.append(convert.seconds_from_clock(m))),
            (
                topics.DIAGNOSTICS,
                lambda m: self.statuses.extend(convert.status_from_diagnostics(m)),
            ),
        ):
            spec = table[name]
            self.node.create_subscription(spec.msg_class, name, keep, qos.rclpy_qos(spec.qos))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, wall_s: float, until=lambda: False) -> None:
        end = time.monotonic() + wall_s
        while time.monotonic() < end and not until():
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def trial(w: Watcher, out: Path, delay_s: float, domain: int) -> tuple[str, float]:
    """One flight: (outcome, sim time of the kill)."""
    scen = out / "short.yaml"
    scen.write_text(yaml.safe_dump(SCENARIO))
    guidance = {"scenario": str(scen), "lockstep": True, "run_end_s": RUN_END_S}
    since = len(w.statuses)
    sim = start_node(
        "sim",
        "formation_sim.sim_node",
        {"scenario": str(scen), "step_s": STEP_S, "t_end_s": RUN_END_S, "lockstep": True,
         "lockstep_timeout_s": LOCKSTEP_TIMEOUT_S, "lockstep_nodes": [NAME]},
        log_path=out / "sim.log",
        domain_id=domain,
    )  # fmt: skip
    g1 = start_node("g1", "formation_guidance.guidance_node", guidance,
                    log_path=out / "g1.log", domain_id=domain)  # fmt: skip
    g2 = None
    try:
        # The delay counts from the first plan (the flight proper starts then).
        w.spin_for(60, lambda: "executing" in (out / "g1.log").read_text())
        w.spin_for(delay_s)
        if sim.poll() is not None:
            return "not killed in flight", w.clock[-1] if w.clock else float("nan")
        g1.popen.send_signal(signal.SIGKILL)
        g1.popen.wait(15)
        w.spin_for(0.5)
        t_kill = w.clock[-1] if w.clock else float("nan")  # the time the sim waits at
        since = len(w.statuses)
        g2 = start_node("g2", "formation_guidance.guidance_node", guidance,
                        log_path=out / "g2.log", domain_id=domain)  # fmt: skip

        def ended() -> bool:
            return sim.poll() is not None

        w.spin_for(LOCKSTEP_TIMEOUT_S + 30.0, ended)
        w.spin_for(1.0)  # the last statuses
        code = sim.poll()
        g2_log = (out / "g2.log").read_text()
        mine = [s for s in w.statuses[since:] if s["name"] == NAME]
        if code == 0 and "planning" not in g2_log:
            return "not killed in flight", t_kill  # the first one was done: nothing to plan
        if code == 0 and any(
            s["values"].get("stage") == "complete" and s["values"].get("constraints_met") == "True"
            for s in mine
        ):
            return "complete", t_kill
        if code == 0 and "after the run ends" in g2_log:
            return "refused", t_kill
        return f"stalled (sim exit {code})", t_kill
    finally:
        for p in (g2, sim, g1):
            if p is not None:
                p.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--domain", type=int, default=os.getpid() % 100 + 100)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    w = Watcher(args.domain)
    counts: dict[str, int] = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.trials):
                out = Path(tmp) / f"trial{k}"
                out.mkdir()
                delay = rng.uniform(0.0, 0.4)
                outcome, t_kill = trial(w, out, delay, args.domain)
                counts[outcome] = counts.get(outcome, 0) + 1
                print(f"trial {k}: kill {delay:.2f} s after the plan, sim at t={t_kill:.0f} s: "
                      f"{outcome}", flush=True)  # fmt: skip
                if outcome.startswith("stalled"):
                    for name in ("sim", "g2"):
                        print(f"  {name}: " + (out / f"{name}.log").read_text()[-600:])
    finally:
        w.close()
    stalled = sum(n for o, n in counts.items() if o.startswith("stalled"))
    print(f"outcomes of {args.trials} trials: {counts}")
    print(f"stalled: {stalled} (target: 0)")
    return 0 if stalled == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
