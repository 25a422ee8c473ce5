"""Across hosts (issue 16 item 8): the sim (and a recorder) in one Linux network namespace,
continuous guidance in another, joined by a veth pair the test makes; DDS limited to that
link by a Fast DDS profile (UDPv4 on the veth address only, no shared memory, the peer as
initial peer; the namespaces have no other interface than lo, so nothing leaves them).
Mid-flight the link is cut (``ip link set down``): guidance sees no state and holds (STALE,
wall-clock watchdog), the sim's command timeout zeroes thrust (stale_commands); when the link
returns the flight resumes (continuous mode: fresh commands are accepted again) and the bag
records the gap (the backlog of commands for the states of the cut arrives late and the sim
refuses it). Skipped, saying why, where namespaces cannot be made (not root, no ``ip``, no
netns or veth support).

The processes start only once both veth ends are operationally up (IFF_RUNNING): Fast DDS
reads the interfaces once, when a participant is made, and drops a whitelisted interface that
is not running ("All whitelist interfaces were filtered out"); that participant then hears
nothing for its whole life. The end set up second (guidance's) is reported not running for
about a second after ``ip link set up`` returns (0.89-1.02 s measured here), about as long as a
node takes to start, so starting the nodes at once made guidance deaf now and then (the sim
held for its first command until the hold timeout).

The figures (link down, hold detected after, gap in the bag, commands late and lost) are
printed on one ``netns figures:`` line; reports/netns_link_cut_report.py collects them."""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from common import TEST_DOMAIN_ID, wait_for

from msgs_py import convert, topics
from msgs_py.bag import read_messages
from msgs_py.processes import NodeProcess, node_command, ros_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "bags" / "sengupta_lyapunov.scenario.yaml"
PREFIX = "fg_netns_"  # every namespace this test makes: fg_netns_<role>_<pytest pid>
NS = (f"{PREFIX}sim_{os.getpid()}", f"{PREFIX}gd_{os.getpid()}")
ADDR = ("10.216.0.1", "10.216.0.2")  # only inside the two namespaces this test makes
VETH = ("fgveth0", "fgveth1")  # made inside the namespaces, never in the machine's own
STEP_S, T_END_S, RATE = 30.0, 1800.0, 300.0  # sim step, end (sim s), real-time factor
CMD_TIMEOUT_S = 60.0  # sim s: the sim zeroes a command this old, refuses one this stale
STALE_WALL_S = 1.5  # guidance's wall-clock watchdog
LINK_DOWN_S = 2.5  # wall s, at least; and until guidance has reported STALE

PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>veth_only</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>{own}</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="veth_only" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports><transport_id>veth_only</transport_id></userTransports>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>{peer}</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""

# Run inside a namespace: exit 0 once DEV is up and running (SIOCGIFFLAGS gives the flags
# getifaddrs reports, which Fast DDS filters on), 1 after TIMEOUT s.
RUNNING_CHECK = """
import fcntl, socket, struct, sys, time
dev, deadline = sys.argv[1].encode(), time.monotonic() + float(sys.argv[2])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
while True:
    req = struct.pack("16sH22x", dev, 0)
    flags = struct.unpack("16sH22x", fcntl.ioctl(s, 0x8913, req))[1]  # SIOCGIFFLAGS
    if flags & 0x41 == 0x41:  # IFF_UP | IFF_RUNNING
        sys.exit(0)
    if time.monotonic() > deadline:
        sys.exit(1)
    time.sleep(0.01)
"""


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)


def _remove_stale_namespaces() -> None:
    """Namespaces of an earlier run of this test whose pytest process is gone (killed before
    its cleanup ran): deleting one deletes its veth end too."""
    for line in _ip("netns", "list").stdout.splitlines():
        m = re.match(rf"({PREFIX}\w+?_(\d+))\b", line)
        if m and not Path(f"/proc/{m.group(2)}").exists():
            _ip("netns", "del", m.group(1))


