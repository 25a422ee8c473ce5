"""formation-guidance: the guidance node shell (parameters -> guidance executive -> topics).

Methods stm and stm_corrected (Eyer & Damaren 2009 two-impulse): on a start request (the
``/<dep>/guidance/start`` std_srvs/Trigger service, setting parameter ``start`` to true, or
``autostart`` on the first usable states) it plans from the latest chief and deputy states in
a worker thread (the executor keeps serving /clock, states and status), publishes the plan
as the deputy's latched burn schedule (executed by the sim at exact sim times) and reports
the stage (planning, waiting for burn k, burning, coasting, complete) and the achieved
errors at t_f on /diagnostics. A scenario with a ``mission`` is flown phase after phase from
one start (formation_guidance/mission.py), each phase's result in the status values.
Bad or stale states hold thrust at zero (the schedule is cancelled); a start request while
planning or executing is refused.

Methods lyapunov and mean_oe_feedback instead run a control loop on sim time: every
``control_period_s`` of deputy states it publishes /<dep>/accel_cmd (ECI) and a status with
V, its terms and the error states; with stale or non-finite states it commands zero.

With ``lockstep`` true it takes part in the sim's lockstep (formation_sim/lockstep.py): once
it holds the chief's and the deputy's states of the same sim time t it does its work for t
(a control step when one is due, the plan on the first states) and then publishes an ack
stamped t on /lockstep/ack with frame_id ``formation_guidance/<deputy>``, after its command.
Its first command and ack wait until the sim (the node publishing its states) has matched
readers of both topics: a recorder's reader matched first does not count for it
(``reaches_peer``). The sim waits for this node's ack, so the states of its next step are
taken even when they lie more than ``stale_after_s`` ahead (a WARN says so once).

Without lockstep, a sim holding for its first command (``hold_until_command``) offers its
states again until that command arrives; the command for an offered time is sent again
(at most every RESEND_AFTER_S), so a first command taken by a recorder alone is not lost.

Configuration: from ROS parameters alone (a ``--params-file`` such as
config/guidance_canx45_ato500.params.yaml: method, deputy, chief, target_type with its
target_* keys, tolerances, accel_max_mps2, gravity_zonals/gravity_mu/gravity_re_m,
duration_s or periods, t1_s/t2_s, control_period_s), with no scenario and so no knowledge
of any true initial state; or with ``scenario`` (a name or path), whose deputy, target,
thruster, gravity, window and options fill the defaults the parameters then override. With
neither ``scenario`` nor ``target_type`` it flies the default scenario. A bad parameter
ends the node with exit code 2 and a message naming it.

A managed (lifecycle) node (msgs_py/node_common.py): ``configure`` reads and checks the
parameters and builds the executive and the topics; ``activate`` commands (plans on the
first usable states when ``autostart``, so a reactivation replans from fresh states);
``deactivate`` holds: the schedule is cancelled (an empty one) or zero thrust commanded,
and the status says "holding zero thrust: deactivated"; while inactive it still acks each
lockstep step. Unless ``managed`` is true it configures and activates itself at start-up.

Fault detection (off by default, so the state subscriptions match any publisher): with
``state_deadline_s`` and/or ``state_lease_s`` (wall s, at least what the sim offers,
msgs_py.topics) the state subscriptions request that deadline and liveliness lease, and a
missed deadline or a lost publisher holds exactly as a deactivation does, with status
ERROR naming the topic (in lockstep a silence while the sim waits for this node's ack is no
fault). Continuous methods command again on the next usable states; two-impulse guidance
replans on the next start request.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from dataclasses import dataclass

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSCompatibility, qos_check_compatible

from formation_guidance import methods
from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
from formation_guidance.continuous_guidance import (
    ContinuousConfig,
    ContinuousGuidanceExecutive,
    ControlStep,
)
from formation_guidance.errors import (
    FormationError,
    MessageError,
    ParameterError,
    PlanningError,
    ScenarioError,
)
from formation_guidance.gravity import GravityModel
from formation_guidance.guidance_status import GuidanceStatus
from formation_guidance.impulsive_executive import GuidanceExecutive, Planner
from formation_guidance.mission import MissionExecutive, mission_tasks
from formation_guidance.problem import GuidanceSpec, Thruster
from formation_guidance.relative_orbits import FormationSpec
from formation_guidance.scenario import Scenario, load_scenario
from formation_guidance.state_gate import SAME_TIME_S, same_time
from msgs_py import convert, topics
from msgs_py.node_common import (
    ReleasesStateMachine,
    bring_up,
    check_fault_qos,
    declare,
    publisher,
    refuse_read_only,
    release,
    run_node,
    spin_once,
    spin_surviving_bad_messages,
    subscription,
    take_pending,
    transition,
    wait_subscriptions,
)

NODE_NAME = "formation_guidance"
SCHEDULE_WAIT_S = 10.0  # wall s a finished plan waits for min_schedule_subscribers
SERVICE_PERIOD_S = 0.05  # wall s between executor spins in the lockstep loop (``spin``)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's node name of an endpoint not yet associated
# Wall s after a command before the same command is sent again for a sim offering its time
# again (a holding sim offers every 0.1 s: the offers queued behind the first answer none).
RESEND_AFTER_S = 0.3
# The parameters that may change while the node runs; every other one is read at start-up
# only, and a later set is refused rather than silently ignored.
SETTABLE_PARAMETERS = frozenset({"method", "start", "use_sim_time"})


@dataclass(frozen=True)
class GuidanceNodeConfig:
    """How the node runs (the problem itself is the GuidanceSpec)."""

    autostart: bool  # plan on the first usable states, without a start request
    stale_after_s: float  # sim s after which a state is stale
    plan_lead_s: float  # sim s between the states planned from and the plan epoch
    execute_late_plans: bool  # publish a plan whose first burn is past (replays)
    status_period_s: float  # sim s between periodic statuses
    status_wall_period_s: float  # wall s between statuses when sim time stands still
    lockstep: bool  # ack each sim step on /lockstep/ack after acting on it
    min_schedule_subscribers: int  # burn_schedule readers to wait for (wall s, bounded)
    min_ack_subscribers: int = 1  # lockstep: /lockstep/ack readers before the first ack
    stale_after_wall_s: float = 10.0  # wall s without /clock or state: STALE, hold
    run_end_s: float = -1.0  # sim s the run ends (a plan ending later is refused); <= 0: none
    state_deadline_s: float = 0.0  # wall s without a state before holding (0: off)
    state_lease_s: float = 0.0  # liveliness lease of the state publishers (0: off)


# -- parameters -> GuidanceSpec (no ROS here: the node reads the values, this checks them) --

DEFAULT_SCENARIO = "canx45_ato1000_ato500"
DEFAULT_METHOD = "stm_corrected"
TARGET_TYPES = ("ato", "pco", "pco_elements")
# What parameters can say about a target: its type and these keys (pco phase in degrees).
TARGET_PARAMETERS = {
    "ato": ("target_separation_m",),
    "pco": ("target_radius_m", "target_phase_deg"),
    "pco_elements": ("target_radius_m", "target_phase_deg"),
}
POINT_MASS = [0]  # gravity_zonals for no zonal term (a ROS parameter cannot be an empty list)


@dataclass(frozen=True)
class ProblemParameters:
    """The guidance problem as the node's parameters give it (SI; ``_deg`` keys in degrees).

    ``target_type`` "" keeps the scenario's target; ``duration_s`` 0 uses ``periods``;
    ``t1_s``/``t2_s`` < 0 let the method choose the impulse times."""

    deputy: str
    chief: str
    method: str
    target_type: str
    target_separation_m: float
    target_radius_m: float
    target_phase_deg: float
    pos_tol_m: float
    vel_tol_mps: float
    accel_max_mps2: float
    gravity_zonals: tuple[int, ...]
    gravity_mu: float
    gravity_re_m: float
    duration_s: float
    periods: float
    t1_s: float
    t2_s: float

    @classmethod
    def defaults(cls, deputy: str, method: str, base: GuidanceSpec | None) -> ProblemParameters:
        """The values a parameter takes when not given: the scenario's (``base``), else the
        package's; NaN where there is none (a required parameter)."""
        nan = math.nan
        if base is None:
            return cls(
                deputy, "chief", method, "", nan, nan, 0.0, 2.5, 0.1, nan,
                (2, 3, 4, 5, 6), MU_EARTH, R_EARTH, 0.0, 1.0, -1.0, -1.0,
            )  # fmt: skip
        t = base.target.params
        return cls(
            deputy=deputy,
            chief=base.chief,
            method=method,
            target_type="",
            target_separation_m=float(t.get("separation_m", nan)),
            target_radius_m=float(t.get("radius_m", nan)),
            target_phase_deg=math.degrees(t.get("phase_rad", 0.0)),
            pos_tol_m=base.pos_tol_m,
            vel_tol_mps=base.vel_tol_mps,
            accel_max_mps2=base.accel_max_mps2,
            gravity_zonals=tuple(sorted(base.gravity.zonals)) or tuple(POINT_MASS),
            gravity_mu=base.gravity.mu,
            gravity_re_m=base.gravity.re_m,
            duration_s=float(base.duration_s or 0.0),
            periods=float(base.periods or 1.0),
            t1_s=float(base.options.get("t1_s", -1.0)),
            t2_s=float(base.options.get("t2_s", -1.0)),
        )


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"parameter {name}: must be a finite number > 0, got {value}")
    return float(value)


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ParameterError(f"parameter {name}: must be a finite number, got {value}")
    return float(value)


