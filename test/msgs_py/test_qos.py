"""QoS of the topic table: what publishers offer, what subscriptions request, and that the
fault-detection QoS (deadline, liveliness) stays compatible with every publisher by default
(player, ros2 CLI) and with the sim's and guidance's offers when requested."""

from __future__ import annotations

import pytest

from msgs_py import qos, topics

pytestmark = pytest.mark.ros  # needs rclpy's QoS classes

TABLE = topics.topic_table("chief", ["deputy1"])


def _compatible(offered, requested) -> bool:
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    return qos_check_compatible(offered, requested)[0] != QoSCompatibility.ERROR


def test_default_subscriptions_match_any_publisher() -> None:
    from rclpy.qos import QoSProfile

    for row in TABLE:
        requested = qos.requested_qos(row.qos)
        assert _compatible(qos.rclpy_qos(row.qos), requested), row.name
        # A publisher with default deadline/lease (ros2 topic pub, the player) still matches.
        plain = QoSProfile(
            depth=10, reliability=requested.reliability, durability=requested.durability
        )
        assert _compatible(plain, requested), row.name


def test_fault_detection_requests_match_the_offers_and_nothing_shorter() -> None:
    from rclpy.qos import QoSProfile

    for role in (topics.Role.STATE, topics.Role.ACCEL_CMD):
        row = next(r for r in TABLE if r.role == role)
        offered = qos.rclpy_qos(row.qos)
        want = qos.requested_qos(row.qos, topics.OFFERED_DEADLINE_S, topics.OFFERED_LEASE_S)
        assert _compatible(offered, want)
        assert _compatible(offered, qos.requested_qos(row.qos, 5.0, 5.0))
        # What validation refuses: a request shorter than the offer matches nothing ...
        short = qos.requested_qos(row.qos, 0.5 * topics.OFFERED_DEADLINE_S)
        assert not _compatible(offered, short)
        # ... and an infinite offer (a plain publisher) cannot serve a finite request.
        assert not _compatible(QoSProfile(depth=10), want)


def test_profile_dicts_carry_the_offered_deadline_and_lease() -> None:
    row = next(r for r in TABLE if r.role == topics.Role.STATE)
    d = qos.qos_profile_dict(row.qos)
    assert d["deadline"] == {"sec": 0, "nsec": 500_000_000}
    assert d["liveliness_lease_duration"] == {"sec": 1, "nsec": 0}
    assert d["liveliness"] == "automatic"
    clock = next(r for r in TABLE if r.role == topics.Role.CLOCK)
    assert qos.qos_profile_dict(clock.qos)["deadline"] == qos.INFINITE_DURATION
    # The player's adapted profile from such a recording offers no deadline of its own, so
    # every subscriber (requesting infinite by default) matches it.
    played = qos.adapted_qos([d])
    assert _compatible(played, qos.requested_qos(row.qos))


def test_the_recorder_still_records_the_monitored_topics() -> None:
    """formation-recorder subscribes with the adapted table QoS (keep all): it must match
    the sim's and guidance's offers with their deadline and lease."""
    for role in (topics.Role.STATE, topics.Role.ACCEL_CMD):
        row = next(r for r in TABLE if r.role == role)
        recorder = qos.adapted_qos([qos.qos_profile_dict(row.qos)], keep_all=True)
        assert _compatible(qos.rclpy_qos(row.qos), recorder), row.name