def _namespaces_or_skip() -> None:
    if sys.platform != "linux":
        pytest.skip("network namespaces are Linux only")
    if os.geteuid() != 0:
        pytest.skip("network namespaces and a veth pair need root (run as root to include it)")
    if shutil.which("ip") is None:
        pytest.skip("network namespaces need iproute2's ip on PATH")
    _remove_stale_namespaces()
    probe = f"{PREFIX}probe_{os.getpid()}"
    r = _ip("netns", "add", probe)
    if r.returncode != 0:
        pytest.skip(f"cannot make a network namespace: {r.stderr.strip()}")
    try:
        r = _ip("-n", probe, "link", "add", "fgprobe0", "type", "veth", "peer", "fgprobe1")
        if r.returncode != 0:
            pytest.skip(f"cannot make a veth pair: {r.stderr.strip()}")
    finally:
        _ip("netns", "del", probe)


def _wait_running(ns: str, dev: str, timeout_s: float = 10.0) -> None:
    cmd = ["ip", "netns", "exec", ns, sys.executable, "-c", RUNNING_CHECK, dev, str(timeout_s)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s + 20)
    state = _ip("-n", ns, "-br", "link", "show", dev).stdout.strip()
    assert r.returncode == 0, f"{ns}/{dev} not running after {timeout_s} s: {state} {r.stderr}"


@pytest.fixture
def link(tmp_path: Path):
    """Two namespaces joined by a veth pair, both ends running, and a Fast DDS profile file
    for each; the namespaces (and with them the veth) are deleted whatever happens."""
    _namespaces_or_skip()
    try:
        for ns in NS:
            assert _ip("netns", "add", ns).returncode == 0
            _ip("-n", ns, "link", "set", "lo", "up")
        r = _ip("link", "add", VETH[0], "netns", NS[0], "type", "veth", "peer", "name",
                VETH[1], "netns", NS[1])  # fmt: skip
        assert r.returncode == 0, r.stderr
        for ns, dev, addr in zip(NS, VETH, ADDR, strict=True):
            assert _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev).returncode == 0
            assert _ip("-n", ns, "link", "set", dev, "up").returncode == 0
        for ns, dev in zip(NS, VETH, strict=True):
            out = _ip("-n", ns, "-br", "link").stdout.splitlines()
            links = [ln.split()[0].split("@")[0] for ln in out]
            assert links == ["lo", dev], out  # nothing else: DDS has no way out of the pair
            _wait_running(ns, dev)  # before any participant reads the interfaces
        profiles = []
        for k in range(2):
            p = tmp_path / f"fastdds_{k}.xml"
            p.write_text(PROFILE.format(own=ADDR[k], peer=ADDR[1 - k]))
            profiles.append(p)
        yield profiles
    finally:
        for ns in NS:
            _ip("netns", "del", ns)  # removes the veth pair with it
    # Nothing of it is left in the machine's own namespace.
    assert _ip("link", "show", VETH[0]).returncode != 0
    assert not any(ns in _ip("netns", "list").stdout for ns in NS)


