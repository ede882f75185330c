"""``fin_sim``: run the whole fin-vehicle graph and summarise it.

::

    fin_sim [--design NAME] [--duration S] [--real-time-factor X] [--record PATH.mcap]
            [--params FILE] [--mission MISSION] [--current EAST,NORTH[,STD]] [--amplitude RAD]
            [--frequency HZ] [--step S] [--event T:NODE:PARAM=VALUE]
            [--namespace NS | --vehicles NAME[:DESIGN],...] [--in-process | --composed]
            [--sweep PARAM=V1,V2,... [--workers N] [--sweep-out DIR]] [--json] [--quiet]

MISSION: ``cruise`` (default), ``turn_left``, ``turn_right`` (open loop), ``heading:DEG[,SPEED]``,
``waypoints:FILE``, ``hold:X,Y``, a mission file or a ``config/missions`` name, ``goal`` (wait for
``goal_pose`` or ``guidance/setpoint``), ``none`` (no guidance node); docs/guidance.md.

By default every node runs as its own process on the current ``ROS_DOMAIN_ID`` (``fin_plant``
and ``fin_drive`` for each fin, ``vehicle_dynamics``, ``guidance`` for the mission, ``sim_clock``
and, with ``--record``, ``fin_recorder``); ``fin_sim`` waits until every node is discovered,
runs the mission until ``--duration`` simulated seconds have passed or Ctrl-C, stops every
process cleanly and prints a summary: the resonance each drive found (beside the physics core's
prediction), the mean thrust, the final speed and the real-time factor.

``--real-time-factor 1`` (default) runs in real time; ``0`` runs in lockstep as fast as possible,
deterministically. ``--in-process`` steps the same cores in this process without DDS (lockstep;
the same trajectory digest as ``--real-time-factor 0``), ``--composed`` runs each vehicle's nodes
in one process (inputs delivered inside it, every message still on DDS; the same digest, faster
than separate processes in lockstep). ``--sweep`` runs one mission per combination of values
(in-process, on a process pool of ``--workers``) and writes a table and a plot.
``--amplitude`` defaults to the flapping amplitude the physics core predicts at resonance at the
drive's voltage limit, less 2 %.

Exit codes: 0 done; 1 the run failed (a node died, a recording failed, an event was refused);
2 a usage or configuration error (one line, nothing started); 3 another graph is running on
this ROS domain (one line naming it, nothing started): another ``fin_sim`` on this host (seen
at once), or a ``/clock`` publisher or a node of this graph's names on the domain (seen within
about 2 s of discovery).

The nodes' logs go to ``--log-dir``, or to a temporary directory that is removed after a
successful run and kept (its path in the summary) when the run failed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ipmc_fin_ros.errors import ConfigError

SIDES = ("left", "right")
#: lockstep: how long [s] the end waits for the nodes' diagnostics still in flight
DRAIN_TIMEOUT = 5.0

#: Exit codes.
EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_CLASH = 0, 1, 2, 3


class GraphClashError(RuntimeError):
    """Another graph is running on this ROS domain."""


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    ap = argparse.ArgumentParser(prog="fin_sim", description=__doc__.split("::")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--design", default="baseline",
                    help="fin design name or YAML path (default: baseline)")
    ap.add_argument("--duration", type=float, default=60.0,
                    help="simulated seconds to run (default 60; 0 = until Ctrl-C)")
    ap.add_argument("--real-time-factor", type=float, default=None, dest="rtf",
                    help="simulated seconds per wall second; 0 = lockstep, as fast as possible "
                         "(default 1; 0 with --in-process)")
    ap.add_argument("--record", metavar="PATH.mcap", help="record every topic to MCAP")
    ap.add_argument("--params", action="append", default=[], metavar="FILE",
                    help="ROS 2 parameter file(s) applied over config/fin_sim.yaml")
    ap.add_argument("--mission", default="cruise", metavar="MISSION",
                    help="cruise (default), turn_left, turn_right (open loop); heading:DEG[,SPEED] "
                         "(ENU degrees, counter-clockwise from east; m/s); waypoints:FILE (YAML "
                         "points in odom); hold:X,Y; a mission file or a config/missions name "
                         "(triangle, two_points, heading_step, station); goal (wait for "
                         "goal_pose or guidance/setpoint); none (no guidance node: command the "
                         "fins yourself)")
    ap.add_argument("--current", default="", metavar="EAST,NORTH[,STD]",
                    help="water current over odom [m/s] (STD: a seeded random walk's standard "
                         "deviation; its time constant and seed from the vehicle file); default: "
                         "the vehicle file's (still water). Use --current=-0.002,0 for a "
                         "negative first number")
    ap.add_argument("--amplitude", type=float, default=None,
                    help="target flapping amplitude [rad] (default: the largest the voltage "
                         "limit allows at resonance)")
    ap.add_argument("--frequency", type=float, default=0.0,
                    help="drive frequency [Hz]; 0 = find and track resonance (default)")
    ap.add_argument("--objective", default="",
                    choices=("", "amplitude", "max_thrust", "thrust_per_watt"),
                    help="what the drives pursue (sent with the mission's commands): amplitude "
                         "(default), max_thrust, thrust_per_watt")
    ap.add_argument("--step", type=float, default=None,
                    help="clock tick, the nodes' exchange period [s] (default from the "
                         "parameter files, 0.1); FinState samples stay at the plant's "
                         "state_period (0.01 s)")
    ap.add_argument("--event", action="append", default=[], metavar="T:NODE:PARAM=VALUE",
                    help="set a node parameter at simulated time T, e.g. "
                         "30:/fin/left/fin_plant:youngs_modulus=2.4e8 (repeatable)")
    grp = ap.add_mutually_exclusive_group()
    grp.add_argument("--namespace", default="", metavar="NS",
                     help="run the vehicle under /NS (topics /NS/fin/left/state, frames "
                          "NS/base_link, ...)")
    grp.add_argument("--vehicles", default="", metavar="NAME[:DESIGN],...",
                     help="several vehicles in one graph under one clock")
    how = ap.add_mutually_exclusive_group()
    how.add_argument("--in-process", action="store_true",
                     help="step the cores in this process, no DDS (lockstep only)")
    how.add_argument("--composed", action="store_true",
                     help="each vehicle's nodes in one process on one executor, handing each "
                          "other their messages without DDS (still published over DDS); the "
                          "same trajectory, faster than separate processes in lockstep")
    ap.add_argument("--sweep", action="append", default=[], metavar="PARAM=V1,V2,...",
                    help="run one mission per value (repeat for a grid); PARAM is a fin_sim "
                         "option (design, amplitude, frequency, duration, step) or "
                         "NODE:PARAM (e.g. fin_plant:youngs_modulus)")
    ap.add_argument("--workers", type=int, default=0,
                    help="sweep: processes in the pool (default: the number of cores)")
    ap.add_argument("--sweep-out", default="runs/sweep", metavar="DIR",
                    help="sweep: where the table (CSV, JSON) and the plot go")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress display")
    ap.add_argument("--log-dir", default=None,
                    help="where the nodes' logs (and their parameter files) go, kept (default: "
                         "a temporary directory, removed after a successful run, kept and "
                         "named in the summary when the run failed)")
    return ap


# --------------------------------------------------------------------------------------------
# checking the request before anything starts
# --------------------------------------------------------------------------------------------

def _finite(name: str, value: float | None, lo: float, hi: float = math.inf) -> None:
    if value is None:
        return
    if not math.isfinite(value) or not lo <= value <= hi:
        rng = f">= {lo:g}" if hi == math.inf else f"in [{lo:g}, {hi:g}]"
        raise ConfigError(name, f"must be a finite number {rng}, got {value!r}")


def _check_params_file(path: str) -> None:
    p = Path(path)
    if p.is_dir():
        raise ConfigError("--params", f"{p} is a directory, not a parameter file")
    if p.exists() and not p.is_file():
        raise ConfigError("--params", f"{p} is not a regular file")
    if not p.is_file():
        raise ConfigError("--params", f"no such file: {p}")
    try:
        p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError("--params", f"{p} is not a text (YAML) file") from None
    except OSError as exc:
        raise ConfigError("--params", f"{p}: {exc.strerror}") from None


def check_args(args: argparse.Namespace) -> None:
    """Refuse a bad request with a one-line reason (:class:`ConfigError`), before starting."""
    if args.in_process:
        if args.rtf not in (None, 0.0):
            raise ConfigError("--in-process", "runs in lockstep only (--real-time-factor 0)")
        args.rtf = 0.0
    elif args.rtf is None:
        args.rtf = 1.0
    _finite("--duration", args.duration, 0.0, 1e7)
    _finite("--real-time-factor", args.rtf, 0.0, 1000.0)
    _finite("--amplitude", args.amplitude, 0.0, math.pi / 4)
    _finite("--frequency", args.frequency, 0.0, 1000.0)
    _finite("--step", args.step, 1e-4, 1.0)
    from ipmc_fin_ros.sim.graph import resolve_mission

    args.mission = resolve_mission(args.mission)
    if args.current:
        from ipmc_fin_ros.vehicle import parse_current

        try:
            parse_current(args.current)
        except ConfigError as exc:
            raise ConfigError("--current", exc.reason) from None
    for f in args.params:
        _check_params_file(f)
    if args.in_process and args.duration == 0.0:
        raise ConfigError("--in-process", "needs a --duration > 0 s")
    if args.record:
        from ipmc_fin_ros.recording.output import check_output_path

        try:
            check_output_path(args.record)
        except ConfigError as exc:
            raise ConfigError("--record", exc.reason.replace(
                " (or --bag-dir for a bag directory)", "")) from None
    if args.workers < 0:
        raise ConfigError("--workers", "must be >= 0")


@dataclass
class Plan:
    """What a run starts: the graph and what the summary reports beside it."""

    procs: list[Any]
    vehicles: list[Any]
    namespaces: list[str]
    predicted: dict[str, dict[str, float]] = field(default_factory=dict)
    amplitude: dict[str, float] = field(default_factory=dict)
    voltage_limit: dict[str, float] = field(default_factory=dict)


def _default_params_file() -> Path | None:
    from ipmc_fin_ros.config_paths import config_dir

    try:
        p = config_dir() / "fin_sim.yaml"
    except ConfigError:
        return None
    return p if p.is_file() else None


def _predicted(design_name: str, voltage_limit: float) -> dict[str, float]:
    """What the physics core predicts for the design at the voltage limit."""
    from ipmc_fin_ros.physics import FinModel, load_design

    model = FinModel(load_design(design_name))
    f_res, tip, flap = model.peak_response(voltage_limit)
    return {"resonance_hz": float(f_res), "flapping_amplitude_rad": float(flap),
            "tip_deflection_m": float(tip)}


def plan_run(args: argparse.Namespace, observers: Sequence[str] = ()) -> Plan:
    """Build the graph of ``args`` (validated), with the mission amplitudes filled in."""
    from ipmc_fin_ros.sim.conductor import ParamEvent
    from ipmc_fin_ros.sim.graph import VehicleSpec, build_graph, parse_vehicles

    events = [ParamEvent.parse(e) for e in args.event]
    if args.vehicles:
        vehicles = parse_vehicles(args.vehicles, args.design)
    else:
        ns = args.namespace.strip().strip("/")
        if ns:
            try:
                parse_vehicles(ns, args.design)         # the same name rules
            except ConfigError as exc:
                raise ConfigError("--namespace", exc.reason) from None
        vehicles = [VehicleSpec(ns, args.design)]
    default_params = _default_params_file()
    common = dict(duration=args.duration, real_time_factor=args.rtf, step_period=args.step,
                  sides=SIDES, mission=args.mission, mission_frequency=args.frequency,
                  mission_objective=args.objective, current=args.current,
                  params_files=list(args.params), default_params=default_params,
                  observers=list(observers), vehicles=vehicles, events=events, auto_band=True)
    procs = build_graph(mission_amplitude=args.amplitude, **common)
    plan = Plan(procs, vehicles, [v.namespace for v in vehicles])
    for v in vehicles:
        drive = next(p for p in procs if p.executable == "fin_drive"
                     and p.vehicle == v.namespace)
        vlim = float(drive.params["limits.voltage_limit"])
        plan.voltage_limit[v.namespace] = vlim
        key = f"{v.design}@{vlim:g}"
        if key not in plan.predicted:
            plan.predicted[key] = _predicted(v.design, vlim)
        pred = plan.predicted[key]
        plan.amplitude[v.namespace] = (args.amplitude if args.amplitude is not None
                                       else 0.98 * pred["flapping_amplitude_rad"])
    if args.mission != "none" and args.amplitude is None:
        for proc in procs:
            if proc.executable == "guidance":
                amp = plan.amplitude[proc.vehicle]
                proc.overrides["mission_amplitude"] = amp
                proc.params["mission_amplitude"] = amp
    return plan


# --------------------------------------------------------------------------------------------
# progress
# --------------------------------------------------------------------------------------------

class Progress:
    """One-line progress display on stderr (a line every 10 % when not a terminal)."""

    def __init__(self, duration: float, quiet: bool) -> None:
        self.duration = duration
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.last_decile = -1
        self.last_draw = 0.0

    def update(self, sim_t: float, wall: float, text: str) -> None:
        """Show the simulated time, the real-time factor and ``text``."""
        if self.quiet:
            return
        frac = sim_t / self.duration if self.duration > 0 else 0.0
        rtf = sim_t / wall if wall > 0 else 0.0
        bar = ""
        if self.duration > 0:
            n = int(30 * min(frac, 1.0))
            bar = "[" + "#" * n + "." * (30 - n) + f"] {100 * min(frac, 1.0):5.1f}% "
        line = f"{bar}t={sim_t:7.2f}s x{rtf:5.2f} {text}"
        if self.tty:
            now = time.monotonic()
            if now - self.last_draw > 0.1:
                sys.stderr.write("\r" + line[:150].ljust(150))
                sys.stderr.flush()
                self.last_draw = now
        else:
            decile = int(10 * frac) if self.duration > 0 else int(sim_t // 10)
            if decile != self.last_decile:
                self.last_decile = decile
                sys.stderr.write(line + "\n")
                sys.stderr.flush()

    def close(self) -> None:
        """End the line."""
        if self.tty and not self.quiet:
            sys.stderr.write("\n")


# --------------------------------------------------------------------------------------------
# in-process
# --------------------------------------------------------------------------------------------

def run_in_process(args: argparse.Namespace, plan: Plan,
                   stop: dict[str, Any] | None = None) -> dict[str, Any]:
    """Step the plan's cores in this process; return the summary."""
    from ipmc_fin_ros.sim.inprocess import InProcessGraph
    from ipmc_fin_ros.sim.lockstep import diagnostics_due
    from ipmc_fin_ros.sim.observer import RunObserver

    observer = RunObserver(plan.namespaces, SIDES)
    sinks: list[Any] = [observer.feed_value]
    rec = None
    if args.record:
        from ipmc_fin_ros.sim.record import InProcessRecorder

        rec = InProcessRecorder(args.record)
        sinks.append(rec.feed)
    # the compiled fin kernel is loaded (or, on a first run, compiled) at start-up, not inside
    # the first tick, so the stepping's real-time factor is the stepping's
    from ipmc_fin_ros.physics.simulator import warm_up_kernels

    t_k = time.monotonic()
    kernels = warm_up_kernels()
    t_k = time.monotonic() - t_k
    if t_k > 1.0 and not args.quiet:
        print(f"fin_sim: fin kernel ready ({kernels}) in {t_k:.1f} s "
              "(compiled once; cached for the next runs)", file=sys.stderr)
    graph = InProcessGraph(plan.procs, sinks)
    progress = Progress(args.duration, args.quiet)
    wall0 = time.monotonic()
    last = [0.0]
    last_diag: list[int | None] = [None]

    def on_tick(sim_t: float) -> None:
        now_ns = graph.tick * graph.step_ns
        if diagnostics_due(now_ns, last_diag[0]):   # as a stepped node does
            _emit_diagnostics(graph, now_ns, sinks)
            last_diag[0] = now_ns
        now = time.monotonic()
        if now - last[0] > 0.1:
            last[0] = now
            progress.update(sim_t, now - wall0, observer.status_text())

    try:
        graph.run(progress=on_tick, stop=(lambda: stop["sig"] is not None) if stop else None)
    finally:
        _emit_diagnostics(graph, max(graph.tick, 0) * graph.step_ns, sinks)
        progress.close()
        if rec is not None:
            rec.close()
    wall = time.monotonic() - wall0
    summary = observer.summary()
    summary["sim_time_s"] = graph.sim_time
    summary["wall_time_s"] = wall
    summary["real_time_factor"] = graph.sim_time / wall if wall > 0 else None
    summary["digest"] = graph.digest()
    summary["topic_digests"] = graph.topic_digests()
    summary["events"] = graph.event_results
    summary["clock"] = {"step_overruns": 0, "ticks": graph.tick + 1,
                        "real_time_factor_achieved": summary["real_time_factor"]}
    summary["mode"] = "in-process lockstep"
    summary["log_dir"] = None
    if rec is not None:
        summary["recording_messages"] = rec.count
    return summary


