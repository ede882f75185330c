"""The guidance on the vehicle model alone: a fin-and-drive surrogate and a closed-loop runner.

:class:`FinDriveSurrogate` stands for one ``fin_drive`` + ``fin_plant`` pair, derived from the
physics core (no fitted numbers), as the drive behaves once locked to the resonance:

* the drive writes one waveform per tick, from the samples of the tick before: it takes a new
  amplitude target at the end of each lock-in window (two periods) among them, asks for the
  voltage ``V = V_lim tan(a) / tan(a_max)`` (the tip deflection is linear in the voltage, the flap
  angle its arctangent), clipped at the voltage limit, and slews its output at the slew rate;
  enabling it sets the target at once (it knows its resonance); a command older than the command
  timeout, or ``enable = false``, sends it to 0 V at once;
* the flapping amplitude follows the voltage's steady amplitude through the first wet mode's
  envelope, a first-order lag ``1 / (xi w_r)``;
* the thrust and its moment about the root are the blade model's cycle means at that amplitude and
  the fin's forward speed, plus the ripple of the instantaneous thrust at twice the flapping
  frequency averaged over each substep (a tick is not a whole number of periods, so the tick-mean
  thrust that the vehicle gets from the real plant ripples too);
* optionally: no thrust during the first ``start_delay`` seconds (the drive's identification
  sweep), and a thrust scale (a fin that differs from the model the guidance uses).

What it leaves out: the drive's own transients after large amplitude steps (its gain estimate
during the fin's ring-down), which the guidance avoids by limiting how fast a command may fall
(docs/guidance.md shows the in-process drive's response against this one).

:func:`simulate` runs a :class:`~ipmc_fin_ros.guidance.core.GuidanceCore` with two surrogates and
the :class:`~ipmc_fin_ros.vehicle.Vehicle3DOF`, with the graph's one-tick delays: the guidance's
command of tick k drives the fin over ``[t_(k+1), t_(k+2)]``, whose mean wrench moves the vehicle
over ``[t_(k+2), t_(k+3)]``, whose odometry the guidance reads at tick k + 4.

``python -m ipmc_fin_ros.guidance.surrogate --help`` runs a mission and prints its summary.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.guidance.control import SIDES
from ipmc_fin_ros.guidance.model import DriveModel, GuidanceModel, ThrustMap
from ipmc_fin_ros.sim.plant_logic import fin_wrench
from ipmc_fin_ros.sim.values import FinCommandValue, OdomValue, WaterVelocityValue
from ipmc_fin_ros.vehicle import FinWrench, Vehicle3DOF, VehicleParams

Array = NDArray[np.float64]
#: Flap rate below which the surrogate's fin is still [rad/s] (the blade model's threshold for
#: a moving flap, ``physics.blade``). With the pitch proportional to the flap the thrust of a
#: tiny flap is tiny anyway (the map holds its 1e-3 ``a_max`` value, ~2e-7 of the largest, below).
PITCH_EPS = 1.0e-12


class FinDriveSurrogate:
    """One fin with its locked drive (see the module docstring).

    Parameters
    ----------
    drive : DriveModel
        The fin's drive (limits, lags).
    thrust_map : ThrustMap
        The fin's thrust at resonance.
    thrust_scale : float
        Multiplies the thrust and its moment (1: the model itself).
    start_delay : float
        No output before this time [s] (the drive's identification).
    ripple : bool
        Add the tick-mean ripple of the instantaneous thrust.
    phase : float
        Initial flapping phase [rad] (the ripple's phase).
    substep : float
        Internal step [s].
    command_timeout : float
        Commands older than this are ignored (0 V) [s].
    """

    def __init__(self, drive: DriveModel, thrust_map: ThrustMap, thrust_scale: float = 1.0,
                 start_delay: float = 0.0, ripple: bool = True, phase: float = 0.0,
                 substep: float = 0.02, command_timeout: float = 0.5) -> None:
        if not (math.isfinite(thrust_scale) and thrust_scale >= 0):
            raise ConfigError("thrust_scale", f"must be >= 0, got {thrust_scale!r}")
        if not (math.isfinite(substep) and substep > 0):
            raise ConfigError("substep", f"must be > 0 s, got {substep!r}")
        self.drive = drive
        self.map = thrust_map
        self.scale = float(thrust_scale)
        self.start_delay = float(start_delay)
        self.ripple = ripple
        self.substep = float(substep)
        self.command_timeout = float(command_timeout)
        self.t = 0.0
        self.phase = float(phase)
        self.command: FinCommandValue | None = None
        self.command_time = -math.inf
        self.voltage_target = 0.0
        self.voltage = 0.0
        self.amplitude = 0.0
        self.saturated = False
        self._next_window = 0.0
        self._was_active = False
        self._tan_max = math.tan(drive.amplitude_max)

    def set_command(self, command: FinCommandValue | None) -> None:
        """The command the drive holds at its step now (``None``: none arrived this tick)."""
        if command is not None:
            self.command = command
            self.command_time = self.t

    def _active(self) -> bool:
        c = self.command
        return (c is not None and c.enable and self.t - self.command_time <= self.command_timeout
                and self.t >= self.start_delay)

    def _goal_voltage(self) -> float:
        c = self.command
        d = self.drive
        if c is None or not self._active():
            self.saturated = False
            return 0.0
        v = d.voltage_limit * math.tan(min(max(c.amplitude, 0.0), 1.5)) / self._tan_max
        self.saturated = v > d.voltage_limit * (1 + 1e-9)
        return min(v, d.voltage_limit)

    def _slew(self, v: float, target: float, span: float) -> float:
        step = self.drive.slew_rate * max(span, 0.0)
        return v + min(max(target - v, -step), step)

    def _drive_step(self, dt: float) -> None:
        """The drive's step at ``t``: decide the voltage for ``[t, t + dt]``.

        It has processed the samples of ``[t - dt, t]``; one waveform per tick, as ``fin_drive``
        writes it.
        """
        d = self.drive
        if not self._active():
            # disabled, stale or still identifying: zero volts at once
            self.voltage = self.voltage_target = 0.0
            self._was_active = False
            return
        if not self._was_active:
            # enabling a drive that knows its resonance sets the target at once
            self._was_active = True
            self.voltage_target = self._goal_voltage()
            self._next_window = self.t + d.window
            self.voltage = self._slew(self.voltage, self.voltage_target, dt)
            return
        # a new target at each lock-in window that ended among the processed samples
        t_cur = self.t - dt
        v = self.voltage
        while self._next_window <= self.t + 1e-12:
            v = self._slew(v, self.voltage_target, self._next_window - t_cur)
            t_cur = self._next_window
            self.voltage_target = self._goal_voltage()
            self._next_window += d.window
        self.voltage = self._slew(v, self.voltage_target, self.t - t_cur)

    def advance(self, dt: float, speed: float) -> tuple[float, float]:
        """Run over ``[t, t + dt]`` at forward ``speed`` [m/s]: mean thrust [N] and moment [N m].

        The drive's step at ``t`` (with the command last set) fixes the voltage for the interval;
        the flapping envelope, the thrust and its ripple are integrated in substeps.
        """
        d, tm = self.drive, self.map
        self._drive_step(dt)
        n = max(1, math.ceil(dt / self.substep - 1e-9))
        h = dt / n
        lag = 1.0 - math.exp(-h / d.envelope_time_constant)
        w = 2.0 * math.pi * tm.frequency_hz
        r_t = tm.centre_of_thrust
        col = tm.at_speed(speed)
        a_ss = math.atan(self._tan_max * self.voltage / d.voltage_limit)
        thrust = moment = 0.0
        for _ in range(n):
            a0 = self.amplitude
            self.amplitude = a0 + (a_ss - a0) * lag
            a_mid = 0.5 * (a0 + self.amplitude)
            # a fin still below 1e-12 rad/s (the proportional pitch dies with the flap: the
            # map's value at its smallest amplitude is negligible, docs/blade.md §2)
            tt, mm, rr = col.values(a_mid if a_mid * w > PITCH_EPS else 0.0)
            if self.ripple:
                p1 = self.phase
                p2 = p1 + w * h
                cm = (math.sin(2 * p2) - math.sin(2 * p1)) / (2 * (p2 - p1))
                tt += rr * cm
                mm += rr * r_t * cm
            self.phase = math.fmod(self.phase + w * h, 2 * math.pi)
            thrust += tt
            moment += mm
        self.t += dt
        return self.scale * thrust / n, self.scale * moment / n


def surrogates(model: GuidanceModel, thrust_scale: Mapping[str, float] | None = None,
               start_delay: float = 0.0, ripple: bool = True,
               phases: Mapping[str, float] | None = None) -> dict[str, FinDriveSurrogate]:
    """A surrogate per side, from the guidance's own model (optionally mismatched)."""
    ts = dict(thrust_scale or {})
    ph = dict(phases or {})
    return {s: FinDriveSurrogate(model.drive, model.thrust_map, ts.get(s, 1.0), start_delay,
                                 ripple, ph.get(s, 0.0)) for s in SIDES}


@dataclass
class Track:
    """A closed-loop run, one row per tick (SI, ENU / FLU).

    Attributes
    ----------
    t, x, y, yaw, u, v, r : ndarray
        Time [s], position [m], ENU yaw [rad], body velocity over ground [m/s], yaw rate [rad/s].
    heading_setpoint, speed_setpoint : ndarray
        The guidance's setpoints (NaN when it had none) [rad], [m/s].
    amplitude_command, amplitude, thrust : dict of ndarray
        Per side: commanded and actual flapping amplitude [rad], tick-mean thrust [N].
    mode : list of str
        The guidance law's mode per tick.
    arrivals : list of dict
        The guidance's waypoint events (:meth:`GuidanceCore.arrivals`).
    """

    t: Array
    x: Array
    y: Array
    yaw: Array
    u: Array
    v: Array
    r: Array
    heading_setpoint: Array
    speed_setpoint: Array
    amplitude_command: dict[str, Array]
    amplitude: dict[str, Array]
    thrust: dict[str, Array]
    mode: list[str] = field(default_factory=list)
    arrivals: list[dict[str, Any]] = field(default_factory=list)


def simulate(core: Any, vehicle: VehicleParams, fins: Mapping[str, FinDriveSurrogate],
             duration: float, step: float = 0.1,
             events: Sequence[tuple[float, str, Any]] = (),
             start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
             relative_speed: bool = True, max_substep: float = 0.05) -> Track:
    """Run ``core`` over ``duration`` [s] with the surrogate fins and the vehicle model.

    Parameters
    ----------
    core : GuidanceCore
        The guidance (any core with the same ports).
    vehicle : VehicleParams
        The body (its ``current`` is the water current).
    fins : mapping
        ``left`` / ``right`` -> :class:`FinDriveSurrogate`.
    duration : float
        Simulated time [s].
    step : float
        The tick [s].
    events : sequence
        ``(t, port, value)``: from the first tick after ``t`` the input ``port`` holds ``value``
        (e.g. ``(30.0, "setpoint", HeadingSpeedValue(...))``).
    start_pose : tuple
        Initial ``(x, y, yaw)`` in ``odom`` [m, rad] (at rest over ground).
    relative_speed : bool
        The fins' free stream is the surge speed relative to the water (False: over ground, as
        ``fin_plant`` reads it from the odometry today).
    max_substep : float
        The vehicle's longest RK4 step [s] (its time constants here are seconds).

    Returns
    -------
    Track
        One row per tick.
    """
    veh = Vehicle3DOF(vehicle, max_substep=max_substep)
    veh.set_pose_enu(*start_pose)
    step_ns = int(round(step * 1e9))
    n = int(round(duration / step))
    cols: dict[str, list[float]] = {k: [] for k in ("t", "x", "y", "yaw", "u", "v", "r", "hs",
                                                    "us")}
    amp_c: dict[str, list[float]] = {s: [] for s in SIDES}
    amp: dict[str, list[float]] = {s: [] for s in SIDES}
    thr: dict[str, list[float]] = {s: [] for s in SIDES}
    modes: list[str] = []
    outs: list[dict[str, Any]] = []
    wrench_prev: dict[str, FinWrench] = {s: FinWrench() for s in SIDES}
    latest: dict[str, Any] = {}
    pending = sorted(events, key=lambda e: e[0])
    odom: OdomValue | None = None
    water = WaterVelocityValue()
    thrust_now = {s: 0.0 for s in SIDES}
    for k in range(n + 1):
        t = k * step
        while pending and pending[0][0] < t - 1e-12:
            _, port, value = pending.pop(0)
            latest[port] = value
        inputs = dict(latest)
        if odom is not None:
            inputs["odom"] = odom
            inputs["water_velocity"] = water
        out = core.step(k * step_ns, step if k > 0 else 0.0, inputs)
        outs.append(out)
        if k > 0:
            cmds = outs[k - 2] if k >= 2 else {}
            speed = veh.relative_velocity_flu()[0] if relative_speed else veh.state.u
            wrench_now = {}
            for s in SIDES:
                fins[s].set_command(cmds.get(f"command_{s}"))
                th, mo = fins[s].advance(step, max(speed, 0.0))
                thrust_now[s] = th
                w = fin_wrench(s, th, 0.0, mo, fins[s].map.centre_of_thrust)
                wrench_now[s] = FinWrench(w.force, w.torque)
            veh.step(step, wrench_prev)
            wrench_prev = wrench_now
        st = veh.state
        odom = OdomValue(x=st.x, y=st.y, yaw=st.yaw, u=st.u, v=st.v, r=st.r)
        u_r, v_r = veh.relative_velocity_flu()
        water = WaterVelocityValue(u=u_r, v=v_r, r=st.r)
        law = getattr(core, "law_output", None)
        for key, val in (("t", t), ("x", st.x), ("y", st.y), ("yaw", st.yaw), ("u", st.u),
                         ("v", st.v), ("r", st.r),
                         ("hs", law.heading if law is not None else math.nan),
                         ("us", law.speed if law is not None else math.nan)):
            cols[key].append(val)
        modes.append(law.mode if law is not None else getattr(core, "mode", ""))
        for s in SIDES:
            c = out.get(f"command_{s}")
            amp_c[s].append(c.amplitude if c is not None and c.enable else 0.0)
            amp[s].append(fins[s].amplitude)
            thr[s].append(thrust_now[s])
    arr = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    return Track(t=arr["t"], x=arr["x"], y=arr["y"], yaw=arr["yaw"], u=arr["u"], v=arr["v"],
                 r=arr["r"], heading_setpoint=arr["hs"], speed_setpoint=arr["us"],
                 amplitude_command={s: np.asarray(v) for s, v in amp_c.items()},
                 amplitude={s: np.asarray(v) for s, v in amp.items()},
                 thrust={s: np.asarray(v) for s, v in thr.items()}, mode=modes,
                 arrivals=core.arrivals() if hasattr(core, "arrivals") else [])


# ------------------------------------------------------------------------------------ CLI
def _pair(text: str, name: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(name, f"expected two numbers A,B, got {text!r}") from None
    return a, b


def main(argv: list[str] | None = None) -> int:
    """Run a mission on the surrogate and print its summary (``--help``)."""
    ap = argparse.ArgumentParser(
        prog="python -m ipmc_fin_ros.guidance.surrogate",
        description="Run a guidance mission on the vehicle model with surrogate fins and drives "
                    "(no ROS) and print a summary.")
    ap.add_argument("--design", default="gomphosus_varius")
    ap.add_argument("--vehicle", default="", help="vehicle YAML (default config/vehicle.yaml)")
    ap.add_argument("--mission", default="heading:30")
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds")
    ap.add_argument("--step", type=float, default=0.1, help="tick [s]")
    ap.add_argument("--voltage-limit", type=float, default=6.0)
    ap.add_argument("--current", default="", help="water current E,N in odom [m/s]")
    ap.add_argument("--current-walk", default="", help="random walk STD,TIME_CONSTANT [m/s, s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--thrust-scale", default="", help="L,R: the true fins' thrust vs the model")
    ap.add_argument("--start-delay", type=float, default=0.0,
                    help="no thrust before this time [s] (the drives' identification)")
    ap.add_argument("--set", action="append", default=[], metavar="PARAM=VALUE",
                    help="a guidance parameter (YAML value), e.g. heading.integral=false")
    ap.add_argument("--plot", default="", help="PNG of the track and the heading")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        summary = _run_cli(args)
    except ConfigError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    if args.json:
        print(json.dumps(summary, indent=1, default=float))
    else:
        for k, v in summary.items():
            print(f"{k}: {v}")
    return 0


def _run_cli(args: argparse.Namespace) -> dict[str, Any]:
    from ipmc_fin_ros import yamlio
    from ipmc_fin_ros.guidance.core import GuidanceCore
    from ipmc_fin_ros.guidance.summary import (
        final_yaw_rate_rad_s,
        plot_track,
        waypoint_arrivals,
    )
    from ipmc_fin_ros.physics import load_design
    from ipmc_fin_ros.vehicle import WaterCurrent, load_vehicle_params

    params: dict[str, Any] = {"design": args.design, "mission": args.mission,
                              "voltage_limit": args.voltage_limit, "step_period": args.step}
    for item in args.set:
        key, sep, val = item.partition("=")
        if not sep:
            raise ConfigError("--set", f"expected PARAM=VALUE, got {item!r}")
        params[key] = yamlio.safe_load(val)
    vp = load_vehicle_params(args.vehicle or None)
    if args.current or args.current_walk:
        vel = _pair(args.current, "--current") if args.current else (0.0, 0.0)
        std, tau = _pair(args.current_walk, "--current-walk") if args.current_walk else \
            (0.0, 300.0)
        vp = vp.replace(current=WaterCurrent(vel, std, tau, args.seed))
    core = GuidanceCore(params, design=load_design(args.design), vehicle=vp)
    model = core.ensure_model()           # the surrogate fins need it (even for a preset)
    scale = dict(zip(SIDES, _pair(args.thrust_scale, "--thrust-scale"))) if args.thrust_scale \
        else None
    fins = surrogates(model, scale, args.start_delay)
    tr = simulate(core, vp, fins, args.duration, args.step)
    out: dict[str, Any] = {
        "design": args.design, "mission": args.mission, "duration_s": args.duration,
        "model": model.summary(core.cruise_speed),
        "gains": {"yaw_rate_bandwidth_rad_s": core.gains.yaw_rate_bandwidth,
                  "heading_gain_1_s": core.gains.heading_gain,
                  "yaw_rate_limit_at_cruise_rad_s": core.gains.yaw_rate_limit,
                  "speed_bandwidth_rad_s": core.gains.speed_bandwidth},
        "cruise_speed_m_s": core.cruise_speed, "stable_speed_m_s": core.stable_speed,
        "min_speed_m_s": core.min_speed,
        "final_x_m": float(tr.x[-1]), "final_y_m": float(tr.y[-1]),
        "final_yaw_deg": math.degrees(float(tr.yaw[-1])),
        "final_yaw_rate_rad_s": final_yaw_rate_rad_s(tr.t, tr.yaw),
        "final_speed_m_s": float(tr.u[-1]),
    }
    wps = core.waypoints()
    if wps:
        out["waypoints"] = waypoint_arrivals(tr.t, tr.x, tr.y, wps)
        out["final_distance_to_last_point_m"] = math.hypot(tr.x[-1] - wps[-1][0],
                                                           tr.y[-1] - wps[-1][1])
    if core.spec.kind == "heading":
        last = core.spec.schedule[-1]
        err = np.degrees(np.angle(np.exp(1j * (last.heading - tr.yaw))))
        after = tr.t >= last.t
        outside = np.nonzero(np.abs(err[after]) > 0.5)[0]
        out["heading_error_final_deg"] = float(err[-1])
        out["heading_settle_0p5deg_s"] = (float(tr.t[after][outside[-1]] - last.t)
                                          if outside.size else 0.0)
        sign = 1.0 if err[after][0] >= 0.0 else -1.0      # the side the error starts on
        out["heading_overshoot_deg"] = float(max(0.0, -np.min(sign * err[after])))
        late = tr.t > tr.t[-1] - 60.0
        out["speed_mean_last_60s_m_s"] = float(np.mean(tr.u[late]))
    if args.plot:
        plot_track(args.plot, tr.t, tr.x, tr.y, tr.yaw, heading_setpoint=tr.heading_setpoint,
                   waypoints=wps or None, title=f"{args.design}, {args.mission}")
        out["plot"] = args.plot
    return out


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["FinDriveSurrogate", "Track", "main", "simulate", "surrogates"]
