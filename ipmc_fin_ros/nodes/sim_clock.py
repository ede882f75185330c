"""``sim_clock``: the simulated clock of the graph, in lockstep or at a real-time factor.

Publishes ``/clock`` (``rosgraph_msgs/Clock``) in ticks of ``step_period``. It first waits until
every node named in ``participants`` (and ``observers``) has announced READY on
``/sim/step_done`` (all of its inputs are matched), then:

* ``real_time_factor == 0`` (lockstep): publishes tick k+1 only once every participant has reported
  DONE for tick k — as fast as the graph computes, and deterministic;
* ``real_time_factor > 0``: publishes ticks on wall time scaled by the factor and counts the
  participants that have not finished a tick by the time the next is due (step overruns), with the
  lateness of each tick's completion.

``events`` (``T:NODE:PARAM=VALUE``) are parameter changes it makes between the ticks before and at
T; in lockstep it holds the tick until the node has answered, so the change lands at the same
step in every run (it resends an unanswered request each second, and gives the event up as refused
after 10 s, so a lost answer cannot hold the clock for ever). It publishes ``/sim/heartbeat``
(``ipmc_fin_msgs/SimHeartbeat``) on the wall clock whatever the simulated clock does, so that the
drives tell a paused lockstep clock from a lost one (and a stalled graph, a tick unacknowledged for
``stall_timeout``). A DONE report's
``node`` may list several nodes, comma separated (a ``fin_vehicle`` process reports all of its
nodes' steps of a tick in one message); each counts. It refuses to run
beside another ``/clock`` publisher (a second graph on the domain). It exits after ``duration``.
"""

from __future__ import annotations

import itertools
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ipmc_fin_msgs.msg import SimHeartbeat, StepDone
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from ipmc_fin_ros.core import ERROR, OK, WARN, Diagnostic
from ipmc_fin_ros.nodes.convert import diagnostic_msg, header, ns_to_stamp, stamp_to_ns
from ipmc_fin_ros.nodes.parameters import SpecParameters, parameter_value
from ipmc_fin_ros.nodes.qos import DATA_QOS, HEARTBEAT_QOS, graph_qos
from ipmc_fin_ros.nodes.run import exit_now, run
from ipmc_fin_ros.nodes.stepped import STEADY
from ipmc_fin_ros.params import SIM_CLOCK
from ipmc_fin_ros.sim.conductor import ClockConductor, ParamEvent

#: Exit code when another graph's clock is found on the domain.
EXIT_CLASH = 3

EVENT_RESEND = 1.0            # resend an unanswered event's set_parameters after [s] (wall)
EVENT_ANSWER_TIMEOUT = 10.0   # give an event up, refused, when unanswered this long [s] (wall)


@dataclass
class _EventCall:
    """One event's SetParameters call in flight: every send of it, until the first answer."""

    key: int
    client: Any
    req: Any
    ev: ParamEvent
    rec: dict[str, Any]
    hold: bool
    first: float
    sent: float = 0.0
    futures: list[Any] = field(default_factory=list)

    def forget(self) -> None:
        """Stop waiting for the sends not answered."""
        for fut in self.futures:
            if not fut.done():
                self.client.remove_pending_request(fut)