def _emit_diagnostics(graph: Any, now_ns: int, sinks: Sequence[Any]) -> None:
    statuses = graph.diagnostics(now_ns)
    for sink in sinks:
        sink("/diagnostics", "Diagnostics", now_ns, statuses, "", "")


# --------------------------------------------------------------------------------------------
# DDS graph
# --------------------------------------------------------------------------------------------

def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent dies (Linux ``PR_SET_PDEATHSIG``)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


def _node_cmd(module: str, ns: str, name: str, files: Sequence[Path | str]) -> list[str]:
    """The command line of one node, as launch_ros builds it."""
    code = f"import sys; from {module} import main; sys.exit(main())"
    cmd = [sys.executable, "-c", code, "--ros-args", "-r", f"__ns:={ns or '/'}",
           "-r", f"__node:={name}"]
    for f in files:
        cmd += ["--params-file", str(f)]
    return cmd


class DomainLock:
    """One ``fin_sim`` DDS run per ROS domain on this host: a Linux abstract socket, held.

    ``acquire`` binds the abstract Unix socket ``@ipmc_fin_ros/fin_sim/domain/<id>`` (no file,
    released by the kernel when the process ends, however it ends). A second ``fin_sim`` on the
    same domain finds it bound at once, before it starts anything, and learns the holder's pid
    from the socket (``SO_PEERCRED``): two runs started at the same instant cannot both start.
    A graph started otherwise (``ros2 launch``, or a ``fin_sim`` on another host) is found by
    :func:`detect_other_graph` on the DDS graph instead.
    """

    def __init__(self, domain: str) -> None:
        self.address = f"\0ipmc_fin_ros/fin_sim/domain/{domain}"
        self.sock: Any = None

    def acquire(self) -> str:
        """Take the lock; return "" or why not (the holder's pid)."""
        import socket
        import struct

        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.bind(self.address)
        except OSError:
            sock.close()
            pid = "?"
            probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                probe.settimeout(1.0)
                probe.connect(self.address)
                cred = probe.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                        struct.calcsize("3i"))
                pid = str(struct.unpack("3i", cred)[0])
            except OSError:
                pass
            finally:
                probe.close()
            return f"fin_sim (pid {pid}) runs on it on this host"
        sock.listen(8)
        self.sock = sock
        return ""

    def release(self) -> None:
        """Give the lock back."""
        if self.sock is not None:
            self.sock.close()
            self.sock = None


