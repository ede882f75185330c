"""``fin_sim``: run the whole fin-vehicle graph, each node in its own process, and summarise it.

::

    fin_sim [--design NAME] [--duration S] [--real-time-factor X] [--record PATH.mcap]
            [--params FILE] [--mission cruise|turn_left|turn_right|none] [--amplitude RAD]
            [--frequency HZ] [--step S] [--event T:NODE:PARAM=VALUE] [--json] [--quiet]

Starts ``fin_plant`` and ``fin_drive`` for each fin, ``vehicle_dynamics``, ``sim_clock`` (and
``fin_recorder`` with ``--record``) as separate processes on the current ``ROS_DOMAIN_ID``, waits
until every node is discovered, runs the mission until ``--duration`` simulated seconds have
passed or Ctrl-C, stops every process cleanly and prints a summary: the resonance each drive found
(beside the physics core's prediction), the mean thrust, the final speed and the real-time factor.

``--real-time-factor 1`` (default) runs in real time; ``0`` runs in lockstep as fast as possible,
deterministically. ``--amplitude`` defaults to the flapping amplitude the physics core predicts at
resonance at the drive's voltage limit (the largest the limit allows), less 2 %.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ipmc_fin_ros.errors import ConfigError

SIDES = ("left", "right")


def _parse_event(text: str) -> tuple[float, str, str, Any]:
    try:
        t, node, assign = text.split(":", 2)
        name, value = assign.split("=", 1)
        tv = float(t)
    except ValueError:
        raise ConfigError("--event", f"expected T:NODE:PARAM=VALUE, got {text!r}") from None
    val: Any
    try:
        val = int(value)
    except ValueError:
        try:
            val = float(value)
        except ValueError:
            val = {"true": True, "false": False}.get(value.lower(), value)
    if not node.startswith("/"):
        node = "/" + node
    return tv, node, name, val


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    ap = argparse.ArgumentParser(prog="fin_sim", description=__doc__.split("::")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--design", default="baseline",
                    help="fin design name or YAML path (default: baseline)")
    ap.add_argument("--duration", type=float, default=60.0,
                    help="simulated seconds to run (default 60; 0 = until Ctrl-C)")
    ap.add_argument("--real-time-factor", type=float, default=1.0, dest="rtf",
                    help="simulated seconds per wall second; 0 = lockstep, as fast as possible")
    ap.add_argument("--record", metavar="PATH.mcap", help="record every topic to MCAP")
    ap.add_argument("--params", action="append", default=[], metavar="FILE",
                    help="ROS 2 parameter file(s) applied over config/fin_sim.yaml")
    ap.add_argument("--mission", default="cruise",
                    choices=("cruise", "turn_left", "turn_right", "none"))
    ap.add_argument("--amplitude", type=float, default=None,
                    help="target flapping amplitude [rad] (default: the largest the voltage "
                         "limit allows at resonance)")
    ap.add_argument("--frequency", type=float, default=0.0,
                    help="drive frequency [Hz]; 0 = find and track resonance (default)")
    ap.add_argument("--step", type=float, default=None,
                    help="clock tick, the nodes' exchange period [s] (default from the "
                         "parameter files, 0.1); FinState samples stay at the plant's "
                         "state_period (0.01 s)")
    ap.add_argument("--event", action="append", default=[], metavar="T:NODE:PARAM=VALUE",
                    help="set a node parameter at simulated time T, e.g. "
                         "30:/fin/left/fin_plant:youngs_modulus=2.4e8 (repeatable)")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress display")
    ap.add_argument("--log-dir", default=None, help="where the nodes' logs go")
    return ap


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


def _band_tmp(args: argparse.Namespace, f_res: float, drive: Any, plant: Any, step: float
              ) -> str | None:
    """Write a parameter file with the drive's search band around ``f_res`` (see ``run``)."""
    import yaml

    from ipmc_fin_ros.params import load_ros_params_file

    user_period = False
    for f in args.params:
        for sec in load_ros_params_file(f).values():
            if any(k in sec for k in ("controller.frequency_min", "controller.frequency_max")):
                return None
            user_period = user_period or "state_period" in sec
    fmax_lim = float(drive.params["limits.max_frequency"])
    fmin_lim = float(drive.params["limits.min_frequency"])
    lo = max(fmin_lim, f_res / 3.0)
    hi = min(fmax_lim, 2.5 * f_res)
    # the controller needs >= 8 FinState samples per period at the top of its band: with a
    # state_period from the user's files the band is cut to fit; otherwise the sample period is
    # made short enough for the band (a whole fraction of the tick)
    period = float(plant.params["state_period"])
    if user_period:
        hi = min(hi, 1.0 / (8.0 * period))
    else:
        period = min(period, 1.0 / (8.0 * hi))
        period = step / max(1, math.ceil(step / period - 1e-9))
    if hi <= lo:
        raise ConfigError("state_period", f"{period:g} s is too long for a fin resonating near "
                                          f"{f_res:.3g} Hz (needs <= "
                                          f"{1.0 / (8.0 * 1.2 * f_res):.3g} s)")
    path = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False, prefix="fin_band_")
    yaml.safe_dump({"fin_drive": {"ros__parameters": {"controller.frequency_min": lo,
                                                      "controller.frequency_max": hi}},
                    "fin_plant": {"ros__parameters": {"state_period": period}}}, path)
    path.close()
    return path.name


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent dies (Linux ``PR_SET_PDEATHSIG``)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