def _target(p: ProblemParameters, base: GuidanceSpec | None) -> FormationSpec:
    if not p.target_type:
        if base is None:
            raise ParameterError(
                f"parameter target_type: must be one of {', '.join(TARGET_TYPES)} "
                "when no scenario is given"
            )
        return base.target
    if p.target_type not in TARGET_TYPES:
        raise ParameterError(
            f"parameter target_type: must be one of {', '.join(TARGET_TYPES)}, "
            f"got {p.target_type!r}"
        )
    if p.target_type == "ato":
        separation_m = _finite("target_separation_m", p.target_separation_m)
        return FormationSpec("ato", {"separation_m": separation_m})
    return FormationSpec(
        p.target_type,
        {
            "radius_m": _positive("target_radius_m", p.target_radius_m),
            "phase_rad": math.radians(_finite("target_phase_deg", p.target_phase_deg)),
        },
    )


def _gravity(p: ProblemParameters, base: GuidanceSpec | None) -> GravityModel:
    degrees = tuple(int(n) for n in p.gravity_zonals)
    mu, re_m = _positive("gravity_mu", p.gravity_mu), _positive("gravity_re_m", p.gravity_re_m)
    if degrees == tuple(POINT_MASS):
        degrees = ()
    bad = [n for n in degrees if n not in J_ZONAL]
    if bad or len(set(degrees)) != len(degrees):
        raise ParameterError(
            f"parameter gravity_zonals: distinct degrees from {sorted(J_ZONAL)} "
            f"(or {POINT_MASS} for a point mass), got {list(p.gravity_zonals)}"
        )
    if (
        base is not None
        and set(degrees) == set(base.gravity.zonals)
        and (mu, re_m) == (base.gravity.mu, base.gravity.re_m)
    ):
        return base.gravity  # the scenario's, with its own coefficients if it set any
    return GravityModel.with_degrees(degrees, mu=mu, re_m=re_m)


def spec_from_parameters(p: ProblemParameters, base: GuidanceSpec | None) -> GuidanceSpec:
    """The guidance problem from parameter values, each checked (ParameterError naming it);
    ``base`` (the scenario's spec, or None) supplies what parameters cannot say (its
    non-ato/pco targets, method options such as gains)."""
    if not p.deputy:
        raise ParameterError("parameter deputy: must name the deputy to guide")
    if not p.chief:
        raise ParameterError("parameter chief: must name the chief")
    if p.duration_s < 0 or not math.isfinite(p.duration_s):
        raise ParameterError(
            f"parameter duration_s: must be >= 0 (0: periods), got {p.duration_s}"
        )
    options = dict(base.options) if base is not None else {}
    times = [k for k in ("t1_s", "t2_s") if getattr(p, k) >= 0]
    if len(times) == 1:
        raise ParameterError("parameters t1_s and t2_s: give both (>= 0) or neither")
    for k in ("t1_s", "t2_s"):
        if times:
            options[k] = _finite(k, getattr(p, k))
        else:
            options.pop(k, None)
    return GuidanceSpec(
        deputy=p.deputy,
        method=p.method,
        target=_target(p, base),
        thruster=dataclasses.replace(
            base.thruster if base is not None else Thruster(math.nan),
            accel_max_mps2=_positive("accel_max_mps2", p.accel_max_mps2),
        ),
        gravity=_gravity(p, base),
        duration_s=p.duration_s if p.duration_s > 0 else None,
        periods=None if p.duration_s > 0 else _positive("periods", p.periods),
        pos_tol_m=_positive("pos_tol_m", p.pos_tol_m),
        vel_tol_mps=_positive("vel_tol_mps", p.vel_tol_mps),
        options=options,
        chief=p.chief,
        name=base.name if base is not None else "",
        initial=base.initial if base is not None else None,  # the start is unknown onboard
    )


# -- the node: one base with the shared parameters and topics, one class per mode ----------


