"""What ``fin_sim`` watches in a run, the same for the DDS graph and in-process (no rclpy).

:class:`RunObserver` takes every message the run's summary needs (``feed``: topic, kind, stamp,
message object), keeps the newest drive status and odometry of each vehicle for the progress
line, and hands the messages to the one summariser,
:class:`~ipmc_fin_ros.recording.summary.RunSummarizer`, at the end. The trajectory digest is
kept by whoever sees the serialized bytes (the DDS monitor, or the in-process graph).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ipmc_fin_ros.recording.summary import (
    ODOM_FIELDS,
    STATE_FIELDS,
    STATUS_FIELDS,
    WRENCH_FIELDS,
    RunSummarizer,
    message_fields,
)

#: Message fields the summary reads, per port kind.
FIELDS = {"FinState": STATE_FIELDS, "DriveStatus": STATUS_FIELDS, "Odometry": ODOM_FIELDS,
          "WrenchStamped": WRENCH_FIELDS}


def diagnostic_fields(msg: Any) -> dict[str, Any]:
    """``status`` of a ``DiagnosticArray`` as the summariser reads it."""
    out = []
    for st in msg.status:
        level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
        out.append({"level": level, "name": st.name, "message": st.message,
                    "values": [{"key": kv.key, "value": kv.value} for kv in st.values]})
    return {"status": out}


class RunObserver:
    """Collect a run for its summary and its progress line (see the module docstring).

    Parameters
    ----------
    namespaces : sequence of str
        Vehicle namespaces (``""``: the default vehicle).
    sides : sequence of str
        Fins of each vehicle.
    """

    def __init__(self, namespaces: Sequence[str], sides: Sequence[str]) -> None:
        self.namespaces = list(namespaces) or [""]
        self.sides = list(sides)
        self.summarizer = RunSummarizer(self.namespaces, self.sides)
        self.sim_time = 0.0
        self.status: dict[tuple[str, str], Any] = {}
        self.odom: dict[str, Any] = {}
        # the in-process path: plain values, kept as columns and handed over at the end
        self._cols: dict[str, tuple[str, list[int], list[Any]]] = {}
        self._status_topics = {f"{ns}/fin/{side}/drive_status": (ns, side)
                               for ns in self.namespaces for side in self.sides}

    def feed(self, topic: str, kind: str, stamp_ns: int | None, msg: Any) -> None:
        """One message of the run (``kind``: its port kind, ``"Clock"`` or ``"Diagnostics"``)."""
        if kind == "Clock":
            self.sim_time = (stamp_ns or 0) * 1e-9
            self.summarizer.feed("/clock", None, {"clock.sec": (stamp_ns or 0) // 10**9,
                                                  "clock.nanosec": (stamp_ns or 0) % 10**9})
            return
        if kind == "Diagnostics":
            self.summarizer.feed(topic, stamp_ns, diagnostic_fields(msg))
            return
        names = FIELDS.get(kind)
        if names is None:
            return
        if kind == "DriveStatus":
            for ns in self.namespaces:
                for side in self.sides:
                    if topic == f"{ns}/fin/{side}/drive_status":
                        self.status[(ns, side)] = msg
        elif kind == "Odometry":
            self.odom[topic.rsplit("/vehicle/odom", 1)[0]] = msg
        self.summarizer.feed(topic, stamp_ns, message_fields(msg, names))

    def feed_value(self, topic: str, kind: str, stamp_ns: int, value: Any, frame_id: str = "",
                   child_frame_id: str = "") -> None:
        """One output of an in-process run (a core's value; see :mod:`ipmc_fin_ros.sim.inprocess`).

        ``kind`` ``"Clock"`` (value None) and ``"Diagnostics"`` (value: ``(fqn, Diagnostic)``
        pairs) as well as the port kinds.
        """
        if kind == "Clock":
            self.sim_time = stamp_ns * 1e-9
            return
        if kind == "Diagnostics":
            # the values as text only when the summary reads them (the summariser keeps the
            # last status of each name): formatting ~170 values each second was most of the cost
            status = [{"level": int(d.level), "name": f"{fqn}: {d.name}", "message": d.message,
                       "values": _DiagnosticValues(d.values)}
                      for fqn, d in value]
            self.summarizer.feed("/diagnostics", stamp_ns, {"status": status})
            return
        if kind not in FIELDS:
            return
        entry = self._cols.get(topic)
        if entry is None:
            entry = self._cols[topic] = (kind, [], [])
        entry[1].append(stamp_ns)
        entry[2].append(value)
        if kind == "DriveStatus":
            key = self._status_topics.get(topic)
            if key is not None:
                self.status[key] = value
        elif kind == "Odometry":
            self.odom[topic.rsplit("/vehicle/odom", 1)[0]] = value

    def _flush_values(self) -> None:
        for topic, (kind, stamps, values) in self._cols.items():
            if not stamps:
                continue
            t = np.asarray(stamps, dtype=float) * 1e-9
            self.summarizer.feed_arrays(topic, t, _columns(kind, values))
            stamps.clear()
            values.clear()

    def status_text(self) -> str:
        """Short status for the progress line."""
        parts = []
        for ns in self.namespaces:
            prefix = f"{ns.strip('/')}:" if len(self.namespaces) > 1 else ""
            for side in self.sides:
                st = self.status.get((ns, side))
                if st is not None:
                    parts.append(f"{prefix}{side[0].upper()}:{st.mode} "
                                 f"{st.output_frequency:.2f}Hz {st.output_amplitude:.2f}V")
            od = self.odom.get(ns)
            if od is not None:
                u = od.u if hasattr(od, "u") else od.twist.twist.linear.x
                parts.append(f"{prefix}u={100 * u:.2f}cm/s")
        return " ".join(parts)

    def summary(self) -> dict[str, Any]:
        """The summariser's figures (see :meth:`RunSummarizer.summary`)."""
        self._flush_values()
        return self.summarizer.summary()


class _DiagnosticValues:
    """A diagnostic's values, formatted as ``{"key", "value"}`` text pairs when iterated.

    Holds a copy of the mapping (the core may reuse its own), so what is read later is what was
    emitted now.
    """

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, Any]) -> None:
        self._values = tuple(values.items())

    def __iter__(self) -> Iterator[dict[str, str]]:
        return iter([{"key": str(k), "value": _fmt(v)} for k, v in self._values])