def _clash_text(clash: str) -> str:
    dom = os.environ.get("ROS_DOMAIN_ID", "0")
    return (f"another graph is running on ROS_DOMAIN_ID {dom}: {clash}; nothing started (use "
            "another ROS_DOMAIN_ID)")


def detect_other_graph(node: Any, plan: Plan, window: float = 2.0) -> str:
    """Why this run would clash with a graph already on the domain ("" if it would not).

    Looks for ``window`` seconds (discovery takes 0.4-3 s here) for a ``/clock`` publisher and
    for any node of the plan's names, with ``node`` (a node without subscriptions: it must not
    disturb the running graph, nor print QoS warnings about it); once something is found it
    looks 0.3 s more, to name all of it.
    """
    import rclpy

    ours = {p.fqn for p in plan.procs} | {"/fin_recorder", "/fin_sim_monitor"}
    end = time.monotonic() + window
    clash = ""
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        clocks = node.get_publishers_info_by_topic("/clock")
        names = set()
        for name, ns in node.get_node_names_and_namespaces():
            names.add((ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name)
        present = sorted(ours & names)
        parts = []
        if clocks:
            pubs = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in clocks})
            parts.append(f"/clock is published by {', '.join(pubs)}")
        if present:
            parts.append(f"nodes already running: {', '.join(present[:6])}"
                         + (" ..." if len(present) > 6 else ""))
        if parts and not clash:
            end = min(end, time.monotonic() + 0.3)
        clash = "; ".join(parts)
    return _clash_text(clash) if clash else ""


