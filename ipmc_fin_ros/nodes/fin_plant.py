"""``fin_plant``: one simulated IPMC fin (one per fin, namespaced ``<vehicle>/fin/<side>``).

Steps :class:`ipmc_fin_ros.sim.plant_core.PlantCore` (the physics core's time-domain model) under
the waveform the simulated amplifier applies (``drive``, ``ipmc_fin_msgs/DriveWaveform``) and the
vehicle's speed through the water (``<vehicle>/vehicle/water_velocity``), and publishes

* ``state`` (``ipmc_fin_msgs/FinState``), one per ``state_period`` (default 10 ms, ten per 100 ms
  tick, each stamped with its own sample time): the instantaneous drive voltage, tip deflection,
  flapping angle, thrust... at that instant, plus the thrust averaged over the sample period. In
  lockstep a tick's samples leave together at the tick; in real time they are paced over the
  following tick, one per sample period of wall time, as a sensor would stream them
  (:class:`ipmc_fin_ros.sim.plant_logic.SamplePacer`);
* ``wrench`` (``geometry_msgs/WrenchStamped``, frame ``<prefix>fin_<side>_link``), one per tick:
  the hydrodynamic force averaged over the tick and its moment about the fin root.

The simulated rig refuses what a real one could not do: a waveform beyond the amplifier's rail
(``amplifier_rail``) is clipped to it, a non-finite one gives 0 V, a waveform stamped in the
future of the clock is refused, and more than one publisher on ``drive`` is warned about; all are
counted in ``/diagnostics``.

``youngs_modulus`` and ``thickness`` can be changed at run time (``ros2 param set``): the model is
rebuilt with the new value and keeps its modal state, so the drive sees its resonance move.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from ipmc_fin_ros.core import WARN, Diagnostic, annotate, join_ns
from ipmc_fin_ros.nodes.convert import marker_msg
from ipmc_fin_ros.nodes.parameters import SpecParameters
from ipmc_fin_ros.nodes.run import run
from ipmc_fin_ros.nodes.stepped import StepHost, frame_prefix, vehicle_namespace
from ipmc_fin_ros.params import FIN_PLANT
from ipmc_fin_ros.physics.simulator import warm_up_kernels
from ipmc_fin_ros.sim.cores import apply_plant_params, base_design, plant_core
from ipmc_fin_ros.sim.plant_logic import SamplePacer
from ipmc_fin_ros.sim.values import WaveformValue


class FinPlant(Node):
    """Simulated fin node (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("fin_plant", **kwargs)
        self.p = SpecParameters(self, FIN_PLANT, on_change=self._on_param)
        self.side = self.p["side"]
        self.lockstep = bool(self.p["lockstep"])
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.vns = vehicle_namespace(self.get_namespace(), f"/fin/{self.side}",
                                     self.p["vehicle_namespace"])
        self.frame_id = f"{frame_prefix(self.vns)}fin_{self.side}_link"
        self.base_design = base_design(self.p.values)
        self.core = plant_core(self.p.values)
        # load (or on a first run compile) the fin kernel before the node takes part in any
        # tick: a real-time graph's first tick must not pay it
        self.get_logger().debug(f"fin kernel: {warm_up_kernels()}")
        self.pacer = SamplePacer()
        self._pace_timer = None
        paced = not self.lockstep and self.core.samples > 1
        self.host = StepHost(self, self.core, lockstep=self.lockstep,
                             step_period=self.p["step_period"], sim_time=self.sim_time,
                             vehicle_ns=self.vns, max_clock_jump=self.p["max_clock_jump"],
                             frame_ids={"state": self.frame_id, "wrench": self.frame_id},
                             publish={"state": self._publish_states} if paced else None,
                             diagnostics=self._diagnostics, hardware_id=self.frame_id)
        self.host.on_clock_jump = self._on_clock_jump
        self.host._on_stepped = self._publish_marker
        # the deflected strip for Foxglove's 3D panel (foxglove/ipmc_fin.json), built only while
        # someone subscribes (a recorder, a viewer): it costs nothing in an unwatched run
        self.marker_pub = self.create_publisher(MarkerArray, join_ns(self.vns, "markers"), 10)
        self.state_pub = self.host.pubs["state"]
        if paced:
            self._pace_timer = self.create_timer(self.core.state_period, self._pace,
                                                 clock=self.host.steady)
            self._pace_timer.cancel()
        self.drive_publishers = 0
        self.create_timer(1.0, self._check_drive_publishers, clock=self.host.steady)
        d = self.core.design
        self.get_logger().info(
            f"fin {self.side}: design {d.name}, physics dt {self.core.dt * 1e3:g} ms, "
            f"{self.core.samples} FinState samples of {self.core.state_period * 1e3:g} ms per "
            f"{self.core.step_period * 1e3:g} ms tick, coefficients {d.force_coefficients}, "
            f"amplifier rail {self.core.rail:g} V")

    # -- parameters -----------------------------------------------------------------------------
    def _on_param(self, values: dict[str, Any], names: list[str]) -> None:
        what = apply_plant_params(self.core, self.base_design, values, names)  # may refuse
        if what:
            self.get_logger().info(what)

    # -- publication ----------------------------------------------------------------------------
    def _publish_states(self, msgs: list[Any]) -> None:
        for st in self.pacer.on_tick(time.monotonic(), msgs):
            self.state_pub.publish(st)
        if self.pacer.pending and self._pace_timer is not None:
            self._pace_timer.timer_period_ns = max(100_000, int(self.pacer.spacing * 1e9))
            self._pace_timer.reset()

    def _pace(self) -> None:
        for st in self.pacer.due(time.monotonic()):
            self.state_pub.publish(st)
        if not self.pacer.pending and self._pace_timer is not None:
            self._pace_timer.cancel()

    def _publish_marker(self, stamp_ns: int, dt: float, outputs: dict[str, Any]) -> None:
        if self.marker_pub.get_subscription_count() == 0:
            return
        spec = self.core.marker(namespace=self.vns)
        self.marker_pub.publish(MarkerArray(markers=[marker_msg(spec, stamp_ns)]))

    def _on_clock_jump(self, reason: str) -> None:
        # the fin gets 0 V until the drive's next waveform (the drives refuse the jump too)
        self.core.waveform = WaveformValue()

    def _check_drive_publishers(self) -> None:
        sub = self.host.subs["drive"]
        n = sub.get_publisher_count()
        if n > 1 and n != self.drive_publishers:
            names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                            for i in self.get_publishers_info_by_topic(sub.topic_name)})
            self.get_logger().warning(f"{n} publishers on {sub.topic_name}: {names}; only "
                                      "the fin's drive should publish there")
        self.drive_publishers = n

    def _diagnostics(self, stamp_ns: int) -> list[Diagnostic]:
        notes, values = self.host.notes()
        if self.drive_publishers > 1:
            notes.append((WARN, f"{self.drive_publishers} publishers on drive"))
        values["drive_publishers"] = self.drive_publishers
        first, *rest = self.core.diagnostics(stamp_ns)
        return [annotate(first, notes, values), *rest]


def main(args: list[str] | None = None) -> int:
    """Run one ``fin_plant`` node (``--ros-args -r __ns:=/fin/left -p side:=left``)."""
    return run(FinPlant, args, doc=__doc__, specs=FIN_PLANT)


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["FinPlant", "main"]