def _fmt(v: Any) -> str:
    from ipmc_fin_ros.core import format_value

    return format_value(v)


def _columns(kind: str, values: list[Any]) -> dict[str, Any]:
    """Columns (message field names) of a list of a kind's values."""
    if kind == "FinState":
        return {f: np.fromiter((getattr(v, f) for v in values), float, len(values))
                for f in STATE_FIELDS}
    if kind == "DriveStatus":
        out: dict[str, Any] = {f: np.asarray([getattr(v, f) for v in values])
                               for f in STATUS_FIELDS}
        out["mode"] = np.asarray([str(v.mode) for v in values], dtype=object)
        return out
    if kind == "Odometry":
        from ipmc_fin_ros.vehicle.frames import quaternion_from_yaw

        q = np.asarray([quaternion_from_yaw(v.yaw) for v in values], dtype=float)
        a = {name: np.asarray([getattr(v, name) for v in values], dtype=float)
             for name in ("x", "y", "u", "v", "r")}
        return {"pose.pose.position.x": a["x"], "pose.pose.position.y": a["y"],
                "pose.pose.orientation.x": q[:, 0], "pose.pose.orientation.y": q[:, 1],
                "pose.pose.orientation.z": q[:, 2], "pose.pose.orientation.w": q[:, 3],
                "twist.twist.linear.x": a["u"], "twist.twist.linear.y": a["v"],
                "twist.twist.angular.z": a["r"]}
    if kind == "WrenchStamped":
        return {"wrench.force.x": np.asarray([v.force[0] for v in values], dtype=float)}
    return {}


def nan_to_none(obj: Any) -> Any:
    """Replace NaN floats by None, recursively (the summary is valid JSON)."""
    if isinstance(obj, float) and math.isnan(obj):
        return None
    if isinstance(obj, dict):
        return {k: nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [nan_to_none(v) for v in obj]
    return obj


__all__ = ["FIELDS", "RunObserver", "diagnostic_fields", "nan_to_none"]
