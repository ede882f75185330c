"""The observer node inside ``fin_sim`` for a DDS run: discovery, progress, digest, summary.

It subscribes to every vehicle's fin states, drive statuses, wrenches and odometry, to
``/clock`` and ``/diagnostics``; the states and odometry arrive as serialized bytes, hashed for
the trajectory digest and decoded only when the summary is made (the monitor shares two cores
with the nodes). The summary itself is :class:`ipmc_fin_ros.sim.observer.RunObserver`'s, the
same as an in-process run's.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from ipmc_fin_msgs.msg import DriveStatus, FinState, StepDone
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header

from ipmc_fin_ros.nodes.convert import stamp_to_ns
from ipmc_fin_ros.nodes.qos import DATA_QOS, graph_qos
from ipmc_fin_ros.sim.observer import RunObserver

#: The monitor acknowledges every ACK_EVERY-th tick it receives (sim_clock's observer_lag, 20
#: by default, must be larger).
ACK_EVERY = 5


class Monitor(Node):
    """Watches the graph for ``fin_sim`` (see the module docstring).

    Parameters
    ----------
    namespaces : sequence of str
        Vehicle namespaces (``""``: the default vehicle).
    sides : sequence of str
        Fins of each vehicle.
    lockstep : bool
        QoS of the graph's writers (transient-local in lockstep).
    mission : bool
        Whether a guidance node publishes mission commands (for :meth:`graph_ready`).
    """

    def __init__(self, namespaces: Sequence[str], sides: Sequence[str], lockstep: bool = True,
                 mission: bool = True) -> None:
        super().__init__("fin_sim_monitor")
        data_qos = graph_qos(lockstep)     # must match the writers' durability (see graph_qos)
        self.namespaces = list(namespaces) or [""]
        self.sides = list(sides)
        self.mission = mission
        self.observer = RunObserver(self.namespaces, self.sides)
        self.first_tick_wall: float | None = None
        self.last_tick_wall: float | None = None
        self.digests: dict[str, Any] = {}
        self._raw: dict[str, tuple[Any, str, list[bytes]]] = {}
        self._ready_pub: Any = None
        self.lockstep = lockstep
        self._clocks = 0
        self.create_subscription(ClockMsg, "/clock", self._on_clock, data_qos)
        for ns in self.namespaces:
            for s in self.sides:
                self._raw_topic(f"{ns}/fin/{s}/state", FinState, "FinState", data_qos, True)
                self._raw_topic(f"{ns}/fin/{s}/wrench", WrenchStamped, "WrenchStamped",
                                data_qos, False)
                self.create_subscription(
                    DriveStatus, f"{ns}/fin/{s}/drive_status",
                    lambda m, t=f"{ns}/fin/{s}/drive_status": self.observer.feed(
                        t, "DriveStatus", stamp_to_ns(m.header.stamp), m), data_qos)
            self._raw_topic(f"{ns}/vehicle/odom", Odometry, "Odometry", data_qos, True)
        # deep: in lockstep every node's diagnostics arrive in bursts, many times a wall second
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag,
                                 graph_qos(False))

    def _raw_topic(self, topic: str, msg_type: Any, kind: str, qos: Any, digest: bool) -> None:
        store: list[bytes] = []
        self._raw[topic] = (msg_type, kind, store)
        if digest:
            self.digests[topic] = hashlib.sha256()
        h = self.digests.get(topic)

        def cb(raw: bytes) -> None:
            if h is not None:
                h.update(raw)
            store.append(raw)

        self.create_subscription(msg_type, topic, cb, qos, raw=True)

    # -- discovery --------------------------------------------------------------------------
    def graph_ready(self, recorder: bool) -> bool:
        """Whether the observers are subscribed to the graph's topics before the first tick.

        Our own subscriptions must be matched; with ``recorder``, the ``fin_recorder`` node must
        have subscribed to every lockstep topic, so the recording holds every tick from the
        first. Subscriber counts would not do: the nodes' time sources subscribe to ``/clock``.
        """
        topics = ["/clock"]
        for ns in self.namespaces:
            topics += [f"{ns}/vehicle/odom", f"{ns}/tf"]
            for s in self.sides:
                topics += [f"{ns}/fin/{s}/state", f"{ns}/fin/{s}/wrench", f"{ns}/fin/{s}/drive",
                           f"{ns}/fin/{s}/drive_status"]
                if self.mission:
                    topics.append(f"{ns}/fin/{s}/mission_command")
        for sub in self.subscriptions:
            if sub.topic_name in topics and sub.get_publisher_count() == 0:
                return False
        if not recorder:
            return True
        for t in topics:
            if self.count_publishers(t) == 0:
                continue
            names = {i.node_name for i in self.get_subscriptions_info_by_topic(t)}
            if "fin_recorder" not in names:
                return False
        return True

    def announce_ready(self) -> None:
        """Tell sim_clock this observer is ready (StepDone READY)."""
        if self._ready_pub is None:
            self._ready_pub = self.create_publisher(StepDone, "/sim/step_done", DATA_QOS)
        self._ready_pub.publish(StepDone(node=self.get_fully_qualified_name(),
                                         kind=StepDone.READY))

    def discovered(self, expected: Sequence[str]) -> set[str]:
        """Which of the ``expected`` fully qualified node names are visible."""
        names = set()
        for name, ns in self.get_node_names_and_namespaces():
            names.add((ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name)
        return {e for e in expected if e in names}

    # -- callbacks --------------------------------------------------------------------------
    def _on_clock(self, msg: ClockMsg) -> None:
        now = time.monotonic()
        if self.first_tick_wall is None:
            self.first_tick_wall = now
        self.last_tick_wall = now
        self.observer.feed("/clock", "Clock", stamp_to_ns(msg.clock), msg)
        # lockstep: tell sim_clock how far this observer has got (every ACK_EVERY ticks), so
        # that the clock never runs more than its observer_lag ahead: a monitor starved of CPU
        # would otherwise fall behind its readers' history and lose samples (seen under load:
        # 40 % of the FinStates, a wrong digest and summary)
        self._clocks += 1
        if self.lockstep and self._ready_pub is not None and self._clocks % ACK_EVERY == 0:
            self._ready_pub.publish(StepDone(header=Header(stamp=msg.clock),
                                             node=self.get_fully_qualified_name(),
                                             kind=StepDone.DONE))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.observer.feed("/diagnostics", "Diagnostics", stamp_to_ns(msg.header.stamp), msg)

    # -- reporting ---------------------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        """Simulated time of the newest tick [s]."""
        return self.observer.sim_time

    def wall_since_first_tick(self) -> float:
        """Wall seconds from the first to the latest tick seen."""
        if self.first_tick_wall is None or self.last_tick_wall is None:
            return 0.0
        return self.last_tick_wall - self.first_tick_wall

    def status_text(self) -> str:
        """Short status for the progress line."""
        if not self.observer.odom:
            for ns in self.namespaces:
                _, _, raws = self._raw[f"{ns}/vehicle/odom"]
                if raws:
                    self.observer.odom[ns] = deserialize_message(raws[-1], Odometry)
        text = self.observer.status_text()
        self.observer.odom.clear()
        return text

    def summary(self) -> dict[str, Any]:
        """Decode what was kept and return the summariser's figures."""
        for topic, (msg_type, kind, raws) in self._raw.items():
            for raw in raws:
                m = deserialize_message(raw, msg_type)
                self.observer.feed(topic, kind, stamp_to_ns(m.header.stamp), m)
            raws.clear()
        return self.observer.summary()

    def digest(self) -> tuple[str, dict[str, str]]:
        """The trajectory digest and the per-topic digests."""
        total = hashlib.sha256()
        for topic in sorted(self.digests):
            total.update(self.digests[topic].digest())
        return total.hexdigest(), {t: h.hexdigest() for t, h in self.digests.items()}


__all__ = ["Monitor"]
