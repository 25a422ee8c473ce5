"""The one topic table: every topic the package uses, with its type, QoS, frame and units.

``<sc>`` is any spacecraft name (the chief and every deputy), ``<dep>`` a deputy name.
States, relative states and /clock are published once per sim step (``step_s`` sim seconds).

- ``/clock`` (rosgraph_msgs/msg/Clock, sim): sim time, s since the scenario epoch.
- ``/<sc>/state`` (nav_msgs/msg/Odometry, sim): header.frame_id ``eci``, child_frame_id the
  spacecraft name; pose.position = r_eci (m) and twist.twist.linear = v_eci (m/s), both in
  ECI axes (not body axes); orientation identity. This is the navigation state: with the
  scenario's ``navigation`` sigmas it carries seeded Gaussian error, and then the diagonal
  of pose.covariance / twist.covariance holds the position / velocity variances (m^2,
  m^2/s^2; the rotation terms stay 0); without it equals the truth, covariances zero.
  Offered with deadline 0.5 s and AUTOMATIC liveliness lease 1 s (wall): a guidance node
  with ``state_deadline_s``/``state_lease_s`` set requests them and holds (zero thrust,
  status ERROR naming the topic) when the sim goes silent or dies.
- ``/<sc>/state_truth`` (nav_msgs/msg/Odometry, sim): the true state, same layout, always
  published (and recorded) beside ``/<sc>/state``.
- ``/<dep>/relative_state`` (nav_msgs/msg/Odometry, sim): frame ``<chief>_lvlh`` (x radial,
  y along-track, z orbit normal); position (m) and the rate seen in the rotating frame (m/s),
  Sengupta 2003 Eqs 3.3-3.4; computed from the navigation states (``/<sc>/state``).
- ``/<dep>/accel_cmd`` (geometry_msgs/msg/Vector3Stamped, guidance): commanded thrust
  acceleration (m/s^2) in header.frame_id ``eci`` or ``<chief>_lvlh``; the sim holds it
  (zero-order), saturates it at accel_max_mps2 and zeroes it after its timeout. Offered
  with deadline 0.5 s and liveliness lease 1 s (wall), requested by the sim with
  ``cmd_deadline_s``/``cmd_lease_s`` set: a guidance gone silent or dead zeroes the command
  at once (status ERROR naming the deputy).
- ``/<dep>/burn_schedule`` (trajectory_msgs/msg/MultiDOFJointTrajectory, guidance, latched):
  the plan as piecewise-constant ECI thrust acceleration (``msgs_py.convert``), executed by
  the sim at exact sim times; an empty schedule cancels.
- ``/diagnostics`` (diagnostic_msgs/msg/DiagnosticArray, sim and guidance): level, message
  and key/values (progress, dv, mass, predicted and achieved errors; for lyapunov and
  mean_oe_feedback, per command V, its terms and the error states). The sim's status is
  named ``formation_sim``; level ERROR when it stops on a failure (propagation produced a
  non-finite state, a lockstep node did not answer: the message names it, a hold timed out).
  The two-impulse guidance status (name ``formation_guidance/<dep>``) has
  ``stage`` = idle | planning | waiting_for_burn | burning | coasting | complete | failed |
  holding, ``t_s`` (sim s), and once planned ``t0_s``, ``t_final_s``, ``dv_planned_mps``,
  ``predicted_Ex_m``, ``burn``/``n_burns``, ``progress``; when complete the achieved errors
  at t_f from the received states: ``achieved_Ex_m``, ``achieved_Ev_mps``,
  ``pos_err_{x,y,z}_m``, ``vel_err_{x,y,z}_mps`` (chief LVLH), ``constraints_met``.
  A message refused at the boundary (``msgs_py.convert`` checked decoders: non-finite values,
  an unknown frame_id, a stamp more than one step ahead or stale, a malformed schedule, a
  /clock going back) is counted and reported as a WARN status named ``<status name>/input``
  (``formation_sim/input``, ``formation_guidance/<dep>/input``) with the reason and
  ``refused_total``, ``refused.<topic>``; a second publisher of /clock is an ERROR there,
  and an active guidance that has heard nothing at all for ``stale_after_wall_s`` says so
  once, a WARN there naming each input's publisher count and the ROS domain. A guidance
  that hears no /clock and no state for ``stale_after_wall_s`` (wall) holds, level STALE.
  The sim's status also has ``refused_messages`` and ``<dep>.budget_clipped``.
- ``/lockstep/ack`` (std_msgs/msg/Header, any node taking part in lockstep): header.stamp =
  the sim time the node has finished with, header.frame_id = the node's lockstep id. In
  lockstep mode (sim parameter ``lockstep``) the sim publishes /clock and the states of t,
  then waits until every id in its ``lockstep_nodes`` parameter has acked t (or later)
  before it steps; a node publishes its commands for t before its ack. While it waits it
  publishes the messages of t again (after 0.5 s, then less often, up to every 2 s), so a
  node that joined late or restarted, or got them before it could answer, answers t; a
  node may so receive the states of t more than once. No answer within
  ``lockstep_timeout_s`` (wall) stops the sim with an ERROR naming the missing ids
  (formation_sim/lockstep.py).

Services (guidance; in ``service_table``):

- ``/<dep>/guidance/start`` (std_srvs/srv/Trigger): start request: plan from the latest
  chief and deputy states (in a worker thread), publish the burn schedule, execute. Refused
  (success false, the reason in message and on /diagnostics) while planning or executing,
  or when the states are missing, non-finite or stale. Setting the guidance node's
  parameter ``start`` to true is the same request.

Visualization (published by ``formation-viz``, formation_guidance/viz_node.py, from the
topics above; for Foxglove, docs/foxglove_layout.json, and RViz; latched):

- ``/<dep>/relative_path`` (nav_msgs/msg/Path, viz): the deputy's relative trajectory so
  far in frame ``<chief>_lvlh`` (m), one pose per kept sample stamped with its sim time.
- ``/formation/markers`` (visualization_msgs/msg/MarkerArray, viz): frame ``<chief>_lvlh``
  (m); namespaces ``chief``, ``deputy`` (current positions), ``target_orbit`` (line strips),
  ``burn`` (arrows along the thrust direction at each burn start, ``msgs_py.viz_msgs``) and
  ``label``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Literal

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
ECI_FRAME = "eci"


def state_topic(spacecraft: str) -> str:
    """ECI state of one spacecraft."""
    return f"/{spacecraft}/state"


def state_truth_topic(spacecraft: str) -> str:
    """True ECI state of one spacecraft (the navigation state is ``state_topic``)."""
    return f"/{spacecraft}/state_truth"


LOCKSTEP_ACK = "/lockstep/ack"


def relative_state_topic(deputy: str) -> str:
    """Deputy state in the chief's LVLH frame."""
    return f"/{deputy}/relative_state"


