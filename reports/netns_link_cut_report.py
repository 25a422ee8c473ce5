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

First, the mechanism behind the test's wait for running veth ends (the cause of the runs where
guidance's first command never reached the sim): a listener made right after ``ip link set up``
(its veth end not yet running, as the kernel reports for up to ~1 s) and one made after the
test's running check, each given 8 s to hear a talker across the pair, with the test's Fast
DDS profile. Target: the first never hears it, the second does.

Needs root and iproute2 (the test skips otherwise). Run:
``sudo PYTHONPATH=. .venv/bin/python reports/netns_link_cut_report.py [RUNS]`` (default 3).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEST = "test/integration/test_netns_dds.py"
MAX_RUN_S = 40.0

LISTENER = """
import fcntl, socket, struct, sys, time
import rclpy
from std_msgs.msg import String
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
req = struct.pack("16sH22x", sys.argv[1].encode(), 0)
running = struct.unpack("16sH22x", fcntl.ioctl(s, 0x8913, req))[1] & 0x41 == 0x41
rclpy.init()
node = rclpy.create_node("listener")
got = []
node.create_subscription(String, "/probe", lambda m: got.append(time.monotonic()), 10)
t0 = time.monotonic()
while time.monotonic() - t0 < 8.0 and not got:
    rclpy.spin_once(node, timeout_sec=0.1)
print(running, round(got[0] - t0, 2) if got else None)
"""
TALKER = """
import time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("talker")
pub = node.create_publisher(String, "/probe", 10)
t0 = time.monotonic()
while time.monotonic() - t0 < 10.0:
    pub.publish(String(data="x"))
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def _test_module():
    spec = importlib.util.spec_from_file_location("netns_test", REPO / TEST)
    mod = importlib.util.module_from_spec(spec)
    sys.path[:0] = [str(REPO / "test"), str(REPO / "test" / "integration")]
    spec.loader.exec_module(mod)
    return mod


def mechanism(wait: bool) -> tuple[bool, float | None]:
    """(veth end running when the listener's participant was made, s until it heard the
    talker or None): a fresh pair, the listener started at once or after the running check."""
    t = _test_module()
    ns = (f"{t.PREFIX}mech0_{os.getpid()}", f"{t.PREFIX}mech1_{os.getpid()}")
    addr = ("10.217.0.1", "10.217.0.2")
    env = dict(os.environ, ROS_DOMAIN_ID="7", ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",
               RMW_IMPLEMENTATION="rmw_fastrtps_cpp")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for n in ns:
                t._ip("netns", "add", n)
                t._ip("-n", n, "link", "set", "lo", "up")
            t._ip("link", "add", t.VETH[0], "netns", ns[0], "type", "veth", "peer", "name",
                  t.VETH[1], "netns", ns[1])  # fmt: skip
            for k in range(2):
                t._ip("-n", ns[k], "addr", "add", f"{addr[k]}/24", "dev", t.VETH[k])
                t._ip("-n", ns[k], "link", "set", t.VETH[k], "up")
            if wait:
                t._wait_running(ns[1], t.VETH[1])
            procs = []
            for k, code in ((1, LISTENER), (0, TALKER)):
                prof = Path(tmp) / f"p{k}.xml"
                prof.write_text(t.PROFILE.format(own=addr[k], peer=addr[1 - k]))
                procs.append(subprocess.Popen(
                    ["ip", "netns", "exec", ns[k], sys.executable, "-c", code, t.VETH[k]],
                    env=dict(env, FASTDDS_DEFAULT_PROFILES_FILE=str(prof)),
                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                ))  # fmt: skip
            out = procs[0].communicate(timeout=60)[0].split()
            procs[1].kill()
            procs[1].wait(10)
        finally:
            for n in ns:
                t._ip("netns", "del", n)
    return out[0] == "True", None if out[1] == "None" else float(out[1])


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
    mech_ok = True
    for wait in (False, True):
        running, heard = mechanism(wait)
        expect = wait  # heard exactly when made on a running interface
        ok = (heard is not None) == expect
        mech_ok &= ok
        when = "after the running check" if wait else "at once"
        said = f"after {heard:.2f} s" if heard is not None else "never (8 s)"
        print(
            f"listener made {when:24s}: veth end running {running}, heard the talker {said} "
            f"(target: {'heard' if expect else 'never'}): {'met' if ok else 'NOT met'}"
        )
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
    return 0 if green and slowest < MAX_RUN_S and mech_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