def _supervisor_class() -> Any:
    from ipmc_fin_ros.cli._monitor import Monitor

    class Supervisor(Monitor):
        """``fin_sim``'s node in a DDS run: starts, watches and summarises the graph.

        A 50 Hz timer runs the run's stages — look for another graph, start the processes,
        wait until every node is discovered and the observers are subscribed, announce READY,
        show progress, notice a dead process or the clock's end — so that the one run loop
        (:func:`ipmc_fin_ros.nodes.run.run`) spins it like any node.
        """

        def __init__(self, args: argparse.Namespace, plan: Plan) -> None:
            super().__init__(plan.namespaces, SIDES, lockstep=args.rtf == 0.0,
                             mission=args.mission != "none")
            self.args, self.plan = args, plan
            self.log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix="fin_sim_"))
            self.log_dir.mkdir(parents=True, exist_ok=True)
            self.children: list[tuple[str, subprocess.Popen[bytes], Any]] = []
            self.stage = "start"
            self.done = False
            self.failure = ""
            self.clash = ""
            self.wall0 = time.monotonic()
            self.progress = Progress(args.duration, args.quiet)
            self.expected = [p.fqn for p in plan.procs] + (["/fin_recorder"] if args.record
                                                           else [])
            self._last_ready = self._last_progress = 0.0
            self._drain_until = 0.0
            self.diagnostics_incomplete: list[str] = []
            self.create_timer(0.02, self._tick)

        # -- stages -----------------------------------------------------------------------
        def _tick(self) -> None:
            if self.done:
                return
            now = time.monotonic()
            if self.stage == "drain":
                self._drain(now)
                return
            if self.stage == "start":
                self._start()
                self.stage = "discover"
                return
            for label, p, _log in self.children:
                if p.poll() is not None and label != "/sim_clock":
                    self.failure = (_recorder_failure(p.returncode, self.log_dir)
                                    if label == "fin_recorder" else
                                    f"{label} exited with code {p.returncode}; log: "
                                    f"{self.log_dir}")
                    self.done = True
                    return
            if self.stage == "discover":
                seen = self.discovered(self.expected)
                if len(seen) == len(self.expected):
                    self.stage = "ready"
                    if not self.args.quiet:
                        sys.stderr.write(f"all {len(self.expected)} nodes discovered "
                                         f"({now - self.wall0:.1f} s); logs in "
                                         f"{self.log_dir}\n")
                elif now - self.wall0 > 60.0:
                    self.failure = (f"nodes not discovered after 60 s: "
                                    f"{sorted(set(self.expected) - seen)}")
                    self.done = True
                    return
            if self.first_tick_wall is None and now - self._last_ready > 0.2:
                self._last_ready = now
                if self.stage == "ready" and self.graph_ready(bool(self.args.record)):
                    self.announce_ready()
            if now - self._last_progress > 0.1:
                self._last_progress = now
                self.progress.update(self.sim_time, self.wall_since_first_tick(),
                                     self.status_text())
            clock = self._clock_proc()
            if clock is not None and clock.poll() is not None:
                if clock.returncode == EXIT_CLASH:
                    why = (_tail(self.log_dir / "sim_clock.log")
                           or "another /clock publisher appeared on the domain")
                    self.clash = f"{why}; logs kept in {self.log_dir}"
                elif clock.returncode != 0:
                    self.failure = f"sim_clock exited with code {clock.returncode}"
                elif self.args.rtf == 0.0:
                    # the clock's end: the nodes' last diagnostics may still be in flight
                    self.stage, self._drain_until = "drain", now + DRAIN_TIMEOUT
                    return
                self.done = True

        def _drain(self, now: float) -> None:
            """Wait for every node's diagnostics of the run's end (lockstep), then end.

            In lockstep the stamps of the nodes' periodic diagnostics follow from the ticks
            (:func:`~ipmc_fin_ros.sim.lockstep.last_diagnostics_stamp`); the summary reports
            each node's state at the end only once those have arrived. What has not come within
            ``DRAIN_TIMEOUT`` is named in the summary (``diagnostics_incomplete``) and on stderr.
            """
            missing = self.missing_final_diagnostics()
            if not missing or now > self._drain_until:
                self.diagnostics_incomplete = missing
                if missing:
                    sys.stderr.write("fin_sim: warning: the diagnostics of the run's end did "
                                     f"not arrive from {', '.join(missing)}; the summary "
                                     "reports their last ones received\n")
                self.done = True

        def missing_final_diagnostics(self) -> list[str]:
            """Nodes whose diagnostics stamped at the run's end have not arrived yet."""
            from ipmc_fin_ros.sim.lockstep import last_diagnostics_stamp

            clock = next(p for p in self.plan.procs if p.executable == "sim_clock")
            step_ns = int(round(float(clock.params.get("step_period", self.args.step)) * 1e9))
            final_ns = int(round(self.sim_time * 1e9))
            due = last_diagnostics_stamp(final_ns, step_ns)
            stamps = self.observer.summarizer.diagnostic_stamps()
            missing = []
            for p in self.plan.procs:
                # sim_clock names its status "sim_clock: clock" and sends it as it ends
                prefix, want = ((f"{p.name}: ", final_ns) if p.executable == "sim_clock"
                                else (f"{p.fqn}: ", due))
                if not any(n.startswith(prefix) and t >= want for n, t in stamps.items()):
                    missing.append(p.fqn)
            return missing

        def _clock_proc(self) -> Any:
            return next((p for label, p, _ in self.children if label == "/sim_clock"), None)

        def _launch(self, label: str, cmd: list[str]) -> None:
            env = dict(os.environ)
            env.setdefault("PYTHONUNBUFFERED", "1")
            env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
            log = open(self.log_dir / f"{label.strip('/').replace('/', '_') or 'node'}.log",
                       "wb")
            # own session: a terminal's Ctrl-C reaches fin_sim only, which stops the nodes in
            # order; parent-death signal: if fin_sim is killed, the nodes get SIGTERM
            p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True, preexec_fn=_die_with_parent)
            self.children.append((label, p, log))

        def _start(self) -> None:
            from ipmc_fin_ros.sim.graph import node_params_file

            args, plan = self.args, self.plan
            default_params = _default_params_file()
            files: list[Path | str] = ([default_params] if default_params else [])
            files += list(args.params)
            if args.record:
                code = ("import sys; from ipmc_fin_ros.nodes.fin_recorder import main; "
                        "sys.exit(main())")
                self._launch("fin_recorder", [sys.executable, "-c", code, "--output",
                                              str(args.record), "--ros-args", "-p",
                                              "use_sim_time:=true"])
            own = {p.fqn: node_params_file(p, self.log_dir / (
                p.fqn.strip("/").replace("/", "_") + ".params.yaml")) for p in plan.procs}
            if args.composed:
                for ns in plan.namespaces:
                    specs = [f"{p.executable}:{p.namespace}:" + ":".join(
                        str(f) for f in [*files, own[p.fqn]])
                        for p in plan.procs if p.vehicle == ns and p.executable != "sim_clock"]
                    code = ("import sys; from ipmc_fin_ros.nodes.composed import main; "
                            "sys.exit(main())")
                    self._launch(f"{ns or '/'}vehicle_process", [sys.executable, "-c", code,
                                                                 *specs])
                clock = next(p for p in plan.procs if p.executable == "sim_clock")
                self._launch(clock.fqn, _node_cmd(clock.module, clock.namespace, clock.name,
                                                  [*files, own[clock.fqn]]))
            else:
                for proc in plan.procs:
                    self._launch(proc.fqn, _node_cmd(proc.module, proc.namespace, proc.name,
                                                     [*files, own[proc.fqn]]))

        # -- the end ----------------------------------------------------------------------
        def finish(self, why: str) -> dict[str, Any]:
            """Stop the processes (nodes first, the recorder last) and make the summary."""
            self.progress.close()
            _stop_children(self.children)
            if self.clash:
                return {}
            summary = self.summary()
            digest, topic_digests = self.digest()
            summary["sim_time_s"] = self.sim_time
            summary["wall_time_s"] = self.wall_since_first_tick()
            summary["real_time_factor"] = (summary["sim_time_s"] / summary["wall_time_s"]
                                           if summary["wall_time_s"] > 0 else None)
            summary["digest"] = digest
            summary["topic_digests"] = topic_digests
            summary["mode"] = ("lockstep" if self.args.rtf == 0 else
                               f"real_time x{self.args.rtf:g}") + (
                ", composed" if self.args.composed else "")
            summary["log_dir"] = str(self.log_dir)
            summary["clock"] = _clock_stats(summary.get("diagnostics", {}))
            summary["events"] = _event_results(summary.get("diagnostics", {}), self.args)
            if self.failure:
                summary["failure"] = self.failure
            if self.diagnostics_incomplete:
                summary["diagnostics_incomplete"] = self.diagnostics_incomplete
            if why != "finished":
                summary["signal"] = why
            return summary

    return Supervisor


