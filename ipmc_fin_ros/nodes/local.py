"""Delivery inside one process between the stepped nodes of a ``fin_vehicle`` container.

:class:`LocalBus` is what ``fin_vehicle`` (:mod:`ipmc_fin_ros.nodes.composed`) adds to the nodes
it hosts, after they are built (:meth:`LocalBus.connect`):

* **Local inputs.** A required input of a node whose topic a node of the same process publishes
  is no longer subscribed over DDS: the publisher hands each message object it publishes to
  the subscriber's input callback directly (no serialisation, no DDS round trip, no second
  Python message). Every message is still published over DDS as before, so the recorder,
  ``fin_sim``'s monitor, ``ros2 topic echo`` and nodes in other processes receive it; a local
  subscriber gets it once, from the local path only. Optional inputs (a user's goal or
  setpoint) and inputs with no local publisher stay on DDS. A second publisher on a local
  input's topic in *another* process (the graph has none; ``fin_plant`` warns of one on
  ``drive``) is not heard by the composed node.
* **One clock.** One ``/clock`` subscription for the process instead of one per node; each tick
  is handed to every node's host in the order they were built.
* **One report per tick.** The DONE reports of the steps that one callback (a tick, an input)
  ran are sent as one ``StepDone`` per stamp whose ``node`` field lists the nodes, comma
  separated (node names cannot hold a comma); ``sim_clock`` counts each of them.

Order and determinism: messages published while a callback runs are queued and handed out, in
publication order (one writer's order, as reliable DDS keeps it), once that callback's steps
are done; then the DONE reports leave. A node steps tick k with the inputs stamped t(k-1)
(:class:`~ipmc_fin_ros.sim.lockstep.StepSynchronizer`), whichever way and in whichever order
they came, so the trajectory is bit-identical to the one of separate processes.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from ipmc_fin_msgs.msg import StepDone
from rosgraph_msgs.msg import Clock as ClockMsg

from ipmc_fin_ros.nodes.convert import header

_ACTIVE: list[LocalBus] = []


def active_bus() -> LocalBus | None:
    """The bus nodes built now join (inside :meth:`LocalBus.collecting`), or None."""
    return _ACTIVE[-1] if _ACTIVE else None


class LocalPublisher:
    """A data publisher of a hosted node: DDS publication plus the local subscribers' delivery.

    Attributes other than :meth:`publish` are the wrapped rclpy publisher's.
    """

    def __init__(self, bus: LocalBus, pub: Any) -> None:
        self.bus = bus
        self.pub = pub
        self.routes: list[Callable[[Any], None]] = []
        #: messages published so far
        self.published = 0

    def publish(self, msg: Any) -> None:
        """Publish ``msg`` over DDS and hand it to the local subscribers."""
        self.pub.publish(msg)
        self.published += 1
        if self.routes:
            self.bus.deliver(self.routes, msg)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.pub, name)


class LocalSubscription:
    """Stands for the DDS subscription of an input fed locally (``topic_name``, counts)."""

    def __init__(self, node: Any, topic: str) -> None:
        self.node = node
        self.topic_name = topic

    def get_publisher_count(self) -> int:
        """Publishers of the topic on the graph (the local one included)."""
        return int(self.node.count_publishers(self.topic_name))


class LocalBus:
    """Local delivery, one clock subscription and grouped DONE reports (module docstring).

    Attributes
    ----------
    hosts : list of StepHost
        The hosts of the process, in build order.
    local_inputs : dict of str to list of str
        Topic -> the ``node:port`` names fed locally (after :meth:`connect`).
    delivered : int
        Messages handed over locally so far.
    """

    def __init__(self) -> None:
        self.hosts: list[Any] = []
        self.local_inputs: dict[str, list[str]] = {}
        self.delivered = 0
        self.reports = 0
        self._queue: deque[tuple[list[Callable[[Any], None]], Any]] = deque()
        self._depth = 0
        self._done: list[tuple[int, str, int]] = []
        self.clock_sub: Any = None
        self._done_pub: Any = None
        self.ticks = 0
        self.busy_s = 0.0
        self.wait_s = 0.0
        self._tick_end: float | None = None

    # -- building ---------------------------------------------------------------------------
    @contextmanager
    def collecting(self) -> Iterator[LocalBus]:
        """Nodes built inside this context join the bus (their :class:`StepHost` registers)."""
        _ACTIVE.append(self)
        try:
            yield self
        finally:
            _ACTIVE.remove(self)

    def add_host(self, host: Any) -> None:
        """Register a host (called by :class:`~ipmc_fin_ros.nodes.stepped.StepHost`)."""
        self.hosts.append(host)

    def wrap(self, pub: Any) -> LocalPublisher:
        """The publisher a host uses for an output (routes filled by :meth:`connect`)."""
        return LocalPublisher(self, pub)

    def connect(self) -> None:
        """Route every locally published input; one ``/clock`` for all hosts.

        Call once, after every node of the process is built.
        """
        publishers: dict[str, list[LocalPublisher]] = {}
        for h in self.hosts:
            for pub in h.pubs.values():
                if isinstance(pub, LocalPublisher):
                    publishers.setdefault(pub.topic_name, []).append(pub)
        for h in self.hosts:
            for port in h.core.inputs:
                topic = h.topics[port.name]
                if not port.required or topic not in publishers:
                    continue
                h.node.destroy_subscription(h.subs[port.name])
                h.subs[port.name] = LocalSubscription(h.node, topic)

                def route(msg: Any, _host: Any = h, _port: Any = port) -> None:
                    _host._on_input(_port, msg)

                for pub in publishers[topic]:
                    pub.routes.append(route)
                self.local_inputs.setdefault(topic, []).append(f"{h.fqn}:{port.name}")
        clocked = [h for h in self.hosts if h.clock_sub is not None]
        if clocked:
            first = clocked[0]
            self._done_pub = first._done_pub
            self.clock_sub = first.node.create_subscription(
                ClockMsg, "/clock", self._on_clock, first.clock_sub.qos_profile)
            for h in clocked:
                h.node.destroy_subscription(h.clock_sub)
                h.clock_sub = self.clock_sub
        elif self.hosts:
            self._done_pub = self.hosts[0]._done_pub

    # -- running ----------------------------------------------------------------------------
    @contextmanager
    def batch(self) -> Iterator[None]:
        """Queue local deliveries and DONE reports until the outermost batch ends."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if self._depth == 0:
                self._flush()

    def _on_clock(self, msg: ClockMsg) -> None:
        t0 = time.perf_counter()
        if self._tick_end is not None:
            self.wait_s += t0 - self._tick_end
        with self.batch():
            for h in self.hosts:
                if h.clock_sub is self.clock_sub:
                    h._on_clock(msg)
        self._tick_end = time.perf_counter()
        self.busy_s += self._tick_end - t0
        self.ticks += 1

    def timing(self) -> str:
        """Wall time per tick in the clock's callback and between ticks (for the exit log)."""
        if not self.ticks:
            return "no ticks"
        return (f"{self.ticks} ticks: {1e3 * self.busy_s / self.ticks:.3f} ms per tick stepping "
                f"and delivering, {1e3 * self.wait_s / max(1, self.ticks - 1):.3f} ms waiting "
                f"for the next tick; {self.delivered} messages delivered locally, "
                f"{self.reports} grouped reports")

    def deliver(self, routes: list[Callable[[Any], None]], msg: Any) -> None:
        """Hand ``msg`` to ``routes`` (queued while a batch runs, else now)."""
        self._queue.append((routes, msg))
        if self._depth == 0:
            with self.batch():
                pass

    def report_done(self, stamp_ns: int, fqn: str, step: int) -> None:
        """A host finished the step ending at ``stamp_ns`` (sent when the batch ends)."""
        self._done.append((stamp_ns, fqn, step))
        if self._depth == 0:
            self._flush()

    def _flush(self) -> None:
        self._depth += 1                      # deliveries below queue behind this drain
        try:
            while self._queue:
                routes, msg = self._queue.popleft()
                self.delivered += 1
                for r in routes:
                    r(msg)
        finally:
            self._depth -= 1
        if not self._done:
            return
        done, self._done = self._done, []
        by_stamp: dict[int, tuple[list[str], int]] = {}
        for stamp, fqn, step in done:
            names, first = by_stamp.setdefault(stamp, ([], step))
            names.append(fqn)
            by_stamp[stamp] = (names, min(first, step))
        for stamp, (names, step) in by_stamp.items():
            self.reports += 1
            self._done_pub.publish(StepDone(header=header(stamp), node=",".join(names),
                                            kind=StepDone.DONE, step=step))


__all__ = ["LocalBus", "LocalPublisher", "LocalSubscription", "active_bus"]
