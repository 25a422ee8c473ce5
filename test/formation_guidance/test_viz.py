"""Visualization: the core (history, burn arrows, target orbits), the Path/MarkerArray
conversions (round trips) and the shipped Foxglove layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.propagator import Burn
from formation_guidance.scenario import load_scenario
from formation_guidance.viz import BurnArrow, TrajectoryHistory, burn_arrow, target_orbits
from msgs_py import topics
from msgs_py.viz_msgs import (
    ARROW_M_PER_MPS,
    FormationScene,
    marker_array_from_scene,
    path_from_positions,
    positions_from_path,
    scene_from_marker_array,
)

REPO = Path(__file__).resolve().parents[2]
CHIEF = np.array([7.0e6, 1.0e5, -2.0e5, 10.0, 7.4e3, 1.1e3])


def test_history_keeps_every_sample_when_every_is_zero() -> None:
    h = TrajectoryHistory()
    for k in range(5):
        assert h.add(10.0 * k, np.array([k, 0.0, 0.0]))
    assert h.times_s == [0.0, 10.0, 20.0, 30.0, 40.0]
    assert not h.add(40.0, np.zeros(3))  # not newer


def test_history_decimates_but_keeps_the_tip_and_caps_length() -> None:
    h = TrajectoryHistory(every_s=30.0, max_points=4)
    for k in range(13):  # t = 0, 10, ..., 120
        h.add(10.0 * k, np.array([k, 0.0, 0.0]))
    assert h.times_s[-1] == 120.0  # newest always present
    assert len(h.times_s) <= 4
    gaps = np.diff(h.times_s[:-1])
    assert np.all(gaps >= 30.0)


def test_burn_arrow_direction_is_lvlh_at_start() -> None:
    dcm = dcm_lvlh_eci(CHIEF[:3], CHIEF[3:])
    along_track_eci = dcm.T @ np.array([0.0, 1.0, 0.0])
    burn = Burn(1, 5.0, 50.0, 8e-4 * along_track_eci)
    arrow = burn_arrow("d", burn, CHIEF, np.array([0, 1000.0, 0]))
    np.testing.assert_allclose(arrow.direction_lvlh, [0.0, 1.0, 0.0], atol=1e-12)
    assert arrow.dv_mps == pytest.approx(0.04)


def test_target_orbit_of_ato_is_its_point() -> None:
    sc = load_scenario("canx45_ato1000_ato500")
    orbit = target_orbits(sc)["deputy1"]
    assert orbit.shape == (200, 6)
    np.testing.assert_allclose(orbit[:, :3], np.tile([0.0, 500.0, 0.0], (200, 1)))


def test_path_round_trip() -> None:
    times = [0.0, 10.0, 20.5]
    pos = [np.array([1.0, 2.0, 3.0]), np.array([-4.0, 5.5, 0.0]), np.array([0.0, 0.0, 1e3])]
    msg = path_from_positions(20.5, "chief_lvlh", times, pos)
    assert msg.header.frame_id == "chief_lvlh" and len(msg.poses) == 3
    t_back, pos_back = positions_from_path(msg)
    assert t_back == times
    np.testing.assert_array_equal(pos_back, np.array(pos))


def test_path_with_a_cache_builds_only_new_poses_and_equals_the_uncached_path() -> None:
    h = TrajectoryHistory(every_s=20.0, max_points=4)
    cache: dict = {}
    built = []
    for k in range(8):  # t = 0 .. 70: the tip is replaced, the oldest dropped beyond 4
        h.add(10.0 * k, np.array([k, 2.0 * k, -1.0]))
        built.append(path_from_positions(10.0 * k, "chief_lvlh", h.times_s, h.positions_m, cache))
        plain = path_from_positions(10.0 * k, "chief_lvlh", h.times_s, h.positions_m)
        assert built[-1] == plain  # rclpy messages compare by value
        assert sorted(cache) == h.times_s  # the cache holds exactly the path's samples
    # The last path reuses the pose object of every sample it shares with the one before.
    before = {p.header.stamp.sec: p for p in built[-2].poses}
    shared = [p for p in built[-1].poses if p.header.stamp.sec in before]
    assert len(shared) >= 2
    assert all(p is before[p.header.stamp.sec] for p in shared)


def test_marker_array_round_trip() -> None:
    direction = np.array([0.6, 0.8, 0.0])
    scene = FormationScene(
        t_s=123.0,
        frame_id="chief_lvlh",
        chief="chief",
        deputies={"deputy1": np.array([1.0, 900.0, -2.0]), "deputy2": np.array([0.0, -5.0, 3.0])},
        target_orbits={"deputy1": np.array([[0.0, 500.0, 0.0], [1.0, 501.0, 0.0]])},
        burns=(BurnArrow("deputy1", np.array([0.0, 1000.0, 0.0]), direction, 0.0437),),
    )
    msg = marker_array_from_scene(scene)
    assert {m.ns for m in msg.markers} == {"chief", "deputy", "target_orbit", "burn", "label"}
    assert all(m.header.frame_id == "chief_lvlh" for m in msg.markers)
    ids = [(m.ns, m.id) for m in msg.markers]
    assert len(ids) == len(set(ids))  # unique (ns, id): viewers replace markers by that key
    arrow = next(m for m in msg.markers if m.ns == "burn")
    tip = np.array([arrow.points[1].x, arrow.points[1].y, arrow.points[1].z])
    np.testing.assert_allclose(tip, [0.0, 1000.0, 0.0] + direction * 0.0437 * ARROW_M_PER_MPS)
    back = scene_from_marker_array(msg)
    assert (back.t_s, back.frame_id, back.chief) == (123.0, "chief_lvlh", "chief")
    assert back.deputies.keys() == scene.deputies.keys()
    for name, r in scene.deputies.items():
        np.testing.assert_array_equal(back.deputies[name], r)
    np.testing.assert_array_equal(back.target_orbits["deputy1"], scene.target_orbits["deputy1"])
    (burn,) = back.burns
    assert burn.deputy == "deputy1"
    np.testing.assert_allclose(burn.direction_lvlh, direction, atol=1e-12)
    assert burn.dv_mps == pytest.approx(0.0437, rel=1e-12)


def test_foxglove_layout_opens_the_viz_topics() -> None:
    layout = json.loads((REPO / "docs" / "foxglove_layout.json").read_text())
    table = {s.name for s in topics.topic_table("chief", ["deputy1", "deputy2", "deputy3"])}
    panel_ids = set(layout["configById"])

    def leaves(node: object) -> set[str]:
        if isinstance(node, str):
            return {node}
        assert isinstance(node, dict)
        return leaves(node["first"]) | leaves(node["second"])

    assert leaves(layout["layout"]) == panel_ids  # every panel placed, none dangling
    three_d = layout["configById"]["3D!formation"]
    assert three_d["followTf"] == topics.lvlh_frame("chief")
    shown = set(three_d["topics"])
    assert topics.FORMATION_MARKERS in shown and topics.relative_path_topic("deputy1") in shown
    assert shown <= table
    for panel in layout["configById"].values():
        for path in panel.get("paths", []):
            topic = "/" + path["value"].split("/", 1)[1].split(".", 1)[0]
            assert topic in table, topic
        if "topicPath" in panel:
            assert panel["topicPath"] in table


def test_topic_index_finds_each_row_by_role_and_spacecraft_and_by_name() -> None:
    rows = topics.topic_table("chief", ["deputy1", "deputy2"])
    index = topics.TopicIndex(rows)
    for row in rows:
        assert index.get(row.role, row.spacecraft) is row
        assert index.named(row.name) is row
    assert index.get(topics.Role.ACCEL_CMD, "deputy2").name == topics.accel_cmd_topic("deputy2")
    assert index.get(topics.Role.STATE, "chief").name == topics.state_topic("chief")
    assert index.get(topics.Role.CLOCK).spacecraft is None
    assert [r.spacecraft for r in index.with_role(topics.Role.STATE)] == [
        "chief",
        "deputy1",
        "deputy2",
    ]
    assert index.named("/nobody/state") is None