def check_domain_id(value: str) -> int:
    """The ``ROS_DOMAIN_ID`` as an int; ConfigError (exit 2) when DDS cannot use it.

    Fast DDS computes its ports from the id (7400 + 250 id + offsets, below 65536): 0-232 work;
    the ROS docs advise 0-101 on Linux (ephemeral ports above). Empty means 0.

    Examples
    --------
    >>> check_domain_id(""), check_domain_id("42")
    (0, 42)
    """
    v = value.strip()
    if not v:
        return 0
    if not v.isdigit() or int(v) > 232:
        raise ConfigError("ROS_DOMAIN_ID", f"{value!r} is not a DDS domain: use 0-232 (0-101 "
                          "advised on Linux)")
    return int(v)


def run_dds(args: argparse.Namespace, plan: Plan, stop: dict[str, Any]) -> dict[str, Any]:
    """Start the plan's nodes as processes, watch them, stop them; return the summary.

    Refused (:class:`GraphClashError`, nothing started) while another ``fin_sim`` holds this
    domain on this host (:class:`DomainLock`) or another graph is seen on it
    (:func:`detect_other_graph`, with a probe node that has no subscriptions). The supervisor
    node then runs on the one run loop (:func:`ipmc_fin_ros.nodes.run.run`), which stops it on
    SIGINT/SIGTERM too.
    """
    import rclpy

    from ipmc_fin_ros.nodes.run import run as run_nodes

    check_domain_id(os.environ.get("ROS_DOMAIN_ID", ""))
    lock = DomainLock(os.environ.get("ROS_DOMAIN_ID", "0"))
    held = lock.acquire()
    if held:
        raise GraphClashError(_clash_text(held))
    supervisor_cls = _supervisor_class()
    out: dict[str, Any] = {}

    def build() -> Any:
        probe = rclpy.create_node("fin_sim_probe")
        try:
            clash = detect_other_graph(probe, plan)
        finally:
            probe.destroy_node()
        if clash:
            raise GraphClashError(clash)
        return supervisor_cls(args, plan)

    def on_stop(node: Any, why: str) -> None:
        out.update(node.finish(why))
        out["_clash"] = node.clash

    try:
        code = run_nodes(build, ["fin_sim", "--ros-args"], on_stop=on_stop,
                         finished=lambda n: n.done, linger=0.5, log_exit=False,
                         exit_process=False)
    finally:
        lock.release()
    if code != 0:
        raise ConfigError("ros", f"the ROS context failed (exit {code})")
    clash = out.pop("_clash", "")
    if clash:
        raise GraphClashError(clash)
    if "signal" in out:
        stop["sig"] = getattr(signal, out.pop("signal"), None) or signal.SIGINT
    return out


