"""``sim_clock``: the simulated clock of the graph, in lockstep or at a real-time factor.

Publishes ``/clock`` (``rosgraph_msgs/Clock``) in ticks of ``step_period``. It first waits until
every node named in ``participants`` has announced READY on ``/sim/step_done`` (all of its
inputs are matched), then:

* ``real_time_factor == 0`` (lockstep): publishes tick k+1 only once every participant has reported
  DONE for tick k — as fast as the graph computes, and deterministic;
* ``real_time_factor > 0``: publishes ticks on wall time scaled by the factor and counts the
  participants that have not finished a tick by the time the next is due (step overruns), with the
  lateness of each tick's completion.

With a built-in ``mission`` it also publishes each fin's ``FinCommand`` at every tick, stamped
with the tick, so commands are part of the deterministic step sequence. It exits after ``duration``.
"""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from ipmc_fin_msgs.msg import FinCommand, StepDone
from rclpy.clock import Clock
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from ipmc_fin_ros.nodes.common import (
    DATA_QOS,
    STEADY,
    SchemaChecked,
    SpecParameters,
    diagnostic_status,
    graph_qos,
    header,
    make_executor,
    node_help,
    ns_to_stamp,
    stamp_to_ns,
)
from ipmc_fin_ros.params import SIM_CLOCK
from ipmc_fin_ros.sim.conductor import ClockConductor
from ipmc_fin_ros.sim.mission import Mission