def reaches_peer(node: Node, pub, spec: topics.TopicSpec, peer_topic: str, minimum: int) -> bool:
    """Whether ``pub`` (a volatile output: what is sent before a reader matched is lost to
    it) reaches at least ``minimum`` readers and the node that publishes ``peer_topic`` (the
    sim, which publishes this guidance's states, whatever its name).

    A reader count alone cannot say whose readers matched: a recorder matched first took the
    first command while the sim never got it. The graph names each reader's node, yet lists
    a reader that discovery knows of, not one this writer has matched; so also every reader
    the graph lists (that can match this QoS) must be matched: the sim's among them."""
    matched = pub.get_subscription_count()
    if matched < max(1, minimum):
        return False
    # Until a participant's node names arrive (their own topic), the graph names its
    # endpoints "_NODE_NAME_UNKNOWN_": such a writer or reader is nobody's yet.
    sim = node.get_publishers_info_by_topic(peer_topic)
    peers = {(i.node_name, i.node_namespace) for i in sim if i.node_name != UNKNOWN_NODE}
    me = (node.get_name(), node.get_namespace())
    # This writer's QoS as the graph states it (a reader's unset deadline reads as a
    # huge one there, not as the 0 of a QoSProfile built here).
    mine = [
        i.qos_profile
        for i in node.get_publishers_info_by_topic(spec.name)
        if (i.node_name, i.node_namespace) == me
    ]
    readers = [  # those this writer can match: its type, a compatible QoS
        i
        for i in node.get_subscriptions_info_by_topic(spec.name)
        if i.topic_type == spec.type_name
        and (not mine or qos_check_compatible(mine[0], i.qos_profile)[0] != QoSCompatibility.ERROR)
    ]
    if not any((i.node_name, i.node_namespace) in peers for i in readers):
        return False
    return matched >= len(readers)


def _check_method(method: object) -> str:
    try:
        return methods.method(method, "parameter method", node=True).name
    except ScenarioError as exc:
        raise ParameterError(str(exc)) from None


def _declare_scenario_and_method(node: Node) -> tuple[Scenario | None, str]:
    """The ``scenario`` (loaded, or None when configured from parameters alone) and the
    method; shared by the mode probe and the node so both read them the same way."""
    name = declare(
        node,
        "scenario",
        "",
        "name or path; empty: parameters alone if target_type is set, else the default scenario",
    )
    target_type = declare(
        node, "target_type", "", "ato | pco | pco_elements; empty: the scenario's target"
    )
    if not name and not target_type:
        name = DEFAULT_SCENARIO  # no guidance parameters at all: the default flight, as before
    scenario = None
    if name:
        try:
            scenario = load_scenario(name)
        except ScenarioError as exc:
            raise ParameterError(f"parameter scenario: {exc}") from None
    default = scenario.maneuver.method if scenario is not None else DEFAULT_METHOD
    method = _check_method(
        declare(
            node,
            "method",
            default,
            "stm | stm_corrected | lyapunov | mean_oe_feedback | collocation",
        )
    )
    return scenario, method


def node_class(*, context: object = None, cli_args: list[str] | None = None) -> type:
    """The node class for the configured method: reads ``scenario`` and ``method`` with a
    short-lived probe node (same name, so the same parameter overrides reach it)."""
    probe = Node(
        NODE_NAME,
        context=context,
        cli_args=cli_args,
        start_parameter_services=False,
        enable_rosout=False,
    )
    try:
        _, method = _declare_scenario_and_method(probe)
    finally:
        probe.destroy_node()
    return _class_for(method)


def _class_for(method: str) -> type:
    """The node class that flies ``method`` (methods.py says its kind)."""
    if methods.METHODS[method].kind == "formation":  # collocation: its own shell module
        from formation_guidance.collocation_node import CollocationGuidanceNode

        return CollocationGuidanceNode
    return ContinuousGuidanceNode if methods.is_continuous(method) else ImpulsiveGuidanceNode


def make_node(
    *, context: object = None, cli_args: list[str] | None = None, planner: Planner | None = None
) -> GuidanceNodeBase:
    """The guidance node of the configured mode, configured and active unless its parameter
    ``managed`` is true; ``context``, ``cli_args`` and ``planner`` are for in-process tests."""
    cls = node_class(context=context, cli_args=cli_args)
    extra = {"planner": planner} if planner is not None and cls is ImpulsiveGuidanceNode else {}
    node = cls(context=context, cli_args=cli_args, **extra)
    if not node.managed:
        try:
            bring_up(node)
        except BaseException:
            node.destroy_node()
            raise
    return node