def _tail(path: Path, n: int = 400) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if "error" in ln]
    except OSError:
        return ""
    return lines[-1][-n:] if lines else ""


def _recorder_failure(code: int, log_dir: Path) -> str:
    from ipmc_fin_ros.recording.output import EXIT_OUTPUT_FAILED

    line = _tail(log_dir / "fin_recorder.log")
    if code == EXIT_OUTPUT_FAILED:
        return f"recording failed: {line or 'output error'}; run stopped, fins at 0 V"
    return f"fin_recorder exited with code {code}: {line}; run stopped, fins at 0 V"


def _clock_stats(diags: dict[str, Any]) -> dict[str, Any]:
    d = diags.get("sim_clock: clock") or {}
    values = d.get("values") or {}

    def num(key: str) -> float | None:
        try:
            v = float(values.get(key, "nan"))
        except (TypeError, ValueError):
            return None
        return v if math.isfinite(v) else None

    return {k: num(k) for k in ("step_overruns", "lateness_p50_ms", "lateness_p99_ms",
                                "real_time_factor_achieved", "ticks", "events_applied",
                                "events_refused")}


def _event_results(diags: dict[str, Any], args: argparse.Namespace) -> list[dict[str, Any]]:
    """The events as ``sim_clock`` reported them in its diagnostics (``event: T:NODE:P=V``)."""
    from ipmc_fin_ros.sim.conductor import ParamEvent

    values = (diags.get("sim_clock: clock") or {}).get("values") or {}
    out = []
    for ev in sorted((ParamEvent.parse(e) for e in args.event), key=lambda e: e.t):
        said = str(values.get(f"event: {ev.text()}", "pending"))
        ok = True if said.startswith("applied") else False if said.startswith(
            ("refused", "failed")) else None
        out.append({"t": ev.t, "node": ev.node, "param": ev.param, "value": ev.value,
                    "successful": ok, "reason": "" if ok else said})
    return out