def accel_cmd_topic(deputy: str) -> str:
    """Continuous acceleration command to one deputy."""
    return f"/{deputy}/accel_cmd"


def burn_schedule_topic(deputy: str) -> str:
    """Scheduled constant-acceleration burns for one deputy."""
    return f"/{deputy}/burn_schedule"


def start_service(deputy: str) -> str:
    """Start request of one deputy's two-impulse guidance (std_srvs/srv/Trigger)."""
    return f"/{deputy}/guidance/start"


def relative_path_topic(deputy: str) -> str:
    """Relative trajectory of one deputy (visualization)."""
    return f"/{deputy}/relative_path"


FORMATION_MARKERS = "/formation/markers"


def lvlh_frame(chief: str) -> str:
    """Frame id of the chief's LVLH frame."""
    return f"{chief}_lvlh"


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile in plain values (the subset rosbag2 records), convertible to rclpy.

    ``deadline_s`` and ``liveliness_lease_s`` (wall s; 0: infinite, the DDS default) are what
    the topic's publishers *offer*: a finite offer lets a subscriber that wants fault
    detection request a deadline or lease at least as long (a request shorter than the offer,
    or any finite request against an infinite offer, is incompatible: no data). Subscriptions
    request infinite unless asked (``msgs_py.qos.requested_qos``), so they match every
    publisher (player, ros2 CLI, Foxglove) as before."""

    history: Literal["keep_last", "keep_all"] = "keep_last"
    depth: int = 100
    reliability: Literal["reliable", "best_effort"] = "reliable"
    durability: Literal["volatile", "transient_local"] = "volatile"
    deadline_s: float = 0.0
    liveliness_lease_s: float = 0.0


# Offered by the sim's navigation-state and the guidance's command publishers: the shortest
# deadline and lease a subscriber may request (guidance ``state_deadline_s``/``state_lease_s``,
# sim ``cmd_deadline_s``/``cmd_lease_s``). Liveliness is AUTOMATIC: the DDS participant
# asserts it, so a killed process is detected one lease after it died, whatever it publishes.
OFFERED_DEADLINE_S = 0.5
OFFERED_LEASE_S = 1.0

STREAM_QOS = QosSpec(depth=100)
MONITORED_STREAM_QOS = QosSpec(
    depth=100, deadline_s=OFFERED_DEADLINE_S, liveliness_lease_s=OFFERED_LEASE_S
)
COMMAND_QOS = QosSpec(depth=10)
MONITORED_COMMAND_QOS = QosSpec(
    depth=10, deadline_s=OFFERED_DEADLINE_S, liveliness_lease_s=OFFERED_LEASE_S
)
LATCHED_QOS = QosSpec(depth=10, durability="transient_local")
VIZ_QOS = QosSpec(depth=1, durability="transient_local")  # a late viewer gets the latest view


class Role:
    """What a topic-table row carries, independent of the spacecraft it is for."""

    CLOCK = "clock"
    DIAGNOSTICS = "diagnostics"
    LOCKSTEP_ACK = "lockstep_ack"
    STATE = "state"
    STATE_TRUTH = "state_truth"
    RELATIVE_STATE = "relative_state"
    ACCEL_CMD = "accel_cmd"
    BURN_SCHEDULE = "burn_schedule"
    RELATIVE_PATH = "relative_path"
    FORMATION_MARKERS = "formation_markers"


@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic table: ``role`` says what it carries, ``spacecraft`` whose it is
    (None for the shared topics), so nodes wire topics by (role, spacecraft), never by
    parsing names."""

    name: str
    type_name: str  # "pkg/msg/Type"
    qos: QosSpec
    role: str = ""
    spacecraft: str | None = None

    @property
    def msg_class(self) -> type:
        return message_class(self.type_name)


