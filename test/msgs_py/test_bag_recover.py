"""Recorder crash safety (issue 16 item 4): a BagWriter killed with SIGKILL loses at most the
chunk it was filling; ``formation bag recover`` writes a valid bag (summary, footer,
metadata.yaml) of the rest, which the independent readers (mcap_ros2 and rosbags, via
``bag check``) accept and ``bag check`` says how much was recovered."""

from __future__ import annotations

import math
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from msgs_py import bag_check, bag_tools
from msgs_py.bag import bag_summary

REPO = Path(__file__).resolve().parents[2]
CHUNK = 4096
N = 3000

WRITER = textwrap.dedent(
    f"""
    import sys, time
    from rclpy.serialization import serialize_message
    from msgs_py import convert
    from msgs_py.bag import BagWriter
    w = BagWriter(sys.argv[1], compression="none", chunk_size={CHUNK})
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for k in range({N}):
        w.write("/clock", serialize_message(convert.clock_from_seconds(10.0 * k)), 10**9 + k)
    print("written", flush=True)
    time.sleep(60)
    """
)


@pytest.fixture(scope="module")
def killed(tmp_path_factory) -> tuple[Path, int]:
    """A bag whose writer was SIGKILLed after N messages; (bag, size of one message). Made
    once for the tests below, which only read it (each writes its recovery elsewhere)."""
    bag = tmp_path_factory.mktemp("killed") / "killed"
    p = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(bag)], stdout=subprocess.PIPE, text=True, cwd=REPO
    )
    try:
        assert p.stdout.readline().strip() == "written"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(30)
    from rclpy.serialization import serialize_message

    from msgs_py import convert

    return bag, len(serialize_message(convert.clock_from_seconds(1.0)))


def test_sigkilled_writer_loses_at_most_one_chunk_and_recovers(killed, tmp_path: Path) -> None:
    bag, size = killed
    assert not (bag / "metadata.yaml").exists()
    assert not bag_check.check_bag(bag).ok  # no footer, no summary: refused as it is
    out = tmp_path / "recovered"
    rec = bag_tools.recover_bag(bag, out)
    per_chunk = math.ceil(CHUNK / (31 + size)) + 1  # a message record: 31 bytes + data
    assert 0 < N - rec.messages <= per_chunk, (rec.describe(), per_chunk)
    assert rec.stopped.endswith("EndOfFile") and rec.readable_bytes <= rec.total_bytes
    report = bag_check.check_bag(out)
    assert report.ok, report.problems
    assert report.messages == rec.messages
    assert bag_summary(out).counts == {"/clock": rec.messages}
    # Independent reader: the recovered file's own summary and every message, in order.
    with (out / "recovered_0.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary().statistics.message_count == rec.messages
        t = [m.clock.sec for _, _, _, m in reader.iter_decoded_messages()]
    assert t == [10 * k for k in range(rec.messages)]
    assert "recovered from" in bag_tools.recovery_note(out)


def test_cli_recover_and_check_say_how_much_was_recovered(killed, tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    shutil.copytree(killed[0], bag)  # `bag recover` writes beside its input: a copy of our own

    def formation(*args: str) -> subprocess.Popen:
        return subprocess.Popen(
            [sys.executable, "-m", "formation_guidance.cli", "bag", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
        )

    def done(p: subprocess.Popen) -> subprocess.CompletedProcess:
        out, err = p.communicate(timeout=60)
        return subprocess.CompletedProcess(p.args, p.returncode, out, err)

    # Two at a time where neither needs the other's output.
    info, recover = formation("info", str(bag)), formation("recover", str(bag))
    assert done(info).returncode == 2
    p = done(recover)
    assert p.returncode == 0, p.stderr
    assert "recovered" in p.stdout and "bytes lost" in p.stdout
    out = tmp_path / "killed_recovered"
    check, info = formation("check", str(out)), formation("info", str(out))
    p = done(check)
    assert p.returncode == 0, p.stderr
    assert "recovered from" in p.stdout and "bytes lost" in p.stdout
    assert done(info).returncode == 0


def test_whole_bag_recovers_every_message(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message

    from msgs_py import convert
    from msgs_py.bag import BagWriter

    with BagWriter(tmp_path / "whole", chunk_size=CHUNK) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(500):
            w.write("/clock", serialize_message(convert.clock_from_seconds(k)), 10**9 + k)
    rec = bag_tools.recover_bag(tmp_path / "whole", tmp_path / "copy")
    assert rec.messages == 500 and rec.stopped == "" and rec.readable_bytes == rec.total_bytes


def test_chunk_period_finishes_chunks_by_wall_time(tmp_path: Path, monkeypatch) -> None:
    from rclpy.serialization import serialize_message

    import msgs_py.bag as bag_mod
    from msgs_py import convert

    now = [0.0]
    monkeypatch.setattr(bag_mod.time, "monotonic", lambda: now[0])
    w = bag_mod.BagWriter(tmp_path / "b", chunk_period_s=1.0)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    size0 = (tmp_path / "b" / "b_0.mcap").stat().st_size
    w.write("/clock", serialize_message(convert.clock_from_seconds(0.0)), 10**9)
    assert (tmp_path / "b" / "b_0.mcap").stat().st_size == size0  # still in the chunk
    now[0] = 1.5
    w.write("/clock", serialize_message(convert.clock_from_seconds(1.0)), 10**9 + 1)
    assert (tmp_path / "b" / "b_0.mcap").stat().st_size > size0  # on disk: survives a kill
    w.close()