def _node_cmd(module: str, fqn_ns: str, name: str, params_file: Path) -> list[str]:
    code = f"import sys; from {module} import main; sys.exit(main())"
    return [sys.executable, "-c", code, "--ros-args", "-r", f"__ns:={fqn_ns}",
            "-r", f"__node:={name}", "--params-file", str(params_file)]


class Progress:
    """One-line progress display on stderr (a line every 10 % when not a terminal)."""

    def __init__(self, duration: float, quiet: bool) -> None:
        self.duration = duration
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.last_decile = -1
        self.last_draw = 0.0

    def update(self, sim_t: float, wall: float, text: str) -> None:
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
        if self.tty and not self.quiet:
            sys.stderr.write("\n")


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the graph as ``args`` says and return the summary."""
    from ipmc_fin_ros.sim.graph import build_graph, write_params_file

    events = [_parse_event(e) for e in args.event]
    if args.duration < 0 or not math.isfinite(args.duration):
        raise ConfigError("--duration", "must be >= 0 s")
    if args.rtf < 0 or not math.isfinite(args.rtf):
        raise ConfigError("--real-time-factor", "must be >= 0 (0 = lockstep)")
    default_params = _default_params_file()
    # first pass with the parameter files to learn the step and the voltage limit
    procs = build_graph(design=args.design, duration=args.duration, real_time_factor=args.rtf,
                        step_period=args.step, mission=args.mission,
                        mission_amplitude=None, mission_frequency=args.frequency,
                        params_files=args.params, default_params=default_params)
    step = float(next(p for p in procs if p.executable == "sim_clock").params["step_period"])
    drive = next(p for p in procs if p.executable == "fin_drive")
    vlim = float(drive.params["limits.voltage_limit"])
    pred = _predicted(args.design, vlim)
    amplitude = args.amplitude
    if amplitude is None:
        amplitude = 0.98 * pred["flapping_amplitude_rad"]
    # The drive's resonance search band, as a user who knows roughly what fin they built would
    # set it: a factor 3 below to 2.5 above the nominal design's resonance (the drive still finds
    # the resonance from the measured response). Only where no parameter file sets the band.
    plant = next(p for p in procs if p.executable == "fin_plant")
    band_file = _band_tmp(args, pred["resonance_hz"], drive, plant, step)
    extra = [band_file] if band_file else []
    procs = build_graph(design=args.design, duration=args.duration, real_time_factor=args.rtf,
                        step_period=step, mission=args.mission, mission_amplitude=amplitude,
                        mission_frequency=args.frequency,
                        params_files=extra + list(args.params),
                        default_params=default_params, observers=["/fin_sim_monitor"])

    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix="fin_sim_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")

    import rclpy

    rclpy.init(args=["--ros-args"], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    from ipmc_fin_ros.cli._monitor import Monitor
    from ipmc_fin_ros.nodes.common import make_executor

    monitor = Monitor(SIDES, events, lockstep=args.rtf == 0.0)
    children: list[tuple[str, subprocess.Popen[bytes], Any]] = []
    stop = {"sig": None}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["sig"] = signum

    old = (signal.signal(signal.SIGINT, on_signal), signal.signal(signal.SIGTERM, on_signal))

    def start(label: str, cmd: list[str]) -> None:
        log = open(log_dir / f"{label.strip('/').replace('/', '_')}.log", "wb")
        # own session: a terminal's Ctrl-C reaches fin_sim only, which stops the nodes in order;
        # parent-death signal: if fin_sim itself is killed, the nodes get SIGTERM, not orphaned
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                             start_new_session=True, preexec_fn=_die_with_parent)
        children.append((label, p, log))

    summary: dict[str, Any] = {}
    wall0 = time.monotonic()
    try:
        if args.record:
            rec_path = Path(args.record)
            rec_path.parent.mkdir(parents=True, exist_ok=True)
            code = ("import sys; from ipmc_fin_ros.nodes.fin_recorder import main; "
                    "sys.exit(main())")
            start("fin_recorder", [sys.executable, "-c", code, "--output", str(rec_path),
                                   "--ros-args", "-p", "use_sim_time:=true"])
        for proc in procs:
            pf = write_params_file(proc, log_dir / f"{proc.fqn.strip('/').replace('/', '_')}"
                                   ".params.yaml")
            start(proc.fqn, _node_cmd(proc.module, proc.namespace, proc.name, pf))
        expected = [p.fqn for p in procs] + (["/fin_recorder"] if args.record else [])
        progress = Progress(args.duration, args.quiet)
        seen: set[str] = set()
        announced = False
        last_ready = 0.0
        last_progress = 0.0
        last_house = 0.0
        # the EventsExecutor: the monitor takes every state, status and odometry message of the
        # run, and rclpy's default executor costs several times more CPU per callback (on two
        # cores that CPU is taken from the nodes)
        executor = make_executor()
        executor.add_node(monitor)
        while stop["sig"] is None:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() - last_house < 0.02:
                continue              # one event per spin_once: look after the rest at 50 Hz
            last_house = time.monotonic()
            for label, p, _log in children:
                if p.poll() is not None and label != "/sim_clock":
                    raise RuntimeError(f"{label} exited with code {p.returncode}; log: "
                                       f"{log_dir}")
            clock_proc = next(p for label, p, _ in children if label == "/sim_clock")
            if not announced:
                seen = monitor.discovered(expected)
                if len(seen) == len(expected):
                    announced = True
                    if not args.quiet:
                        sys.stderr.write(f"all {len(expected)} nodes discovered "
                                         f"({time.monotonic() - wall0:.1f} s); logs in "
                                         f"{log_dir}\n")
                elif time.monotonic() - wall0 > 60.0:
                    missing = sorted(set(expected) - seen)
                    raise RuntimeError(f"nodes not discovered after 60 s: {missing}")
            if monitor.first_tick_wall is None and time.monotonic() - last_ready > 0.2:
                last_ready = time.monotonic()
                if monitor.graph_ready(bool(args.record)):
                    monitor.announce_ready()
            now = time.monotonic()
            if now - last_progress > 0.1:
                last_progress = now
                progress.update(monitor.sim_time, monitor.wall_since_first_tick(),
                                monitor.status_text())
            if clock_proc.poll() is not None:
                if clock_proc.returncode != 0:
                    raise RuntimeError(f"sim_clock exited with code {clock_proc.returncode}")
                break
        progress.close()
        # let the last messages arrive, then summarise
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        summary = monitor.summary()
        summary["design"] = args.design
        summary["mission"] = args.mission
        summary["mission_amplitude_rad"] = amplitude
        summary["predicted"] = pred
        summary["voltage_limit_v"] = vlim
        summary["mode"] = "lockstep" if args.rtf == 0 else f"real_time x{args.rtf:g}"
        summary["stopped_by"] = ("signal " + signal.Signals(stop["sig"]).name
                                 if stop["sig"] else "duration")
        summary["log_dir"] = str(log_dir)
    finally:
        _stop_children(children)
        if stop["sig"] is None:
            signal.signal(signal.SIGINT, old[0])
            signal.signal(signal.SIGTERM, old[1])
        monitor.destroy_node()
        rclpy.try_shutdown()
    if args.record:
        summary["recording"] = str(args.record)
    return summary


def _stop_children(children: list[tuple[str, Any, Any]]) -> None:
    """SIGINT every node (the recorder last, so it keeps the final messages), then wait."""
    order = [c for c in children if c[0] != "fin_recorder"] + [
        c for c in children if c[0] == "fin_recorder"]
    for group in (order[:-1] if order and order[-1][0] == "fin_recorder" else order,
                  [c for c in order if c[0] == "fin_recorder"]):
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


def _print_summary(s: dict[str, Any]) -> None:
    pred = s.get("predicted", {})
    print(f"fin_sim summary ({s.get('mode')}, design {s.get('design')}, mission "
          f"{s.get('mission')}, stopped by {s.get('stopped_by')})")
    print(f"  simulated {s['sim_time_s']:.2f} s in {s['wall_time_s']:.2f} s wall: "
          f"real-time factor {s['real_time_factor']:.2f}")
    print(f"  physics core: resonance {pred.get('resonance_hz', float('nan')):.3f} Hz, flap "
          f"amplitude at {s.get('voltage_limit_v', float('nan')):g} V "
          f"{math.degrees(pred.get('flapping_amplitude_rad', float('nan'))):.2f} deg")
    for side, f in s["fins"].items():
        print(f"  fin {side}: mode {f['mode']}, resonance found {f['resonance_hz']:.3f} Hz "
              f"(locked at t={f['locked_at_s']:.1f} s), drive {f['drive_frequency_hz']:.3f} Hz "
              f"{f['drive_amplitude_v']:.2f} V, flap amplitude "
              f"{math.degrees(f['flapping_amplitude_rad']):.2f} deg (target "
              f"{math.degrees(f['target_amplitude_rad']):.2f}), mean thrust "
              f"{f['mean_thrust_n'] * 1e3:.4f} mN")
    v = s["vehicle"]
    print(f"  vehicle: final speed {v['final_speed_m_s'] * 100:.2f} cm/s, distance "
          f"{v['distance_m'] * 100:.1f} cm, yaw {math.degrees(v['final_yaw_rad']):.1f} deg, "
          f"yaw rate {math.degrees(v['mean_yaw_rate_rad_s']):.3f} deg/s")
    from ipmc_fin_ros.recording.analysis import DIAGNOSTIC_LEVELS

    diags = s.get("diagnostics", {})
    not_ok = {n: d for n, d in diags.items() if d["worst_level"] > 0}
    if not diags:
        print("  diagnostics: none received")
    elif not not_ok:
        print(f"  diagnostics: {len(diags)} statuses, all OK throughout")
    for name, d in sorted(not_ok.items()):
        level = DIAGNOSTIC_LEVELS.get(d["worst_level"], str(d["worst_level"]))
        now = "" if d["level"] == d["worst_level"] else f"; at the end: {d['message']}"
        print(f"  diagnostics: {name}: {level} {d['worst_message']}{now}")
    if "recording" in s:
        print(f"  recording: {s['recording']}")
    print(f"  trajectory digest {s['digest'][:16]}; logs {s['log_dir']}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fin_sim``; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        summary = run(args)
    except ConfigError as exc:
        print(f"fin_sim: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"fin_sim: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary, sort_keys=True, default=float))
    else:
        _print_summary(summary)
    return 0


__all__ = ["main", "build_parser", "run"]


if __name__ == "__main__":
    raise SystemExit(main())
