"""One summary of a run, fed live (message by message) or from a recording (no rclpy).

:class:`RunSummarizer` is what ``fin_sim``'s observer and ``fin_analyze`` both report: per fin
its mode, lock, resonance, drive, flapping amplitude and thrust; the vehicle's track; the worst
and the last ``/diagnostics`` status of every name; the rate of every topic.

Feed it message by message (:meth:`RunSummarizer.feed`: topic, header stamp, the message's
fields as a dict with the messages' own field names, nested fields dotted:
``pose.pose.position.x``) or whole topics at once (:meth:`RunSummarizer.feed_arrays`, what
:meth:`RunSummarizer.from_recording` does with a loaded recording). Both go through the same
bookkeeping and :meth:`RunSummarizer.summary` computes the figures the same way.

Topics are recognised by name under each vehicle namespace ``NS`` (``""`` = today's names)
and by their fields, whatever their type is called:

* ``NS/fin/<side>/state`` with ``flapping_angle`` or ``drive_frequency``
  (``ipmc_fin_msgs/FinState``);
* any ``NS/fin/<side>/...`` with a ``locked`` field (``ipmc_fin_msgs/DriveStatus``, normally
  ``NS/fin/<side>/drive_status``);
* ``NS/fin/<side>/wrench`` with ``wrench.force.x`` (``geometry_msgs/WrenchStamped``);
* ``NS/vehicle/odom`` with ``pose.pose.position.x`` (``nav_msgs/Odometry``, ENU / FLU);
* ``/diagnostics`` or ``NS/diagnostics`` with ``status`` (``diagnostic_msgs/DiagnosticArray``);
* ``/clock`` with ``clock.sec`` (the time of topics without a header).

A topic of another type under one of these names (no such fields) counts in the topic rates
only.

Definitions (times in the run's clock [s], angles [rad]):

* **lock**: ``locked`` is the controller's flag in its last status; ``locked_at_s`` the start
  of its last locked run (so, when ``locked`` is true, since when it has held the lock);
  ``lock_lost_at_s`` the end of that run when the lock was lost again (None when locked at the
  end); ``first_locked_at_s`` the first time it locked; ``locked_frequency_hz`` the median
  controller output frequency over the last locked run.
* **analysis window** (``analysis_window_s``): the tail of the run, the last
  ``max(2 s, 25 %)`` of the fin's samples, starting no earlier than ``locked_at_s`` when the fin
  is locked at the end (if at least two drive periods remain), trimmed to a whole number of
  drive periods (at the median drive frequency over the window).
* over that window: ``drive_frequency_hz`` and ``drive_amplitude_v`` (medians),
  ``flapping_amplitude_rad`` and ``tip_amplitude_m`` (half the peak-to-peak),
  ``mean_thrust_n`` (mean of the instantaneous thrust over the whole periods),
  ``mean_hydrodynamic_power_w``, ``mean_electrical_power_w`` (mean of V x I when the drive
  current is measured, else None), ``mean_wrench_force_x_n``.
* **vehicle**: ``distance_m`` (path length), ``displacement_m``, ``final_x_m``,
  ``final_y_m``, ``initial_yaw_rad``, ``final_yaw_rad``, ``yaw_change_rad`` (unwrapped),
  ``final_speed_m_s`` (|body velocity|), ``final_surge_speed_m_s``, ``mean_speed_m_s``
  (distance / duration), ``max_speed_m_s``, ``mean_yaw_rate_rad_s`` (over the last
  ``max(2 s, 25 %)``), ``final_yaw_rate_rad_s`` (least-squares slope of the unwrapped yaw over
  the last 10 s, :func:`~ipmc_fin_ros.guidance.summary.final_yaw_rate_rad_s`).
* **waypoints** (a waypoint mission: the guidance's status ``<NS>/guidance: guidance`` names its
  points and radii): per point in mission order ``index``, ``x_m``, ``y_m``, ``radius_m``,
  ``reached``, ``arrival_time_s`` (first time within the radius), ``miss_distance_m`` (closest
  approach), ``closest_time_s`` (:func:`~ipmc_fin_ros.guidance.summary.waypoint_arrivals`).

Unknown values are None (never NaN), so the summary is valid JSON.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "DIAGNOSTIC_LEVELS", "DIAGNOSTIC_FIELDS", "ODOM_FIELDS", "RunSummarizer", "STATE_FIELDS",
    "STATUS_FIELDS", "WRENCH_FIELDS", "detect_namespaces", "message_fields",
    "normalize_namespace",
]

#: ``diagnostic_msgs/DiagnosticStatus`` levels.
DIAGNOSTIC_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}

#: Fields of ``FinState`` the summary uses.
STATE_FIELDS = ("drive_voltage", "drive_amplitude", "drive_frequency", "drive_current",
                "tip_deflection", "flapping_angle", "thrust", "hydrodynamic_power")
#: Fields of ``DriveStatus`` the summary uses.
STATUS_FIELDS = ("mode", "locked", "saturated", "estop", "resonance_estimate",
                 "target_amplitude", "output_amplitude", "output_frequency")
#: Fields of ``nav_msgs/Odometry`` the summary uses.
ODOM_FIELDS = ("pose.pose.position.x", "pose.pose.position.y", "pose.pose.orientation.x",
               "pose.pose.orientation.y", "pose.pose.orientation.z", "pose.pose.orientation.w",
               "twist.twist.linear.x", "twist.twist.linear.y", "twist.twist.angular.z")
#: Fields of ``geometry_msgs/WrenchStamped`` the summary uses.
WRENCH_FIELDS = ("wrench.force.x",)
#: Fields of ``diagnostic_msgs/DiagnosticArray`` the summary uses (``status``: a list of
#: mappings with ``level``, ``name``, ``message`` and ``values`` = list of ``key``/``value``).
DIAGNOSTIC_FIELDS = ("status",)

_STATUS_NUMERIC = ("resonance_estimate", "target_amplitude", "output_amplitude",
                   "output_frequency")
_STATUS_LAST = ("mode", "saturated", "estop", "resonance_estimate", "target_amplitude",
                "output_amplitude")
_FIN_RE = re.compile(r"^(.*)/fin/([A-Za-z0-9_]+)/([A-Za-z0-9_/]+)$")
_ODOM_RE = re.compile(r"^(.*)/vehicle/odom$")


def normalize_namespace(ns: str | None) -> str:
    """Return a vehicle namespace as a topic prefix: ``""`` or ``"/name"`` (no trailing ``/``).

    Examples
    --------
    >>> [normalize_namespace(n) for n in ("", "/", "auv1", "/auv1/", None)]
    ['', '', '/auv1', '/auv1', '']
    """
    s = (ns or "").strip().strip("/")
    return f"/{s}" if s else ""


def detect_namespaces(topics: Iterable[str]) -> list[str]:
    """Vehicle namespaces whose fin or odometry topics appear among ``topics``.

    Examples
    --------
    >>> detect_namespaces(["/clock", "/auv2/fin/left/state", "/auv1/vehicle/odom",
    ...                    "/fin/right/drive_status"])
    ['', '/auv1', '/auv2']
    >>> detect_namespaces(["/rosout", "/chatter"])
    []
    """
    found: set[str] = set()
    for name in topics:
        m = _FIN_RE.match(name)
        if m and m.group(3) in ("state", "drive_status", "wrench", "command", "drive"):
            found.add(m.group(1))
            continue
        m = _ODOM_RE.match(name)
        if m:
            found.add(m.group(1))
    return sorted(found)


def _plain(value: Any) -> Any:
    """Convert ROS message objects (duck-typed) and sequences of them to dicts and lists."""
    if hasattr(value, "get_fields_and_field_types"):
        return {k: _plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bytes, bytearray)) and len(value) == 1:
        return value[0]
    return value


def message_fields(msg: Any, names: Sequence[str]) -> dict[str, Any]:
    """Read dotted fields of a message object into the dict :meth:`RunSummarizer.feed` takes.

    Parameters
    ----------
    msg : object
        A ROS message object (rclpy's generated classes; only attribute access is used, no
        rclpy import) or anything with those attributes.
    names : sequence of str
        Dotted field names, e.g. :data:`ODOM_FIELDS`. Missing fields are left out.

    Returns
    -------
    dict
        ``name -> value``; nested messages and sequences of messages become dicts and lists,
        a ``byte`` field an int.

    Examples
    --------
    >>> from types import SimpleNamespace as S
    >>> m = S(pose=S(pose=S(position=S(x=1.5))), locked=True)
    >>> message_fields(m, ["pose.pose.position.x", "locked", "missing"])
    {'pose.pose.position.x': 1.5, 'locked': True}
    """
    out: dict[str, Any] = {}
    for name in names:
        obj = msg
        try:
            for part in name.split("."):
                obj = getattr(obj, part)
        except AttributeError:
            continue
        out[name] = _plain(obj)
    return out


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _key_values(values: Iterable[Any] | None) -> dict[str, str]:
    """``{key: value}`` text of a status's ``values`` (``KeyValue`` messages or mappings)."""
    out = {}
    for kv in values or []:
        if isinstance(kv, Mapping):
            out[str(kv.get("key"))] = str(kv.get("value"))
        else:
            out[str(getattr(kv, "key", ""))] = str(getattr(kv, "value", ""))
    return out


