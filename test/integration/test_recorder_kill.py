"""A recorder SIGKILLed during a flight (issue 16 item 4): the sim flies on, the killed bag
is refused as it is, ``recover_bag`` makes a valid bag of it which the independent readers
(mcap_ros2 and rosbags through ``bag check``, and rosbags' AnyReader here) accept, holding
every sim step from the start up to the kill without a gap."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
from common import init_test_context, start_test_node, stop_process, wait_for
from rosbags.highlevel import AnyReader

from msgs_py import bag_check, bag_tools, convert, qos, topics
from msgs_py.bag import read_messages

pytestmark = pytest.mark.ros

STEP_S = 10.0


def test_sigkilled_recorder_mid_flight_is_recovered(tmp_path: Path) -> None:
    import rclpy

    context = init_test_context()
    node = rclpy.create_node("kill_test", context=context)
    clock: list[float] = []
    spec = {s.name: s for s in topics.topic_table("chief", ["deputy1"])}[topics.CLOCK]
    node.create_subscription(
        spec.msg_class,
        spec.name,
        lambda m: clock.append(convert.seconds_from_clock(m)),
        qos.rclpy_qos(spec.qos),
    )
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    bag = tmp_path / "flight"
    sim = recorder = None
    try:
        recorder = start_test_node(
            "recorder",
            "msgs_py.recorder_node",
            {"bag": str(bag), "scenario": "canx45_ato1000_ato500"},
            log_dir=tmp_path,
        )
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": "canx45_ato1000_ato500",
                "step_s": STEP_S,
                "real_time_factor": 200.0,
                "min_subscribers": 1,  # the recorder (of the chief state)
                "hold_timeout_s": 60.0,
            },
            log_dir=tmp_path,
        )

        def flying(t_s: float) -> bool:
            executor.spin_once(timeout_sec=0.05)
            return bool(clock) and clock[-1] >= t_s

        wait_for(lambda: flying(600.0), 60, message=lambda: sim.log_tail())
        time.sleep(1.5)  # past one chunk period of the recorder: something is on disk
        recorder.popen.send_signal(signal.SIGKILL)
        assert recorder.popen.wait(15) == -signal.SIGKILL
        assert sim.poll() is None, sim.log_tail()  # the flight goes on without its recorder
    finally:
        stop_process(sim)
        stop_process(recorder)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert not (bag / "metadata.yaml").exists()
    assert not bag_check.check_bag(bag).ok
    out = tmp_path / "recovered"
    rec = bag_tools.recover_bag(bag, out)
    assert rec.messages > 0, rec.describe()
    report = bag_check.check_bag(out)
    assert report.ok and report.messages == rec.messages, report.problems
    times = [
        convert.seconds_from_clock(m.message)
        for m in read_messages(out, topics=[topics.CLOCK])
        if m.topic == topics.CLOCK
    ]
    steps = sorted({round(t / STEP_S) for t in times})
    assert steps[-1] * STEP_S >= 600.0  # up to the kill at least
    assert steps == list(range(steps[0], steps[-1] + 1))  # no step missing on the way
    with AnyReader([out]) as reader:  # rosbags, independent
        assert sum(1 for _ in reader.messages()) == rec.messages
