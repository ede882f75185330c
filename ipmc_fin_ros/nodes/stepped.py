"""Host a pure core (:mod:`ipmc_fin_ros.core`) in an rclpy node: the one wiring of every node.

:class:`StepHost` turns a core's ports into subscriptions and publishers (topic names resolved
against the node's and the vehicle's namespaces), decides when to step it and with which inputs
(:class:`~ipmc_fin_ros.sim.lockstep.StepSynchronizer`), publishes its outputs and reports each
step to the conductor. Where the ticks come from:

* ``use_sim_time`` true: ``/clock`` (``sim_clock``, or any clock publisher). In lockstep the node
  announces READY once its inputs are matched, steps tick k with the inputs stamped t(k-1) and
  reports DONE on ``/sim/step_done``; in real time it steps each tick with the newest inputs.
  A tick more than ``max_clock_jump`` step periods after the previous one, or before it, is
  refused (:meth:`StepHost.on_clock_jump` hook; no simulation of the gap).
* ``use_sim_time`` false (the ROS default): the node's own steady wall-clock timer at
  ``step_period``, stamped with the node's clock (system time), with the newest inputs.

It also logs, at start-up and whenever an input goes silent, what the node is waiting for.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ipmc_fin_msgs.msg import StepDone
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from ipmc_fin_ros.core import Diagnostic, Port, StepCore, frame_prefix, join_ns
from ipmc_fin_ros.nodes.convert import (
    MSG_TYPES,
    diagnostic_msg,
    from_msg,
    header,
    stamp_to_ns,
    to_msg,
)
from ipmc_fin_ros.nodes.local import active_bus
from ipmc_fin_ros.nodes.qos import BATCH_HISTORY, COMMAND_QOS, DATA_QOS, graph_qos
from ipmc_fin_ros.sim.lockstep import InputChannel, StepSynchronizer, diagnostics_due

STEADY = ClockType.STEADY_TIME


def vehicle_namespace(node_ns: str, suffix: str, override: str = "") -> str:
    """The vehicle namespace of a node: ``override``, or its namespace without its role suffix.

    Examples
    --------
    >>> vehicle_namespace("/auv1/fin/left", "/fin/left")
    '/auv1'
    >>> vehicle_namespace("/fin/left", "/fin/left")
    ''
    >>> vehicle_namespace("/auv2/vehicle", "/vehicle"), vehicle_namespace("/auv3", "/vehicle")
    ('/auv2', '/auv3')
    """
    if override:
        return join_ns(override) if override.strip("/") else ""
    ns = join_ns(node_ns)
    suf = join_ns(suffix)
    if ns == suf:
        return ""
    if ns.endswith(suf):
        return ns[: -len(suf)]
    return "" if ns == "/" else ns


def port_topic(port: Port, vehicle_ns: str) -> str:
    """The name a node passes to rclpy for ``port``.

    Relative for node-scoped ports (so remaps and ``__ns`` apply as usual), absolute for
    vehicle-scoped and global ones.
    """
    if port.scope == "node":
        return port.topic
    return port.resolve(vehicle_ns, "")


class StepHost:
    """Wire ``core`` into ``node`` (see the module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The node (plain or lifecycle).
    core : StepCore
        Its core.
    lockstep : bool
        Lockstep protocol (needs ``sim_time``).
    step_period : float
        The tick [s] (the node's own timer's period without ``sim_time``).
    sim_time : bool
        Ticks from ``/clock`` (else the node's own wall timer).
    vehicle_ns : str
        The vehicle namespace the vehicle-scoped ports resolve against.
    max_clock_jump : int
        Largest tick gap accepted, in step periods.
    frame_ids : mapping, optional
        Output port name -> header frame id (``(frame, child frame)`` for odometry).
    step : callable, optional
        ``step(stamp_ns, dt, inputs) -> outputs`` instead of ``core.step`` (a node that does
        more around its core's step).
    publish : mapping, optional
        Output port name -> ``fn(msgs)`` instead of publishing (e.g. paced publication).
    on_stepped : callable, optional
        Called with ``(stamp_ns, dt, outputs)`` after each step's outputs are published.
    diagnostics : callable, optional
        ``diagnostics(stamp_ns) -> list of Diagnostic`` (default ``core.diagnostics``).
    hardware_id : str
        ``DiagnosticStatus.hardware_id``.
    """

    def __init__(self, node: Node, core: StepCore, *, lockstep: bool, step_period: float,
                 sim_time: bool, vehicle_ns: str, max_clock_jump: int = 5,
                 frame_ids: Mapping[str, Any] | None = None,
                 step: Callable[[int, float, Mapping[str, Any]], dict[str, Any]] | None = None,
                 publish: Mapping[str, Callable[[list[Any]], None]] | None = None,
                 on_stepped: Callable[[int, float, dict[str, Any]], None] | None = None,
                 diagnostics: Callable[[int], list[Diagnostic]] | None = None,
                 hardware_id: str = "") -> None:
        if lockstep and not sim_time:
            from ipmc_fin_ros.errors import ConfigError

            raise ConfigError("lockstep", "lockstep needs a simulated clock: set use_sim_time "
                                          "true (and run sim_clock), or lockstep false")
        self.node = node
        self.core = core
        self.lockstep = lockstep
        self.step_period = float(step_period)
        self.step_ns = int(round(step_period * 1e9))
        self.sim_time = sim_time
        self.vehicle_ns = vehicle_ns
        self.frame_ids = dict(frame_ids or {})
        self._step = step or core.step
        self._publish_override = dict(publish or {})
        self._on_stepped = on_stepped
        self._diagnostics = diagnostics or core.diagnostics
        self.hardware_id = hardware_id
        self.fqn = node.get_fully_qualified_name()
        self.started = False
        self.step_index = 0
        self.overruns = 0
        self.step_wall_time_max = 0.0
        self.last_stamp_ns: int | None = None
        self.last_step_wall: float | None = None
        self._last_diag_sim: int | None = None
        self._last_diag_wall = 0.0
        self._jumps_seen = 0
        self._reanchors_seen = 0
        self.on_clock_jump: Callable[[str], None] | None = None
        self.on_clock_ok: Callable[[], None] | None = None
        self.on_clock_msg: Callable[[float], None] | None = None
        #: ``on_input_msg(port_name, wall)`` on every message of an input, as it arrives
        self.on_input_msg: Callable[[str, float], None] | None = None
        self.steady = Clock(clock_type=STEADY)
        #: the process's local delivery (``fin_vehicle``), None in a node's own process
        self.bus = active_bus()
        qos = graph_qos(lockstep)
        self.channels: list[InputChannel] = []
        self.subs: dict[str, Any] = {}
        self.topics: dict[str, str] = {}
        self.last_input_wall: dict[str, float] = {}
        for port in core.inputs:
            ch = InputChannel(port.name, required=port.required, batch=port.batch,
                              history=BATCH_HISTORY if port.batch else 256)
            self.channels.append(ch)
            topic = port_topic(port, vehicle_ns)

            def cb(msg: Any, _port: Port = port) -> None:
                if self.bus is None:
                    self._on_input(_port, msg)
                else:
                    with self.bus.batch():
                        self._on_input(_port, msg)

            # an optional input is a user's (a goal, a setpoint): the ROS default QoS, so that any
            # publisher (ros2 topic pub, RViz's goal tool) matches in lockstep too
            self.subs[port.name] = node.create_subscription(
                MSG_TYPES[port.kind], topic, cb, qos if port.required else COMMAND_QOS)
            self.topics[port.name] = self.subs[port.name].topic_name
        self.pubs: dict[str, Any] = {}
        for port in core.outputs:
            pub = node.create_publisher(MSG_TYPES[port.kind], port_topic(port, vehicle_ns), qos)
            self.pubs[port.name] = pub if self.bus is None else self.bus.wrap(pub)
            self.topics[port.name] = pub.topic_name
        self.kinds = {p.name: p.kind for p in (*core.inputs, *core.outputs)}
        horizon = 2 * self.step_ns if sim_time else None
        max_gap = max_clock_jump * self.step_ns if sim_time else None
        self.sync = StepSynchronizer(self.channels, lockstep=lockstep, max_gap_ns=max_gap,
                                     horizon_ns=horizon)
        self._done_pub = node.create_publisher(StepDone, "/sim/step_done", DATA_QOS)
        self._diag_pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.clock_sub = None
        self._tick_timer = None
        self._ready_timer = None
        if sim_time:
            self.clock_sub = node.create_subscription(ClockMsg, "/clock", self._on_clock, qos)
            self._ready_timer = node.create_timer(0.2, self._announce_ready, clock=self.steady)
        else:
            self._tick_timer = node.create_timer(self.step_period, self._on_own_tick,
                                                 clock=self.steady)
        self._waiting: dict[str, str] = {}
        # (a callback with a parameter would be handed rclpy's TimerInfo by the executor)
        self._watch_timer = node.create_timer(1.0, self._on_watch_timer, clock=self.steady)
        self._watch_inputs(initial=True)
        if self.bus is not None:
            self.bus.add_host(self)

    # -- ticks ----------------------------------------------------------------------------------
    def inputs_matched(self) -> bool:
        """Whether ``/clock`` and every required input have at least one matched publisher."""
        if self.clock_sub is not None and self.clock_sub.get_publisher_count() == 0:
            return False
        return all(self.subs[c.name].get_publisher_count() > 0
                   for c in self.channels if c.required)

    def _announce_ready(self) -> None:
        if self.started and self._ready_timer is not None:
            self._ready_timer.cancel()
            return
        if self.inputs_matched():
            self._done_pub.publish(StepDone(node=self.fqn, kind=StepDone.READY))

    def _on_clock(self, msg: ClockMsg) -> None:
        wall = time.monotonic()
        if self.on_clock_msg is not None:
            self.on_clock_msg(wall)
        self._tick(stamp_to_ns(msg.clock))

    def _on_own_tick(self) -> None:
        self._tick(self.node.get_clock().now().nanoseconds)

    def _tick(self, stamp_ns: int) -> None:
        steps = self.sync.on_tick(stamp_ns)
        if self.sync.jumps != self._jumps_seen:
            self._jumps_seen = self.sync.jumps
            prev, bad = self.sync.last_jump or (0, stamp_ns)
            reason = (f"/clock went from {prev * 1e-9:.3f} s to {bad * 1e-9:.3f} s "
                      f"({(bad - prev) * 1e-9:+.3f} s; more than "
                      f"{self.sync.max_gap_ns * 1e-9 if self.sync.max_gap_ns else 0:g} s "
                      "forward or any step backward is refused)")
            self.node.get_logger().error(f"clock jump refused: {reason}",
                                         throttle_duration_sec=1.0)
            if self.on_clock_jump is not None:
                self.on_clock_jump(reason)
            self.publish_diagnostics(self.last_stamp_ns or 0)
        if self.sync.reanchors != self._reanchors_seen:
            self._reanchors_seen = self.sync.reanchors
            self.node.get_logger().warning("clock consistent again: stepping resumes from "
                                           f"{(self.sync.last_stamp or 0) * 1e-9:.3f} s")
            if self.on_clock_ok is not None:
                self.on_clock_ok()
        self._run(steps)

    def _on_input(self, port: Port, msg: Any) -> None:
        wall = time.monotonic()
        self.last_input_wall[port.name] = wall
        if self.on_input_msg is not None:
            self.on_input_msg(port.name, wall)
        try:
            stamp, value = from_msg(port.kind, msg)
        except (AttributeError, TypeError, ValueError):
            return
        # a batch input hands the step (stamp, value) pairs, in stamp order
        self._run(self.sync.on_input(port.name, stamp, (stamp, value) if port.batch else value))

    def _run(self, steps: list[tuple[int, int | None, dict[str, Any]]]) -> None:
        for stamp, prev, raw in steps:
            self.started = True
            inputs: dict[str, Any] = {}
            for c in self.channels:
                v = raw.get(c.name)
                if c.batch:
                    inputs[c.name] = list(v or [])
                else:
                    inputs[c.name] = v
            t0 = time.perf_counter()
            dt = 0.0 if prev is None else (stamp - prev) * 1e-9
            outputs = self._step(stamp, dt, inputs)
            wall = time.perf_counter() - t0
            self.step_wall_time_max = max(self.step_wall_time_max, wall)
            if not self.lockstep and wall > dt > 0.0:
                self.overruns += 1
            self.last_stamp_ns = stamp
            self.last_step_wall = time.monotonic()
            self.publish_outputs(stamp, outputs)
            self.step_index += 1
            if self._on_stepped is not None:
                self._on_stepped(stamp, dt, outputs)
            if self.bus is not None and self.sim_time:
                self.bus.report_done(stamp, self.fqn, self.step_index)
            elif self.sim_time:
                self._done_pub.publish(StepDone(header=header(stamp), node=self.fqn,
                                                kind=StepDone.DONE, step=self.step_index))
            # diagnostics once per second of the node's time (simulated or wall)
            if diagnostics_due(stamp, self._last_diag_sim):
                self._last_diag_sim = stamp
                self.publish_diagnostics(stamp)

    def publish_outputs(self, stamp_ns: int, outputs: Mapping[str, Any]) -> None:
        """Publish a step's outputs (each port's value, or list of ``(stamp, value)``)."""
        for name, value in outputs.items():
            pub = self.pubs.get(name)
            if pub is None:
                continue
            kind = self.kinds[name]
            frames = self.frame_ids.get(name, "")
            frame, child = frames if isinstance(frames, tuple) else (frames, "")
            if isinstance(value, list):
                msgs = [to_msg(kind, v, s, frame, child) for s, v in value]
            else:
                msgs = [to_msg(kind, value, stamp_ns, frame, child)]
            override = self._publish_override.get(name)
            if override is not None:
                override(msgs)
            else:
                for m in msgs:
                    pub.publish(m)

    # -- diagnostics and input watching -----------------------------------------------------------
    def publish_diagnostics(self, stamp_ns: int) -> None:
        """Publish the core's statuses on ``/diagnostics`` now."""
        self._last_diag_wall = time.monotonic()
        statuses = [diagnostic_msg(d, self.fqn, self.hardware_id)
                    for d in self._diagnostics(stamp_ns)]
        if statuses:
            self._diag_pub.publish(DiagnosticArray(header=header(stamp_ns), status=statuses))

    def notes(self) -> tuple[list[tuple[int, str]], dict[str, Any]]:
        """The node-level notes every stepped node adds to its core's first status.

        Step overruns, inputs refused for a stamp in the future of the clock, a refused clock
        jump (ERROR), and their counts as values.
        """
        from ipmc_fin_ros.core import ERROR, WARN

        future = sum(self.sync.refused_future.values())
        notes: list[tuple[int, str]] = []
        if self.overruns:
            notes.append((WARN, f"{self.overruns} step overruns"))
        if future:
            notes.append((WARN, f"{future} inputs stamped in the future of the clock refused"))
        if self.sync.in_jump:
            notes.append((ERROR, "clock jump refused: output held until the clock is "
                                 "consistent again"))
        values = {"step_overruns": self.overruns, "future_inputs_refused": future,
                  "clock_jumps_refused": self.sync.jumps, "steps": self.step_index,
                  "step_wall_time_max_ms": self.step_wall_time_max * 1e3}
        return notes, values

    def waiting_for(self) -> dict[str, str]:
        """Inputs the node is waiting for: topic -> why (no publisher, or silent for N s)."""
        out: dict[str, str] = {}
        now = time.monotonic()
        if self.clock_sub is not None:
            if self.clock_sub.get_publisher_count() == 0:
                out["/clock"] = "no publisher"
        for c in self.channels:
            sub = self.subs[c.name]
            topic = self.topics[c.name]
            if sub.get_publisher_count() == 0:
                if c.required:
                    out[topic] = "no publisher"
                continue
            last = self.last_input_wall.get(c.name)
            if last is not None and now - last > max(2.0, 5 * self.step_period):
                out[topic] = f"silent for {now - last:.1f} s"
        return out

    def _on_watch_timer(self) -> None:
        self._watch_inputs()

    def _watch_inputs(self, initial: bool = False) -> None:
        waiting = self.waiting_for()
        log = self.node.get_logger()
        for topic, why in waiting.items():
            kind = why.split(" ")[0]
            if self._waiting.get(topic, "").split(" ")[0] != kind:
                log.info(f"waiting for {topic}: {why}")
        for topic in set(self._waiting) - set(waiting):
            log.info(f"{topic}: receiving")
        self._waiting = waiting
        # the wall-clock fallback of the diagnostics: a paused, lost or absent clock still
        # shows the node's state once a wall second
        if time.monotonic() - self._last_diag_wall >= 0.9 and not initial:
            self.publish_diagnostics(self.last_stamp_ns or 0)


__all__ = ["STEADY", "StepHost", "frame_prefix", "port_topic", "vehicle_namespace"]