def _start(name: str, ns: str, profile: Path, module: str, params: dict, log: Path):
    base = dict(os.environ)
    base.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",  # the profile decides: the veth only
        FASTDDS_DEFAULT_PROFILES_FILE=str(profile),
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
    )
    base.pop("ROS_STATIC_PEERS", None)
    with log.open("w") as out:
        popen = subprocess.Popen(
            ["ip", "netns", "exec", ns, *node_command(module, params)],
            env=ros_env(TEST_DOMAIN_ID, base),
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    return NodeProcess(name, popen, log)


def _sockets(ns: str) -> str:
    """UDP sockets in ``ns``: a deaf participant has none bound to its veth address."""
    return subprocess.run(["ip", "netns", "exec", ns, "ss", "-uanp"], capture_output=True,
                          text=True, timeout=20).stdout  # fmt: skip


def _log_wall_s(log: Path, needle: str, after_s: float) -> float | None:
    """Wall time (s since the epoch) of the first log line holding ``needle`` stamped after
    ``after_s`` (rcutils stamps lines with the system clock)."""
    for line in log.read_text().splitlines():
        m = re.match(r"\[\w+\] \[(\d+\.\d+)\]", line)
        if m and needle in line and float(m.group(1)) > after_s:
            return float(m.group(1))
    return None


def test_link_cut_mid_flight_guidance_holds_sim_zeroes_thrust_flight_resumes(
    link, tmp_path: Path
) -> None:
    bag = tmp_path / "flight"
    logs = {n: tmp_path / f"{n}.log" for n in ("sim", "recorder", "guidance")}
    procs: dict[str, NodeProcess] = {}

    def tails() -> str:
        return "\n".join(
            [p.log_tail() for p in procs.values()]
            + [f"--- sockets in {ns}\n{_sockets(ns)}" for ns in NS]
        )

    try:
        procs["recorder"] = _start("recorder", NS[0], link[0], "msgs_py.recorder_node",
                                   {"bag": str(bag), "scenario": str(SCENARIO)},
                                   logs["recorder"])  # fmt: skip
        procs["guidance"] = _start(
            "guidance", NS[1], link[1], "formation_guidance.guidance_node",
            # The sim and the recorder read the first command (volatile): wait for both.
            {"scenario": str(SCENARIO), "stale_after_wall_s": STALE_WALL_S,
             "min_cmd_subscribers": 2},
            logs["guidance"],
        )  # fmt: skip
        procs["sim"] = _start(
            "sim", NS[0], link[0], "formation_sim.sim_node",
            {"scenario": str(SCENARIO), "step_s": STEP_S, "real_time_factor": RATE,
             "t_end_s": T_END_S, "hold_until_command": True, "hold_timeout_s": 40.0,
             "cmd_timeout_s": CMD_TIMEOUT_S},
            logs["sim"],
        )  # fmt: skip
        # Flying once the sim's log says it runs (guidance's first command crossed the link).
        wait_for(lambda: "running" in logs["sim"].read_text(), 45, message=tails)
        time.sleep(1.0)  # ~300 s of sim time under control
        assert _ip("-n", NS[1], "link", "set", VETH[1], "down").returncode == 0
        t_cut = time.time()  # the link is down from here at the latest
        stale_at = wait_for(
            lambda: _log_wall_s(logs["guidance"], "stale:", t_cut), 20, message=tails
        )
        time.sleep(max(0.0, LINK_DOWN_S - (time.time() - t_cut)))
        t_up = time.time()  # and down until here at least
        assert _ip("-n", NS[1], "link", "set", VETH[1], "up").returncode == 0
        assert procs["sim"].wait(60) == 0, tails()
    finally:
        for name in ("sim", "guidance", "recorder"):
            if name in procs:
                procs[name].stop(20)

    # -- what the bag recorded (the recorder sits beside the sim: it saw the whole flight) --
    def statuses(name: str) -> list[tuple[float, dict]]:
        return [(m.log_time_ns * 1e-9, s) for m in read_messages(bag, [topics.DIAGNOSTICS])
                for s in convert.status_from_diagnostics(m.message)
                if s["name"] == name]  # fmt: skip

    clocks = [(m.log_time_ns * 1e-9, convert.seconds_from_clock(m.message))
              for m in read_messages(bag, [topics.CLOCK])]  # fmt: skip
    # Commands as (received, published, stamp, sim time when received), wall s and sim s; one
    # older than the command timeout then is refused by the sim.
    cmds = []
    for m in read_messages(bag, [topics.accel_cmd_topic("deputy1")]):
        got = m.log_time_ns * 1e-9
        now = max((t for w, t in clocks if w <= got), default=0.0)
        stamp = convert.vector_from_accel_cmd(m.message)[0]
        cmds.append((got, m.publish_time_ns * 1e-9, stamp, now))
    assert cmds, tails()
    late = [c for c in cmds if c[3] - c[2] > CMD_TIMEOUT_S]
    on_time = [c for c in cmds if c[3] - c[2] <= CMD_TIMEOUT_S]
    after_cut = [c for c in cmds if c[1] >= t_cut]  # published once the link was down
    # The gap the bag shows: the longest pause between commands the sim took, around the cut.
    gap = max((b[0] - a[0], a, b) for a, b in itertools.pairwise(on_time)
              if a[0] <= t_up and b[0] >= t_cut)  # fmt: skip
    state_stamps = {convert.state_from_odometry(m.message).t_s
                    for m in read_messages(bag, [topics.state_topic("deputy1")])}  # fmt: skip
    commanded = {c[2] for c in cmds}
    # States from the first command on (but the last: the sim ends there) with no command in
    # the bag. Inside the gap: commands dropped from guidance's KEEP_LAST history before the
    # link could deliver them (newer ones replace them). Elsewhere: a step guidance skipped
    # (one spacecraft's state came after the next step's), which the link plays no part in.
    lost = [t for t in state_stamps if min(commanded) <= t < T_END_S and t not in commanded]
    lost_in_gap = sum(gap[1][2] < t < gap[2][2] for t in lost)
    sim_status = statuses("formation_sim")
    refusals = [s["message"] for _, s in statuses("formation_sim/input")]
    guidance = [s for _, s in statuses("formation_guidance/deputy1")]
    # What guidance refused of the backlog (older than its stale limit against its newest
    # input), by topic, from its last input report.
    g_input = [s["values"] for _, s in statuses("formation_guidance/deputy1/input")]
    g_refused = {k.removeprefix("refused."): int(v) for k, v in (g_input or [{}])[-1].items()
                 if k.startswith("refused.")}  # fmt: skip
    figures = {
        "link_down_s": round(t_up - t_cut, 3),
        "hold_detected_after_s": round(stale_at - t_cut, 3),
        "bag_gap_wall_s": round(gap[0], 3),
        "bag_gap_sim_s": [gap[1][3], gap[2][3]],
        "commands": len(cmds),
        "commands_published_during_cut": sum(c[1] <= t_up for c in after_cut),
        "resumed_after_link_up_s": round(gap[2][0] - t_up, 3),
        "commands_late": len(late),
        "late_stamps_sim_s": [min(c[2] for c in late), max(c[2] for c in late)] if late else [],
        "states_unanswered_in_gap": lost_in_gap,
        "states_unanswered_elsewhere": len(lost) - lost_in_gap,
        "guidance_refused": g_refused,
        "sim_refused": int(sim_status[-1][1]["values"]["refused_messages"]),
        "sim_stale_commands": int(sim_status[-1][1]["values"]["deputy1.stale_commands"]),
    }
    print(f"netns figures: {json.dumps(figures)}")

    # Guidance detected the silence and held (STALE), and said so on /diagnostics too.
    stale = [k for k, s in enumerate(guidance) if "wall time" in s["message"]]
    assert stale and guidance[stale[0]]["message"].startswith("holding zero thrust"), guidance
    # The sim's command timeout zeroed thrust during the cut.
    assert figures["sim_stale_commands"] >= 1, figures
    # The bag records the gap: nothing guidance published after the cut crossed before the
    # link was back, and the commands answering the states of the cut came too late: the sim
    # refused them.
    assert all(c[0] >= t_up for c in after_cut), (after_cut, figures)
    assert late and any("stale after" in r for r in refusals), (figures, refusals)
    # Resumed (continuous mode): guidance controls again and its fresh commands are accepted
    # to the end of the flight.
    assert any(s["level"] == 0 for s in guidance[stale[0] :]), guidance[stale[0] :]
    assert max(c[2] for c in on_time) >= T_END_S - 2 * STEP_S, figures