def _level(x: Any) -> int:
    if isinstance(x, (bytes, bytearray)):
        return int(x[0]) if x else 0
    try:
        return int(x)
    except (TypeError, ValueError):
        return 0


class _Columns:
    """Append-only numeric/object columns, fed by scalars or by arrays."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._rows: dict[str, list[Any]] = {n: [] for n in self.names}
        self._chunks: dict[str, list[np.ndarray]] = {n: [] for n in self.names}
        self.n = 0

    def add(self, values: Mapping[str, Any]) -> None:
        for name in self.names:
            self._rows[name].append(values.get(name, math.nan))
        self.n += 1

    def add_arrays(self, n: int, values: Mapping[str, Any]) -> None:
        self._flush()
        for name in self.names:
            v = values.get(name)
            arr = np.full(n, math.nan) if v is None else np.asarray(v)
            if arr.shape[:1] != (n,):
                arr = np.full(n, math.nan)
            self._chunks[name].append(arr)
        self.n += n

    def _flush(self) -> None:
        for name in self.names:
            rows = self._rows[name]
            if rows:
                self._chunks[name].append(_array(rows))
                self._rows[name] = []

    def get(self, name: str) -> np.ndarray:
        self._flush()
        chunks = self._chunks[name]
        if not chunks:
            return np.zeros(0)
        out = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
        self._chunks[name] = [out]
        return out


def _array(values: list[Any]) -> np.ndarray:
    if values and all(isinstance(v, (bool, np.bool_)) for v in values):
        return np.asarray(values, dtype=bool)
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out


def _floats(a: np.ndarray) -> np.ndarray:
    try:
        return np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return np.full(a.shape[0], math.nan)


class _TopicStats:
    __slots__ = ("type_name", "count", "t_min", "t_max", "base", "decode_errors")

    def __init__(self, type_name: str) -> None:
        self.type_name = type_name
        self.count = 0
        self.t_min = math.inf
        self.t_max = -math.inf
        self.base = ""
        self.decode_errors = 0


class RunSummarizer:
    """Summary of one run of the graph (one or more vehicles), fed live or from a recording.

    Parameters
    ----------
    namespaces : sequence of str
        Vehicle namespaces (``""`` = today's names; ``"auv1"`` = topics under ``/auv1``).
    sides : sequence of str, optional
        Fins always reported (in this order, even without data); fins seen in the data are
        added after them.

    Examples
    --------
    >>> s = RunSummarizer()
    >>> for k in range(201):                       # 2 s of a 2.5 Hz flap of 0.05 rad, 100 Hz
    ...     t = 0.01 * k
    ...     s.feed("/fin/left/state", int(t * 1e9), {
    ...         "flapping_angle": 0.05 * math.sin(2 * math.pi * 2.5 * t),
    ...         "drive_frequency": 2.5, "drive_amplitude": 3.0, "thrust": 1e-6})
    ...     s.feed("/fin/left/drive_status", int(t * 1e9), {"locked": t >= 0.5,
    ...         "mode": "lock", "output_frequency": 2.5, "resonance_estimate": 2.5})
    >>> fin = s.summary()["fins"]["left"]
    >>> fin["locked"], fin["locked_at_s"], fin["lock_lost_at_s"]
    (True, 0.5, None)
    >>> round(fin["flapping_amplitude_rad"], 4), fin["drive_frequency_hz"]
    (0.05, 2.5)
    >>> s.summary()["topics"]["/fin/left/state"]["rate_hz"]
    100.0
    """

    def __init__(self, namespaces: Sequence[str] = ("",),
                 sides: Sequence[str] | None = None) -> None:
        self.namespaces = [normalize_namespace(n) for n in namespaces] or [""]
        self._sides = list(sides or [])
        self._states: dict[tuple[str, str], _Columns] = {}
        self._statuses: dict[tuple[str, str], _Columns] = {}
        self._last_status: dict[tuple[str, str], dict[str, Any]] = {}
        self._wrenches: dict[tuple[str, str], _Columns] = {}
        self._odom: dict[str, _Columns] = {}
        self._diag: dict[str, dict[str, Any]] = {}
        self._diag_stamp: dict[str, int] = {}
        self._topics: dict[str, _TopicStats] = {}
        self._clock: float | None = None
        self._kinds: dict[tuple[str, str, bool], tuple[str, str, str] | None] = {}

    # -- construction from a recording -----------------------------------------------------
    @classmethod
    def from_recording(cls, rec: Any, namespaces: Sequence[str] | None = None,
                       sides: Sequence[str] | None = None) -> RunSummarizer:
        """Summarise a :class:`~ipmc_fin_ros.recording.analysis.Recording`.

        Parameters
        ----------
        rec : Recording
            From :func:`~ipmc_fin_ros.recording.analysis.load_recording`.
        namespaces : sequence of str, optional
            Vehicle namespaces; default: those found in the topic names
            (:func:`detect_namespaces`), else ``[""]``.
        sides : sequence of str, optional
            As in the constructor.

        Returns
        -------
        RunSummarizer
            Fed with every topic of the recording.
        """
        if namespaces is None:
            namespaces = detect_namespaces(td.topic for td in rec.topics.values()) or [""]
        s = cls(namespaces, sides)
        for label, td in rec.topics.items():
            t, base = td.stamp, "header.stamp"
            if t is None and td.topic == "/clock" and "clock.sec" in td.fields:
                t = td.fields["clock.sec"] + 1e-9 * td.fields["clock.nanosec"]
                base = "/clock"
            if t is None:
                t, base = rec.sim_time(td.log_time), "/clock"
            if t is None:
                t, base = td.log_time, "log time"
            s.feed_arrays(td.topic, np.asarray(t, dtype=float), td.fields,
                          type_name=td.type_name, time_base=base, label=label,
                          decode_errors=td.decode_errors)
        return s

    # -- feeding --------------------------------------------------------------------------
    def _kind(self, topic: str, type_name: str, keys: Any) -> tuple[str, str, str] | None:
        """``(kind, namespace, side)`` of a topic, None when the summary does not use it."""
        m = _FIN_RE.match(topic)
        if m and m.group(1) in self.namespaces:
            ns, side, rest = m.group(1), m.group(2), m.group(3)
            if rest == "state" and ("flapping_angle" in keys or "drive_frequency" in keys):
                return ("state", ns, side)
            if "locked" in keys:
                return ("status", ns, side)
            if rest == "wrench" and "wrench.force.x" in keys:
                return ("wrench", ns, side)
            return None
        m = _ODOM_RE.match(topic)
        if m and m.group(1) in self.namespaces and "pose.pose.position.x" in keys:
            return ("odom", m.group(1), "")
        if "status" in keys and (topic == "/diagnostics" or any(
                topic == f"{ns}/diagnostics" for ns in self.namespaces)):
            return ("diagnostics", "", "")
        return None

    def _stats(self, label: str, type_name: str) -> _TopicStats:
        st = self._topics.get(label)
        if st is None:
            st = self._topics[label] = _TopicStats(type_name)
        return st

    def feed(self, topic: str, stamp_ns: int | None, fields: Mapping[str, Any], *,
             type_name: str = "", log_time_ns: int | None = None) -> None:
        """Add one message.

        Parameters
        ----------
        topic : str
            Fully qualified topic name.
        stamp_ns : int or None
            ``header.stamp`` [ns] (None for a message without a header: then the last
            ``/clock`` fed gives its time, else ``log_time_ns``).
        fields : mapping
            Field name -> value, the messages' own names, nested fields dotted (see
            :data:`STATE_FIELDS`, :data:`STATUS_FIELDS`, :data:`ODOM_FIELDS`,
            :data:`WRENCH_FIELDS`, :data:`DIAGNOSTIC_FIELDS`; ``clock.sec`` and
            ``clock.nanosec`` for ``/clock``); :func:`message_fields` reads them from a message
            object.
        type_name : str
            ``pkg/msg/Type`` (for the topic table).
        log_time_ns : int, optional
            Receive time [ns], the time of last resort.
        """
        if topic == "/clock" and "clock.sec" in fields:
            self._clock = float(fields["clock.sec"]) + 1e-9 * float(fields.get("clock.nanosec",
                                                                               0))
            t: float | None = self._clock
            base = "/clock"
        elif stamp_ns is not None:
            t, base = stamp_ns * 1e-9, "header.stamp"
        elif self._clock is not None:
            t, base = self._clock, "/clock"
        elif log_time_ns is not None:
            t, base = log_time_ns * 1e-9, "log time"
        else:
            t, base = None, ""
        st = self._stats(topic, type_name)
        st.count += 1
        if t is not None:
            st.t_min, st.t_max = min(st.t_min, t), max(st.t_max, t)
            st.base = st.base or base
        ck = (topic, type_name, "locked" in fields)
        if ck not in self._kinds:
            self._kinds[ck] = self._kind(topic, type_name, fields)
        kind = self._kinds[ck]
        if kind is None or (t is None and kind[0] != "diagnostics"):
            return
        what, ns, side = kind
        row = dict(fields)
        row["t"] = t
        if what == "state":
            self._cols(self._states, (ns, side), ("t",) + STATE_FIELDS).add(row)
        elif what == "status":
            self._cols(self._statuses, (ns, side), ("t", "locked", "output_frequency")).add(row)
            self._last_status[(ns, side)] = dict(fields)
        elif what == "wrench":
            self._cols(self._wrenches, (ns, side), ("t",) + WRENCH_FIELDS).add(row)
        elif what == "odom":
            if ns not in self._odom:
                self._odom[ns] = _Columns(("t",) + ODOM_FIELDS)
            self._odom[ns].add(row)
        else:
            self._add_diagnostics(fields.get("status") or [], stamp_ns)

    def feed_arrays(self, topic: str, t: np.ndarray | None, columns: Mapping[str, Any], *,
                    type_name: str = "", time_base: str = "header.stamp",
                    label: str | None = None, decode_errors: int = 0) -> None:
        """Add many messages of one topic at once (in their order).

        Parameters
        ----------
        topic : str
            Fully qualified topic name.
        t : numpy.ndarray or None
            Time of each message [s] (None: unknown).
        columns : mapping
            Field name -> array with one entry per message (the names of :meth:`feed`).
        type_name : str
            ``pkg/msg/Type``.
        time_base : str
            What ``t`` is: ``header.stamp``, ``/clock`` or ``log time``.
        label : str, optional
            Key of the topic in the topic table (default ``topic``; a recording keys a topic
            recorded with several types as ``topic [type]``).
        decode_errors : int
            Messages of the topic that could not be decoded.
        """
        n = int(next(iter(columns.values())).shape[0]) if columns else (
            0 if t is None else int(np.asarray(t).size))
        st = self._stats(label or topic, type_name)
        st.count += n
        st.decode_errors += int(decode_errors)
        if t is not None and n:
            tt = np.asarray(t, dtype=float)
            st.t_min, st.t_max = min(st.t_min, float(tt.min())), max(st.t_max, float(tt.max()))
            st.base = st.base or time_base
        kind = self._kind(topic, type_name, columns)
        if kind is None or n == 0 or (t is None and kind[0] != "diagnostics"):
            return
        what, ns, side = kind
        cols = dict(columns)
        cols["t"] = t
        if what == "state":
            self._cols(self._states, (ns, side), ("t",) + STATE_FIELDS).add_arrays(n, cols)
        elif what == "status":
            self._cols(self._statuses, (ns, side),
                       ("t", "locked", "output_frequency")).add_arrays(n, cols)
            self._last_status[(ns, side)] = {
                k: np.asarray(columns[k])[-1] for k in STATUS_FIELDS if k in columns}
        elif what == "wrench":
            self._cols(self._wrenches, (ns, side), ("t",) + WRENCH_FIELDS).add_arrays(n, cols)
        elif what == "odom":
            if ns not in self._odom:
                self._odom[ns] = _Columns(("t",) + ODOM_FIELDS)
            self._odom[ns].add_arrays(n, cols)
        else:
            for statuses in columns["status"]:
                self._add_diagnostics(statuses or [])

    @staticmethod
    def _cols(store: dict[tuple[str, str], _Columns], key: tuple[str, str],
              names: Sequence[str]) -> _Columns:
        if key not in store:
            store[key] = _Columns(names)
        return store[key]

    def _add_diagnostics(self, statuses: Iterable[Any], stamp_ns: int | None = None) -> None:
        for st in statuses:
            get = st.get if isinstance(st, Mapping) else (lambda k, d=None, s=st: getattr(s, k, d))
            name = str(get("name", ""))
            level = _level(get("level", 0))
            message = str(get("message", ""))
            rec = self._diag.setdefault(name, {"worst_level": -1, "count": 0})
            if level >= rec["worst_level"]:
                rec["worst_level"], rec["worst_message"] = level, message
            # only the last status's values are reported: read them when the summary is made
            rec.update(level=level, message=message, values=get("values", None) or [],
                       count=rec["count"] + 1)
            if stamp_ns is not None:
                self._diag_stamp[name] = stamp_ns

    def diagnostic_stamps(self) -> dict[str, int]:
        """Status name -> ``header.stamp`` [ns] of its last array fed (the arrays stamped)."""
        return dict(self._diag_stamp)

    # -- results --------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """Compute the figures (see the module docstring for each definition).

        Returns
        -------
        dict
            ``topics`` (label -> ``type``, ``messages``, ``rate_hz``, ``time_base``,
            ``decode_errors``), ``vehicles`` (namespace -> ``fins`` (side -> figures) and
            ``vehicle``), ``diagnostics`` (status name -> ``level``, ``level_name``,
            ``message``, ``worst_level``, ``worst_level_name``, ``worst_message``, ``values``,
            ``count``); with a single namespace also ``fins`` and ``vehicle`` at the top level.
        """
        vehicles: dict[str, Any] = {}
        for ns in self.namespaces:
            seen = sorted({side for (n, side) in (list(self._states) + list(self._statuses)
                                                   + list(self._wrenches)) if n == ns})
            sides = self._sides + [s for s in seen if s not in self._sides]
            vehicles[ns] = {"fins": {side: self._fin(ns, side) for side in sides},
                            "vehicle": self._vehicle(self._odom.get(ns))}
            wps = self._waypoints(ns)
            if wps is not None:
                vehicles[ns]["waypoints"] = wps
        out: dict[str, Any] = {"topics": self._topic_table(), "vehicles": vehicles,
                               "diagnostics": self._diagnostics()}
        if len(self.namespaces) == 1:
            only = vehicles[self.namespaces[0]]
            out["fins"], out["vehicle"] = only["fins"], only["vehicle"]
            if "waypoints" in only:
                out["waypoints"] = only["waypoints"]
        return out

    def mission_waypoints(self, ns: str) -> list[tuple[float, float, float]] | None:
        """The waypoints ``(x, y, radius)`` [m] the guidance of vehicle ``ns`` reports, or None.

        Read from the ``waypoints`` value (``x,y,r;x,y,r;...``) of its ``guidance`` status.
        """
        d = self._diag.get(f"{ns}/guidance: guidance")
        text = _key_values((d or {}).get("values")).get("waypoints", "")
        if not text:
            return None
        try:
            pts = [tuple(float(v) for v in item.split(",")) for item in text.split(";")]
        except ValueError:
            return None
        return [p for p in pts if len(p) == 3] or None  # type: ignore[misc]

    def _waypoints(self, ns: str) -> list[dict[str, Any]] | None:
        wps = self.mission_waypoints(ns)
        odom = self._odom.get(ns)
        if wps is None:
            return None
        from ipmc_fin_ros.guidance.summary import waypoint_arrivals

        if odom is None or odom.n == 0:
            t = x = y = np.zeros(0)
        else:
            t = _floats(odom.get("t"))
            order = np.argsort(t, kind="stable")
            t = t[order]
            x = _floats(odom.get("pose.pose.position.x"))[order]
            y = _floats(odom.get("pose.pose.position.y"))[order]
        out = waypoint_arrivals(t, x, y, wps)
        return [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                 for k, v in rec.items()} for rec in out]

    def _topic_table(self) -> dict[str, Any]:
        table: dict[str, Any] = {}
        for label in sorted(self._topics):
            st = self._topics[label]
            span = st.t_max - st.t_min if st.count > 1 and math.isfinite(st.t_min) else 0.0
            table[label] = {"type": st.type_name, "messages": st.count,
                            "rate_hz": (st.count - 1) / span if span > 0 else None,
                            "time_base": st.base or None, "decode_errors": st.decode_errors}
        return table

    def _diagnostics(self) -> dict[str, Any]:
        out = {}
        for name in sorted(self._diag):
            d = dict(self._diag[name])
            d["values"] = _key_values(d.get("values"))
            d["level_name"] = DIAGNOSTIC_LEVELS.get(d["level"], str(d["level"]))
            d["worst_level_name"] = DIAGNOSTIC_LEVELS.get(d["worst_level"], str(d["worst_level"]))
            out[name] = d
        return out

    def _fin(self, ns: str, side: str) -> dict[str, Any]:  # noqa: C901
        res: dict[str, Any] = {
            "mode": None, "locked": False, "saturated": None, "estop": None,
            "resonance_hz": None, "locked_at_s": None, "lock_lost_at_s": None,
            "first_locked_at_s": None, "locked_frequency_hz": None,
            "target_amplitude_rad": None, "drive_frequency_hz": None, "drive_amplitude_v": None,
            "flapping_amplitude_rad": None, "tip_amplitude_m": None, "mean_thrust_n": None,
            "mean_thrust_whole_run_n": None, "mean_hydrodynamic_power_w": None,
            "mean_electrical_power_w": None, "mean_wrench_force_x_n": None, "samples": 0,
            "duration_s": None, "analysis_window_s": None,
        }
        last = self._last_status.get((ns, side))
        if last:
            mode = last.get("mode")
            res["mode"] = None if mode is None else str(mode)
            for key in ("saturated", "estop"):
                if key in last:
                    res[key] = bool(last[key])
            res["resonance_hz"] = _finite(last.get("resonance_estimate"))
            res["target_amplitude_rad"] = _finite(last.get("target_amplitude"))
        run: tuple[float, float] | None = None
        status = self._statuses.get((ns, side))
        if status is not None and status.n:
            ts = _floats(status.get("t"))
            order = np.argsort(ts, kind="stable")
            ts = ts[order]
            flags = np.asarray(status.get("locked"), dtype=bool)[order]
            fout = _floats(status.get("output_frequency"))[order]
            res["locked"] = bool(flags[-1])
            idx = np.flatnonzero(flags)
            if idx.size:
                end = int(idx[-1]) + 1
                before = np.flatnonzero(~flags[:end])
                start = int(before[-1]) + 1 if before.size else 0
                res["first_locked_at_s"] = float(ts[idx[0]])
                res["locked_at_s"] = float(ts[start])
                res["lock_lost_at_s"] = None if end == flags.size else float(ts[end])
                run = (float(ts[start]), float(ts[end - 1]))
                fr = fout[start:end]
                fr = fr[np.isfinite(fr)]
                res["locked_frequency_hz"] = float(np.median(fr)) if fr.size else None
        state = self._states.get((ns, side))
        window: tuple[float, float] | None = None
        if state is not None and state.n:
            t = _floats(state.get("t"))
            order = np.argsort(t, kind="stable")
            t = t[order]
            col = {k: _floats(state.get(k))[order] for k in STATE_FIELDS}
            t0, t1 = float(t[0]), float(t[-1])
            w0 = t1 - max(2.0, 0.25 * (t1 - t0))
            fr_all = col["drive_frequency"]
            if res["locked"] and run is not None and run[0] > w0:
                f_lock = res["locked_frequency_hz"] or _median(fr_all[t >= run[0]])
                if f_lock and t1 - run[0] >= 2.0 / f_lock:
                    w0 = run[0]
            w0 = max(w0, t0)
            f_win = _median(fr_all[(t >= w0) & (t <= t1)])
            window = _whole_cycles((w0, t1), t0, f_win)
            sel = (t >= window[0] - 1e-12) & (t <= window[1])
            if np.count_nonzero(sel) < 4:
                sel = np.ones_like(t, dtype=bool)
            res["samples"] = int(t.size)
            res["duration_s"] = t1 - t0
            res["analysis_window_s"] = [float(window[0]), float(window[1])]
            res["drive_frequency_hz"] = _median(fr_all[sel])
            res["drive_amplitude_v"] = _median(col["drive_amplitude"][sel])
            res["flapping_amplitude_rad"] = _half_range(col["flapping_angle"][sel])
            res["tip_amplitude_m"] = _half_range(col["tip_deflection"][sel])
            res["mean_thrust_n"] = _mean(col["thrust"][sel])
            res["mean_thrust_whole_run_n"] = _mean(col["thrust"])
            res["mean_hydrodynamic_power_w"] = _mean(col["hydrodynamic_power"][sel])
            cur, vol = col["drive_current"][sel], col["drive_voltage"][sel]
            ok = np.isfinite(cur) & np.isfinite(vol)
            res["mean_electrical_power_w"] = (
                _finite(np.mean(vol[ok] * cur[ok])) if np.count_nonzero(ok) >= 4 else None)
            if res["locked_frequency_hz"] is None and run is not None:
                res["locked_frequency_hz"] = _median(fr_all[(t >= run[0]) & (t <= run[1])])
        wrench = self._wrenches.get((ns, side))
        if wrench is not None and wrench.n:
            tw = _floats(wrench.get("t"))
            fx = _floats(wrench.get("wrench.force.x"))
            if window is not None:
                selw = (tw >= window[0] - 1e-12) & (tw <= window[1])
            else:
                selw = tw >= tw.min() + 0.75 * (tw.max() - tw.min())
            if not np.any(selw):
                selw = np.ones_like(tw, dtype=bool)
            res["mean_wrench_force_x_n"] = _mean(fx[selw])
            if res["mean_thrust_n"] is None:
                res["mean_thrust_n"] = res["mean_wrench_force_x_n"]
        return res

    @staticmethod
    def _vehicle(odom: _Columns | None) -> dict[str, Any]:
        keys = ("samples", "duration_s", "distance_m", "displacement_m", "final_x_m",
                "final_y_m", "initial_yaw_rad", "final_yaw_rad", "yaw_change_rad",
                "final_speed_m_s", "final_surge_speed_m_s", "mean_speed_m_s", "max_speed_m_s",
                "mean_yaw_rate_rad_s", "final_yaw_rate_rad_s")
        out: dict[str, Any] = dict.fromkeys(keys)
        out["samples"] = 0
        if odom is None or odom.n == 0:
            return out
        t = _floats(odom.get("t"))
        order = np.argsort(t, kind="stable")
        c = {k: _floats(odom.get(k))[order] for k in ODOM_FIELDS}
        t = t[order]
        px, py = c["pose.pose.position.x"], c["pose.pose.position.y"]
        qx, qy, qz, qw = (c[f"pose.pose.orientation.{a}"] for a in "xyzw")
        yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        u, v, r = (c["twist.twist.linear.x"], c["twist.twist.linear.y"],
                   c["twist.twist.angular.z"])
        speed = np.hypot(u, v)
        from ipmc_fin_ros.guidance.summary import final_yaw_rate_rad_s

        dist = float(np.sum(np.hypot(np.diff(px), np.diff(py)))) if px.size > 1 else 0.0
        dur = float(t[-1] - t[0])
        tail = t >= t[-1] - max(2.0, 0.25 * dur)
        out.update(
            samples=int(t.size), duration_s=dur, distance_m=_finite(dist),
            displacement_m=_finite(math.hypot(px[-1] - px[0], py[-1] - py[0])),
            final_x_m=_finite(px[-1]), final_y_m=_finite(py[-1]),
            initial_yaw_rad=_finite(yaw[0]), final_yaw_rad=_finite(yaw[-1]),
            yaw_change_rad=_finite(np.sum(np.diff(np.unwrap(yaw)))) if yaw.size > 1 else 0.0,
            final_speed_m_s=_finite(speed[-1]), final_surge_speed_m_s=_finite(u[-1]),
            mean_speed_m_s=_finite(dist / dur) if dur > 0 else None,
            max_speed_m_s=_finite(np.nanmax(speed)) if np.any(np.isfinite(speed)) else None,
            mean_yaw_rate_rad_s=_mean(r[tail]),
            final_yaw_rate_rad_s=_finite(final_yaw_rate_rad_s(t, yaw)),
        )
        return out


def _median(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


def _mean(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else None


def _half_range(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(0.5 * (np.max(x) - np.min(x))) if x.size >= 4 else None


def _whole_cycles(
    window: tuple[float, float], t_first: float, f_hz: float | None
) -> tuple[float, float]:
    """Shrink/extend an analysis window to a whole number (>= 2 if possible) of drive periods.

    Parameters
    ----------
    window : tuple of float
        (start, end) [s].
    t_first : float
        Earliest time available [s].
    f_hz : float or None
        Drive frequency [Hz]; the window is returned unchanged when unknown or not positive.

    Returns
    -------
    tuple of float
        (start, end) [s], same end.
    """
    if f_hz is None or f_hz <= 0:
        return window
    period = 1.0 / f_hz
    start, end = window
    length = end - start
    if length < 2 * period:
        length = min(2 * period, end - t_first)
    if length >= period:
        length = math.floor(length / period + 1e-9) * period
    return end - length, end