class SimClock(Node):
    """The simulated clock and lockstep conductor (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sim_clock", **kwargs)
        self.p = SpecParameters(self, SIM_CLOCK)
        self.step_ns = int(round(self.p["step_period"] * 1e9))
        self.rtf = float(self.p["real_time_factor"])
        self.participants = {n for n in self.p["participants"] if n}
        self.observers = {n for n in self.p["observers"] if n}
        self.duration_ns = int(round(self.p["duration"] * 1e9))
        events = [ParamEvent.parse(e) for e in self.p["events"] if e]
        qos = graph_qos(self.rtf == 0.0)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos)
        self.hb_pub = self.create_publisher(SimHeartbeat, "/sim/heartbeat", HEARTBEAT_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(StepDone, "/sim/step_done", self._on_done, DATA_QOS)
        self.step_period = self.p["step_period"]
        self.conductor = ClockConductor(self.step_ns, self.rtf, self.participants, self.observers,
                                        self.duration_ns, events=events,
                                        stall_timeout=self.p["stall_timeout"],
                                        observer_lag=int(self.p["observer_lag"]))
        self.finished = False
        self.exit_code = 0
        self.clash = ""
        self.stalled: list[str] = []
        self.event_results: list[dict[str, Any]] = []
        self._param_clients = {node: self.create_client(SetParameters, f"{node}/set_parameters")
                               for node in {e.node for e in events}}
        self._calls: dict[int, _EventCall] = {}
        self._call_keys = itertools.count()
        self.wait_started = time.monotonic()
        self._steady = Clock(clock_type=STEADY)
        # real time: wake at least four times per tick and every 5 ms, so a tick leaves at most
        # 5 ms (or a quarter period) late; lockstep: the timer only watches for stalls
        period = min(self.step_period / self.rtf / 4.0, 0.005) if self.rtf > 0 else 0.05
        self.timer = self.create_timer(period, self._on_timer, clock=self._steady)
        self.diag_timer = self.create_timer(1.0, self._diagnostics, clock=self._steady)
        self.hb_timer = self.create_timer(self.p["heartbeat_period"], self._heartbeat,
                                          clock=self._steady)
        self.get_logger().info(
            f"waiting for {len(self.participants)} participants: {sorted(self.participants)}; "
            f"{'lockstep' if self.rtf == 0 else f'real-time factor {self.rtf:g}'}, "
            f"step {self.step_period:g} s, {len(events)} events")

    # -- protocol (the decisions are ClockConductor's) ----------------------------------------
    def _on_done(self, msg: StepDone) -> None:
        now = time.monotonic()
        if msg.kind == StepDone.READY:
            if msg.node in self.conductor.everyone and msg.node not in self.conductor.ready:
                self.get_logger().info(f"ready: {msg.node}")
            if self._other_clock():
                return
            ticks = self.conductor.on_ready(msg.node, now)
            if ticks:
                self.get_logger().info("all participants ready: starting the clock")
        else:
            # one report may stand for several nodes of one process (fin_vehicle): "a,b,c"
            stamp = stamp_to_ns(msg.header.stamp)
            ticks = []
            for node in msg.node.split(","):
                ticks += self.conductor.on_done(node, stamp, now)
        self._publish(ticks)
        if self.conductor.holding is not None and not self._calls:
            k = self.conductor.holding
            self._apply_events(self.conductor.take_events(k), k, hold=True)

    def _publish(self, ticks: list[int]) -> None:
        for k in ticks:
            self.clock_pub.publish(ClockMsg(clock=ns_to_stamp(k * self.step_ns)))
            if not self.conductor.lockstep:
                self._apply_events(self.conductor.take_events(k), k, hold=False)
        if self.conductor.finished and not self.finished:
            self.finish()

    def _apply_events(self, events: list[ParamEvent], k: int, hold: bool) -> None:
        """Set each event's parameter; in lockstep publish the held tick once all answered."""
        if not events:
            if hold:
                self._publish(self.conductor.events_done(time.monotonic()))
            return
        for ev in events:
            rec: dict[str, Any] = {"t": ev.t, "node": ev.node, "param": ev.param,
                                   "value": ev.value, "applied_at_s": k * self.step_ns * 1e-9,
                                   "successful": None, "reason": ""}
            self.event_results.append(rec)
            client = self._param_clients[ev.node]
            if not client.service_is_ready():
                rec.update(successful=False, reason=f"{ev.node}/set_parameters not available")
                self.get_logger().error(f"event {ev.text()}: {rec['reason']}")
                continue
            req = SetParameters.Request(parameters=[ParameterMsg(
                name=ev.param, value=parameter_value(ev.value))])
            call = _EventCall(next(self._call_keys), client, req, ev, rec, hold,
                              time.monotonic())
            self._calls[call.key] = call
            self._send(call)
        if hold and not self._calls:
            self._publish(self.conductor.events_done(time.monotonic()))

    def _send(self, call: _EventCall) -> None:
        """(Re)send an event's request; the first answer to any of its sends settles it."""
        call.sent = time.monotonic()
        fut = call.client.call_async(call.req)
        call.futures.append(fut)
        fut.add_done_callback(lambda f, key=call.key: self._answered(key, f))

    def _answered(self, key: int, fut: Any) -> None:
        call = self._calls.pop(key, None)
        if call is None:
            return                      # settled already (an earlier send, or given up)
        call.forget()
        res, rec, ev = fut.result(), call.rec, call.ev
        if res is not None and res.results:
            rec["successful"] = bool(res.results[0].successful)
            rec["reason"] = res.results[0].reason
        log = self.get_logger().info if rec["successful"] else self.get_logger().error
        log(f"event {ev.text()}: {'applied' if rec['successful'] else 'refused'}"
            f"{': ' + rec['reason'] if rec['reason'] else ''}")
        self._settled(call)

    def _settled(self, call: _EventCall) -> None:
        if call.hold and not self._calls:
            self._publish(self.conductor.events_done(time.monotonic()))

    def _check_calls(self, now: float) -> None:
        """Resend unanswered event requests; give one up after ``EVENT_ANSWER_TIMEOUT``.

        A server drops its answer when it has not yet matched this client's response reader
        (ros2/rmw_fastrtps#390), and a dropped answer would hold a lockstep tick for ever.
        Setting a parameter to the same value twice is harmless, so the request is resent.
        """
        for key, call in list(self._calls.items()):
            if now - call.first >= EVENT_ANSWER_TIMEOUT:
                del self._calls[key]
                call.forget()
                call.rec.update(successful=False, reason=f"no answer from {call.ev.node}"
                                f"/set_parameters in {EVENT_ANSWER_TIMEOUT:g} s")
                self.get_logger().error(f"event {call.ev.text()}: {call.rec['reason']}")
                self._settled(call)
            elif now - call.sent >= EVENT_RESEND:
                self.get_logger().warning(f"event {call.ev.text()}: no answer yet, resending")
                self._send(call)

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
        self._heartbeat()

    def _other_clock(self) -> bool:
        """Refuse to run beside another ``/clock`` publisher (a second graph on the domain)."""
        n = self.count_publishers("/clock")
        if n <= 1:
            return False
        names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                        for i in self.get_publishers_info_by_topic("/clock")})
        self.clash = (f"another /clock publisher on ROS_DOMAIN_ID "
                      f"{self.context.get_domain_id()}: {n} publishers ({', '.join(names)}); "
                      "a second graph is running here - use another ROS_DOMAIN_ID")
        self.get_logger().error(self.clash)
        self.exit_code = EXIT_CLASH
        self.finished = True
        return True

    # -- timers -------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        c = self.conductor
        if self._calls:
            self._check_calls(now)
        if c.tick < 0:
            if self._other_clock():
                return
            if now - self.wait_started > self.p["ready_timeout"]:
                self.get_logger().error(f"participants not ready after "
                                        f"{self.p['ready_timeout']:g} s: {c.not_ready()}")
                self.wait_started = now
            return
        if c.lockstep:
            if now - c.last_progress > self.p["ack_timeout"] and c.holding is None:
                self.stalled = c.missing() or c.lagging()
                self.get_logger().error(f"tick {c.tick} not acknowledged by {self.stalled}",
                                        throttle_duration_sec=self.p["ack_timeout"])
            return
        self._publish(c.due_ticks(now))

    def _heartbeat(self) -> None:
        c = self.conductor
        now = time.monotonic()
        state = (SimHeartbeat.FINISHED if self.finished else
                 SimHeartbeat.WAITING if c.tick < 0 else SimHeartbeat.RUNNING)
        since = now - (c.last_progress if c.tick >= 0 else self.wait_started)
        self.hb_pub.publish(SimHeartbeat(
            header=header(max(c.tick, 0) * self.step_ns), conductor=self.get_fully_qualified_name(),
            state=state, tick=max(c.tick, 0), real_time_factor=self.rtf, since_progress=since,
            stalled=c.stalled(now)))

    def _diagnostics(self) -> None:
        c = self.conductor
        st = c.stats(time.monotonic())
        level = OK
        msg = "running" if c.tick >= 0 else "waiting for participants"
        stall = c.stalled(time.monotonic())
        if self.clash:
            level, msg = ERROR, self.clash
        elif stall:
            level, msg = ERROR, "stalled: " + stall
        elif self.stalled:
            level, msg = ERROR, "stalled: " + ", ".join(self.stalled)
        elif c.overruns:
            level, msg = WARN, f"{c.overruns} step overruns"
        failed = [r for r in self.event_results if r["successful"] is False]
        if failed:
            level = max(level, WARN)
            msg += f"; {len(failed)} events refused"
        if self.finished:
            msg = "finished" if msg == "running" else "finished; " + msg
        values: dict[str, Any] = {"mode": "lockstep" if c.lockstep else "real_time"}
        values.update(st)
        values["ticks"] = c.tick + 1
        values["step_overruns"] = c.overruns
        values["participants_ready"] = f"{len(c.ready)}/{len(c.everyone)}"
        values["finished"] = self.finished
        values["events_applied"] = sum(1 for r in self.event_results if r["successful"])
        values["events_refused"] = len(failed)
        for r in self.event_results:
            ev = ParamEvent(r["t"], r["node"], r["param"], r["value"])
            if r["successful"] is None:
                said = "pending"
            elif r["successful"]:
                said = f"applied before the tick at {r['applied_at_s']:.6g} s"
            else:
                said = f"refused: {r['reason']}"
            values[f"event: {ev.text()}"] = said
        status = diagnostic_msg(Diagnostic("clock", level, msg, values), "sim_clock",
                                "sim_clock")
        self.diag_pub.publish(DiagnosticArray(header=header(max(c.tick, 0) * self.step_ns),
                                              status=[status]))


def _stop(node: SimClock, why: str) -> None:
    if why != "finished" and not node.finished:
        node.finish(f"stopped by {why}")


def main(args: list[str] | None = None) -> int:
    """Run ``sim_clock`` until its duration has elapsed, Ctrl-C or SIGTERM."""
    holder: dict[str, SimClock] = {}

    def build() -> SimClock:
        holder["node"] = SimClock()
        return holder["node"]

    code = run(build, args, doc=__doc__, specs=SIM_CLOCK, on_stop=_stop,
               finished=lambda n: n.finished, linger=0.3, exit_process=False)
    node = holder.get("node")
    if code == 0 and node is not None and node.exit_code:
        print(f"sim_clock: error: {node.clash}", file=sys.stderr)
        code = node.exit_code
    holder.clear()
    if args is None:
        exit_now(code)
    return code


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["EXIT_CLASH", "SimClock", "main"]
