"""fin_plant's run-time parameters over the real SetParameters service of a running node."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import rclpy
import rclpy.executors
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from ros_helpers import call_answered

from ipmc_fin_ros.nodes.parameters import parameter_value


@pytest.fixture(scope="module")
def plant():
    cmd = [sys.executable, "-c",
           "import sys; from ipmc_fin_ros.nodes.fin_plant import main; sys.exit(main())",
           "--ros-args", "-r", "__ns:=/fin/left", "-p", "side:=left", "-p", "lockstep:=false",
           "-p", "use_vehicle_speed:=false"]
    proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    ctx = rclpy.Context()                        # own context: other tests may hold the default
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_plant_params", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    set_cli = node.create_client(SetParameters, "/fin/left/fin_plant/set_parameters")
    get_cli = node.create_client(GetParameters, "/fin/left/fin_plant/get_parameters")
    assert set_cli.wait_for_service(timeout_sec=30.0), "fin_plant did not come up"
    assert get_cli.wait_for_service(timeout_sec=10.0)

    def call(cli, req):  # parameter get/set may be repeated: resent until answered
        return call_answered(cli, req, lambda: executor.spin_once(timeout_sec=0.01), 10.0)

    def set_(name, value):
        msg = ParameterMsg(name=name, value=parameter_value(value))
        req = SetParameters.Request(parameters=[msg])
        return call(set_cli, req).results[0]

    def get(name):
        return call(get_cli, GetParameters.Request(names=[name])).values[0]

    yield proc, set_, get
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    proc.terminate()
    proc.wait(timeout=10)


@pytest.mark.parametrize("name,value,words", [
    ("thickness", "thin", ["thickness", "number"]),
    ("thickness", 1.0, ["thickness", "[1e-05, 0.005] or 0"]),
    ("thickness", float("nan"), ["thickness", "finite"]),
    ("youngs_modulus", -5.0, ["youngs_modulus", "below"]),
    ("substeps", 5, ["substeps", "read-only"]),
    ("design", "scarus_frenatus", ["design", "read-only"]),
])
def test_bad_values_are_refused_with_the_reason(plant, name, value, words):
    proc, set_, get = plant
    before = get(name)
    res = set_(name, value)
    assert not res.successful
    for w in words:
        assert w in res.reason, res.reason
    assert get(name) == before                    # unchanged
    assert proc.poll() is None                    # and the node survives


def test_valid_change_is_applied_and_an_integer_is_taken_for_a_float(plant):
    proc, set_, get = plant
    assert set_("thickness", 0.3e-3).successful
    assert get("thickness").double_value == pytest.approx(0.3e-3)
    res = set_("speed_override", 0)               # what `ros2 param set ... 0` sends
    assert res.successful, res.reason
    assert get("speed_override").double_value == 0.0
    assert proc.poll() is None
