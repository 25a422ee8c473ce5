"""A destroyed guidance node leaves nothing on the domain: rclpy's LifecycleNode keeps its
state machine, which holds the node's handle and so its DDS participant, after
``destroy_node`` (node_common.ReleasesStateMachine destroys it too). Without that, every
in-process test left a ghost ``formation_guidance`` whose lifecycle services took later
clients' requests and never answered."""

from __future__ import annotations

import time

import pytest
import yaml
from common import init_test_context, wait_for
from sample_scenarios import SCENARIO

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("managed", [False, True])
def test_destroyed_guidance_node_leaves_no_participant(tmp_path, managed) -> None:
    import rclpy

    from formation_guidance.guidance_node import make_node

    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    context = init_test_context()
    args = ["--ros-args", "-p", f"scenario:={path}", "-p", f"managed:={str(managed).lower()}"]
    node = make_node(context=context, cli_args=args)
    name = node.get_name()
    node.destroy_node()
    rclpy.try_shutdown(context=context)

    # A probe and a control node in two more contexts: once the probe sees the control, the
    # graph is populated, and a ghost would be in it too.
    probe_ctx, control_ctx = init_test_context(), init_test_context()
    probe = rclpy.create_node("teardown_probe", context=probe_ctx)
    control = rclpy.create_node("teardown_control", context=control_ctx)
    try:
        wait_for(lambda: "teardown_control" in probe.get_node_names(), 30)
        time.sleep(1.0)  # announcements of any other participant arrive alike
        assert name not in probe.get_node_names()
        assert probe.count_services(f"/{name}/get_state") == 0
    finally:
        for n, c in ((probe, probe_ctx), (control, control_ctx)):
            n.destroy_node()
            rclpy.try_shutdown(context=c)
