"""Issue 16 figures that are not timings: every bad message the DDS tests send, fed to the
boundary decoders here (each must be refused, with its reason), and what a SIGKILLed bag
writer loses (messages written, recovered by ``recover_bag``, lost).

Run: ``PYTHONPATH=. .venv/bin/python reports/reliability_report.py``.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

from formation_guidance.errors import MessageError
from formation_guidance.propagator import Burn
from msgs_py import bag_check, bag_tools, convert

REPO = Path(__file__).resolve().parents[1]
A = 0.0008475


def _cmd(t, a, frame="eci"):
    m = convert.accel_cmd_from_vector(max(t, 0.0), np.zeros(3), frame)
    m.vector.x, m.vector.y, m.vector.z = (float(c) for c in a)
    if t < 0:
        m.header.stamp.sec = int(t)
    return m


def _sched(change):
    m = convert.schedule_from_burns("deputy1", 100.0, [Burn(1, 101.0, 5.0, (A, 0, 0))])
    first, last = m.points
    if change == "nan":
        first.accelerations[0].linear.x = math.nan
    elif change == "empty":
        last.accelerations = []
    elif change == "unsorted":
        m.points = [last, first]
    elif change == "1e9 s":
        last.time_from_start = convert.duration_from_seconds(1e9)
    elif change == "no end":
        last.accelerations[0].linear.y = 1e-4
    return m


def _state(t, frame="eci", x=(7e6, 0, 0, 0, 7.5e3, 0)):
    return convert.odometry_from_state(t, "chief", np.array(x[:3]), np.array(x[3:]), frame)


def bad_messages() -> list[tuple[str, object]]:
    b = convert.Boundary(stale_s=20.0, step_s=10.0, now_s=100.0)  # the sim at t = 100 s
    g = convert.Boundary(stale_s=60.0, now_s=100.0, clock_s=100.0)  # guidance at t = 100 s
    clock = convert.clock_from_seconds(0.0)
    clock.clock.sec = -5
    nan_x = (math.nan, 0, 0, 0, 7.5e3, 0)

    def cmd(t, a, frame="eci"):
        return lambda: convert.checked_accel_cmd(_cmd(t, a, frame), b, "chief")

    def sched(change):
        return lambda: convert.checked_schedule(_sched(change), "deputy1", 6000.0)

    return [
        ("accel_cmd NaN", cmd(100, [math.nan, 0, 0])),
        ("accel_cmd inf", cmd(100, [math.inf, 0, 0])),
        ("accel_cmd frame bogus_frame", cmd(100, [1e-4, 0, 0], "bogus_frame")),
        ("accel_cmd stamped 1e6 s ahead", cmd(1e6, [1e-4, 0, 0])),
        ("accel_cmd stamped -5 s", cmd(-5, [1e-4, 0, 0])),
        ("schedule NaN acceleration", sched("nan")),
        ("schedule point without accelerations", sched("empty")),
        ("schedule points unsorted", sched("unsorted")),
        ("schedule 1e9 s burn", sched("1e9 s")),
        ("schedule without a burn end", sched("no end")),
        ("/clock at -5 s", lambda: convert.checked_clock(clock)),
        ("/clock going back 100 -> 20 s",
         lambda: convert.checked_clock(convert.clock_from_seconds(20.0), g)),
        ("state frame bogus_frame",
         lambda: convert.checked_state(_state(100, "bogus_frame"), g)),
        ("state NaN position", lambda: convert.checked_state(_state(100, x=nan_x), g)),
        ("state 40 s older than the last",
         lambda: convert.checked_state(_state(60), g, latest_s=100.0)),
        ("state stamped 1e6 s", lambda: convert.checked_state(_state(1e6), g)),
    ]  # fmt: skip


WRITER = textwrap.dedent(
    """
    import sys, time
    from rclpy.serialization import serialize_message
    from msgs_py import convert
    from msgs_py.bag import BagWriter
    period = float(sys.argv[4]) or None
    w = BagWriter(sys.argv[1], chunk_size=int(sys.argv[3]), chunk_period_s=period)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    t0 = time.monotonic()
    for k in range(int(sys.argv[2])):
        w.write("/clock", serialize_message(convert.clock_from_seconds(10.0 * k)), 10**9 + k)
        if period:  # at 1 kHz, as a recorder would see a busy flight
            while time.monotonic() < t0 + (k + 1) / 1000.0:
                pass
    print("written", flush=True)
    time.sleep(60)
    """
)


def killed_writer(n: int, chunk: int, period_s: float, tmp: Path) -> None:
    bag = tmp / f"killed_{chunk}_{period_s}"
    args = [str(bag), str(n), str(chunk), str(period_s)]
    p = subprocess.Popen([sys.executable, "-c", WRITER, *args],
                         stdout=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
    assert p.stdout.readline().strip() == "written"
    p.send_signal(signal.SIGKILL)
    p.wait(30)
    out = tmp / f"recovered_{chunk}_{period_s}"
    rec = bag_tools.recover_bag(bag, out)
    ok = bag_check.check_bag(out).ok
    how = f"a chunk at least every {period_s:g} s (the recorder)" if period_s else "when full"
    print(f"  chunk {chunk} B, finished {how}: {n} written, {rec.messages} recovered, "
          f"{n - rec.messages} lost; recovered bag check {'OK' if ok else 'FAILED'}")  # fmt: skip


def main() -> int:
    print("bad messages (issue 16 item 1), each through the boundary decoders:")
    refused = 0
    cases = bad_messages()
    for what, decode in cases:
        try:
            decode()
            print(f"  {what:<40} ACCEPTED")
        except MessageError as exc:
            refused += 1
            print(f"  {what:<40} refused: {exc}")
    print(f"{refused} of {len(cases)} refused")
    print("SIGKILLed bag writer (issue 16 item 4), then formation bag recover:")
    with tempfile.TemporaryDirectory() as tmp:
        killed_writer(20000, 4096, 0.0, Path(tmp))
        killed_writer(3000, 1024 * 1024, 0.0, Path(tmp))
        killed_writer(3000, 1024 * 1024, 1.0, Path(tmp))
    return 0 if refused == len(cases) else 1


if __name__ == "__main__":
    sys.exit(main())