def message_class(type_name: str) -> Any:
    """Import the Python class of ``pkg/msg/Type`` (or ``pkg/srv/Type``)."""
    pkg, kind, cls = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), cls)


def topic_table(chief: str, deputies: list[str] | tuple[str, ...]) -> list[TopicSpec]:
    """Every topic of a scenario with this chief and these deputies."""
    odom, path = "nav_msgs/msg/Odometry", "nav_msgs/msg/Path"
    rows = [
        TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", STREAM_QOS, Role.CLOCK),
        TopicSpec(
            DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", STREAM_QOS, Role.DIAGNOSTICS
        ),
        TopicSpec(LOCKSTEP_ACK, "std_msgs/msg/Header", COMMAND_QOS, Role.LOCKSTEP_ACK),
        TopicSpec(state_topic(chief), odom, MONITORED_STREAM_QOS, Role.STATE, chief),
        TopicSpec(state_truth_topic(chief), odom, STREAM_QOS, Role.STATE_TRUTH, chief),
    ]
    for dep in deputies:
        rows += [
            TopicSpec(state_topic(dep), odom, MONITORED_STREAM_QOS, Role.STATE, dep),
            TopicSpec(state_truth_topic(dep), odom, STREAM_QOS, Role.STATE_TRUTH, dep),
            TopicSpec(relative_state_topic(dep), odom, STREAM_QOS, Role.RELATIVE_STATE, dep),
            TopicSpec(
                accel_cmd_topic(dep),
                "geometry_msgs/msg/Vector3Stamped",
                MONITORED_COMMAND_QOS,
                Role.ACCEL_CMD,
                dep,
            ),
            TopicSpec(
                burn_schedule_topic(dep),
                "trajectory_msgs/msg/MultiDOFJointTrajectory",
                LATCHED_QOS,
                Role.BURN_SCHEDULE,
                dep,
            ),
        ]
    rows += [
        TopicSpec(relative_path_topic(dep), path, VIZ_QOS, Role.RELATIVE_PATH, dep)
        for dep in deputies
    ]
    rows.append(
        TopicSpec(
            FORMATION_MARKERS,
            "visualization_msgs/msg/MarkerArray",
            VIZ_QOS,
            Role.FORMATION_MARKERS,
        )
    )
    return rows


class TopicIndex:
    """The topic table looked up by (role, spacecraft)."""

    def __init__(self, rows: list[TopicSpec]) -> None:
        self.rows = rows
        self._by_key = {(r.role, r.spacecraft): r for r in rows}
        self._by_name = {r.name: r for r in rows}

    @classmethod
    def of(cls, chief: str, deputies: list[str] | tuple[str, ...]) -> TopicIndex:
        return cls(topic_table(chief, deputies))

    def get(self, role: str, spacecraft: str | None = None) -> TopicSpec:
        """The row of ``role`` for ``spacecraft`` (None: a shared topic); KeyError if absent."""
        return self._by_key[(role, spacecraft)]

    def named(self, name: str) -> TopicSpec | None:
        """The row of a topic name (e.g. a bag's channel), whose role and spacecraft say
        what it is without parsing the name; None when the table has no such topic."""
        return self._by_name.get(name)

    def with_role(self, role: str) -> list[TopicSpec]:
        """Every row of ``role``, in table order."""
        return [r for r in self.rows if r.role == role]


@dataclass(frozen=True)
class ServiceSpec:
    """One service: name and type."""

    name: str
    type_name: str  # "pkg/srv/Type"

    @property
    def srv_class(self) -> type:
        return message_class(self.type_name)


def service_table(deputies: list[str] | tuple[str, ...]) -> list[ServiceSpec]:
    """Every service of a scenario with these deputies."""
    return [ServiceSpec(start_service(dep), "std_srvs/srv/Trigger") for dep in deputies]