def _stop_children(children: list[tuple[str, Any, Any]]) -> None:
    """SIGINT every node (the recorder last, so it keeps the final messages), then wait."""
    nodes = [c for c in children if c[0] != "fin_recorder"]
    recorder = [c for c in children if c[0] == "fin_recorder"]
    for group in (nodes, recorder):
        for _label, p, _log in group:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for _label, p, _log in group:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    for _label, _p, log in children:
        log.close()


# --------------------------------------------------------------------------------------------
# the run, the summary
# --------------------------------------------------------------------------------------------

def run(args: argparse.Namespace, stop: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the graph as ``args`` says and return the summary (``stop['sig']``: a signal)."""
    check_args(args)
    plan = plan_run(args, observers=[] if args.in_process else ["/fin_sim_monitor"])
    stop = stop if stop is not None else {"sig": None}
    if args.in_process:
        summary = run_in_process(args, plan, stop)
    else:
        summary = run_dds(args, plan, stop)
    first = plan.vehicles[0]
    summary["design"] = first.design if not args.vehicles else {
        v.name: v.design for v in plan.vehicles}
    summary["mission"] = args.mission
    amps = {ns: a for ns, a in plan.amplitude.items()}
    summary["mission_amplitude_rad"] = amps[first.namespace] if len(amps) == 1 else amps
    preds = {ns: plan.predicted[f"{v.design}@{plan.voltage_limit[ns]:g}"]
             for v, ns in zip(plan.vehicles, plan.namespaces)}
    summary["predicted"] = preds[first.namespace] if len(preds) == 1 else preds
    vl = plan.voltage_limit
    summary["voltage_limit_v"] = vl[first.namespace] if len(vl) == 1 else vl
    summary["namespaces"] = plan.namespaces
    summary["stopped_by"] = ("signal " + signal.Signals(stop["sig"]).name
                             if stop["sig"] else "failure" if summary.get("failure")
                             else "duration")
    if args.record:
        summary["recording"] = str(args.record)
    _tidy_log_dir(args, summary)
    from ipmc_fin_ros.sim.observer import nan_to_none

    return nan_to_none(summary)


def _tidy_log_dir(args: argparse.Namespace, summary: dict[str, Any]) -> None:
    """Remove the nodes' temporary log directory after a successful run.

    A directory given with ``--log-dir`` is always kept; the temporary one (in the system's
    temporary directory) is kept only when the run failed or an event was refused, and the
    summary says where (``log_dir``; None once removed).
    """
    log_dir = summary.get("log_dir")
    if not log_dir or args.log_dir:
        return
    failed = summary.get("failure") or any(ev.get("successful") is False
                                           for ev in summary.get("events") or [])
    if failed:
        summary["log_dir_kept"] = True
        return
    shutil.rmtree(log_dir, ignore_errors=True)
    summary["log_dir"] = None


def _fmt(v: Any, spec: str = ".3f", scale: float = 1.0, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v * scale:{spec}}{unit}"


def _lock_text(f: dict[str, Any]) -> str:
    """What a fin's last drive status said of the resonance and the lock.

    >>> _lock_text({"locked": True, "locked_at_s": 18.5, "resonance_hz": 2.789})
    'resonance found 2.789 Hz (locked since t=18.5 s)'
    >>> _lock_text({"locked": False, "resonance_hz": None})
    'no resonance estimate (not locked)'
    """
    res = f.get("resonance_hz")
    have = isinstance(res, (int, float)) and math.isfinite(res)
    if f.get("locked"):
        since = f.get("locked_at_s")
        when = f" since t={_fmt(since, '.1f')} s" if since is not None else ""
        return f"resonance found {_fmt(res)} Hz (locked{when})" if have else f"locked{when}"
    lost = f.get("lock_lost_at_s")
    why = f": lost at t={_fmt(lost, '.1f')} s" if lost is not None else ""
    return (f"resonance estimate {_fmt(res)} Hz (not locked{why})" if have
            else f"no resonance estimate (not locked{why})")


def _print_summary(s: dict[str, Any]) -> None:
    print(f"fin_sim summary ({s.get('mode')}, mission {s.get('mission')}, stopped by "
          f"{s.get('stopped_by')})")
    print(f"  simulated {_fmt(s.get('sim_time_s'), '.2f')} s in "
          f"{_fmt(s.get('wall_time_s'), '.2f')} s wall: real-time factor "
          f"{_fmt(s.get('real_time_factor'), '.2f')}")
    vehicles = s.get("vehicles") or {"": {"fins": s.get("fins", {}),
                                          "vehicle": s.get("vehicle", {})}}
    multi = len(vehicles) > 1
    for ns, veh in vehicles.items():
        pred = s["predicted"].get(ns, {}) if multi else s.get("predicted", {})
        design = s["design"].get(ns.strip("/"), "") if isinstance(s.get("design"), dict) \
            else s.get("design")
        vlim = s["voltage_limit_v"].get(ns) if multi else s.get("voltage_limit_v")
        head = f"  vehicle {ns}: " if multi or ns else "  "
        print(f"{head}design {design}; physics core: resonance "
              f"{_fmt(pred.get('resonance_hz'))} Hz, flap amplitude at {_fmt(vlim, 'g')} V "
              f"{_fmt(pred.get('flapping_amplitude_rad'), '.2f', 180 / math.pi)} deg")
        for side, f in veh["fins"].items():
            deg = 180 / math.pi
            print(f"    fin {side}: mode {f.get('mode')}, {_lock_text(f)}, drive "
                  f"{_fmt(f.get('drive_frequency_hz'))} Hz "
                  f"{_fmt(f.get('drive_amplitude_v'), '.2f')} V, flap amplitude "
                  f"{_fmt(f.get('flapping_amplitude_rad'), '.2f', deg)} deg (target "
                  f"{_fmt(f.get('target_amplitude_rad'), '.2f', deg)}), mean thrust "
                  f"{_fmt(f.get('mean_thrust_n'), '.4f', 1e3)} mN")
        v = veh["vehicle"]
        print(f"    vehicle: final speed {_fmt(v.get('final_speed_m_s'), '.2f', 100)} cm/s, "
              f"distance {_fmt(v.get('distance_m'), '.1f', 100)} cm, yaw "
              f"{_fmt(v.get('final_yaw_rad'), '.1f', 180 / math.pi)} deg, yaw rate "
              f"{_fmt(v.get('final_yaw_rate_rad_s'), '.3f', 180 / math.pi)} deg/s, at "
              f"({_fmt(v.get('final_x_m'), '.3f')}, {_fmt(v.get('final_y_m'), '.3f')}) m")
        for w in veh.get("waypoints") or []:
            got = (f"reached at t={_fmt(w.get('arrival_time_s'), '.1f')} s" if w.get("reached")
                   else "NOT reached")
            print(f"    waypoint {w['index']} ({w['x_m']:g}, {w['y_m']:g}) m, radius "
                  f"{w['radius_m']:g} m: {got}, miss distance "
                  f"{_fmt(w.get('miss_distance_m'), '.3f')} m")
    diags = s.get("diagnostics", {})
    not_ok = {n: d for n, d in diags.items() if (d.get("worst_level") or 0) > 0}
    if not diags:
        print("  diagnostics: none received")
    elif not not_ok:
        print(f"  diagnostics: {len(diags)} statuses, all OK throughout")
    for name, d in sorted(not_ok.items()):
        now = "" if d["level"] == d["worst_level"] else f"; at the end: {d['message']}"
        print(f"  diagnostics: {name}: {d.get('worst_level_name')} {d['worst_message']}{now}")
    for ev in s.get("events") or []:
        if ev.get("successful") is False:
            print(f"  event {ev['t']:g}:{ev['node']}:{ev['param']}={ev['value']} REFUSED"
                  f"{': ' + ev['reason'] if ev.get('reason') else ''}")
    if s.get("failure"):
        print(f"  FAILED: {s['failure']}")
    if "recording" in s:
        print(f"  recording: {s['recording']}")
    logs = (f"logs kept in {s['log_dir']}" if s.get("log_dir") else
            "node logs removed (--log-dir DIR keeps them)" if s.get("mode") != "in-process "
            "lockstep" else "no node logs (in-process)")
    print(f"  trajectory digest {str(s.get('digest'))[:16]}; {logs}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fin_sim``; returns the process exit code."""
    args = build_parser().parse_args(argv)
    stop: dict[str, Any] = {"sig": None}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["sig"] = signum

    old = (signal.signal(signal.SIGINT, on_signal), signal.signal(signal.SIGTERM, on_signal))
    try:
        if args.sweep:
            from ipmc_fin_ros.sim.sweep import main_sweep

            return main_sweep(args)
        summary = run(args, stop)
    except ConfigError as exc:
        print(f"fin_sim: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except GraphClashError as exc:
        print(f"fin_sim: error: {exc}", file=sys.stderr)
        return EXIT_CLASH
    except RuntimeError as exc:
        print(f"fin_sim: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if stop["sig"] is None:
            signal.signal(signal.SIGINT, old[0])
            signal.signal(signal.SIGTERM, old[1])
    if args.json:
        print(json.dumps(summary, sort_keys=True, default=float))
    else:
        _print_summary(summary)
    failed = summary.get("failure") or any(ev.get("successful") is False
                                           for ev in summary.get("events") or [])
    if failed:
        if args.json:
            print(f"fin_sim: {summary.get('failure') or 'an event was refused'}",
                  file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


__all__ = ["EXIT_CLASH", "EXIT_CONFIG", "EXIT_FAILED", "EXIT_OK", "build_parser", "main", "run"]


if __name__ == "__main__":
    raise SystemExit(main())
