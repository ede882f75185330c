"""Analysis of recordings without a running graph (no rclpy).

Numpy arrays per topic/field, fin and vehicle summary, PNG plots and CSV files.

Any rosbag2-style MCAP file loads (:func:`load_recording`), with messages decoded from the
definitions embedded in the file. The fin/vehicle summary (:func:`summarize`) uses the package's
topics when they are present:

* ``/fin/<side>/state`` (``ipmc_fin_msgs/FinState``): drive voltage/frequency, tip deflection,
  flapping angle, thrust, drive current;
* any ``/fin/<side>/...`` topic with a ``locked`` field (the drive controller's status, e.g.
  ``ipmc_fin_msgs/DriveStatus``): lock time and frequency;
* ``/fin/<side>/wrench`` (``geometry_msgs/WrenchStamped``): thrust when no state is recorded;
* ``/vehicle/odom`` (``nav_msgs/Odometry``, ENU): speed, heading, distance;
* ``/diagnostics``: counts of WARN/ERROR/STALE statuses.

Unknown topics and fields are loaded generically and otherwise ignored.
"""

from __future__ import annotations

import csv
import gc
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .cdr import CdrError, TypeDecoder, decode_many
from .reader import McapBag, ReadReport

# diagnostic_msgs/DiagnosticStatus levels
DIAGNOSTIC_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}

_FIN_RE = re.compile(r"^/fin/([A-Za-z0-9_]+)/([A-Za-z0-9_/]+)$")


@dataclass
class TopicData:
    """All messages of one topic as arrays.

    Attributes
    ----------
    topic, type_name : str
        Topic and ``pkg/msg/Type``.
    log_time : numpy.ndarray
        Receive times [s since epoch].
    publish_time : numpy.ndarray
        Publish times [s since epoch].
    fields : dict of str to numpy.ndarray
        Column per flattened field (``pose.pose.position.x``); fixed-size arrays are 2-D,
        variable-size data are object arrays.
    decode_errors : int
        Messages that did not decode with the embedded definition.
    """

    topic: str
    type_name: str
    log_time: np.ndarray
    publish_time: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    decode_errors: int = 0

    def __len__(self) -> int:
        """Return the number of messages."""
        return int(self.log_time.size)

    def __getitem__(self, name: str) -> np.ndarray:
        """Return the item of that name."""
        return self.fields[name]

    def __contains__(self, name: object) -> bool:
        """Return whether the name is present."""
        return name in self.fields

    @property
    def stamp(self) -> np.ndarray | None:
        """``header.stamp`` [s] when the type has a header with non-zero stamps, else None."""
        if "header.stamp.sec" not in self.fields:
            return None
        t = self.fields["header.stamp.sec"] + 1e-9 * self.fields["header.stamp.nanosec"]
        if t.size == 0 or not np.any(t != 0):
            return None
        return np.asarray(t, dtype=float)

    @property
    def t(self) -> np.ndarray:
        """Time axis [s]: ``header.stamp`` if available, else receive time."""
        s = self.stamp
        return s if s is not None else self.log_time


@dataclass
class Recording:
    """A loaded recording: per-topic arrays and the reader's recovery report."""

    path: Path
    topics: dict[str, TopicData]
    report: ReadReport
    types: dict[str, str]

    def __getitem__(self, topic: str) -> TopicData:
        """Return the item of that name."""
        return self.topics[topic]

    def __contains__(self, topic: object) -> bool:
        """Return whether the name is present."""
        return topic in self.topics

    def sim_time(self, log_time: np.ndarray) -> np.ndarray | None:
        """Simulated time [s] at the given receive times [s], from the recorded ``/clock``.

        Interpolates between the receive times of the ``/clock`` messages and the times they
        carry (held at the ends). ``None`` without at least two ``/clock`` messages. This puts
        topics without a header stamp (``/tf``, ``/rosout``...) on the graph's clock, which in a
        lockstep run runs many times faster than the recorder's wall clock.
        """
        clock = self.topics.get("/clock")
        if clock is None or len(clock) < 2 or "clock.sec" not in clock.fields:
            return None
        t_sim = clock.fields["clock.sec"] + 1e-9 * clock.fields["clock.nanosec"]
        order = np.argsort(clock.log_time, kind="stable")
        t_log, t_sim = clock.log_time[order], np.maximum.accumulate(t_sim[order])
        return np.asarray(np.interp(log_time, t_log, t_sim), dtype=float)


