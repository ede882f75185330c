"""``fin_drive``: the drive-voltage controller of one fin, a lifecycle (managed) node.

Namespaced ``/fin/<side>``. It reads the fin's measured response (``state``,
``ipmc_fin_msgs/FinState``: the drive voltage and flapping angle actually present; every sample
since the previous tick is fed to the controller, in stamp order), finds and
tracks the resonance and sets the voltage amplitude for the commanded flapping amplitude
(``command``, ``ipmc_fin_msgs/FinCommand``), and writes the waveform to the amplifier through the
driver interface: the simulated amplifier (publishes ``drive``, ``ipmc_fin_msgs/DriveWaveform``, to
``fin_plant``) or a SCPI function generator (PyVISA). All of that logic lives in
:class:`ipmc_fin_ros.drive_core.DriveCore`; this node wires it to ROS.

Lifecycle: unconfigured -> configure (open the driver, read its identity and limits) -> inactive
-> activate (output on at 0 V) -> active. Deactivate: 0 V, then output off. A driver error takes the
node out of active with zero output. ``autostart`` (default true) runs configure and activate at
start-up.

Safety: ``estop`` (``std_msgs/Bool``, true latches; also ``/estop`` for the whole vehicle) and the
``~/estop`` service (``std_srvs/Trigger``) latch the output at zero until ``~/reset_estop``, in
every lifecycle state (a latch set while unconfigured, or held through cleanup, is applied at the
next configure). SIGINT and SIGTERM drive the output to 0 V before anything else.

Parameters: the ``limits.*`` can be changed at run time only while the node is not active; every
change is checked against the schema (:mod:`ipmc_fin_ros.params`) and a refusal's reason names
the parameter and its allowed range (an integer is accepted for a floating-point parameter).

Published: ``drive`` every tick, ``drive_status`` (``ipmc_fin_msgs/DriveStatus``) at about 20 Hz
and ``/diagnostics`` once per simulated second.
"""

from __future__ import annotations

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from ipmc_fin_msgs.msg import DriveStatus, DriveWaveform, FinCommand, FinState
from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from ipmc_fin_ros.control import ResonanceConfig
from ipmc_fin_ros.drive_core import DriveCore, DriveReport
from ipmc_fin_ros.drivers.base import AmplifierDriver, DriverState, Waveform
from ipmc_fin_ros.drivers.safety import SafetyLimits
from ipmc_fin_ros.drivers.simulated import SimulatedAmplifier
from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.nodes.common import (
    BATCH_HISTORY,
    COMMAND_QOS,
    SpecParameters,
    SteppedNode,
    diagnostic_status,
    graph_qos,
    header,
    run_node,
    stamp_to_ns,
)
from ipmc_fin_ros.params import FIN_DRIVE


class LifecycleSteppedNode(SteppedNode, LifecycleNode):
    """A lifecycle node that is also stepped by the simulated clock."""


