"""formation-viz: the visualization shell (states + schedules -> Path and MarkerArray).

Subscribes to the chief's ECI state, each deputy's relative state and burn schedule (topic
table, msgs_py.topics) and publishes ``/<dep>/relative_path`` and ``/formation/markers`` in
the chief's LVLH frame, every ``publish_every_s`` sim seconds and at the scenario's end.

Parameters: ``scenario`` (name or path), ``path_every_s`` (sim s between kept path samples,
0 = every state), ``path_max_points`` (5000), ``publish_every_s`` (sim s, 100),
``publish_min_wall_s`` (wall s, 0.2: at most one publish per that much wall time, however fast
the sim runs; the end of the scenario is always published).

Off the critical path of a lockstep flight (hundreds of steps per wall second): the node
takes its input messages in batches, every ``TAKE_PERIOD_S`` of wall time at most, instead
of waking for each one, and builds only the new poses of its growing paths.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node

from formation_guidance.errors import FormationError, ParameterError
from formation_guidance.propagator import Burn
from formation_guidance.scenario import load_scenario
from formation_guidance.viz import BurnArrow, TrajectoryHistory, burn_arrow, target_orbits
from msgs_py import convert, topics, viz_msgs
from msgs_py.node_common import (
    declare,
    publisher,
    run_node,
    spin_once,
    subscription,
    take_pending,
    wait_subscriptions,
)

NODE_NAME = "formation_viz"
TAKE_PERIOD_S = 0.05  # wall s between batches of input messages (queues hold 100 per topic)


class VizNode(Node):
    """States and schedules in, the relative paths and the formation markers out."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.scenario = load_scenario(
            declare(self, "scenario", "canx45_ato1000_ato500", "name or path")
        )
        every = float(declare(self, "path_every_s", 0.0, "sim s between path samples"))
        max_points = int(declare(self, "path_max_points", 5000, "oldest dropped beyond"))
        self.publish_every_s = float(declare(self, "publish_every_s", 100.0, "sim s"))
        self.publish_min_wall_s = float(
            declare(self, "publish_min_wall_s", 0.2, "wall s between publishes at least")
        )
        if every < 0 or max_points < 2 or not self.publish_every_s > 0:
            raise ParameterError(
                "parameters path_every_s >= 0, path_max_points >= 2, publish_every_s > 0: "
                f"got {every}, {max_points}, {self.publish_every_s}"
            )
        if not (np.isfinite(self.publish_min_wall_s) and self.publish_min_wall_s >= 0):
            raise ParameterError(
                f"parameter publish_min_wall_s: must be >= 0, got {self.publish_min_wall_s}"
            )
        sc = self.scenario
        self.frame = topics.lvlh_frame(sc.chief_name)
        self.deputies = [d.name for d in sc.deputies]
        self.histories = {d: TrajectoryHistory(every, max_points) for d in self.deputies}
        self.current: dict[str, np.ndarray] = {}
        self.targets = {d: x[:, :3] for d, x in target_orbits(sc).items()}
        self.pending: dict[str, list[Burn]] = {d: [] for d in self.deputies}
        self.arrows: list[BurnArrow] = []
        self.chief_state: np.ndarray | None = None
        self.t_s = 0.0
        self._last_publish = -np.inf
        self._last_publish_wall = -np.inf
        self._published_end = False
        self._pose_cache: dict[str, dict] = {d: {} for d in self.deputies}
        table = topics.TopicIndex.of(sc.chief_name, self.deputies)
        Role = topics.Role
        self.path_pubs = {
            d: publisher(self, table.get(Role.RELATIVE_PATH, d)) for d in self.deputies
        }
        self.marker_pub = publisher(self, table.get(Role.FORMATION_MARKERS))
        self._subs = [subscription(self, table.get(Role.STATE, sc.chief_name), self._on_chief)]
        for d in self.deputies:
            self._subs.append(
                subscription(
                    self,
                    table.get(Role.RELATIVE_STATE, d),
                    lambda m, d=d: self._on_relative(d, m),
                )
            )
            self._subs.append(
                subscription(
                    self, table.get(Role.BURN_SCHEDULE, d), lambda m, d=d: self._on_schedule(d, m)
                )
            )

    def spin(self, executor) -> None:
        """Wait on the input subscriptions alone, take what came in (node_common), then let
        TAKE_PERIOD_S pass before the next wait, so that a fast sim's messages are taken in
        batches; the executor (parameter services) spins once per round."""
        executor.add_node(self)
        while self.context.ok():
            wait_subscriptions(self.context, self._subs, TAKE_PERIOD_S)
            try:
                take_pending(self._subs)
            except (FormationError, ValueError) as exc:  # one bad message never ends it
                self.get_logger().warn(f"message refused: {exc}", throttle_duration_sec=1.0)
            spin_once(self, executor, 0.0)
            time.sleep(TAKE_PERIOD_S)

    def _on_chief(self, msg) -> None:
        self.chief_state = convert.state_from_odometry(msg).vector

    def _on_schedule(self, deputy: str, msg) -> None:
        _, _, burns = convert.burns_from_schedule(msg)
        self.pending[deputy] = sorted(burns, key=lambda b: b.t_start_s)
        # A new schedule replaces the old one's future burns; drawn ones stay.

    def _on_relative(self, deputy: str, msg) -> None:
        s = convert.state_from_odometry(msg)
        if not np.all(np.isfinite(s.r_m)):
            return
        self.histories[deputy].add(s.t_s, s.r_m)
        self.current[deputy] = s.r_m
        self.t_s = max(self.t_s, s.t_s)
        due = [b for b in self.pending[deputy] if b.t_start_s <= s.t_s]
        if due and self.chief_state is not None:
            for b in due:
                self.arrows.append(burn_arrow(deputy, b, self.chief_state, s.r_m))
            self.pending[deputy] = [b for b in self.pending[deputy] if b not in due]
        at_end = s.t_s >= self.scenario.t_final_s - 1e-6
        now = time.monotonic()
        due = (
            s.t_s - self._last_publish >= self.publish_every_s
            and now - self._last_publish_wall >= self.publish_min_wall_s
        )
        if due or (at_end and not self._published_end):
            self._published_end = self._published_end or at_end
            self._last_publish_wall = now
            self.publish()

    def publish(self) -> None:
        self._last_publish = self.t_s
        for d, hist in self.histories.items():
            if hist.times_s:
                self.path_pubs[d].publish(
                    viz_msgs.path_from_positions(
                        self.t_s, self.frame, hist.times_s, hist.positions_m, self._pose_cache[d]
                    )
                )
        scene = viz_msgs.FormationScene(
            t_s=self.t_s,
            frame_id=self.frame,
            chief=self.scenario.chief_name,
            deputies=dict(self.current),
            target_orbits=self.targets,
            burns=tuple(self.arrows),
        )
        self.marker_pub.publish(viz_msgs.marker_array_from_scene(scene))


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(VizNode, args))


if __name__ == "__main__":
    main()
