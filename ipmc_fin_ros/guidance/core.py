"""``GuidanceCore``: missions, heading / speed / waypoint guidance and the fin commands (no rclpy).

The pure core of the ``guidance`` node, in the shape of :mod:`ipmc_fin_ros.core`::

    outputs_k = core.step(now_ns=t_k, dt, inputs={"odom": OdomValue of t_(k-1), ...})

Inputs (topics relative to the vehicle's namespace):

* ``odom`` (``vehicle/odom``, ``nav_msgs/Odometry`` -> :class:`~ipmc_fin_ros.sim.values.OdomValue`),
  required: the pose and the velocity over ground;
* ``water_velocity`` (``vehicle/water_velocity``, ``geometry_msgs/TwistStamped`` ->
  :class:`~ipmc_fin_ros.sim.values.WaterVelocityValue`), required: the body's velocity through
  the water (what a DVL in water-track mode or a flow sensor measures; in still water the
  odometry's twist) — the fins' free stream, the drag and the Munk moment act on it;
* ``goal_pose`` (``goal_pose``, ``geometry_msgs/PoseStamped`` ->
  :class:`~ipmc_fin_ros.guidance.values.GoalPoseValue`), optional: go to the point and keep
  station there;
* ``setpoint`` (``guidance/setpoint``, ``ipmc_fin_msgs/HeadingSpeed`` ->
  :class:`~ipmc_fin_ros.guidance.values.HeadingSpeedValue`), optional: hold a heading and speed.

A new goal or setpoint (one that differs from the last on its port) replaces the mission.

Outputs: ``command_left`` / ``command_right`` (``fin/<side>/mission_command``, the drives' mission
input, ``ipmc_fin_msgs/FinCommand`` -> :class:`~ipmc_fin_ros.sim.values.FinCommandValue`) at every
tick — with the mission ``goal`` (or ``none``), before any goal or setpoint, ``enable = false``
(the fins off; a user's ``fin/<side>/command`` overrides the mission in the drive); and
``target`` (``guidance/target``, ``PoseStamped``: the point steered to, or the vehicle's own
position in heading mode, with the heading setpoint as orientation) in closed loop.

The model (:func:`~ipmc_fin_ros.guidance.model.guidance_model`, a few seconds of blade-element
tabulation) is built when the first closed-loop mission needs it: at start-up for a closed-loop
mission, at the first goal or setpoint otherwise.

The open-loop presets (``cruise``, ``turn_left``, ``turn_right``) send exactly what
:class:`ipmc_fin_ros.sim.mission.Mission` sends for the same parameters at the same ticks.
Deterministic: no clock but ``now_ns``, no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ipmc_fin_ros.core import OK, WARN, Diagnostic, Port, StepCore
from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.guidance.control import SIDES, ControlOutput, FinController, design_gains, wrap_pi
from ipmc_fin_ros.guidance.law import (
    HeadingSchedule,
    LawOutput,
    LineOfSight,
    StationKeeper,
    WaypointFollower,
)
from ipmc_fin_ros.guidance.missions import HeadingStep, MissionSpec, Waypoint, parse_mission
from ipmc_fin_ros.guidance.model import GuidanceModel, guidance_model
from ipmc_fin_ros.guidance.values import GoalPoseValue, HeadingSpeedValue
from ipmc_fin_ros.params import GUIDANCE, validate_all
from ipmc_fin_ros.physics.design import FinDesign
from ipmc_fin_ros.sim.mission import Mission
from ipmc_fin_ros.sim.values import FinCommandValue, OdomValue, WaterVelocityValue
from ipmc_fin_ros.vehicle import VehicleParams

NAN = float("nan")
#: Seconds without odometry in closed loop before the status is WARN.
ODOM_GRACE = 1.0
#: Lookahead (and default acceptance radius) in units of ``U / k_psi`` at least: the path loop's
#: bandwidth ``U / Delta`` this factor below the heading loop's (as ``k_psi = w_r / 4``).
LOOKAHEAD_SEPARATION = 4.0
#: Missions that wait for a goal or a setpoint (the fins off meanwhile).
IDLE = ("none", "goal")


class GuidanceCore(StepCore):
    """Guidance of a two-fin vehicle (see the module docstring).

    Parameters
    ----------
    params : mapping, optional
        Values of :data:`~ipmc_fin_ros.guidance.params.GUIDANCE` (validated; unknown names are
        refused).
    design : FinDesign, optional
        Fin design (default: the ``design`` parameter's).
    vehicle : VehicleParams, optional
        Vehicle (default: the ``vehicle_config`` parameter's file).
    model : GuidanceModel, optional
        A prebuilt model (overrides ``design``, ``vehicle`` and the amplitude parameters).

    Raises
    ------
    ConfigError
        A parameter or the mission is invalid.
    """

    inputs = (
        Port("odom", "vehicle/odom", "Odometry", scope="vehicle"),
        Port("water_velocity", "vehicle/water_velocity", "TwistStamped", scope="vehicle"),
        Port("goal_pose", "goal_pose", "PoseStamped", scope="vehicle", required=False),
        Port("setpoint", "guidance/setpoint", "HeadingSpeed", scope="vehicle", required=False),
    )
    outputs = (
        Port("command_left", "fin/left/mission_command", "FinCommand", scope="vehicle"),
        Port("command_right", "fin/right/mission_command", "FinCommand", scope="vehicle"),
        Port("target", "guidance/target", "PoseStamped", scope="vehicle"),
    )

    def __init__(self, params: Mapping[str, Any] | None = None, *,
                 design: FinDesign | None = None, vehicle: VehicleParams | None = None,
                 model: GuidanceModel | None = None) -> None:
        p = validate_all(GUIDANCE, dict(params or {}))
        self.params = p
        self.spec = parse_mission(p["mission"])
        self.fins = list(p["fins"])
        self.objective = str(p["mission_objective"])
        self.frequency = float(p["mission_frequency"])
        self._design, self._vehicle = design, vehicle
        self.model: GuidanceModel | None = model
        self._preset = Mission("none", p["mission_amplitude"], self.frequency,
                               p["mission_turn_ratio"])
        self._odom: OdomValue | None = None
        self._water: WaterVelocityValue | None = None
        self._odom_t = NAN
        self._last_goal: GoalPoseValue | None = None
        self._last_setpoint: HeadingSpeedValue | None = None
        self._refused = 0
        self._refusal = ""
        self._bad_odom = 0
        self._t = 0.0
        self._t_start = 0.0
        self.law_output: LawOutput | None = None
        self._law: Any = None
        self._ready = False          # the model and what derives from it are built
        if not self.spec.open_loop and self.spec.kind not in IDLE:
            self.ensure_model()
        self._start(self.spec, 0.0)

    def ensure_model(self) -> GuidanceModel:
        """The model, built with everything derived from it on the first call.

        A closed-loop mission needs it (the constructor builds it for one); an open-loop preset
        or the ``goal`` mode build it at the first goal or setpoint.

        Raises
        ------
        ConfigError
            Fins other than ``[left, right]``, or an objective that ignores the amplitude.
        """
        p = self.params
        if self.fins != list(SIDES):
            raise ConfigError("fins", "closed-loop guidance steers with both fins: fins must be "
                              f"[left, right], got {self.fins}")
        if self.objective not in ("", "amplitude"):
            raise ConfigError("mission_objective", "closed-loop guidance commands the flapping "
                              "amplitude: the objective must be empty or amplitude, got "
                              f"{self.objective!r}")
        if self.model is None:
            from ipmc_fin_ros.physics import load_design
            from ipmc_fin_ros.vehicle import load_vehicle_params

            design = self._design if self._design is not None else load_design(p["design"])
            vehicle = self._vehicle if self._vehicle is not None else load_vehicle_params(
                p["vehicle_config"] or None)
            self.model = guidance_model(design, vehicle, p["voltage_limit"],
                                        p["amplitude_margin"], p["amplitude_floor"])
        if not hasattr(self, "controller"):
            model = self.model
            self.max_speed = model.max_speed()
            self.min_speed = model.min_speed()
            # the yaw loop first (its bandwidth does not depend on the speed), then the cruise
            # speed: cruise_fraction of the top speed, but not where the body diverges faster
            # than the yaw loop answers
            w_r = design_gains(model, p["step_period"], p["heading.bandwidth"],
                               operating_speed=0.0).yaw_rate_bandwidth
            self.stable_speed = model.stable_speed(w_r)
            self.cruise_speed = (p["speed"] if p["speed"] > 0 else min(
                p["cruise_fraction"] * self.max_speed, self.stable_speed))
            self.gains = design_gains(
                model, p["step_period"], p["heading.bandwidth"], p["heading.gain"],
                p["heading.rate_limit_fraction"], p["speed.bandwidth"], p["heading.integral"],
                p["speed.integral"], p["anti_windup"], operating_speed=self.cruise_speed,
                munk_feedforward=p["munk_feedforward"])
            self.controller = FinController(model, self.gains)
            self._ready = True
            self.acceptance_radius, self.lookahead = self._distances(self.spec)
            self.surge_time_constant = model.surge_time_constant(self.cruise_speed)
        return self.model

    def _distances(self, spec: MissionSpec) -> tuple[float, float]:
        """Default acceptance radius and lookahead of a mission [m].

        Both the larger of the turning radius at its speed (the mission's, else the cruise
        speed) and ``4 U / k_psi``, unless the parameters set them: a leg's turn towards the next
        starts that far before its point, so that the vehicle does not overshoot the corner by a
        turning radius; and the line of sight's path loop (bandwidth ~ ``U / Delta``) stays a
        factor four below the heading loop ``k_psi``, as the heading loop is below the yaw-rate
        loop. (With the pitch proportional to the flap the fish fins turn tightly at their low
        cruise speed, 5 cm for Gomphosus: a lookahead of one turning radius there put the path
        loop at the heading loop's bandwidth and the vehicle weaved -50..+65 deg about the legs.)
        """
        p = self.params
        speed = spec.speed if math.isfinite(spec.speed) else self.cruise_speed
        dist = max(self.turn_radius(speed), LOOKAHEAD_SEPARATION * speed / self.gains.heading_gain)
        return (p["waypoint.acceptance_radius"] or dist, p["los.lookahead"] or dist)

    def turn_radius(self, speed: float) -> float:
        """Radius of the guidance's tightest turn at ``speed``: ``speed / r_lim(speed)`` [m].

        ``r_lim`` is the yaw-rate demand's limit, ``heading.rate_limit_fraction`` x the largest
        steady yaw rate at that speed; a speed without turning authority gives 100 m.
        """
        m = self.ensure_model()
        r = self.gains.rate_limit_fraction * m.max_yaw_rate(speed)
        return min(speed / r, 100.0) if r > 0 else 100.0

    # ------------------------------------------------------------------ missions
    @property
    def mode(self) -> str:
        """``idle``, ``open_loop``, ``heading``, ``waypoints`` or ``hold``."""
        return self._mode

    def _start(self, spec: MissionSpec, t: float) -> None:
        self.spec = spec
        self._t_start = t
        self.law_output = None
        self._law = None
        if spec.kind in IDLE:
            self._mode = "idle"
            return
        if spec.open_loop:
            self._mode = "open_loop"
            self._preset = Mission(spec.kind, self.params["mission_amplitude"], self.frequency,
                                   self.params["mission_turn_ratio"])
            return
        self.ensure_model()
        self.controller.reset()
        if spec.kind == "heading":
            self._mode = "heading"
            self._law = HeadingSchedule(spec.schedule, self.cruise_speed, t0=t)
        elif spec.kind in ("waypoints", "hold"):
            self._mode = spec.kind
            self.acceptance_radius, self.lookahead = self._distances(spec)
            wps = spec.resolved_waypoints(self.acceptance_radius, self.cruise_speed)
            los = LineOfSight(self.lookahead, self.params["los.integral_gain"])
            if spec.kind == "hold":
                w = wps[0]
                self._law = StationKeeper(
                    point=(w.x, w.y), radius_in=w.radius,
                    radius_out=self.params["station.exit_factor"] * w.radius, speed=w.speed,
                    time_constant=self.surge_time_constant, los=los)
            else:
                self._law = WaypointFollower(
                    wps, spec.end, los, self.surge_time_constant,
                    hold_radius_factor=self.params["station.exit_factor"])
        else:  # pragma: no cover - parse_mission only returns known kinds
            raise ConfigError("mission", f"unsupported kind {spec.kind!r}")

    def _on_goal(self, goal: GoalPoseValue, t: float) -> None:
        if not goal.finite:
            self._refused += 1
            self._refusal = f"goal ({goal.x}, {goal.y}) is not finite"
            return
        self._start(MissionSpec(kind="hold", name="goal_pose",
                                waypoints=(Waypoint(goal.x, goal.y),), source="goal_pose"), t)

    def _on_setpoint(self, sp: HeadingSpeedValue, t: float) -> None:
        speed = sp.speed
        if math.isfinite(speed) and not 0.0 <= speed <= 2.0:
            self._refused += 1
            self._refusal = f"speed setpoint {speed:g} m/s outside [0, 2] m/s"
            return
        if math.isinf(sp.heading):
            self._refused += 1
            self._refusal = "heading setpoint is infinite"
            return
        heading = sp.heading
        if math.isnan(heading):
            if self.law_output is not None:
                heading = self.law_output.heading
            elif self._odom is not None:
                heading = self._odom.yaw
            else:
                heading = 0.0
        self._start(MissionSpec(kind="heading", name="setpoint",
                                schedule=(HeadingStep(0.0, heading, speed),),
                                source="guidance/setpoint"), t)

    # ------------------------------------------------------------------ step
    def _command(self, enable: bool, amplitude: float) -> FinCommandValue:
        return FinCommandValue(enable=enable, amplitude=float(amplitude),
                               frequency=self.frequency, objective=self.objective)

    def _off(self) -> dict[str, Any]:
        return {f"command_{s}": FinCommandValue(enable=False, amplitude=0.0,
                                                frequency=self.frequency,
                                                objective=self.objective) for s in self.fins}

    def step(self, now_ns: int, dt: float, inputs: Mapping[str, Any]) -> dict[str, Any]:
        """Advance one tick (see :class:`ipmc_fin_ros.core.StepCore`)."""
        t = now_ns * 1e-9
        self._t = t
        odom = inputs.get("odom")
        if odom is not None:
            if all(math.isfinite(v) for v in (odom.x, odom.y, odom.yaw, odom.u, odom.v, odom.r)):
                self._odom = odom
                self._odom_t = t
            else:
                self._bad_odom += 1
        water = inputs.get("water_velocity")
        if water is not None:
            if all(math.isfinite(v) for v in (water.u, water.v, water.r)):
                self._water = water
            else:
                self._bad_odom += 1
        goal = inputs.get("goal_pose")
        if goal is not None and goal != self._last_goal:
            self._last_goal = goal
            self._on_goal(goal, t)
        sp = inputs.get("setpoint")
        if sp is not None and sp != self._last_setpoint:
            self._last_setpoint = sp
            self._on_setpoint(sp, t)
        if self._mode == "idle":
            return self._off()
        if self._mode == "open_loop":
            out: dict[str, Any] = {}
            for side in self.fins:
                c = self._preset.command(side, t)
                if c is not None:
                    out[f"command_{side}"] = (replace(c, objective=self.objective)
                                              if self.objective else c)
            return out
        o = self._odom
        if o is None:
            ctl = self.controller.hold(dt)
            return {f"command_{s}": self._command(True, ctl.amplitude[s]) for s in SIDES}
        law = self._law.update(t, o.x, o.y, o.yaw, dt) if self._mode != "heading" \
            else self._law.update(t)
        self.law_output = law
        cmds: dict[str, Any]
        if not law.enable:
            self.controller.reset()
            cmds = {f"command_{s}": self._command(False, 0.0) for s in SIDES}
        else:
            w = self._water
            u_r, v_r = (w.u, w.v) if w is not None else (o.u, o.v)
            # coasting (the point behind): back towards it, law.speed <= 0
            e_psi = wrap_pi(law.heading - o.yaw)
            ctl = self.controller.update(dt, e_psi, o.r, o.u, law.speed,
                                         water_surge=u_r, water_sway=v_r)
            cmds = {f"command_{s}": self._command(True, ctl.amplitude[s]) for s in SIDES}
        tx, ty = law.target if law.target is not None else (o.x, o.y)
        cmds["target"] = GoalPoseValue(tx, ty, law.heading, now_ns)
        return cmds

    # ------------------------------------------------------------------ status
    @property
    def control(self) -> ControlOutput:
        """The inner loops' last tick."""
        return self.controller.last

    def waypoints(self) -> list[tuple[float, float, float]]:
        """The mission's points as ``(x [m], y [m], acceptance radius [m])`` (empty if none).

        The radii are resolved as the guidance uses them (point, mission file, then the
        ``waypoint.acceptance_radius`` parameter or the turning radius at the mission's speed,
        :meth:`turn_radius`), so a
        summary (:func:`~ipmc_fin_ros.guidance.summary.waypoint_arrivals`) can use them.
        """
        if self.spec.kind not in ("waypoints", "hold") or not self._ready:
            return []
        return [(w.x, w.y, w.radius) for w in
                self.spec.resolved_waypoints(self.acceptance_radius, self.cruise_speed)]

    def set_params(self, values: Mapping[str, Any]) -> None:
        """Change run-time parameters in place; the rest are read-only.

        ``mission_amplitude``, ``mission_frequency``, ``mission_turn_ratio`` and
        ``mission_objective`` (a closed-loop mission keeps its state).

        Raises
        ------
        ConfigError
            An unknown or read-only parameter, a value out of its range, or an objective a
            closed-loop mission cannot send.
        """
        from ipmc_fin_ros.params import specs_by_name, validate

        specs = specs_by_name(GUIDANCE)
        new = dict(self.params)
        for name, value in values.items():
            sp = specs.get(name)
            if sp is None or sp.read_only:
                raise ConfigError(name, "unknown or read-only parameter")
            new[name] = validate(sp, value)
        objective = str(new["mission_objective"])
        if self.model is not None and objective not in ("", "amplitude") and \
                self._mode not in ("open_loop", "idle"):
            raise ConfigError("mission_objective", "closed-loop guidance commands the flapping "
                              "amplitude: the objective must be empty or amplitude")
        self.params = new
        self.objective = objective
        self.frequency = float(new["mission_frequency"])
        if self._mode == "open_loop":
            self._preset = Mission(self.spec.kind, new["mission_amplitude"], self.frequency,
                                   new["mission_turn_ratio"])

    def arrivals(self) -> list[dict[str, Any]]:
        """Waypoints reached or passed so far: index, time [s], distance [m], reached."""
        law = self._law
        if not isinstance(law, WaypointFollower):
            return []
        return [{"index": a.index, "time_s": a.time, "distance_m": a.distance,
                 "reached": a.reached} for a in law.arrivals]

    def diagnostics(self, now_ns: int) -> list[Diagnostic]:
        """One status, ``guidance``: mode, setpoints, errors, saturation, waypoint progress."""
        t = now_ns * 1e-9
        law = self.law_output
        o = self._odom
        vals: dict[str, Any] = {
            "mode": self._mode, "mission": self.spec.name or self.spec.kind,
            "law": law.mode if law is not None else "",
            "odom_received": o is not None,
            "refused_inputs": self._refused, "non_finite_odometry": self._bad_odom,
        }
        if self._mode == "open_loop":
            m = self._preset
            vals.update({"amplitude_rad": m.amplitude, "frequency_hz": m.frequency,
                         "turn_ratio": m.turn_ratio})
        if self._ready and self.model is not None:
            u_now = self._water.u if self._water is not None else (
                o.u if o is not None else self.cruise_speed)
            vals.update({
                "max_speed_m_s": self.max_speed, "min_speed_m_s": self.min_speed,
                "stable_speed_m_s": self.stable_speed,
                "cruise_speed_m_s": self.cruise_speed,
                "turn_radius_at_cruise_m": self.turn_radius(self.cruise_speed),
                "yaw_rate_limit_rad_s": self.gains.rate_limit_fraction
                * self.model.max_yaw_rate(max(u_now, 0.0)),
                "amplitude_cap_rad": self.model.amplitude_cap,
                "amplitude_floor_rad": self.model.amplitude_floor})
        wps = self.waypoints()
        if wps:
            # the points with their resolved radii, for the run's summary (fin_sim, fin_analyze)
            vals["waypoints"] = ";".join(f"{x:.9g},{y:.9g},{r:.9g}" for x, y, r in wps)
        level, msg = OK, self._mode
        if self._mode == "idle":
            msg = "idle: waiting for goal_pose or guidance/setpoint, fins off"
        elif self._mode == "open_loop":
            msg = f"open-loop mission {self.spec.kind}"
        elif o is None or (math.isfinite(self._odom_t) and t - self._odom_t > ODOM_GRACE):
            if t - self._t_start > ODOM_GRACE or o is not None:
                level = WARN
            msg = "no odometry: both fins at the floor amplitude"
        if law is not None and o is not None:
            c = self.controller.last
            e_psi = wrap_pi(law.heading - o.yaw)
            vals.update({
                "heading_setpoint_rad": law.heading, "heading_rad": o.yaw,
                "heading_error_rad": e_psi, "yaw_rate_setpoint_rad_s": c.yaw_rate_setpoint,
                "yaw_rate_rad_s": o.r, "speed_setpoint_m_s": law.speed, "speed_m_s": o.u,
                "speed_error_m_s": law.speed - o.u,
                "yaw_moment_demand_n_m": c.yaw_moment_demand, "yaw_moment_n_m": c.yaw_moment,
                "surge_force_demand_n": c.surge_force_demand, "surge_force_n": c.surge_force,
                "yaw_saturated": c.yaw_saturated, "surge_saturated": c.surge_saturated,
                "rate_limited": c.rate_limited,
                "yaw_integral_rad_s2": self.controller.yaw_integral,
                "speed_integral_m_s2": self.controller.speed_integral,
                "amplitude_left_rad": c.amplitude.get("left", NAN),
                "amplitude_right_rad": c.amplitude.get("right", NAN),
                "distance_to_target_m": law.distance, "cross_track_m": law.cross_track,
            })
            msg = (f"{law.mode}: heading {math.degrees(o.yaw):.1f} deg -> "
                   f"{math.degrees(law.heading):.1f} deg, speed {o.u * 1e3:.2f} -> "
                   f"{law.speed * 1e3:.2f} mm/s")
            sat = [n for n, f in (("yaw", c.yaw_saturated), ("surge", c.surge_saturated != 0),
                                  ("rate", c.rate_limited)) if f]
            if sat:
                msg += f" ({', '.join(sat)} limited)"
            if law.speed > self.max_speed * (1 + 1e-6):
                level = max(level, WARN)
                msg += f"; speed setpoint above the top speed {self.max_speed * 1e3:.2f} mm/s"
            elif law.speed > self.stable_speed * (1 + 1e-6):
                level = max(level, WARN)
                msg += (f"; speed setpoint above {self.stable_speed * 1e3:.2f} mm/s, where the "
                        "body turns away faster than the yaw loop answers")
        if isinstance(self._law, WaypointFollower):
            wl = self._law
            missed = sum(1 for a in wl.arrivals if not a.reached)
            vals.update({"waypoint_index": wl.index, "waypoints_total": len(wl.waypoints),
                         "waypoints_reached": len(wl.arrivals) - missed,
                         "waypoints_missed": missed})
            msg = f"waypoint {min(wl.index + 1, len(wl.waypoints))}/{len(wl.waypoints)}, " + msg
            if missed:
                level = max(level, WARN)
                msg += f"; {missed} waypoint(s) passed outside the acceptance radius"
        if self._refused:
            level = max(level, WARN)
            msg += f"; last refused input: {self._refusal}"
        if self._bad_odom:
            level = max(level, WARN)
            msg += f"; {self._bad_odom} non-finite odometry or water-velocity message(s) ignored"
        return [Diagnostic("guidance", level, msg, vals)]


__all__ = ["GuidanceCore"]