def _column(values: list[Any]) -> np.ndarray:
    if not values:
        return np.zeros(0)
    first = values[0]
    if isinstance(first, bool):
        return np.asarray(values, dtype=bool)
    if isinstance(first, (int, float)):
        try:
            return np.asarray(values)
        except (ValueError, OverflowError):
            return np.asarray(values, dtype=object)
    if isinstance(first, str):
        return np.asarray(values, dtype=object)
    if isinstance(first, tuple) and all(isinstance(x, (int, float)) for x in first):
        n = len(first)
        if all(len(v) == n for v in values):
            return np.asarray(values, dtype=float if n and isinstance(first[0], float) else None)
    out = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        out[i] = v
    return out


def load_recording(path: str | Path, topics: list[str] | None = None) -> Recording:
    """Load a recording into numpy arrays per topic and field.

    Parameters
    ----------
    path : str or pathlib.Path
        ``.mcap`` file or rosbag2 bag directory; truncated files load what is complete.
    topics : list of str, optional
        Only these topics.

    Returns
    -------
    Recording
        Arrays and the recovery report (``recording.report``).
    """
    # the load allocates millions of small objects and no reference cycles: without this, the
    # cyclic collector rescans them over and over (the load time grows faster than linearly)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _load(path, topics)
    finally:
        if gc_was_enabled:
            gc.enable()


def _load(path: str | Path, topics: list[str] | None) -> Recording:
    bag = McapBag(path, scan=False)
    datas: dict[int, list[bytes]] = {}
    times: dict[int, list[tuple[int, int]]] = {}
    for msg in bag.messages(topics, update_report=True):
        cid = msg.channel.id
        if cid not in datas:
            datas[cid] = []
            times[cid] = []
        datas[cid].append(msg.data)
        times[cid].append((msg.log_time, msg.publish_time))
    out: dict[str, TopicData] = {}
    for cid in datas:
        ch = bag.channels[cid]
        dec: TypeDecoder | None = None
        if ch.message_encoding == "cdr" and ch.schema_encoding == "ros2msg":
            try:
                dec = TypeDecoder(ch.schema_name, ch.schema_text)
            except (CdrError, ValueError, SyntaxError):
                dec = None
        tt = np.asarray(times[cid], dtype=np.int64).reshape(-1, 2)
        if dec is None:
            out[ch.topic] = TopicData(ch.topic, ch.schema_name, tt[:0, 0] * 1e-9,
                                      tt[:0, 1] * 1e-9, decode_errors=len(datas[cid]))
            continue
        errors = 0
        try:
            cols = decode_many(dec, datas[cid])
        except CdrError:
            rows, keep = [], []
            for i, d in enumerate(datas[cid]):
                try:
                    rows.append(dec.decode(d))
                    keep.append(i)
                except CdrError:
                    errors += 1
            tt = tt[keep]
            cols = {c: list(v) for c, v in zip(dec.columns, zip(*rows))} if rows else {
                c: [] for c in dec.columns}
        td = TopicData(ch.topic, ch.schema_name, tt[:, 0] * 1e-9, tt[:, 1] * 1e-9,
                       decode_errors=errors)
        for name in dec.columns:
            col = cols[name]
            td.fields[name] = col if isinstance(col, np.ndarray) else _column(list(col))
        out[ch.topic] = td
    types = {c.topic: c.schema_name for c in bag.channels.values()}
    return Recording(bag.path, out, bag.report, types)


# ------------------------------------------------------------------------------------------
# Summary
# ------------------------------------------------------------------------------------------


