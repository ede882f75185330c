"""Guidance laws: from a mission and the vehicle's pose to a heading and a speed setpoint.

* :class:`HeadingSchedule` — heading / speed setpoints switched at given times.
* :class:`LineOfSight` — integral line-of-sight (ILOS) path following along a straight leg,
  ``psi_d = gamma - atan((e + sigma y_int) / Delta)``, ``y_int_dot = Delta e / ((e + sigma
  y_int)^2 + Delta^2)`` with the cross-track error ``e`` (positive left of the leg), the lookahead
  ``Delta`` and ``sigma = k_sigma U``: the integral learns the crab angle that a cross current
  needs, so the vehicle stays on the leg (Borhaug, Pavlov & Pettersen, IEEE CDC 2008; Caharija et
  al., IEEE TCST 24(5), 2016). It integrates only within a quarter lookahead of the leg (not
  while it swings back onto a new leg after a turn).
* :class:`WaypointFollower` — legs from the start through each waypoint; a waypoint is reached
  inside its acceptance radius, and passed (a miss) if the vehicle gets beyond it along the leg
  without entering the radius; after the last one it keeps station (``end: hold``) or stops.
  The last leg slows down as ``u_d = d / tau_u``: with forward thrust only, the vehicle brakes
  by drag alone, and coasting from ``u`` covers ``u tau_u``.
* :class:`StationKeeper` — keep station at a point. Outside ``r_out`` it heads for the point;
  inside ``r_in`` it follows the line through the point along the heading it arrived with, the
  speed set by the distance still ahead (``u_d = e_a / tau_u``); with the point behind it, it
  keeps the line of sight and backs towards it over ground, ``u_d = e_a / tau_u < 0`` (in still
  water the fins' least thrust, as they cannot reverse; in a current the water carries it back).
  In a current the vehicle is swept downstream, heads back (which points it into the current)
  and the speed loop's integrator finds the thrust that holds it there; the ILOS integral
  removes a sideways drift.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ipmc_fin_ros.guidance.control import wrap_pi
from ipmc_fin_ros.guidance.missions import HeadingStep, Waypoint

NAN = float("nan")


@dataclass
class LawOutput:
    """One tick of a guidance law.

    Attributes
    ----------
    heading : float
        ENU heading setpoint [rad].
    speed : float
        Surge speed setpoint [m/s].
    mode : str
        ``heading``, ``leg``, ``approach``, ``hold``, ``coast`` or ``stopped``.
    enable : bool
        Fins on (``stopped``: off).
    target : tuple or None
        The point steered to, ``(x, y)`` in ``odom`` [m].
    cross_track : float
        Cross-track error, positive left of the leg [m] (NaN when not on a leg).
    distance : float
        Distance to the target [m] (NaN without one).
    """

    heading: float
    speed: float
    mode: str
    enable: bool = True
    target: tuple[float, float] | None = None
    cross_track: float = NAN
    distance: float = NAN


class HeadingSchedule:
    """Heading / speed setpoints switched at given times (from the mission's start).

    Parameters
    ----------
    steps : sequence of HeadingStep
        Increasing times; a NaN speed means ``cruise_speed``.
    cruise_speed : float
        Default speed [m/s].
    t0 : float
        Mission start time [s].
    """

    def __init__(self, steps: tuple[HeadingStep, ...], cruise_speed: float, t0: float = 0.0
                 ) -> None:
        self.steps = tuple(steps)
        self.cruise_speed = cruise_speed
        self.t0 = t0

    def update(self, t: float) -> LawOutput:
        """The setpoint in force at time ``t`` [s] (the first before the first step)."""
        cur = self.steps[0]
        for st in self.steps:
            if t - self.t0 >= st.t - 1e-9:
                cur = st
        sp = cur.speed if math.isfinite(cur.speed) else self.cruise_speed
        return LawOutput(heading=wrap_pi(cur.heading), speed=sp, mode="heading")


@dataclass
class LineOfSight:
    """Integral line-of-sight path following along a straight leg (see the module docstring).

    Attributes
    ----------
    lookahead : float
        ``Delta`` [m] (> 0).
    integral_gain : float
        ``k_sigma``: ``sigma = k_sigma U`` [-] (0: plain LOS, no integral).
    integral : float
        ``y_int`` [s].
    """

    lookahead: float
    integral_gain: float = 0.5
    integral: float = 0.0

    def reset(self) -> None:
        """Forget the integral (a new leg)."""
        self.integral = 0.0

    def update(self, x: float, y: float, start: tuple[float, float], end: tuple[float, float],
               speed: float, dt: float) -> tuple[float, float]:
        """Heading setpoint and cross-track error on the leg ``start`` -> ``end``.

        Parameters
        ----------
        x, y : float
            Vehicle position in ``odom`` [m].
        start, end : tuple
            The leg [m].
        speed : float
            Speed along the leg [m/s] (scales ``sigma``).
        dt : float
            Tick [s] (integration).

        Returns
        -------
        tuple
            ``(psi_d [rad], e [m])``.

        Examples
        --------
        >>> los = LineOfSight(lookahead=1.0, integral_gain=0.0)
        >>> psi, e = los.update(0.0, 1.0, (0.0, 0.0), (10.0, 0.0), 0.01, 0.1)
        >>> round(math.degrees(psi), 6), e          # 1 m left of an eastward leg: 45 deg right
        (-45.0, 1.0)
        """
        gam = math.atan2(end[1] - start[1], end[0] - start[0])
        c, s = math.cos(gam), math.sin(gam)
        e = -(x - start[0]) * s + (y - start[1]) * c
        sigma = self.integral_gain * max(speed, 0.0)
        d = self.lookahead
        z = e + sigma * self.integral
        psi = gam - math.atan(z / d)
        if dt > 0 and sigma > 0 and abs(e) < 0.25 * d:
            self.integral += dt * d * e / (z * z + d * d)
        return wrap_pi(psi), e


@dataclass
class StationKeeper:
    """Keep station at a point (see the module docstring).

    Attributes
    ----------
    point : tuple
        ``(x, y)`` in ``odom`` [m].
    radius_in : float
        Hold once closer than this [m].
    radius_out : float
        Head back once farther than this [m] (> ``radius_in``).
    speed : float
        Largest speed setpoint [m/s].
    time_constant : float
        ``tau_u``: the speed setpoint is the distance over it [s].
    los : LineOfSight
        Line-of-sight along the hold line.
    """

    point: tuple[float, float]
    radius_in: float
    radius_out: float
    speed: float
    time_constant: float
    los: LineOfSight
    inside: bool = False
    hold_heading: float = 0.0

    def update(self, t: float, x: float, y: float, yaw: float, dt: float) -> LawOutput:
        """Setpoints at time ``t`` [s] (unused) and pose ``(x, y, yaw)``."""
        px, py = self.point
        dx, dy = px - x, py - y
        d = math.hypot(dx, dy)
        if not self.inside and d < self.radius_in:
            self.inside = True
            self.hold_heading = yaw
            self.los.reset()
        elif self.inside and d > self.radius_out:
            self.inside = False
        if not self.inside:
            return LawOutput(heading=math.atan2(dy, dx),
                             speed=min(self.speed, d / self.time_constant), mode="approach",
                             target=self.point, distance=d)
        g = self.hold_heading
        ahead = dx * math.cos(g) + dy * math.sin(g)
        far = (px + math.cos(g), py + math.sin(g))
        psi, e = self.los.update(x, y, self.point, far, self.speed, dt)
        if ahead <= 0.0:
            # back over ground at the distance over tau_u: in still water the least thrust (the
            # fins do not reverse), in a current a swim a little slower than the water, which
            # carries the body back. The heading stays on the hold line's line of sight: in a
            # current the swim's direction sets the sideways drift (a setpoint of 0 with the
            # heading frozen held the body beside the point, drifting sideways for ever)
            return LawOutput(heading=psi, speed=max(ahead / self.time_constant, -self.speed),
                             mode="coast", target=self.point, cross_track=e,
                             distance=d)
        return LawOutput(heading=psi, speed=min(self.speed, ahead / self.time_constant),
                         mode="hold", target=self.point, cross_track=e, distance=d)


@dataclass
class Arrival:
    """What happened at a waypoint.

    Attributes
    ----------
    index : int
        Waypoint index.
    time : float
        When it was reached or passed [s].
    distance : float
        Distance to it then [m].
    reached : bool
        Inside the acceptance radius (False: passed outside it).
    """

    index: int
    time: float
    distance: float
    reached: bool


@dataclass
class WaypointFollower:
    """Follow waypoints with ILOS, then hold or stop (see the module docstring).

    Attributes
    ----------
    waypoints : tuple of Waypoint
        Resolved points (finite radius and speed).
    end : str
        ``hold`` or ``stop``.
    los : LineOfSight
        Path following along the legs.
    time_constant : float
        ``tau_u`` for the slow-down on the last leg [s].
    station : StationKeeper or None
        Created at the end of a ``hold`` mission.
    """

    waypoints: tuple[Waypoint, ...]
    end: str
    los: LineOfSight
    time_constant: float
    hold_radius_factor: float = 2.0
    index: int = 0
    start: tuple[float, float] | None = None
    arrivals: list[Arrival] = field(default_factory=list)
    station: StationKeeper | None = None

    @property
    def done(self) -> bool:
        """Every waypoint reached or passed."""
        return self.index >= len(self.waypoints)

    def update(self, t: float, x: float, y: float, yaw: float, dt: float) -> LawOutput:
        """Setpoints at time ``t`` [s] and pose ``(x, y, yaw)``."""
        if self.start is None:
            self.start = (x, y)
        while not self.done:
            wp = self.waypoints[self.index]
            d = math.hypot(wp.x - x, wp.y - y)
            a = self.start
            leg = math.hypot(wp.x - a[0], wp.y - a[1])
            along = ((x - a[0]) * (wp.x - a[0]) + (y - a[1]) * (wp.y - a[1])) / leg \
                if leg > 0 else math.inf
            if d <= wp.radius or along > leg:
                self.arrivals.append(Arrival(self.index, t, d, d <= wp.radius))
                self.start = (wp.x, wp.y)
                self.index += 1
                self.los.reset()
                continue
            last = self.index == len(self.waypoints) - 1
            sp = min(wp.speed, d / self.time_constant) if last else wp.speed
            psi, e = self.los.update(x, y, a, (wp.x, wp.y), wp.speed, dt)
            return LawOutput(heading=psi, speed=sp, mode="leg", target=(wp.x, wp.y),
                             cross_track=e, distance=d)
        last_wp = self.waypoints[-1]
        if self.end == "stop":
            return LawOutput(heading=yaw, speed=0.0, mode="stopped", enable=False,
                             target=(last_wp.x, last_wp.y),
                             distance=math.hypot(last_wp.x - x, last_wp.y - y))
        if self.station is None:
            self.station = StationKeeper(
                point=(last_wp.x, last_wp.y), radius_in=last_wp.radius,
                radius_out=self.hold_radius_factor * last_wp.radius, speed=last_wp.speed,
                time_constant=self.time_constant,
                los=LineOfSight(self.los.lookahead, self.los.integral_gain))
            self.station.inside = True
            self.station.hold_heading = yaw
        return self.station.update(t, x, y, yaw, dt)


__all__ = ["Arrival", "HeadingSchedule", "LawOutput", "LineOfSight", "StationKeeper",
           "WaypointFollower"]
