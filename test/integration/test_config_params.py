"""Every config/*.params.yaml loads into its node with ``--ros-args --params-file``: the node
(started managed, then configured through its lifecycle service) holds each key of the file
with the file's value, so a misspelt or mistyped key fails here instead of being ignored."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from common import init_test_context, start_test_node, stop_process

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[2] / "config"
MODULES = {
    "formation_sim": "formation_sim.sim_node",
    "formation_guidance": "formation_guidance.guidance_node",
    "formation_recorder": "msgs_py.recorder_node",
}
FILES = sorted(CONFIG.glob("*.params.yaml"))


def test_each_node_has_a_params_file() -> None:
    nodes = {next(iter(yaml.safe_load(f.read_text()))) for f in FILES}
    assert nodes == set(MODULES)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_params_file_loads_into_its_node(path: Path, tmp_path: Path) -> None:
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import parameter_value_to_python

    from msgs_py.lifecycle_client import LifecycleClient

    ((node_name, body),) = yaml.safe_load(path.read_text()).items()
    want = body["ros__parameters"]
    override = {"managed": True}
    if node_name == "formation_recorder":
        override["bag"] = str(tmp_path / "bag")  # not in the repository
    proc = start_test_node(
        node_name, MODULES[node_name], override, log_dir=tmp_path, params_file=path
    )
    context = init_test_context()
    node = rclpy.create_node("params_file_test", context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        life = LifecycleClient(node, ex, node_name, alive=proc.running)
        life.change_state("configure", 60)  # declares and checks every parameter
        client = node.create_client(GetParameters, f"/{node_name}/get_parameters")
        names = sorted(want)
        future = client.call_async(GetParameters.Request(names=names))
        ex.spin_until_future_complete(future, timeout_sec=30)
        got = dict(zip(names, map(parameter_value_to_python, future.result().values), strict=True))
        for key, value in want.items():
            if key in override:
                continue
            assert got[key] == value, (key, got[key], value, proc.log_tail())
        life.change_state("shutdown")
    finally:
        stop_process(proc, timeout=10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