class SimClock(SchemaChecked, Node):
    """The simulated clock and lockstep conductor (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("sim_clock")
        self.p = SpecParameters(self, SIM_CLOCK)
        self.step_ns = int(round(self.p["step_period"] * 1e9))
        self.rtf = float(self.p["real_time_factor"])
        self.participants = {n for n in self.p["participants"] if n}
        self.observers = {n for n in self.p["observers"] if n}
        self.duration_ns = int(round(self.p["duration"] * 1e9))
        self.mission = Mission(self.p["mission"], self.p["mission_amplitude"],
                               self.p["mission_frequency"], self.p["mission_turn_ratio"])
        qos = graph_qos(self.rtf == 0.0)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos)
        self.cmd_pubs = {}
        if self.mission.kind != "none":
            for side in self.p["mission_fins"]:
                self.cmd_pubs[side] = self.create_publisher(
                    FinCommand, f"/fin/{side}/command", qos)   # lockstep: drives read history
        self.create_subscription(StepDone, "/sim/step_done", self._on_done, DATA_QOS)
        self.step_period = self.p["step_period"]
        self.conductor = ClockConductor(self.step_ns, self.rtf, self.participants, self.observers,
                                        self.duration_ns)
        self.finished = False
        self.stalled: list[str] = []
        self.wait_started = time.monotonic()
        self._steady = Clock(clock_type=STEADY)
        # real time: wake at least four times per tick and every 5 ms, so a tick leaves at most
        # 5 ms (or a quarter period) late; lockstep: the timer only watches for stalled
        # participants
        period = min(self.step_period / self.rtf / 4.0, 0.005) if self.rtf > 0 else 0.05
        self.timer = self.create_timer(period, self._on_timer, clock=self._steady)
        self.diag_timer = self.create_timer(1.0, self._diagnostics, clock=self._steady)
        self.get_logger().info(
            f"waiting for {len(self.participants)} participants: {sorted(self.participants)}; "
            f"{'lockstep' if self.rtf == 0 else f'real-time factor {self.rtf:g}'}, "
            f"step {self.step_period:g} s, mission {self.mission.kind}")

    # -- protocol (the decisions are ClockConductor's) ----------------------------------------
    def _on_done(self, msg: StepDone) -> None:
        now = time.monotonic()
        if msg.kind == StepDone.READY:
            if msg.node in self.conductor.everyone and msg.node not in self.conductor.ready:
                self.get_logger().info(f"ready: {msg.node}")
            ticks = self.conductor.on_ready(msg.node, now)
            if ticks:
                self.get_logger().info("all participants ready: starting the clock")
        else:
            ticks = self.conductor.on_done(msg.node, stamp_to_ns(msg.header.stamp), now)
        self._publish(ticks)

    def _publish(self, ticks: list[int]) -> None:
        for k in ticks:
            t_ns = k * self.step_ns
            t = t_ns * 1e-9
            for side, pub in self.cmd_pubs.items():
                c = self.mission.command(side, t)
                if c is not None:
                    pub.publish(FinCommand(header=header(t_ns), enable=c.enable,
                                           amplitude=float(c.amplitude),
                                           frequency=float(c.frequency)))
            self.clock_pub.publish(ClockMsg(clock=ns_to_stamp(t_ns)))
        if self.conductor.finished and not self.finished:
            self.finish()

    def finish(self, how: str = "done") -> None:
        """Log the run's figures (``how``: why it ended) and publish the final diagnostics."""
        self.finished = True
        st = self.conductor.stats(time.monotonic())
        self.get_logger().info(
            f"{how}: {st['sim_time_s']:.3f} s simulated in {st['wall_time_s']:.3f} s wall "
            f"(x{st['real_time_factor_achieved']:.2f}), overruns {st['step_overruns']:.0f}, "
            f"tick completion lateness p50 {st['lateness_p50_ms']:.2f} ms "
            f"p99 {st['lateness_p99_ms']:.2f} ms")
        self._diagnostics()

    # -- timers -------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        c = self.conductor
        if c.tick < 0:
            if now - self.wait_started > self.p["ready_timeout"]:
                self.get_logger().error(f"participants not ready after "
                                        f"{self.p['ready_timeout']:g} s: {c.not_ready()}")
                self.wait_started = now
            return
        if c.lockstep:
            if now - c.last_progress > self.p["ack_timeout"]:
                self.stalled = c.missing()
                self.get_logger().error(f"tick {c.tick} not acknowledged by {self.stalled}")
                c.last_progress = now
            return
        self._publish(c.due_ticks(now))

    def _diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        c = self.conductor
        st = c.stats(time.monotonic())
        level = DiagnosticStatus.OK
        msg = "running" if c.tick >= 0 else "waiting for participants"
        if self.stalled:
            level, msg = DiagnosticStatus.ERROR, "stalled: " + ", ".join(self.stalled)
        elif c.overruns:
            level, msg = DiagnosticStatus.WARN, f"{c.overruns} step overruns"
        if self.finished:
            msg = "finished" if msg == "running" else "finished; " + msg
        values: dict[str, Any] = {"mode": "lockstep" if c.lockstep else "real_time"}
        values.update(st)
        values["ticks"] = c.tick + 1
        values["step_overruns"] = c.overruns
        values["participants_ready"] = f"{len(c.ready)}/{len(c.everyone)}"
        values["finished"] = self.finished
        status = diagnostic_status("sim_clock: clock", "sim_clock", level, msg, values)
        pub = getattr(self, "_diag_pub", None)
        if pub is None:
            pub = self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        pub.publish(DiagnosticArray(header=header(max(c.tick, 0) * self.step_ns),
                                    status=[status]))


def main(args: list[str] | None = None) -> int:
    """Run ``sim_clock`` until its duration has elapsed, Ctrl-C or SIGTERM."""
    import signal
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from ipmc_fin_ros.errors import ConfigError

    argv = args if args is not None else sys.argv
    if node_help(argv, __doc__, SIM_CLOCK):
        return 0
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop: dict[str, Any] = {"sig": None}
    signal.signal(signal.SIGINT, lambda s, f: stop.__setitem__("sig", s))
    signal.signal(signal.SIGTERM, lambda s, f: stop.__setitem__("sig", s))
    code = 0
    node = None
    try:
        node = SimClock()
        ex = make_executor()
        ex.add_node(node)
        while rclpy.ok() and stop["sig"] is None and not node.finished:
            ex.spin_once(timeout_sec=0.05)
        if not node.finished and stop["sig"] is not None:
            node.finish(f"stopped by {signal.Signals(stop['sig']).name}")
        elif node.finished:
            # give the final diagnostics a moment to leave
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        if stop["sig"] is not None:   # see run_node: a second signal must not abort the exit
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    return code


__all__ = ["SimClock", "main"]