class FinDrive(LifecycleSteppedNode):
    """The drive node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("fin_drive", lockstep=True, step_period=0.01)
        self._staged: dict[str, Any] | None = None
        self.p = SpecParameters(self, FIN_DRIVE, on_change=self._on_param)
        self.lockstep = self.p["lockstep"]
        self.step_period = self.p["step_period"]
        self.side = self.p["side"]
        self.limits = self._limits(self.p.values)
        self.controller_cfg = ResonanceConfig.from_mapping(
            {"voltage_limit": self.limits.voltage_limit,
             **{k.split(".", 1)[1]: v for k, v in self.p.values.items()
                if k.startswith("controller.")}})
        self.core: DriveCore | None = None
        self.driver: AmplifierDriver | None = None
        self.active = False
        self.now = 0.0
        self.last_meas_ns: int | None = None
        self.cmd_pub_count = 0
        self.report: DriveReport | None = None
        self.last_refusal = ""
        # an e-stop latched while there is no DriveCore (unconfigured, after cleanup)
        self.estop_pending: str | None = None

        # every FinState sample since the last tick (the plant publishes several per tick)
        self.add_input(FinState, "state", batch=True)
        if self.p["command_lockstep"] and self.lockstep:
            self.add_input(FinCommand, "command")       # the mission's, from sim_clock
            self._cmd_sub = self._subs["command"]
        else:
            self._cmd_sub = self.create_subscription(FinCommand, "command", self._on_command,
                                                     COMMAND_QOS)
        self.create_subscription(Bool, "estop", self._on_estop_topic, COMMAND_QOS)
        self.create_subscription(Bool, "/estop", self._on_estop_topic, COMMAND_QOS)
        self.create_service(Trigger, "~/estop", self._srv_estop)
        self.create_service(Trigger, "~/reset_estop", self._srv_reset)
        self.wave_pub = self.create_publisher(DriveWaveform, "drive", graph_qos(self.lockstep))
        self.status_pub = self.create_publisher(DriveStatus, "drive_status",
                                                  graph_qos(self.lockstep))
        self.start_stepping()
        if self.p["autostart"]:
            self.trigger_configure()
            if self.core is not None:
                self.trigger_activate()

    # -- parameters -----------------------------------------------------------------------------
    @staticmethod
    def _limits(values: dict[str, Any]) -> SafetyLimits:
        return SafetyLimits.from_mapping(
            {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("limits.")},
            prefix="limits.")

    def _on_param(self, name: str, value: Any) -> None:
        if not name.startswith("limits."):
            return
        # all the limits of this request together (see _precheck), so that an atomic change of
        # several is checked as a whole and never half-applied
        values = dict(self._staged if self._staged is not None else self.p.values)
        values[name] = value
        new = self._limits(values)        # raises ConfigError with the reason: rejected
        if self.active:
            raise ConfigError(name, "limits can only be changed while the node is not active "
                                    "(deactivate first)")
        if new == self.limits:
            return
        if self.core is not None:
            try:
                self.core.set_limits(new)   # configured: takes effect at the next activate
            except RuntimeError as exc:
                raise ConfigError(name, str(exc)) from None
            except ConfigError as exc:
                raise ConfigError(f"limits.{exc.field}", exc.reason) from None
        self.limits = new

    def precheck_group(self, staged: dict[str, Any], names: list[str]) -> str:
        """Check the limits of one parameter request together (see ``SchemaChecked``)."""
        if any(n.startswith("limits.") for n in names):
            try:
                self._limits(staged)
            except ConfigError as exc:
                return str(exc)
        return ""

    # -- lifecycle ------------------------------------------------------------------------------
    def _make_driver(self) -> AmplifierDriver:
        if self.p["driver"] == "simulated":
            return SimulatedAmplifier(name=f"simulated_amplifier_{self.side}")
        from ipmc_fin_ros.drivers.scpi import ScpiFunctionGenerator

        if not self.p["driver.resource"]:
            raise ConfigError("driver.resource", "a VISA resource string is required for the "
                                                 "scpi driver")
        return ScpiFunctionGenerator(self.p["driver.resource"], self.p["driver.instrument"],
                                     self.p["driver.amplifier_gain"],
                                     channel=self.p["driver.channel"],
                                     timeout=self.p["driver.timeout"])

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        """Open the driver (output off) and read its identity and limits."""
        try:
            self.driver = self._make_driver()
            self.core = DriveCore(self.driver, self.limits, self.controller_cfg,
                                  measurement_timeout=max(0.5, 20 * self.step_period))
        except ConfigError as exc:
            self.get_logger().error(f"configure failed: {exc}")
            self.core = None
            return TransitionCallbackReturn.FAILURE
        if self.estop_pending is not None:
            self.core.estop(self.estop_pending)
        if not self.core.configure():
            self.get_logger().error(f"configure failed: driver {self.driver.error}")
            self._keep_estop()
            self.core = None
            return TransitionCallbackReturn.FAILURE
        self.estop_pending = None
        info = self.driver.info
        self.get_logger().info(f"configured {info.identity if info else self.driver.name}; "
                               f"limits {self.core.safe.effective_limits}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        """Output on at 0 V (recovering a driver fault first)."""
        if self.core is None or not self.core.activate(self.now):
            self.get_logger().error("activate failed: driver error")
            return TransitionCallbackReturn.FAILURE
        self.active = True
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        """Output to 0 V, then off."""
        self.active = False
        if self.core is not None:
            self.core.deactivate()
        self._publish_wave(self._stamp_ns())
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        """Close the driver (an e-stop latch is kept for the next configure)."""
        if self.core is not None:
            self.core.cleanup()
            self._keep_estop()
        self.core = None
        self.report = None
        return TransitionCallbackReturn.SUCCESS

    def _keep_estop(self) -> None:
        """Carry an e-stop latch over a cleanup (or a failed configure) to the next core."""
        if self.core is not None and self.core.safe.estop_latched:
            self.estop_pending = next((v for k, v in self.core.safe.status().values
                                       if k == "estop_reason"), "") or "e-stop"

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        """Output to 0 V, then off and closed."""
        self.zero_now("lifecycle shutdown")
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: State) -> TransitionCallbackReturn:
        """Output to 0 V, then off and closed."""
        self.zero_now("lifecycle error")
        return TransitionCallbackReturn.SUCCESS

    def zero_now(self, reason: str) -> None:
        """Output to zero volts first, then off (signals, shutdown). Never raises."""
        self.active = False
        if self.core is not None:
            self.core.shutdown(reason)
        self._publish_wave(self._stamp_ns())

    # -- inputs ---------------------------------------------------------------------------------
    def _stamp_ns(self) -> int:
        return int(round(self.now * 1e9))

    def _on_command(self, msg: FinCommand) -> None:
        self._apply_command(msg)

    def _apply_command(self, msg: FinCommand) -> None:
        if self.core is None:
            return
        chk = self.core.on_command(self.now, msg.enable, msg.amplitude, msg.frequency)
        if not chk.accepted:
            self.last_refusal = chk.reason
            self.get_logger().warning(f"command refused: {chk.reason}",
                                      throttle_duration_sec=1.0)
        elif chk.clamped:
            self.get_logger().warning(f"command clamped: {chk.reason}",
                                      throttle_duration_sec=1.0)

    def _estop(self, reason: str) -> None:
        if self.core is None:
            self.estop_pending = reason      # applied at the next configure
        else:
            self.core.estop(reason)
        self._publish_wave(self._stamp_ns())

    def _on_estop_topic(self, msg: Bool) -> None:
        if msg.data:
            self._estop("e-stop topic")

    def _srv_estop(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self._estop("e-stop service")
        res.success, res.message = True, "output latched at 0 V until ~/reset_estop"
        return res

    def _srv_reset(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        if self.core is None:
            self.estop_pending = None
            res.success, res.message = True, "e-stop released (node not configured)"
            return res
        ok = self.core.reset_estop(self.now)
        res.success = bool(ok)
        res.message = ("e-stop released; output stays at 0 V until the next valid command"
                       if ok else "e-stop released but the driver is in error")
        return res

    # -- the tick -------------------------------------------------------------------------------
    def on_step(self, stamp_ns: int, dt: float, inputs: dict[str, Any]) -> None:
        """Run one tick: commands, measurement, watchdogs, driver write, outputs."""
        self.now = stamp_ns * 1e-9
        core = self.core
        if core is not None:
            cmd = inputs.get("command")
            if cmd is not None and "command" in self._subs and dt > 0:
                self._apply_command(cmd)
            n_pub = self._cmd_sub.get_publisher_count()
            if self.cmd_pub_count > 0 and n_pub == 0:
                core.peer_lost("command publisher gone")
            self.cmd_pub_count = n_pub
            for st in inputs.get("state") or ():
                t_ns = stamp_to_ns(st.header.stamp)
                if self.last_meas_ns is None or t_ns > self.last_meas_ns:
                    self.last_meas_ns = t_ns
                    core.on_measurement(t_ns * 1e-9, st.drive_voltage, st.flapping_angle)
            self.report = core.step(self.now)
            if self.active and core.safe.state is DriverState.ERROR:
                self.get_logger().error(f"driver error: {core.driver.error}; deactivating "
                                        "with zero output")
                self.trigger_deactivate()
        self._publish_wave(stamp_ns)
        # DriveStatus at about 20 Hz (every tick would add a message per tick per fin)
        if self.step_index % max(1, int(round(0.05 / self.step_period))) == 0:
            self._publish_status(stamp_ns)
        if self.step_index % max(1, int(round(1.0 / self.step_period))) == 0:
            self._diagnostics(stamp_ns)

    def _output(self) -> tuple[Waveform, bool]:
        if isinstance(self.driver, SimulatedAmplifier):
            return self.driver.output
        applied = self.core.safe.applied if self.core is not None else None
        on = self.driver is not None and self.driver.state is DriverState.ACTIVE
        return (applied or Waveform(0.0, 0.0, 0.0)), bool(on and applied is not None)

    def _publish_wave(self, stamp_ns: int) -> None:
        wf, on = self._output()
        self.wave_pub.publish(DriveWaveform(header=header(stamp_ns, f"fin_{self.side}_link"),
                                            output_enabled=bool(on),
                                            amplitude=float(wf.amplitude) if on else 0.0,
                                            frequency=float(wf.frequency),
                                            offset=float(wf.offset) if on else 0.0))

    def _publish_status(self, stamp_ns: int) -> None:
        r = self.report
        msg = DriveStatus(header=header(stamp_ns, f"fin_{self.side}_link"))
        if r is None:
            msg.mode = "unconfigured" if self.core is None else "idle"
            msg.resonance_estimate = msg.gain = msg.phase = msg.command_age = math.nan
        else:
            msg.mode = r.mode if self.active or r.mode in ("fault", "estop") else "inactive"
            msg.locked, msg.saturated, msg.estop = r.locked, r.saturated, r.estop
            msg.resonance_estimate, msg.gain, msg.phase = (r.resonance_estimate, r.gain, r.phase)
            msg.target_amplitude = r.target_amplitude
            msg.output_amplitude = r.output_amplitude
            msg.output_frequency = r.output_frequency
            msg.command_age = r.command_age
            msg.refused_commands = r.refused_commands
            msg.clamped_commands = r.clamped_commands
        self.status_pub.publish(msg)

    def _diagnostics(self, stamp_ns: int) -> None:
        name = self.get_fully_qualified_name()
        hw = f"fin_{self.side}_link"
        if self.core is None:
            if self.estop_pending is not None:
                lvl, text = DiagnosticStatus.ERROR, f"unconfigured, e-stop latched: " \
                                                    f"{self.estop_pending}"
            else:
                lvl, text = DiagnosticStatus.WARN, "unconfigured"
            self.publish_diagnostics([diagnostic_status(f"{name}: driver", hw, lvl, text,
                                                        {"estop_latched":
                                                         int(self.estop_pending is not None)})],
                                     stamp_ns)
            return
        safety = self.core.safe.status()
        r = self.report
        drv = diagnostic_status(f"{name}: driver", hw, int(safety.level), safety.message,
                                dict(safety.values))
        ctl_level, ctl_msg = DiagnosticStatus.OK, "idle"
        values: dict[str, Any] = {}
        if r is not None:
            ctl_msg = r.mode + (", locked" if r.locked else "")
            if r.saturated:
                ctl_level, ctl_msg = DiagnosticStatus.WARN, ctl_msg + ", saturated at the " \
                                                                      "voltage limit"
            age = r.command_age
            if math.isfinite(age) and age > self.limits.command_timeout:
                ctl_level = DiagnosticStatus.WARN
                ctl_msg += f", command stale ({age:.2f} s)"
            if self.inputs_dropped:
                ctl_level = DiagnosticStatus.WARN
                ctl_msg += f", {self.inputs_dropped} state samples dropped (more than " \
                           f"{BATCH_HISTORY} per step)"
            if r.refusal:
                ctl_level = DiagnosticStatus.WARN
                ctl_msg += f", last command refused ({r.refusal}), output held at 0 V"
            elif r.clamp:
                ctl_level = DiagnosticStatus.WARN
                ctl_msg += f", command clamped ({r.clamp})"
            values = {"mode": r.mode, "locked": r.locked, "saturated": r.saturated,
                      "resonance_estimate_hz": r.resonance_estimate, "gain_rad_per_v": r.gain,
                      "phase_rad": r.phase, "target_amplitude_rad": r.target_amplitude,
                      "output_amplitude_v": r.output_amplitude,
                      "output_frequency_hz": r.output_frequency, "command_age_s": age,
                      "refused_commands": r.refused_commands,
                      "clamped_commands": r.clamped_commands,
                      "last_refusal": self.last_refusal,
                      "clamp": r.clamp,
                      "step_overruns": self.overruns,
                      "state_samples_dropped": self.inputs_dropped,
                      "step_wall_time_max_ms": self.step_wall_time_max * 1e3,
                      "parameter_changes_rejected": self.p.rejected}
        ctl = diagnostic_status(f"{name}: resonance controller", hw, ctl_level, ctl_msg, values)
        self.publish_diagnostics([drv, ctl], stamp_ns)


def _stop(node: Any) -> None:
    # First thing after SIGINT/SIGTERM: zero volts, published while the context is alive.
    node.zero_now("signal")
    time.sleep(0.1)   # let the reliable zero-volt waveform leave before the context goes


def main(args: list[str] | None = None) -> int:
    """Run one ``fin_drive`` node (``--ros-args -r __ns:=/fin/left -p side:=left``)."""
    return run_node(FinDrive, args, on_signal=_stop, doc=__doc__, specs=FIN_DRIVE)


if __name__ == "__main__":
    raise SystemExit(main())