class GuidanceNodeBase(ReleasesStateMachine, LifecycleNode):
    """What both modes share: the lifecycle (configure: parameters -> GuidanceSpec and
    config, the topics and the start service from the one table; activate: command;
    deactivate: ``hold``; cleanup/shutdown: release), statuses, and the lockstep ack after
    acting on a sim step.

    A mode supplies ``_init_mode`` (its parameters and ``executive``, whose state ``gate``
    the lockstep path reads), ``_activate``, ``hold``, ``_feed``, ``_on_synced_state``,
    ``_on_sim_time``, ``_lockstep_step``, ``_outputs_matched``, ``_start`` and
    ``_set_method``.
    """

    def __init__(self, *, context: object = None, cli_args: list[str] | None = None) -> None:
        super().__init__(
            NODE_NAME,
            context=context,
            cli_args=cli_args,
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
        )
        self.managed = bool(
            declare(self, "managed", False, "wait unconfigured for lifecycle transitions")
        )
        self.executor_kind = str(declare(self, "executor", "single", "single | multi | events"))
        self._owned: list = []  # what configure created, released by cleanup
        self._active = False
        self._param_callback = None
        self.transition_error: Exception | None = None

    # -- lifecycle: configure builds, activate commands, deactivate holds ------------------

    def on_configure(self, state) -> TransitionCallbackReturn:
        return transition(self, "configure", self._configure)

    def _configure(self) -> None:
        self.scenario, method = _declare_scenario_and_method(self)
        if _class_for(method) is not type(self):  # set between a cleanup and a configure
            raise ParameterError(
                f"parameter method: {method} needs a restart of the node "
                f"(started as {type(self).__name__})"
            )
        self._now_s = -math.inf  # latest sim time heard (state stamps, /clock)
        self.spec = self._declare_problem(method)
        self.cfg = self._declare_config()
        self._make_io()
        self._init_mode()
        # Last: the callback also sees every later declare_parameter, which it would refuse.
        self._param_callback = self.add_on_set_parameters_callback(self._on_set_parameters)

    def spin(self, executor) -> None:
        """rclpy.spin, except in lockstep: there the node waits on its two state
        subscriptions alone and takes their messages directly (node_common), and the
        executor (services, timers, /clock of use_sim_time, QoS events) gets a spin every
        SERVICE_PERIOD_S: once per sim step the executor's wait, rebuilt over every entity
        of the node, costs more than the control step itself (bench_latency.py)."""
        executor.add_node(self)
        if self.executor_kind == "multi":
            # Its threads run the node's callbacks one at a time (the node's default group is
            # mutually exclusive); direct takes in this thread would run beside them.
            spin_surviving_bad_messages(self, executor)
            return
        next_serve = 0.0
        while self.context.ok():
            subs = self._state_subs if self._owned and self.cfg.lockstep else None
            if not subs:
                spin_once(self, executor, SERVICE_PERIOD_S)  # a bad /clock does not end it
                continue
            wait_subscriptions(self.context, subs, SERVICE_PERIOD_S)
            take_pending(subs)
            now = time.monotonic()
            if now >= next_serve:
                spin_once(self, executor, 0.0)
                next_serve = now + SERVICE_PERIOD_S

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._active = True
        self._active_since_wall = time.monotonic()
        self._activate()
        self.get_logger().info("active")
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        self.hold("deactivated")
        self.get_logger().info("inactive: holding zero thrust")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        self._active = False
        if self._param_callback is not None:
            self.remove_on_set_parameters_callback(self._param_callback)
            self._param_callback = None
        release(self, self._owned)

    def hold(self, why: str, level: str = "warn") -> None:
        """Stop commanding: cancel the schedule or command zero thrust, and say why on
        /diagnostics (a deactivation; a dead publisher, ``level`` error)."""
        raise NotImplementedError

    # -- parameters -> spec and config ------------------------------------------------------

    def _declare_problem(self, method: str) -> GuidanceSpec:
        sc = self.scenario
        deputy = declare(
            self, "deputy", sc.deputies[0].name if sc else "deputy1", "deputy to guide"
        )
        base = None
        if sc is not None and sc.mission and methods.METHODS[method].kind != "impulsive":
            raise ParameterError(f"parameter method: a mission is flown as burns, not {method}")
        if sc is not None:
            try:  # a mission: the first phase's task (each phase has its own, mission.py)
                base = (
                    sc.phase_spec(0, deputy, method)
                    if sc.mission
                    else sc.guidance_spec(deputy, method)
                )
            except ScenarioError as exc:
                raise ParameterError(f"parameter deputy: {exc}") from None
        d = ProblemParameters.defaults(deputy, method, base)

        def param(name: str, default: object, text: str) -> object:
            # One call per parameter, so docs/gen_reference.py lists each with its text.
            return declare(self, name, _ros_default(default), text)

        values = {
            "chief": param("chief", d.chief, "chief's name (its state topic)"),
            "target_separation_m": param(
                "target_separation_m", d.target_separation_m, "ato: along-track separation (m)"
            ),
            "target_radius_m": param(
                "target_radius_m", d.target_radius_m, "pco, pco_elements: radius (m)"
            ),
            "target_phase_deg": param(
                "target_phase_deg", d.target_phase_deg, "pco: phase a0 (deg, Sengupta Eq. 3.12)"
            ),
            "pos_tol_m": param("pos_tol_m", d.pos_tol_m, "LVLH position tolerance at t_f (m)"),
            "vel_tol_mps": param(
                "vel_tol_mps", d.vel_tol_mps, "LVLH velocity tolerance at t_f (m/s)"
            ),
            "accel_max_mps2": param(
                "accel_max_mps2", d.accel_max_mps2, "thrust acceleration limit (m/s^2)"
            ),
            "gravity_zonals": tuple(
                param("gravity_zonals", d.gravity_zonals, "zonal degrees; [0]: point mass")
            ),
            "gravity_mu": param("gravity_mu", d.gravity_mu, "mu (m^3/s^2)"),
            "gravity_re_m": param("gravity_re_m", d.gravity_re_m, "Re of the zonals (m)"),
            "duration_s": param("duration_s", d.duration_s, "manoeuvre length (s); 0: periods"),
            "periods": param("periods", d.periods, "chief orbits from the plan epoch"),
            "t1_s": param("t1_s", d.t1_s, "first impulse time (s); < 0: the method's"),
            "t2_s": param("t2_s", d.t2_s, "second impulse time (s); < 0: the method's"),
        }
        p = dataclasses.replace(d, target_type=self.get_parameter("target_type").value, **values)
        return spec_from_parameters(p, base)

    def _declare_config(self) -> GuidanceNodeConfig:
        autostart = bool(declare(self, "autostart", True, "plan on the first states"))
        start = bool(declare(self, "start", False, "set true: start request"))
        cfg = GuidanceNodeConfig(
            autostart=autostart or start,
            stale_after_s=float(
                declare(
                    self, "stale_after_s", 60.0, "sim s (lockstep: a longer sim step is taken)"
                )
            ),
            plan_lead_s=float(declare(self, "plan_lead_s", 0.0, "sim s")),
            execute_late_plans=bool(
                declare(self, "execute_late_plans", False, "publish late plans")
            ),
            status_period_s=float(declare(self, "status_period_s", 10.0, "sim s")),
            status_wall_period_s=float(declare(self, "status_wall_period_s", 1.0, "wall s")),
            lockstep=bool(declare(self, "lockstep", False, "ack each sim step")),
            min_schedule_subscribers=int(
                declare(
                    self, "min_schedule_subscribers", 1, "burn_schedule readers before publishing"
                )
            ),
            min_ack_subscribers=int(
                declare(
                    self,
                    "min_ack_subscribers",
                    1,
                    "lockstep/ack readers before the first (the sim's among them)",
                )
            ),
            stale_after_wall_s=float(
                declare(self, "stale_after_wall_s", 10.0, "wall s without /clock or state")
            ),
            run_end_s=float(
                declare(self, "run_end_s", -1.0, "sim s; a plan ending later is refused")
            ),
            state_deadline_s=float(
                declare(self, "state_deadline_s", 0.0, "wall s without states: hold; 0: off")
            ),
            state_lease_s=float(
                declare(self, "state_lease_s", 0.0, "state publishers' liveliness lease; 0: off")
            ),
        )
        if not math.isfinite(cfg.run_end_s):
            raise ParameterError(f"parameter run_end_s: must be finite, got {cfg.run_end_s}")
        check_fault_qos(cfg, "state_deadline_s", "state_lease_s", "the sim")
        for key in (
            "stale_after_s",
            "status_period_s",
            "status_wall_period_s",
            "stale_after_wall_s",
        ):
            if not (getattr(cfg, key) > 0 and math.isfinite(getattr(cfg, key))):
                raise ParameterError(f"parameter {key}: must be > 0, got {getattr(cfg, key)}")
        if not cfg.plan_lead_s >= 0:
            raise ParameterError(f"parameter plan_lead_s: must be >= 0, got {cfg.plan_lead_s}")
        return cfg

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        refused = refuse_read_only(
            params, set(self.list_parameters([], 0).names) - SETTABLE_PARAMETERS
        )
        if refused is not None:
            return refused
        for p in params:
            if p.name == "method":
                why = self._set_method(p.value)
                if why:
                    return SetParametersResult(successful=False, reason=why)
            if p.name == "start" and p.value is True:
                ok, msg = self._start() if self._active else (False, "the node is not active")
                if not ok:
                    return SetParametersResult(successful=False, reason=msg)
        return SetParametersResult(successful=True)

    # -- topics and services from the one table ---------------------------------------------

    def _make_io(self) -> None:
        deputy, chief = self.spec.deputy, self.spec.chief
        table = topics.TopicIndex.of(chief, [deputy])
        Role = topics.Role
        own = self._owned
        self.schedule_pub = publisher(self, table.get(Role.BURN_SCHEDULE, deputy), own)
        self._cmd_spec = table.get(Role.ACCEL_CMD, deputy)
        self._ack_spec = table.get(Role.LOCKSTEP_ACK)
        self.cmd_pub = publisher(self, self._cmd_spec, own)
        self.diag_pub = publisher(self, table.get(Role.DIAGNOSTICS), own)
        self._state_subs = [
            subscription(
                self,
                table.get(Role.STATE, name),
                self._on_state,
                own,
                deadline_s=self.cfg.state_deadline_s,
                lease_s=self.cfg.state_lease_s,
                on_fault=self._on_fault,
            )
            for name in (chief, deputy)
        ]
        if not self.cfg.lockstep:  # lockstep acts on states only: the sim waits for them
            subscription(self, table.get(Role.CLOCK), self._on_clock, own)
        self.ack_pub = publisher(self, self._ack_spec, own)
        self._acked_t = -1e18
        self._first_output_ok = False  # lockstep: the sim's readers matched (once)
        self._ahead: dict[str, object] = {}  # lockstep: states of the sim's next step
        self._step_warned = False
        self._clock_warned = False
        self._fault: str | None = None  # the fault held for, until states flow again
        srv = {s.name: s for s in topics.service_table([deputy])}[topics.start_service(deputy)]
        own.append(self.create_service(srv.srv_class, srv.name, self._on_start_service))
        self.status_name = f"{NODE_NAME}/{deputy}"
        # Received stamps are judged against the latest accepted time, within stale_after_s
        # either way (topics may lag each other by a few steps under load).
        self.boundary = convert.Boundary(stale_s=self.cfg.stale_after_s)
        self._last_input_wall = time.monotonic()
        self._heard = False  # any state or /clock message since configure
        self._deaf_warned = False
        self._active_since_wall = time.monotonic()
        own.append(
            self.create_timer(
                min(1.0, self.cfg.stale_after_wall_s / 4),
                self._watchdog,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
        )

    def _watchdog(self) -> None:
        """Wall-clock watchdog (not in lockstep, where the sim waits on its slowest node): no
        /clock and no state for stale_after_wall_s holds an executing plan, reported STALE;
        a second publisher of /clock (another sim on this domain) is reported."""
        clocks = self.count_publishers(topics.CLOCK)
        if clocks > 1 and not self._clock_warned:
            self._clock_warned = True
            msg = f"{clocks} publishers of {topics.CLOCK}: another sim on this ROS domain?"
            self.get_logger().error(msg)
            self.diag_pub.publish(
                convert.diagnostics_from_status(
                    max(self.boundary.now_s, 0.0), f"{self.status_name}/input", "error", msg
                )
            )
        if self._active and not self._heard and not self._deaf_warned:
            self._report_deaf(time.monotonic() - self._active_since_wall)
        if self.cfg.lockstep or not self._active:
            return
        silent = time.monotonic() - self._last_input_wall
        gate = self.executive.gate
        if silent <= self.cfg.stale_after_wall_s:
            gate.silence = None
            return
        if not self._flying() and gate.silence is None:
            return  # nothing flying to hold (idle, planning, complete)
        why = f"no {topics.CLOCK} or state for {silent:.1f} s of wall time"
        first = gate.silence is None
        gate.silence = why
        if first:
            self.get_logger().error(f"stale: {why}; holding zero thrust")
            self._on_silence(why)

    def _report_deaf(self, waited_s: float) -> None:
        """Active for stale_after_wall_s without one input message: say so once (WARN on
        ``<status name>/input``), with each input's publisher count: no publisher is no sim
        on this domain (or one that cannot be reached), one that never sends is stalled."""
        if waited_s <= self.cfg.stale_after_wall_s:
            return
        self._deaf_warned = True
        names = [topics.state_topic(self.spec.chief), topics.state_topic(self.spec.deputy)]
        if not self.cfg.lockstep:
            names.append(topics.CLOCK)
        counts = ", ".join(f"{n} {self.count_publishers(n)}" for n in names)
        domain = self.context.get_domain_id()
        msg = (
            f"nothing heard for {waited_s:.1f} s of wall time (publishers: {counts}): "
            f"is a sim running on ROS domain {domain}?"
        )
        self.get_logger().warn(msg)
        self.diag_pub.publish(
            convert.diagnostics_from_status(
                max(self.boundary.now_s, 0.0), f"{self.status_name}/input", "warn", msg
            )
        )

    def _publish_status(self, now: float, status: GuidanceStatus) -> None:
        self.diag_pub.publish(
            convert.diagnostics_from_status(
                now, self.status_name, status.level, status.message, status.values
            )
        )

    # -- callbacks: message -> core -> messages ---------------------------------------------

    def _refuse(self, topic: str, exc: FormationError) -> None:
        """Count and report a refused message (WARN ``<status name>/input``); never raise."""
        if self.boundary.refuse(topic, exc):
            self.diag_pub.publish(
                self.boundary.diagnostics(self.boundary.now_s, self.status_name, topic)
            )
            self.get_logger().warn(f"refused {topic}: {exc}")

    def _on_state(self, msg) -> None:
        self._heard = True
        self._fault = None  # states flow again: a later silence is a new fault
        latest = self.executive.gate.latest(msg.child_frame_id)
        latest_s = latest[0] if latest else -math.inf
        try:
            s = convert.checked_state(msg, self.boundary, latest_s=latest_s)
        except MessageError as exc:
            step = self._next_step_states(msg, latest_s) if self.cfg.lockstep else None
            if step is not None:  # the sim's next step, further ahead than stale_after_s
                for s in step:
                    self._take_state(s)
                return
            self._refuse(topics.state_topic(msg.child_frame_id or "?"), exc)
            if exc.decoded is None:
                return
            s = exc.decoded  # non-finite: the gate holds thrust at zero and says why
        self._take_state(s)

    def _next_step_states(self, msg, latest_s: float) -> list | None:
        """Lockstep: a state refused only for being more than stale_after_s ahead, while
        this node has answered every step it holds, is the sim's next step (the sim cannot
        step further than one step_s past this node's ack): kept until the chief's and the
        deputy's of that time are both in, then returned together (an empty list while one
        is missing). None for anything else (refused as usual), e.g. a lone far-future state.
        """
        try:
            far = dataclasses.replace(self.boundary, step_s=math.inf)  # any step ahead
            s = convert.checked_state(msg, far, latest_s=latest_s)
        except MessageError:
            return None
        synced = self._synced_time()
        if synced is None or self._acked_t < synced - SAME_TIME_S or s.t_s <= self._acked_t:
            return None  # not waiting on this node's ack: nothing to excuse
        self._ahead[s.name] = s
        pair = [self._ahead.get(n) for n in (self.spec.chief, self.spec.deputy)]
        if any(p is None for p in pair) or not same_time(pair[0].t_s, pair[1].t_s):
            return []
        self._ahead.clear()
        if not self._step_warned:
            self._step_warned = True
            msg = (
                f"lockstep: the sim stepped {s.t_s - self._acked_t:.6g} s (its step_s) from "
                f"t={self._acked_t:.6g} s, more than stale_after_s {self.cfg.stale_after_s:.6g}"
                " s: each step's states are taken as the sim's next step (set stale_after_s "
                ">= the sim's step_s to judge them by it)"
            )
            self.get_logger().warn(msg)
            self.diag_pub.publish(
                convert.diagnostics_from_status(
                    max(self._acked_t, 0.0), f"{self.status_name}/input", "warn", msg
                )
            )
        return pair

    def _take_state(self, s) -> None:
        """An accepted state (or a non-finite one the gate holds for): on to the mode."""
        self.boundary.advance(s.t_s)
        self._last_input_wall = time.monotonic()
        self.executive.gate.silence = None
        if self.cfg.lockstep:
            self._on_state_lockstep(s)
        else:
            self._on_synced_state(s)

    def _on_clock(self, msg) -> None:
        self._heard = True
        try:
            t = convert.checked_clock(msg, self.boundary)
        except MessageError as exc:
            self._refuse(topics.CLOCK, exc)
            return
        self.boundary.advance(t)
        self._last_input_wall = time.monotonic()
        if not self.cfg.lockstep:  # lockstep acts on states only: the sim waits for them
            self._on_sim_time(t)

    def _on_fault(self, why: str) -> None:
        """A state publisher went silent or died (DDS deadline or liveliness event): hold.
        Silence is expected, not a fault, while inactive or, in lockstep, while the sim
        waits for this node's own ack."""
        if not self._active or why == self._fault:
            return  # inactive, or the same silence reported again (deadlines repeat)
        if self.cfg.lockstep and "deadline" in why:
            t = self._synced_time()
            if t is None or t > self._acked_t:
                return  # the sim waits for us
        self._fault = why
        self.get_logger().error(why)
        self.hold(why, "error")

    def _on_start_service(self, _req, resp):
        if not self._active:
            resp.success, resp.message = False, "start refused: the node is not active"
        else:
            resp.success, resp.message = self._start()
        return resp

    # -- lockstep ---------------------------------------------------------------------------

    def _synced_time(self) -> float | None:
        """The sim time of which both states are in (the executive's gate), or None."""
        sync = self.executive.gate.synchronized()
        return None if sync is None else sync[0]

    def _ack(self, t: float) -> None:
        self.ack_pub.publish(convert.ack_from_time(t, self.status_name))
        self._acked_t = max(self._acked_t, t)

    def _on_state_lockstep(self, s) -> None:
        """Act once per sim time, on both states of that time, then ack it."""
        self._feed(s)
        t = self._synced_time()
        if t is None or t < self._acked_t:
            return
        if t == self._acked_t:
            # The sim offers its first states again until answered: the ack was lost. (Not
            # the command: the gate below held it until the sim's reader matched, and sent
            # again it would reach a sim that may have stepped on, late.)
            self._ack(t)
            return
        if not self._first_output_ok:
            # Discovery is per topic: a command sent before the sim's subscription matched
            # would be lost while its ack arrived (a recorder's reader matched first counts
            # for nothing), and an ack before a recorder's matched is missing from its bag.
            # Wait; the sim offers these states again.
            acks = reaches_peer(
                self,
                self.ack_pub,
                self._ack_spec,
                topics.state_topic(self.spec.deputy),
                self.cfg.min_ack_subscribers,
            )
            if not (acks and self._outputs_matched()):
                self.get_logger().info(
                    "lockstep: waiting for the sim's readers before the first output",
                    throttle_duration_sec=5.0,
                )
                return
            self._first_output_ok = True
        if not self._active:
            self._on_sim_time(t)  # inactive: report, hold (zero thrust), let the sim go on
            self._ack(t)
            return
        self._lockstep_step(t)


class ImpulsiveGuidanceNode(GuidanceNodeBase):
    """Two-impulse guidance (stm, stm_corrected): start request -> plan in a worker thread ->
    latched burn schedule -> stages and the achieved errors at t_f on /diagnostics."""

    def __init__(
        self,
        *,
        context: object = None,
        cli_args: list[str] | None = None,
        planner: Planner | None = None,
    ) -> None:
        self._planner = planner  # read by _init_mode, during the base's __init__
        super().__init__(context=context, cli_args=cli_args)

    def _init_mode(self) -> None:
        self._lock = threading.Lock()  # the core is shared with the planning worker
        sc, kw = self.scenario, {"planner": self._planner} if self._planner is not None else {}
        if sc is not None and sc.mission is not None:  # one executive per phase, in turn
            method = self.spec.method if self.spec.method != sc.maneuver.method else None
            kw["phases"] = mission_tasks(sc, self.spec.deputy, method)
        executive = MissionExecutive if "phases" in kw else GuidanceExecutive
        self.core = self.executive = executive(
            self.spec, self.cfg.stale_after_s, self.cfg.plan_lead_s, **kw
        )
        self._lockstep_plan_t: float | None = None  # the step a lockstep plan answers
        self._last_report: tuple[float, float, str] | None = None  # sim, wall, message
        self._plan_gen = 0  # a hold or cleanup makes a plan in progress stale
        # Statuses keep coming while sim time stands still (a holding sim, planning).
        self._owned.append(
            self.create_timer(
                self.cfg.status_wall_period_s,
                self._heartbeat,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
        )

    def _activate(self) -> None:
        with self._lock:
            # Plan on the first usable states from here (a reactivation replans from fresh
            # states), or wait for a start request.
            self.core.start_pending = self.cfg.autostart

    def hold(self, why: str, level: str = "warn") -> None:
        with self._lock:
            self._plan_gen += 1
            cancel = self.core.hold(why)
            now = self.core.now_s if math.isfinite(self.core.now_s) else 0.0
            if cancel:
                self.schedule_pub.publish(convert.schedule_from_burns(self.spec.deputy, now, []))
            status = self.core.status()
        self._ack_plan()  # a lockstep sim waiting for the plan coasts on
        self.get_logger().warn(status.message)
        if status.holding:
            status = dataclasses.replace(status, level=level)  # "error" for a fault
        self._publish_status(now, status)
        self._last_report = (now, time.monotonic(), status.message)

    def _release(self) -> None:
        if hasattr(self, "_lock"):
            with self._lock:
                self._plan_gen += 1  # a plan worker still running publishes nothing
        super()._release()

    def _feed(self, s) -> None:
        with self._lock:
            self.core.on_state(s.name, s.t_s, s.vector)

    def _outputs_matched(self) -> bool:
        return self.schedule_pub.get_subscription_count() >= 1

    def _lockstep_step(self, t: float) -> None:
        with self._lock:
            pending = self._active and self.core.start_pending
            decision = self.core.request_start(wait=True) if pending else None
        if decision is not None and decision.accepted:
            self._lockstep_plan_t = t
            self._spawn_planner(decision.t0_s, decision.states0)
        self._on_sim_time(t)
        if self.core.phase != "planning":
            self._ack(t)  # while planning, the plan worker acks once the schedule is out

    def _set_method(self, method: object) -> str:
        try:
            method = _check_method(method)
        except ValueError as exc:
            return str(exc)
        if methods.is_continuous(method):
            return "method can change only between stm and stm_corrected"
        with self._lock:
            if self.core.phase in ("planning", "executing"):
                return f"method cannot change while {self.core.phase}"
            self.core.method = method
        return ""

    def _start(self) -> tuple[bool, str]:
        """A start request (service or parameter): (accepted, message)."""
        with self._lock:
            decision = self.core.request_start()
            status = self.core.status()
            now = self.core.now_s
        if decision.accepted:
            self._spawn_planner(decision.t0_s, decision.states0)
        else:
            self.get_logger().warn(decision.message)
            status = dataclasses.replace(status, level="warn", message=decision.message)
        # Before the first /clock the core's time is -inf: stamp such a status 0.
        self._publish_status(now if math.isfinite(now) else 0.0, status)
        return decision.accepted, decision.message

    def _on_synced_state(self, s) -> None:
        with self._lock:
            self.core.on_state(s.name, s.t_s, s.vector)
            pending = self._active and self.core.start_pending
            decision = self.core.request_start(wait=True) if pending else None
        if decision is not None and decision.accepted:
            self._spawn_planner(decision.t0_s, decision.states0)
        self._on_sim_time(s.t_s)

    def _spawn_planner(self, t0: float, states0) -> None:
        self.get_logger().info(f"planning {self.core.method} from t={t0:.1f}s")
        gen = self._plan_gen
        threading.Thread(target=self._plan_worker, args=(t0, states0, gen), daemon=True).start()

    def _plan_worker(self, t0: float, states0, gen: int) -> None:
        try:
            plan = self.core.compute_plan(t0, states0)
            end = self.cfg.run_end_s
            if end > 0 and plan.t_final_s > end + SAME_TIME_S:
                # A restarted node plans a new window from now: refuse one the run cannot
                # finish rather than fly it and never reach t_f.
                raise PlanningError(
                    f"plan ends at t={plan.t_final_s:.1f}s, after the run ends at "
                    f"t={end:.1f}s (run_end_s)"
                )
        except Exception as exc:  # any failure must leave "planning", or the node sticks
            why = str(exc) if isinstance(exc, FormationError) else repr(exc)
            with self._lock:
                if gen != self._plan_gen:
                    return  # held or cleaned up meanwhile: the failure is moot
                self.core.plan_failed(why)
            self.get_logger().error(f"planning failed: {why}")
            self._ack_plan()  # answered: the sim coasts on, the failure is on diagnostics
            return
        # The schedule is latched, but a reader that matches only after this node has
        # exited (a short flight, a loaded machine) never gets it: wait for the readers
        # the launcher asked for (the sim, a recorder, a viewer), at most SCHEDULE_WAIT_S.
        deadline = time.monotonic() + SCHEDULE_WAIT_S
        while (
            self.context.ok()
            and self.schedule_pub.get_subscription_count() < self.cfg.min_schedule_subscribers
            and time.monotonic() < deadline
        ):
            time.sleep(0.02)
        if not self.context.ok():
            return
        with self._lock:
            if gen != self._plan_gen:
                return  # held (deactivated) or cleaned up while planning: discard the plan
            # Decide and publish under the lock so a cancel cannot overtake the schedule.
            decision = self.core.plan_ready(plan, self.cfg.execute_late_plans)
            if decision.execute:
                self.schedule_pub.publish(
                    convert.schedule_from_burns(self.core.deputy, plan.t0_s, plan.burns)
                )
        self._ack_plan()  # the sim waits at the planning step for this schedule
        log = self.get_logger()
        (log.info if decision.execute else log.error)(decision.message)

    def _ack_plan(self) -> None:
        if self.cfg.lockstep and self._lockstep_plan_t is not None:
            t, self._lockstep_plan_t = self._lockstep_plan_t, None
            self._ack(t)

    def _on_sim_time(self, now: float) -> None:
        with self._lock:
            self.core.on_clock(now)
            cancel = self.core.check()
            if cancel:
                self.schedule_pub.publish(convert.schedule_from_burns(self.spec.deputy, now, []))
            status = self.core.status()
        if cancel:
            self.get_logger().error(status.message)
        self._report(now, status)

    def _flying(self) -> bool:
        return self.core.phase == "executing"

    def _on_silence(self, why: str) -> None:
        with self._lock:
            cancel = self.core.check()  # the gate reports the silence: executing -> holding
            if cancel:
                self.schedule_pub.publish(
                    convert.schedule_from_burns(self.spec.deputy, self.core.now_s, [])
                )
            status = dataclasses.replace(self.core.status(), level="stale")
        self._report(self.core.now_s if math.isfinite(self.core.now_s) else 0.0, status, True)

    def _heartbeat(self) -> None:
        with self._lock:
            status = self.core.status()
            now = self.core.now_s
        # Skip only when a status went out within the last half period (gaps <= 1 period).
        if self._last_report is None or (
            time.monotonic() - self._last_report[1] >= 0.5 * self.cfg.status_wall_period_s
        ):
            self._report(now if math.isfinite(now) else 0.0, status, force=True)

    def _report(self, now: float, status: GuidanceStatus, force: bool = False) -> None:
        """Publish on a change of message, every status_period_s of sim time, or forced."""
        last = self._last_report
        if (
            force
            or last is None
            or status.message != last[2]
            or now - last[0] >= self.cfg.status_period_s
        ):
            self._publish_status(now, status)
            self._last_report = (now, time.monotonic(), status.message)


class ContinuousGuidanceNode(GuidanceNodeBase):
    """Continuous control (lyapunov, mean_oe_feedback): every ``control_period_s`` of deputy
    states an ECI acceleration command and a status with V, its terms and the errors."""

    _last_cmd_msg = None  # the last accel_cmd, sent again when the sim offers its time again
    _last_cmd_wall = 0.0  # monotonic wall s it was last published

    def _init_mode(self) -> None:
        try:
            cfg = ContinuousConfig.from_spec(self.spec, self.cfg.stale_after_s)
        except ScenarioError as exc:
            raise ParameterError(f"parameters of method {self.spec.method}: {exc}") from None
        period = declare(self, "control_period_s", cfg.control_period_s, "sim s")
        if not (math.isfinite(period) and period > 0):
            raise ParameterError(f"parameter control_period_s: must be > 0, got {period}")
        cfg = dataclasses.replace(cfg, control_period_s=float(period))
        self.ccore = self.executive = ContinuousGuidanceExecutive(self.spec, cfg)
        # The first command must not be lost to a subscriber still matching (the sim
        # holding for it, a recorder): commands are volatile.
        self.min_cmd_subscribers = int(
            declare(
                self,
                "min_cmd_subscribers",
                1,
                "accel_cmd readers before the first (lockstep: the sim's among them)",
            )
        )
        self._last_cmd_t = -1e18
        self._clock_t0: float | None = None  # first /clock: stale checks count from it

    def _activate(self) -> None:
        pass  # the next due step commands from the latest states

    def hold(self, why: str, level: str = "warn") -> None:
        now = self._now_s if math.isfinite(self._now_s) else 0.0
        if hasattr(self.ccore, "hold"):
            out = self.ccore.hold(now, why, level)  # accounts the thrust integral too
        else:  # an executive without one (collocation): zero thrust, the same status
            status = GuidanceStatus(level, f"holding zero thrust: {why}", {}, "holding", True)
            out = ControlStep(now, np.zeros(3), status)
        self._last_cmd_msg = convert.accel_cmd_from_vector(now, out.accel_eci_mps2)
        self.cmd_pub.publish(self._last_cmd_msg)
        self._last_cmd_wall = time.monotonic()
        self._last_cmd_t = max(self._last_cmd_t, now)
        self._publish_status(now, out.status)
        self.get_logger().warn(out.message)

    def _feed(self, s) -> None:
        self._now_s = max(self._now_s, s.t_s)
        self.ccore.on_state(s.name, s.t_s, s.vector)

    def _outputs_matched(self) -> bool:
        return reaches_peer(
            self,
            self.cmd_pub,
            self._cmd_spec,
            topics.state_topic(self.spec.deputy),
            self.min_cmd_subscribers,
        )

    def _resend(self, t: float) -> None:
        """The command for sim time t again, if it was the last and went out RESEND_AFTER_S
        ago or more."""
        if (
            self._last_cmd_msg is not None
            and same_time(self._last_cmd_t, t)
            and time.monotonic() - self._last_cmd_wall >= RESEND_AFTER_S
        ):
            self.cmd_pub.publish(self._last_cmd_msg)
            self._last_cmd_wall = time.monotonic()

    def _due(self, t: float) -> bool:
        return t - self._last_cmd_t >= self.ccore.config.control_period_s - 1e-6

    def _lockstep_step(self, t: float) -> None:
        if not self._due(t):
            self._ack(t)
            return
        status = self._control(t, publish_status=False)
        self._ack(t)
        # After the ack, while the sim steps: off the sim's critical path.
        self._publish_status(t, status)
        if hasattr(self.ccore, "prefetch"):  # not collocation's executive
            self.ccore.prefetch(t + self.ccore.config.control_period_s)

    def _set_method(self, method: object) -> str:
        return "method can change only between stm and stm_corrected"

    def _start(self) -> tuple[bool, str]:
        return False, f"method {self.spec.method} runs continuously; nothing to start"

    def _on_synced_state(self, s) -> None:
        self._feed(s)
        if self._active and self.ccore.synchronized(s.t_s) and not self._due(s.t_s):
            # A holding sim offers its states again until its first command arrives: that
            # command went to other readers only (a recorder's matched first). Again.
            self._resend(s.t_s)
            return
        # Control once both states of a step are in, whichever topic arrives last.
        if self._active and self.ccore.synchronized(s.t_s) and self._due(s.t_s):
            if self._last_cmd_t < -1e17 and (
                self.cmd_pub.get_subscription_count() < self.min_cmd_subscribers
            ):
                return  # the sim holds at t0 and republishes the states: retry then
            self._control(s.t_s)

    def _on_sim_time(self, now: float) -> None:
        # States stop arriving or go stale: command zero thrust and say why (not at
        # start-up, where /clock may come a moment before the first states).
        self._now_s = max(self._now_s, now)
        if self._clock_t0 is None:
            self._clock_t0 = now
        if not self._active:
            return  # inactive: the zero command of the hold stands
        if now - max(self._last_cmd_t, self._clock_t0) > self.ccore.config.stale_after_s:
            self._control(now)

    def _flying(self) -> bool:
        return self._last_cmd_t > -1e17  # commanding since the first states

    def _on_silence(self, why: str) -> None:
        self._control(max(self.boundary.now_s, self._last_cmd_t))  # zero thrust, says why

    def _control(self, now: float, publish_status: bool = True) -> GuidanceStatus:
        """Command from the latest states; the status is published too unless the caller
        publishes it (lockstep: after its ack). Returns the status."""
        out = self.ccore.step(now)
        self._last_cmd_msg = convert.accel_cmd_from_vector(now, out.accel_eci_mps2)
        self.cmd_pub.publish(self._last_cmd_msg)
        self._last_cmd_wall = time.monotonic()
        self._last_cmd_t = now
        if publish_status:
            self._publish_status(now, out.status)
        if out.holding:
            self.get_logger().warn(out.message, throttle_duration_sec=5.0)
        return out.status


def _ros_default(value: object) -> object:
    """A parameter default ROS can type: lists of ints, floats as floats."""
    if isinstance(value, tuple):
        return [int(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(make_node, args))


if __name__ == "__main__":
    main()
