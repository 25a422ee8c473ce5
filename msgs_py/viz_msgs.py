"""Conversions for the visualization topics (msgs_py.topics): nav_msgs/Path and
visualization_msgs/MarkerArray in the chief's LVLH frame, one function per direction.

Marker conventions (namespaces, so a viewer can toggle them): ``chief`` (sphere at the
origin), ``deputy`` (a sphere per deputy, id = index in ``deputies``), ``target_orbit``
(line strip per deputy), ``burn`` (arrow per burn from the deputy's position along the thrust
direction, length ``ARROW_M_PER_MPS`` m per m/s of delta-v), ``label`` (text per spacecraft).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from geometry_msgs.msg import Point, PoseStamped, Vector3
from nav_msgs.msg import Path
from numpy.typing import NDArray
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from formation_guidance.viz import BurnArrow
from msgs_py.convert import seconds_from_time, time_from_seconds

ARROW_M_PER_MPS = 2000.0  # a 0.05 m/s burn draws as a 100 m arrow at formation scale
SPACECRAFT_DIAMETER_M = 20.0  # drawn size, not physical size: visible at km scale
LINE_WIDTH_M = 4.0
CHIEF_COLOR = (0.9, 0.9, 0.9, 1.0)
DEPUTY_COLORS = ((0.12, 0.47, 0.71, 1.0), (1.0, 0.5, 0.05, 1.0), (0.17, 0.63, 0.17, 1.0))
TARGET_COLOR = (0.6, 0.6, 0.6, 0.8)
BURN_COLOR = (0.84, 0.15, 0.16, 1.0)


def path_from_positions(
    t_s: float,
    frame_id: str,
    times_s: list[float],
    positions_m: list[NDArray],
    cache: dict[float, PoseStamped] | None = None,
) -> Path:
    """A Path stamped ``t_s`` in ``frame_id``; one pose per sample (orientation identity).

    ``cache`` (sample time -> pose, for samples whose position never changes, as in
    ``viz.TrajectoryHistory``) keeps the poses between calls: a growing path then builds
    only its new poses (the viz node republishes paths of thousands of samples)."""
    msg = Path()
    msg.header.stamp = time_from_seconds(t_s)
    msg.header.frame_id = frame_id
    poses = []
    for t, r in zip(times_s, positions_m, strict=True):
        pose = cache.get(t) if cache is not None else None
        if pose is None:
            pose = PoseStamped()
            pose.header.stamp = time_from_seconds(t)
            pose.header.frame_id = frame_id
            pose.pose.position = Point(x=float(r[0]), y=float(r[1]), z=float(r[2]))
            pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    if cache is not None:  # exactly this path's samples: dropped ones leave the cache
        cache.clear()
        cache.update(zip(times_s, poses, strict=True))
    return msg


def positions_from_path(msg: Path) -> tuple[list[float], NDArray]:
    """(times s, (N, 3) positions m) of a Path."""
    times = [seconds_from_time(p.header.stamp) for p in msg.poses]
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses])
    return times, pos.reshape(-1, 3)


@dataclass(frozen=True)
class FormationScene:
    """What ``/formation/markers`` shows, LVLH of the chief (m)."""

    t_s: float
    frame_id: str
    chief: str
    deputies: dict[str, NDArray]  # name -> current relative position
    target_orbits: dict[str, NDArray] = field(default_factory=dict)  # name -> (N, 3)
    burns: tuple[BurnArrow, ...] = ()


def _color(rgba: tuple[float, float, float, float]) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _point(r: NDArray) -> Point:
    return Point(x=float(r[0]), y=float(r[1]), z=float(r[2]))


def _marker(scene: FormationScene, ns: str, ident: int, kind: int) -> Marker:
    m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
    m.header.stamp = time_from_seconds(scene.t_s)
    m.header.frame_id = scene.frame_id
    m.pose.orientation.w = 1.0
    return m


def marker_array_from_scene(scene: FormationScene) -> MarkerArray:
    """MarkerArray of a scene (conventions in the module docstring)."""
    out = MarkerArray()
    d = SPACECRAFT_DIAMETER_M
    chief = _marker(scene, "chief", 0, Marker.SPHERE)
    chief.scale = Vector3(x=d, y=d, z=d)
    chief.color = _color(CHIEF_COLOR)
    chief.text = scene.chief
    out.markers.append(chief)
    names = list(scene.deputies)
    for k, name in enumerate(names):
        color = DEPUTY_COLORS[k % len(DEPUTY_COLORS)]
        dep = _marker(scene, "deputy", k, Marker.SPHERE)
        dep.pose.position = _point(scene.deputies[name])
        dep.scale = Vector3(x=d, y=d, z=d)
        dep.color = _color(color)
        dep.text = name
        out.markers.append(dep)
        if name in scene.target_orbits:
            line = _marker(scene, "target_orbit", k, Marker.LINE_STRIP)
            line.scale.x = LINE_WIDTH_M
            line.color = _color(TARGET_COLOR)
            line.points = [_point(r) for r in scene.target_orbits[name]]
            line.text = name
            out.markers.append(line)
    for j, burn in enumerate(scene.burns):
        arrow = _marker(scene, "burn", j, Marker.ARROW)
        tip = burn.r_lvlh_m + burn.direction_lvlh * burn.dv_mps * ARROW_M_PER_MPS
        arrow.points = [_point(burn.r_lvlh_m), _point(tip)]
        arrow.scale = Vector3(x=LINE_WIDTH_M, y=2 * LINE_WIDTH_M, z=2 * LINE_WIDTH_M)
        arrow.color = _color(BURN_COLOR)
        arrow.text = f"{burn.deputy} {burn.dv_mps:.4f} m/s"
        out.markers.append(arrow)
    for k, (name, r) in enumerate([(scene.chief, np.zeros(3)), *scene.deputies.items()]):
        label = _marker(scene, "label", k, Marker.TEXT_VIEW_FACING)
        label.pose.position = _point(np.asarray(r) + np.array([0.0, 0.0, 2 * d]))
        label.scale.z = 2 * d
        label.color = _color(CHIEF_COLOR)
        label.text = name
        out.markers.append(label)
    return out


def _arr(p: Point) -> NDArray:
    return np.array([p.x, p.y, p.z])


def scene_from_marker_array(msg: MarkerArray) -> FormationScene:
    """The scene a MarkerArray of ``marker_array_from_scene`` shows (inverse, to float
    precision; burn dv and direction are recovered from the arrow's length)."""
    t_s, frame, chief = 0.0, "", ""
    deputies: dict[str, NDArray] = {}
    targets: dict[str, NDArray] = {}
    burns: list[BurnArrow] = []
    for m in msg.markers:
        t_s, frame = seconds_from_time(m.header.stamp), m.header.frame_id
        if m.ns == "chief":
            chief = m.text
        elif m.ns == "deputy":
            p = m.pose.position
            deputies[m.text] = np.array([p.x, p.y, p.z])
        elif m.ns == "target_orbit":
            targets[m.text] = np.array([_arr(p) for p in m.points])
        elif m.ns == "burn":
            start, tip = _arr(m.points[0]), _arr(m.points[1])
            length = float(np.linalg.norm(tip - start))
            direction = (tip - start) / length if length > 0 else np.zeros(3)
            burns.append(
                BurnArrow(m.text.split(" ")[0], start, direction, length / ARROW_M_PER_MPS)
            )
    return FormationScene(t_s, frame, chief, deputies, targets, tuple(burns))
