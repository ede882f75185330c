"""``fin_plant``: one simulated IPMC fin (run one per fin, namespaced ``/fin/<side>``).

Steps the physics core's time-domain model (:class:`ipmc_fin_ros.physics.FinSimulator`) under the
drive waveform the amplifier applies (``drive``, ``ipmc_fin_msgs/DriveWaveform``) and the vehicle's
forward speed (``/vehicle/odom``), and publishes

* ``state`` (``ipmc_fin_msgs/FinState``), one per ``state_period`` (default 10 ms, i.e. ten per
  100 ms tick, each stamped with its own sample time): the instantaneous drive voltage, tip
  deflection, flapping angle, thrust... at that instant, plus the thrust averaged over the sample
  period. In lockstep a tick's samples leave together at the tick; in real time they are paced
  over the following tick, one per sample period of wall time, as a sensor would stream them
  (:class:`ipmc_fin_ros.sim.plant_logic.SamplePacer`);
* ``wrench`` (``geometry_msgs/WrenchStamped``, frame ``fin_<side>_link``), one per tick: the
  hydrodynamic force averaged over the tick and its moment about the fin root.

The physics runs ``substeps`` steps per sample (1 ms by default). The tick (``step_period``) is
the exchange period of the graph; the fin's signals are sampled at ``state_period`` whatever the
tick, so the drive sees the fin at the same rate with a short or a long tick.

``youngs_modulus`` and ``thickness`` can be changed at run time (``ros2 param set``): the model is
rebuilt with the new value and keeps its modal state, so the drive sees its resonance move.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from ipmc_fin_msgs.msg import DriveWaveform, FinState
from nav_msgs.msg import Odometry

from ipmc_fin_ros.nodes.common import (
    SpecParameters,
    SteppedNode,
    diagnostic_status,
    graph_qos,
    header,
    run_node,
)
from ipmc_fin_ros.params import FIN_PLANT
from ipmc_fin_ros.physics import FinSimulator, load_design
from ipmc_fin_ros.sim.plant_logic import (
    SamplePacer,
    SineSource,
    fin_wrench,
    samples_per_tick,
)


class FinPlant(SteppedNode):
    """Simulated fin node (see the module docstring)."""

    def __init__(self) -> None:
        # lockstep/step_period are needed before the parameters object exists
        super().__init__("fin_plant", lockstep=True, step_period=0.01)
        self.p = SpecParameters(self, FIN_PLANT, on_change=self._on_param)
        self.lockstep = self.p["lockstep"]
        self.step_period = self.p["step_period"]
        self.side = self.p["side"]
        self.frame_id = f"fin_{self.side}_link"
        design = load_design(self.p["design"])
        if self.p["coefficients"]:
            design = design.replace(force_coefficients=self.p["coefficients"])
        self.base_design = design
        self.design = self._apply_overrides(design, self.p.values)
        self.substeps = int(self.p["substeps"])
        self.state_period = float(self.p["state_period"])
        self.samples = samples_per_tick(self.step_period, self.state_period)
        self.dt = self.state_period / self.substeps
        self.sim = FinSimulator(self.design, self.dt)
        self.source = SineSource()  # the amplifier's sine, phase-continuous across ticks
        self.ref_freq = 0.0
        self.waveform = DriveWaveform()
        self.speed = 0.0
        self.last: dict[str, float] = {}
        self.bad_waveforms = 0

        self.add_input(DriveWaveform, "drive")
        if self.p["use_vehicle_speed"]:
            self.add_input(Odometry, "/vehicle/odom")
        self.state_pub = self.create_publisher(FinState, "state", graph_qos(self.lockstep))
        self.pacer = SamplePacer()
        self._pace_timer = None
        if not self.lockstep and self.samples > 1:
            self._pace_timer = self.create_timer(self.state_period, self._pace,
                                                 clock=self._steady)
            self._pace_timer.cancel()
        self.wrench_pub = self.create_publisher(WrenchStamped, "wrench",
                                                 graph_qos(self.lockstep))
        self.start_stepping()
        self.get_logger().info(
            f"fin {self.side}: design {self.design.name}, physics dt {self.dt * 1e3:g} ms, "
            f"{self.samples} FinState samples of {self.state_period * 1e3:g} ms per "
            f"{self.step_period * 1e3:g} ms tick, coefficients {self.design.force_coefficients}")

    # -- parameters -----------------------------------------------------------------------------
    @staticmethod
    def _apply_overrides(design: Any, values: dict[str, Any]) -> Any:
        changes = {}
        if values.get("youngs_modulus", 0.0) > 0.0:
            changes["youngs_modulus"] = values["youngs_modulus"]
        if values.get("thickness", 0.0) > 0.0:
            changes["thickness"] = values["thickness"]
        return design.replace(**changes).validate() if changes else design

    def _on_param(self, name: str, value: Any) -> None:
        if name not in ("youngs_modulus", "thickness"):
            return
        values = dict(self.p.values)
        values[name] = value
        new = self._apply_overrides(self.base_design, values)  # raises ConfigError if invalid
        self.sim.set_design(new)
        if self.ref_freq > 0:
            self.sim.set_reference_frequency(self.ref_freq)
        self.design = new
        self.get_logger().info(f"{name} set to {value:g}: model rebuilt")

    # -- stepping -------------------------------------------------------------------------------
    def on_step(self, stamp_ns: int, dt: float, inputs: dict[str, Any]) -> None:
        wf = inputs.get("drive")
        if wf is not None:
            self.waveform = wf
        odom = inputs.get("/vehicle/odom")
        if self.p["use_vehicle_speed"]:
            if odom is not None:
                self.speed = float(odom.twist.twist.linear.x)   # body FLU surge speed
        else:
            self.speed = float(self.p["speed_override"])
        on = bool(self.waveform.output_enabled)
        amp = float(self.waveform.amplitude) if on else 0.0
        freq = float(self.waveform.frequency) if on else 0.0
        off = float(self.waveform.offset) if on else 0.0
        if not all(math.isfinite(v) for v in (amp, freq, off)):
            amp = freq = off = 0.0   # a bad waveform never reaches the fin
            self.bad_waveforms += 1
        # Gamma(w) and the fluid damping are evaluated at the drive frequency; re-discretising
        # costs a matrix exponential, so it is redone only when the frequency has moved by more
        # than 0.5 % (Gamma changes by about 0.2 % for a 0.5 % change of frequency here).
        if freq > 0.0 and (self.ref_freq <= 0.0 or abs(freq / self.ref_freq - 1.0) > 0.005):
            self.sim.set_reference_frequency(freq)
            self.ref_freq = freq

        # samples of this tick: round(dt / state_period) (dt is the tick; a real-time graph
        # that lost a tick steps over two), each `substeps` physics steps long
        n_samp = max(1, int(round(dt / self.state_period))) if dt > 0 else 0
        if n_samp:
            sub = self.substeps
            sub_dt = dt / (n_samp * sub)
            if abs(sub_dt - self.dt) > 1e-12:
                self.dt = sub_dt
                self.sim = self._rebuild_sim(sub_dt)
            volts = self.source.samples(amp, freq, off, sub_dt, n_samp * sub)
            block = self.sim.step_block(volts, self.speed)
            thrust_mean = float(np.mean(block.thrust))
            lift_mean = float(np.mean(block.lift))
            radius = float(np.mean(block.thrust_radius))
            moment = float(np.mean(block.thrust_moment))     # sum r dT, about the root
            ends = np.arange(1, n_samp + 1) * sub - 1
            cols = {k: np.asarray(getattr(block, k))[ends].tolist() for k in (
                "voltage", "tip_deflection", "tip_velocity", "flapping_angle", "thrust", "lift",
                "power")}
            cols["mean_thrust"] = np.asarray(block.thrust).reshape(n_samp, sub).mean(
                axis=1).tolist()
            dt_ns = int(round(dt * 1e9))
            prev_ns = stamp_ns - dt_ns
            stamps = [prev_ns + (dt_ns * (j + 1)) // n_samp for j in range(n_samp)]
            stamps[-1] = stamp_ns
        else:
            row = {"voltage": self.source.value(amp, off), "tip_deflection": 0.0,
                   "tip_velocity": 0.0, "flapping_angle": 0.0, "thrust": 0.0, "lift": 0.0,
                   "power": 0.0, "mean_thrust": 0.0}
            if self.last:
                row.update({k: self.last[k] for k in row if k not in ("voltage", "mean_thrust")})
            thrust_mean = lift_mean = radius = moment = 0.0
            stamps, cols = [stamp_ns], {k: [v] for k, v in row.items()}
        self.last = {k: v[-1] for k, v in cols.items()}

        # the samples in stamp order, the tick's own last: a lockstep reader takes the one
        # stamped with the tick as "the burst is complete" (see ipmc_fin_ros.sim.lockstep)
        burst = []
        for j, t_ns in enumerate(stamps):
            r = {k: v[j] for k, v in cols.items()}
            st = FinState(header=header(t_ns, self.frame_id))
            st.drive_voltage = r["voltage"]
            st.drive_amplitude = amp
            st.drive_frequency = freq
            st.drive_offset = off
            st.drive_current = float("nan")
            st.tip_deflection = r["tip_deflection"]
            st.tip_velocity = r["tip_velocity"]
            st.flapping_angle = r["flapping_angle"]
            st.thrust = r["thrust"]
            st.lift = r["lift"]
            st.hydrodynamic_power = r["power"]
            st.mean_thrust = r["mean_thrust"]
            st.forward_speed = self.speed
            burst.append(st)
        paced = self._pace_timer is not None
        for st in self.pacer.on_tick(time.monotonic(), burst) if paced else burst:
            self.state_pub.publish(st)
        if paced and self.pacer.pending:
            self._pace_timer.timer_period_ns = max(100_000, int(self.pacer.spacing * 1e9))
            self._pace_timer.reset()

        w = WrenchStamped(header=header(stamp_ns, self.frame_id))
        wr = fin_wrench(self.side, thrust_mean, lift_mean, moment, radius)
        f, t = w.wrench.force, w.wrench.torque
        f.x, f.y, f.z = wr.force
        t.x, t.y, t.z = wr.torque
        self.wrench_pub.publish(w)

        if self.step_index % max(1, int(round(1.0 / self.step_period))) == 0:
            self._diagnostics(stamp_ns)

    def _pace(self) -> None:
        for st in self.pacer.due(time.monotonic()):
            self.state_pub.publish(st)
        if not self.pacer.pending:
            self._pace_timer.cancel()

    def _rebuild_sim(self, dt: float) -> FinSimulator:
        state = self.sim.get_state()
        sim = FinSimulator(self.design, dt)
        try:
            sim.set_state(state)
        except (ValueError, KeyError):
            pass
        if self.ref_freq > 0:
            sim.set_reference_frequency(self.ref_freq)
        return sim

    def _diagnostics(self, stamp_ns: int) -> None:
        level = DiagnosticStatus.OK
        msg = "running"
        if self.overruns:
            level, msg = DiagnosticStatus.WARN, f"{self.overruns} step overruns"
        st = diagnostic_status(
            f"{self.get_fully_qualified_name()}: fin plant", self.frame_id, level, msg,
            {"design": self.design.name, "youngs_modulus_pa": float(self.design.youngs_modulus),
             "thickness_m": float(self.design.thickness),
             "force_coefficients": self.design.force_coefficients,
             "drive_frequency_hz": float(self.waveform.frequency),
             "forward_speed_m_s": self.speed, "steps": self.step_index,
             "step_overruns": self.overruns, "non_finite_waveforms": self.bad_waveforms,
             "step_wall_time_max_ms": self.step_wall_time_max * 1e3})
        self.publish_diagnostics([st], stamp_ns)


def main(args: list[str] | None = None) -> int:
    """Run one ``fin_plant`` node (``--ros-args -r __ns:=/fin/left -p side:=left``)."""
    return run_node(FinPlant, args, doc=__doc__, specs=FIN_PLANT)


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["FinPlant", "main"]