def _f(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _last_true_run(flags: np.ndarray) -> tuple[int, int] | None:
    """Return (start, end) indices of the last run of True values (end exclusive)."""
    idx = np.flatnonzero(flags)
    if idx.size == 0:
        return None
    end = int(idx[-1]) + 1
    false_before = np.flatnonzero(~flags[:end])
    start = int(false_before[-1]) + 1 if false_before.size else 0
    return start, end


def _amplitude(x: np.ndarray) -> float | None:
    """Zero-to-peak amplitude of a sinusoid from its RMS about the mean (sqrt(2) * std)."""
    x = x[np.isfinite(x)]
    if x.size < 4:
        return None
    return float(math.sqrt(2.0) * np.std(x))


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


def _fin_summary(rec: Recording, side: str) -> dict[str, Any]:  # noqa: C901
    res: dict[str, Any] = {"side": side}
    state = rec.topics.get(f"/fin/{side}/state")
    status = None
    for name, td in sorted(rec.topics.items()):
        m = _FIN_RE.match(name)
        if m and m.group(1) == side and "locked" in td.fields and len(td):
            status = td
            break
    # lock: from the controller status, else from a `locked` field in the state
    lock_src = status if status is not None else (
        state if state is not None and "locked" in state.fields else None
    )
    window: tuple[float, float] | None = None
    res["locked"] = False
    res["lock_time_s"] = None
    res["locked_frequency_hz"] = None
    if lock_src is not None and len(lock_src):
        flags = np.asarray(lock_src["locked"], dtype=bool)
        run = _last_true_run(flags)
        t = lock_src.t
        if run is not None:
            res["locked"] = bool(flags[-1])
            res["lock_time_s"] = float(t[run[0]])
            window = (float(t[run[0]]), float(t[run[1] - 1]))
            for fname in ("output_frequency", "drive_frequency", "frequency"):
                if fname in lock_src.fields:
                    fr = np.asarray(lock_src[fname][run[0]:run[1]], dtype=float)
                    res["locked_frequency_hz"] = _f(np.median(fr))
                    break
        if "resonance_estimate" in lock_src.fields and len(lock_src):
            res["resonance_estimate_hz"] = _f(lock_src["resonance_estimate"][-1])
    if state is not None and len(state):
        t = state.t
        if window is None:
            # steady window: last quarter of the run
            window = (float(t[0] + 0.75 * (t[-1] - t[0])), float(t[-1]))
        if "drive_frequency" in state.fields:
            in_win = (t >= window[0]) & (t <= window[1])
            fr_win = np.asarray(state["drive_frequency"], dtype=float)[in_win]
            f_drive = _f(np.median(fr_win)) if fr_win.size else None
            window = _whole_cycles(window, float(t[0]), f_drive)
        sel = (t >= window[0]) & (t <= window[1])
        if np.count_nonzero(sel) < 4:
            sel = np.ones_like(t, dtype=bool)
        res["samples"] = len(state)
        res["duration_s"] = float(t[-1] - t[0])
        res["analysis_window_s"] = [window[0], window[1]]
        if "drive_frequency" in state.fields:
            fr = np.asarray(state["drive_frequency"], dtype=float)
            res["drive_frequency_hz"] = _f(np.median(fr[sel]))
            if res["locked_frequency_hz"] is None and res["lock_time_s"] is not None:
                res["locked_frequency_hz"] = res["drive_frequency_hz"]
        if "drive_amplitude" in state.fields:
            res["drive_amplitude_v"] = _f(np.median(np.asarray(state["drive_amplitude"])[sel]))
        if "flapping_angle" in state.fields:
            a = _amplitude(np.asarray(state["flapping_angle"], dtype=float)[sel])
            res["flapping_amplitude_rad"] = a
            res["flapping_amplitude_deg"] = None if a is None else math.degrees(a)
        if "tip_deflection" in state.fields:
            res["tip_amplitude_m"] = _amplitude(np.asarray(state["tip_deflection"], float)[sel])
        if "thrust" in state.fields:
            th = np.asarray(state["thrust"], dtype=float)
            res["mean_thrust_n"] = _f(np.nanmean(th[sel]))
            res["mean_thrust_whole_run_n"] = _f(np.nanmean(th))
        if "hydrodynamic_power" in state.fields:
            res["mean_hydrodynamic_power_w"] = _f(
                np.nanmean(np.asarray(state["hydrodynamic_power"], float)[sel]))
        if "drive_current" in state.fields and "drive_voltage" in state.fields:
            cur = np.asarray(state["drive_current"], dtype=float)[sel]
            vol = np.asarray(state["drive_voltage"], dtype=float)[sel]
            ok = np.isfinite(cur) & np.isfinite(vol)
            res["mean_electrical_power_w"] = (
                _f(np.mean(vol[ok] * cur[ok])) if np.count_nonzero(ok) >= 4 else None
            )
    wrench = rec.topics.get(f"/fin/{side}/wrench")
    if wrench is not None and len(wrench) and "wrench.force.x" in wrench.fields:
        fx = np.asarray(wrench["wrench.force.x"], dtype=float)
        t = wrench.t
        if window is not None:
            sel = (t >= window[0]) & (t <= window[1])
            if np.count_nonzero(sel) == 0:
                sel = np.ones_like(t, dtype=bool)
        else:
            sel = t >= t[0] + 0.75 * (t[-1] - t[0])
        res["mean_wrench_force_x_n"] = _f(np.mean(fx[sel]))
        if "mean_thrust_n" not in res:
            res["mean_thrust_n"] = res["mean_wrench_force_x_n"]
    return res


def yaw_from_quaternion(x: np.ndarray, y: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Yaw [rad] (rotation about +z) of unit quaternions, vectorised."""
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _vehicle_summary(odom: TopicData) -> dict[str, Any]:
    t = odom.t
    px = np.asarray(odom["pose.pose.position.x"], float)
    py = np.asarray(odom["pose.pose.position.y"], float)
    vx = np.asarray(odom["twist.twist.linear.x"], float)
    vy = np.asarray(odom["twist.twist.linear.y"], float)
    yaw = yaw_from_quaternion(*(np.asarray(odom[f"pose.pose.orientation.{c}"], float)
                                for c in "xyzw"))
    speed = np.hypot(vx, vy)
    dist = float(np.sum(np.hypot(np.diff(px), np.diff(py)))) if px.size > 1 else 0.0
    dur = float(t[-1] - t[0]) if t.size else 0.0
    return {
        "samples": int(t.size),
        "duration_s": dur,
        "distance_m": dist,
        "displacement_m": float(math.hypot(px[-1] - px[0], py[-1] - py[0])) if px.size else 0.0,
        "final_position_m": [float(px[-1]), float(py[-1])] if px.size else None,
        "mean_speed_m_s": float(dist / dur) if dur > 0 else None,
        "final_speed_m_s": float(speed[-1]) if speed.size else None,
        "max_speed_m_s": float(np.max(speed)) if speed.size else None,
        "initial_heading_deg": float(math.degrees(yaw[0])) if yaw.size else None,
        "final_heading_deg": float(math.degrees(yaw[-1])) if yaw.size else None,
        "heading_change_deg": float(math.degrees(np.sum(np.diff(np.unwrap(yaw)))))
        if yaw.size > 1 else 0.0,
    }


def fin_sides(rec: Recording) -> list[str]:
    """Sides ``<side>`` that have ``/fin/<side>/...`` topics in the recording."""
    sides: set[str] = set()
    for name in rec.topics:
        m = _FIN_RE.match(name)
        if m:
            sides.add(m.group(1))
    return sorted(sides)


def summarize(rec: Recording) -> dict[str, Any]:
    """Summarise a recording.

    Parameters
    ----------
    rec : Recording
        From :func:`load_recording`.

    Returns
    -------
    dict
        ``file`` (recovery report), ``topics`` (type, count, rate [Hz] and the time it is
        measured in: ``header.stamp``, ``/clock`` or ``log time``), ``fins`` (per side:
        ``locked_frequency_hz``, ``lock_time_s``, ``flapping_amplitude_rad``/``_deg``,
        ``mean_thrust_n``, ``mean_electrical_power_w``, ...), ``vehicle`` (``distance_m``,
        speeds [m/s], headings [deg]) and ``diagnostics`` (status counts per level).
    """
    rep = rec.report
    topics: dict[str, Any] = {}
    for name, td in sorted(rec.topics.items()):
        # time base of the rate: the header stamp, else the recorded /clock (simulated time),
        # else the receive time
        t, base = td.stamp, "header.stamp"
        if t is None and name == "/clock" and "clock.sec" in td.fields:
            t, base = td.fields["clock.sec"] + 1e-9 * td.fields["clock.nanosec"], "/clock"
        if t is None:
            t, base = rec.sim_time(td.log_time), "/clock"
        if t is None:
            t, base = td.log_time, "log time"
        dur = float(np.max(t) - np.min(t)) if len(td) > 1 else 0.0
        topics[name] = {
            "type": td.type_name,
            "messages": len(td),
            "rate_hz": (len(td) - 1) / dur if dur > 0 else None,
            "time_base": base,
            "decode_errors": td.decode_errors,
        }
    out: dict[str, Any] = {
        "file": {
            "path": str(rec.path),
            "complete": rep.complete,
            "messages": rep.messages,
            "bytes": rep.file_size,
            "bytes_unreadable": rep.bytes_unreadable,
            "problems": list(rep.problems),
        },
        "topics": topics,
        "fins": {side: _fin_summary(rec, side) for side in fin_sides(rec)},
    }
    odom = rec.topics.get("/vehicle/odom")
    if odom is not None and len(odom) and "pose.pose.position.x" in odom.fields:
        out["vehicle"] = _vehicle_summary(odom)
    diag = rec.topics.get("/diagnostics")
    if diag is not None and len(diag) and "status" in diag.fields:
        names = DIAGNOSTIC_LEVELS
        counts: dict[str, int] = {}
        worst: dict[str, str] = {}
        for statuses in diag["status"]:
            for st in statuses:
                lvl = names.get(int(st.get("level", 0)), str(st.get("level")))
                counts[lvl] = counts.get(lvl, 0) + 1
                if lvl in ("WARN", "ERROR", "STALE"):
                    worst[str(st.get("name"))] = lvl
        out["diagnostics"] = {"status_counts": counts, "non_ok": worst}
    return out


# ------------------------------------------------------------------------------------------
# Output: CSV and plots
# ------------------------------------------------------------------------------------------


def _scalar_columns(td: TopicData) -> list[str]:
    return [k for k, v in td.fields.items() if v.ndim == 1 and v.dtype != object]


def write_csv(rec: Recording, summary: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write ``summary.csv`` and one CSV of scalar fields per topic.

    Parameters
    ----------
    rec : Recording
        Loaded recording.
    summary : dict
        From :func:`summarize`.
    out_dir : str or pathlib.Path
        Created if missing.

    Returns
    -------
    list of pathlib.Path
        Files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    p = out / "summary.csv"
    with p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["group", "item", "quantity", "value"])
        for side, fin in summary.get("fins", {}).items():
            for k, v in fin.items():
                if not isinstance(v, list):
                    w.writerow(["fin", side, k, v])
        for k, v in summary.get("vehicle", {}).items():
            w.writerow(["vehicle", "", k, v])
        for name, info in summary.get("topics", {}).items():
            w.writerow(["topic", name, "messages", info["messages"]])
    written.append(p)
    for name, td in sorted(rec.topics.items()):
        cols = _scalar_columns(td)
        if not len(td):
            continue
        fname = name.strip("/").replace("/", "__") or "root"
        p = out / f"{fname}.csv"
        data = [td.t - (td.t[0] if td.stamp is None else 0.0), td.log_time] + [
            np.asarray(td[c]) for c in cols]
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "log_time"] + cols)
            for row in zip(*data):
                w.writerow([repr(float(x)) if isinstance(x, (float, np.floating)) else x
                            for x in row])
        written.append(p)
    return written


def write_plots(rec: Recording, summary: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write PNG plots: fin time series, tip-deflection/thrust cycle, vehicle track and speed.

    Parameters
    ----------
    rec : Recording
        Loaded recording.
    summary : dict
        From :func:`summarize`.
    out_dir : str or pathlib.Path
        Created if missing.

    Returns
    -------
    list of pathlib.Path
        Files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    sides = [s for s in summary.get("fins", {}) if f"/fin/{s}/state" in rec.topics]
    if sides:
        quantities = [("drive_frequency", "drive frequency [Hz]", 1.0),
                      ("drive_voltage", "drive voltage [V]", 1.0),
                      ("flapping_angle", "flapping angle [deg]", 180.0 / math.pi),
                      ("thrust", "thrust [mN]", 1e3)]
        fig, axes = plt.subplots(len(quantities), 1, figsize=(9, 9), sharex=True)
        for k, side in enumerate(sides):
            st = rec.topics[f"/fin/{side}/state"]
            color = f"C{k % 10}"
            for ax, (fname, label, scale) in zip(axes, quantities):
                if fname in st.fields:
                    ax.plot(st.t, np.asarray(st[fname], float) * scale, lw=0.7, label=side,
                            color=color)
                ax.set_ylabel(label)
            for name, td in sorted(rec.topics.items()):
                m = _FIN_RE.match(name)
                if (m and m.group(1) == side and "output_frequency" in td.fields and len(td)
                        and td is not st):
                    axes[0].plot(td.t, np.asarray(td["output_frequency"], float), ls=":",
                                 lw=1.2, color="k" if k == 0 else "0.5",
                                 label=f"{side} controller output")
                    break
            lock = summary["fins"][side].get("lock_time_s")
            if lock is not None:
                for ax in axes:
                    ax.axvline(lock, ls="--", lw=0.8, color="k")
        axes[0].legend(loc="best")
        axes[-1].set_xlabel("time [s]")
        fig.suptitle("Fin time series")
        fig.tight_layout()
        p = out / "fins_timeseries.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
        fig, ax = plt.subplots(figsize=(6, 5))
        for side in sides:
            st = rec.topics[f"/fin/{side}/state"]
            if "tip_deflection" not in st.fields or "thrust" not in st.fields:
                continue
            t = st.t
            f = summary["fins"][side].get("drive_frequency_hz") or 0.0
            sel = t >= t[-1] - (3.0 / f if f > 0 else 0.1 * (t[-1] - t[0]))
            ax.plot(np.asarray(st["tip_deflection"], float)[sel] * 1e3,
                    np.asarray(st["thrust"], float)[sel] * 1e3, lw=0.8, label=side)
        ax.set_xlabel("tip deflection [mm]")
        ax.set_ylabel("thrust [mN]")
        ax.set_title("Tip deflection / thrust over the last 3 drive cycles")
        ax.legend(loc="best")
        fig.tight_layout()
        p = out / "fins_cycle.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    odom = rec.topics.get("/vehicle/odom")
    if odom is not None and len(odom) > 1 and "vehicle" in summary:
        t = odom.t
        yaw = yaw_from_quaternion(*(np.asarray(odom[f"pose.pose.orientation.{c}"], float)
                                    for c in "xyzw"))
        speed = np.hypot(np.asarray(odom["twist.twist.linear.x"], float),
                         np.asarray(odom["twist.twist.linear.y"], float))
        fig, axes = plt.subplots(3, 1, figsize=(8, 9))
        axes[0].plot(odom["pose.pose.position.x"], odom["pose.pose.position.y"])
        axes[0].set_xlabel("x (east) [m]")
        axes[0].set_ylabel("y (north) [m]")
        axes[0].set_aspect("equal", adjustable="datalim")
        axes[1].plot(t, speed * 1e3)
        axes[1].set_ylabel("speed [mm/s]")
        axes[2].plot(t, np.degrees(np.unwrap(yaw)))
        axes[2].set_ylabel("heading (ENU yaw) [deg]")
        axes[2].set_xlabel("time [s]")
        fig.tight_layout()
        p = out / "vehicle.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written
