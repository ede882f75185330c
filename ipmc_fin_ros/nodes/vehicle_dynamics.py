"""``vehicle_dynamics``: the fish-sized body driven by the fins' wrenches (namespace ``/vehicle``).

Integrates Fossen's 3-DOF model (:class:`ipmc_fin_ros.vehicle.Vehicle3DOF`, added mass inside the
mass matrix) over each clock tick with the wrenches the fins published for the previous tick
(``/fin/<side>/wrench``), and publishes

* ``/vehicle/odom`` (``nav_msgs/Odometry``): pose in ``odom`` (ENU, REP 105), twist in
  ``base_link`` (FLU, REP 103) — the fins read their free-stream speed from it;
* ``/tf``: ``odom -> base_link``; ``/tf_static``: ``base_link -> fin_<side>_link``.

The vehicle starts at the origin of ``odom`` facing +x (east).
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import TransformStamped, WrenchStamped
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage

from ipmc_fin_ros.nodes.common import (
    LATCHED_QOS,
    SpecParameters,
    SteppedNode,
    diagnostic_status,
    graph_qos,
    header,
    run_node,
)
from ipmc_fin_ros.params import VEHICLE
from ipmc_fin_ros.vehicle import FinWrench, Vehicle3DOF, load_vehicle_params
from ipmc_fin_ros.vehicle.frames import quaternion_from_yaw


class VehicleDynamics(SteppedNode):
    """Vehicle body node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("vehicle_dynamics", lockstep=True, step_period=0.01)
        self.p = SpecParameters(self, VEHICLE)
        self.lockstep = self.p["lockstep"]
        self.step_period = self.p["step_period"]
        self.params = load_vehicle_params(self.p["vehicle_config"] or None)
        self.vehicle = Vehicle3DOF(self.params)
        self.vehicle.set_pose_enu(0.0, 0.0, 0.0)
        self.fins = list(self.p["fins"])
        self.odom_frame = self.p["odom_frame"]
        self.base_frame = self.p["base_frame"]
        self.wrenches: dict[str, FinWrench] = {s: FinWrench() for s in self.fins}
        self.bad_wrenches = 0
        for side in self.fins:
            self.add_input(WrenchStamped, f"/fin/{side}/wrench")
        self.odom_pub = self.create_publisher(Odometry, "odom", graph_qos(self.lockstep))
        self.tf_pub = self.create_publisher(TFMessage, "/tf", graph_qos(self.lockstep))
        self.tf_static_pub = self.create_publisher(TFMessage, "/tf_static", LATCHED_QOS)
        if self.p["publish_tf"]:
            self._publish_static()
        self.start_stepping()
        self.get_logger().info(f"vehicle {self.params.name}: mass {self.params.mass:g} kg, fins "
                               f"{', '.join(self.fins)}")

    def _publish_static(self) -> None:
        tfs = []
        for side in self.fins:
            pos = self.params.fins[side]
            t = TransformStamped(header=header(0, self.base_frame),
                                 child_frame_id=f"fin_{side}_link")
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (
                float(pos[0]), float(pos[1]), float(pos[2]))
            t.transform.rotation.w = 1.0
            tfs.append(t)
        self.tf_static_pub.publish(TFMessage(transforms=tfs))

    def on_step(self, stamp_ns: int, dt: float, inputs: dict[str, Any]) -> None:
        for side in self.fins:
            w = inputs.get(f"/fin/{side}/wrench")
            if w is None:
                continue
            f, t = w.wrench.force, w.wrench.torque
            vals = (f.x, f.y, f.z, t.x, t.y, t.z)
            if all(math.isfinite(v) for v in vals):
                self.wrenches[side] = FinWrench(force=(f.x, f.y, f.z), torque=(t.x, t.y, t.z))
            else:
                self.bad_wrenches += 1
                self.wrenches[side] = FinWrench()
        if dt > 0:
            st = self.vehicle.step(dt, self.wrenches)
        else:
            st = self.vehicle.state
        odom = Odometry(header=header(stamp_ns, self.odom_frame), child_frame_id=self.base_frame)
        odom.pose.pose.position.x = st.x
        odom.pose.pose.position.y = st.y
        qx, qy, qz, qw = quaternion_from_yaw(st.yaw)
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        odom.twist.twist.linear.x = st.u
        odom.twist.twist.linear.y = st.v
        odom.twist.twist.angular.z = st.r
        self.odom_pub.publish(odom)
        if self.p["publish_tf"]:
            tf = TransformStamped(header=header(stamp_ns, self.odom_frame),
                                  child_frame_id=self.base_frame)
            tf.transform.translation.x = st.x
            tf.transform.translation.y = st.y
            r = tf.transform.rotation
            r.x, r.y, r.z, r.w = qx, qy, qz, qw
            self.tf_pub.publish(TFMessage(transforms=[tf]))
        if self.step_index % max(1, int(round(1.0 / self.step_period))) == 0:
            level = DiagnosticStatus.OK if not self.bad_wrenches else DiagnosticStatus.WARN
            msg = "running" if not self.bad_wrenches else f"{self.bad_wrenches} non-finite wrenches"
            self.publish_diagnostics([diagnostic_status(
                f"{self.get_fully_qualified_name()}: vehicle", self.base_frame, level, msg,
                {"speed_m_s": st.u, "yaw_rad": st.yaw, "yaw_rate_rad_s": st.r,
                 "x_m": st.x, "y_m": st.y, "steps": self.step_index,
                 "non_finite_wrenches": self.bad_wrenches,
                 "step_wall_time_max_ms": self.step_wall_time_max * 1e3})], stamp_ns)


def main(args: list[str] | None = None) -> int:
    """Run the ``vehicle_dynamics`` node (``--ros-args -r __ns:=/vehicle``)."""
    return run_node(VehicleDynamics, args, doc=__doc__, specs=VEHICLE)


if __name__ == "__main__":
    raise SystemExit(main())
