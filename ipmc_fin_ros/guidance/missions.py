"""Missions of the guidance core: the command-line forms, the mission files, the parsed spec.

Command-line forms (``fin_sim --mission ...``; degrees and metres for humans, radians inside):

* ``cruise``, ``turn_left``, ``turn_right`` — the open-loop missions (presets: the same commands
  at the same ticks as before the guidance existed);
* ``goal`` — wait for a ``goal_pose`` or a ``guidance/setpoint`` (the fins off meanwhile);
  ``none`` — for ``fin_sim``: no guidance node at all (the same as ``goal`` for the node itself);
* ``heading:DEG[,SPEED]`` — hold the ENU heading ``DEG`` (counter-clockwise from ``odom`` +x,
  i.e. 0 = east, 90 = north) at ``SPEED`` m/s (default: the cruise speed);
* ``waypoints:FILE`` — follow the waypoints of a YAML file (below);
* ``hold:X,Y`` — go to ``(X, Y)`` in ``odom`` [m] and keep station there;
* ``NAME`` — ``config/missions/NAME.yaml``; ``file:PATH`` or a path ending ``.yaml`` / ``.yml``.

Mission file (``config/missions/*.yaml``)::

    name: square                # label (default: the file name)
    description: ...            # free text
    kind: waypoints             # waypoints | heading | hold | cruise | turn_left | turn_right
                                # | none
    # kind: waypoints
    acceptance_radius: 0.15     # m, default radius of every point (> 0)
    speed: 0.003                # m/s, optional: speed along the legs (default: cruise speed)
    end: hold                   # after the last point: hold (keep station) | stop (fins off)
    waypoints:                  # points in odom (ENU, m): [x, y] or {x, y, radius, speed}
      - [1.0, 0.0]
      - {x: 1.0, y: 1.0, radius: 0.2, speed: 0.002}
    # kind: heading — a schedule of setpoints from the mission's start
    schedule:
      - {t: 0.0, heading_deg: 0.0, speed: 0.003}   # t [s], heading [deg ENU], speed [m/s]
      - {t: 100.0, heading_deg: 30.0}              # speed omitted: the previous one
    # (or simply heading_deg: 30 and speed: 0.003 for one setpoint)
    # kind: hold
    point: [0.5, 0.0]           # m, in odom; acceptance_radius as above

A waypoints file may also be a bare YAML list of points (radius: the guidance's default).
Every error is a :class:`~ipmc_fin_ros.errors.ConfigError` naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ipmc_fin_ros import yamlio
from ipmc_fin_ros.config_paths import config_file
from ipmc_fin_ros.errors import ConfigError

PRESETS = ("none", "cruise", "turn_left", "turn_right")
KINDS = PRESETS + ("goal", "heading", "waypoints", "hold")
ENDS = ("hold", "stop")
NAN = float("nan")
#: Largest distance of a point from the origin of odom accepted in a mission [m].
MAX_DISTANCE = 1.0e4
#: Largest speed a mission may ask for [m/s] (far above any fin here; a typo guard).
MAX_SPEED = 2.0


@dataclass(frozen=True)
class Waypoint:
    """A point of a waypoint mission.

    Attributes
    ----------
    x, y : float
        Position in ``odom`` [m].
    radius : float
        Acceptance radius [m]; NaN: the mission's (or the guidance's) default.
    speed : float
        Speed on the leg towards it [m/s]; NaN: the mission's (or the cruise speed).
    """

    x: float
    y: float
    radius: float = NAN
    speed: float = NAN


@dataclass(frozen=True)
class HeadingStep:
    """One setpoint of a heading schedule.

    Attributes
    ----------
    t : float
        Start time from the mission's start [s].
    heading : float
        ENU yaw setpoint [rad].
    speed : float
        Surge speed setpoint [m/s]; NaN: the cruise speed.
    """

    t: float
    heading: float
    speed: float = NAN


@dataclass(frozen=True)
class MissionSpec:
    """A parsed mission.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        Label.
    schedule : tuple of HeadingStep
        ``heading`` missions.
    waypoints : tuple of Waypoint
        ``waypoints`` (and ``hold``: one point) missions.
    acceptance_radius : float
        Default acceptance radius [m]; NaN: the guidance's default.
    speed : float
        Default speed [m/s]; NaN: the cruise speed.
    end : str
        ``hold`` or ``stop`` after the last waypoint.
    source : str
        What it was parsed from (the command-line text or the file path).
    """

    kind: str
    name: str = ""
    schedule: tuple[HeadingStep, ...] = ()
    waypoints: tuple[Waypoint, ...] = ()
    acceptance_radius: float = NAN
    speed: float = NAN
    end: str = "hold"
    source: str = ""

    @property
    def open_loop(self) -> bool:
        """An open-loop preset (``cruise``, ``turn_left``, ``turn_right``)."""
        return self.kind in PRESETS and self.kind != "none"

    def resolved_waypoints(self, radius: float, speed: float) -> tuple[Waypoint, ...]:
        """Waypoints with every NaN radius / speed replaced (mission default, then the given)."""
        r0 = self.acceptance_radius if math.isfinite(self.acceptance_radius) else radius
        s0 = self.speed if math.isfinite(self.speed) else speed
        return tuple(replace(w, radius=w.radius if math.isfinite(w.radius) else r0,
                             speed=w.speed if math.isfinite(w.speed) else s0)
                     for w in self.waypoints)


# --------------------------------------------------------------------------------- parsing
def _number(field: str, v: Any, lo: float, hi: float, unit: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ConfigError(field, f"must be a number [{unit}], got {v!r}")
    try:
        x = float(v)
    except ValueError:
        raise ConfigError(field, f"must be a number [{unit}], got {v!r}") from None
    if not (math.isfinite(x) and lo <= x <= hi):
        raise ConfigError(field, f"must be in [{lo:g}, {hi:g}] {unit}, got {v!r}")
    return x


def _speed(field: str, v: Any) -> float:
    if v is None:
        return NAN
    return _number(field, v, 0.0, MAX_SPEED, "m/s")


def _radius(field: str, v: Any) -> float:
    if v is None:
        return NAN
    x = _number(field, v, 0.0, MAX_DISTANCE, "m")
    if x <= 0.0:
        raise ConfigError(field, "must be > 0 m")
    return x


def _point(field: str, v: Any) -> Waypoint:
    if isinstance(v, Mapping):
        unknown = set(v) - {"x", "y", "radius", "speed"}
        if unknown:
            raise ConfigError(f"{field}.{sorted(unknown)[0]}", "unknown key; known: x, y, radius, "
                              "speed")
        for k in ("x", "y"):
            if k not in v:
                raise ConfigError(f"{field}.{k}", "is required")
        return Waypoint(_number(f"{field}.x", v["x"], -MAX_DISTANCE, MAX_DISTANCE, "m"),
                        _number(f"{field}.y", v["y"], -MAX_DISTANCE, MAX_DISTANCE, "m"),
                        _radius(f"{field}.radius", v.get("radius")),
                        _speed(f"{field}.speed", v.get("speed")))
    if isinstance(v, Sequence) and not isinstance(v, str) and len(v) == 2:
        return Waypoint(_number(f"{field}[0]", v[0], -MAX_DISTANCE, MAX_DISTANCE, "m"),
                        _number(f"{field}[1]", v[1], -MAX_DISTANCE, MAX_DISTANCE, "m"))
    raise ConfigError(field, f"a point is [x, y] or {{x, y, radius, speed}} in m, got {v!r}")


def _heading_deg(field: str, v: Any) -> float:
    return math.radians(_number(field, v, -3600.0, 3600.0, "deg"))


def mission_from_mapping(data: Any, source: str = "", name: str = "") -> MissionSpec:
    """Build a :class:`MissionSpec` from a mission file's content (see the module docstring).

    Parameters
    ----------
    data : mapping or list
        The YAML content (a bare list is a list of waypoints).
    source : str
        Where it came from (for messages).
    name : str
        Default label.

    Returns
    -------
    MissionSpec
        The mission.

    Raises
    ------
    ConfigError
        A missing or invalid field (named ``mission.<field>``).
    """
    if isinstance(data, Sequence) and not isinstance(data, str):
        data = {"kind": "waypoints", "waypoints": list(data)}
    if not isinstance(data, Mapping):
        raise ConfigError("mission", f"{source or 'mission'}: expected a mapping or a list of "
                          "points")
    known = {"name", "description", "kind", "acceptance_radius", "speed", "end", "waypoints",
             "schedule", "heading_deg", "point"}
    for key in data:
        if key not in known:
            raise ConfigError(f"mission.{key}", f"unknown key; known: {', '.join(sorted(known))}")
    kind = data.get("kind", "waypoints" if "waypoints" in data else None)
    if kind is None:
        raise ConfigError("mission.kind", f"is required, one of {', '.join(KINDS)}")
    if kind not in KINDS:
        raise ConfigError("mission.kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    label = str(data.get("name", name or kind))
    radius = _radius("mission.acceptance_radius", data.get("acceptance_radius"))
    speed = _speed("mission.speed", data.get("speed"))
    end = data.get("end", "hold")
    if end not in ENDS:
        raise ConfigError("mission.end", f"must be one of {', '.join(ENDS)}, got {end!r}")
    base = dict(kind=kind, name=label, acceptance_radius=radius, speed=speed, end=end,
                source=source)
    if kind == "waypoints":
        pts = data.get("waypoints")
        if not isinstance(pts, Sequence) or isinstance(pts, str) or not pts:
            raise ConfigError("mission.waypoints", "must be a non-empty list of points")
        return MissionSpec(waypoints=tuple(_point(f"mission.waypoints[{i}]", p)
                                           for i, p in enumerate(pts)), **base)
    if kind == "hold":
        if "point" not in data:
            raise ConfigError("mission.point", "is required for a hold mission ([x, y] in m)")
        return MissionSpec(waypoints=(_point("mission.point", data["point"]),), **base)
    if kind == "heading":
        if "schedule" in data:
            sched = data["schedule"]
            if not isinstance(sched, Sequence) or isinstance(sched, str) or not sched:
                raise ConfigError("mission.schedule", "must be a non-empty list of "
                                  "{t, heading_deg, speed}")
            steps: list[HeadingStep] = []
            last_speed = speed
            for i, st in enumerate(sched):
                f = f"mission.schedule[{i}]"
                if not isinstance(st, Mapping):
                    raise ConfigError(f, "must be a mapping {t, heading_deg, speed}")
                unknown = set(st) - {"t", "heading_deg", "speed"}
                if unknown:
                    raise ConfigError(f"{f}.{sorted(unknown)[0]}", "unknown key; known: t, "
                                      "heading_deg, speed")
                if "heading_deg" not in st:
                    raise ConfigError(f"{f}.heading_deg", "is required")
                t = _number(f"{f}.t", st.get("t", 0.0), 0.0, 1e7, "s")
                if steps and t <= steps[-1].t:
                    raise ConfigError(f"{f}.t", "times must increase")
                if "speed" in st:
                    last_speed = _speed(f"{f}.speed", st["speed"])
                steps.append(HeadingStep(t, _heading_deg(f"{f}.heading_deg", st["heading_deg"]),
                                         last_speed))
            return MissionSpec(schedule=tuple(steps), **base)
        if "heading_deg" not in data:
            raise ConfigError("mission.heading_deg", "is required for a heading mission (or a "
                              "schedule)")
        return MissionSpec(schedule=(HeadingStep(0.0, _heading_deg("mission.heading_deg",
                                                                   data["heading_deg"]), speed),),
                           **base)
    return MissionSpec(**base)


def load_mission_file(path: str | Path) -> MissionSpec:
    """Read a mission file (see the module docstring).

    Raises
    ------
    ConfigError
        Missing file, YAML syntax error, invalid field.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError("mission", f"cannot read {p}: {exc.strerror}") from None
    try:
        data = yamlio.safe_load(text)
    except yamlio.YAMLError as exc:
        raise ConfigError("mission", f"{p} is not valid YAML: {exc}") from None
    return mission_from_mapping(data, source=str(p), name=p.stem)


def missions_dir() -> Path:
    """The packaged missions directory (``config/missions``)."""
    return config_file("missions")


def parse_mission(text: str) -> MissionSpec:
    """Parse a ``--mission`` argument (see the module docstring).

    Parameters
    ----------
    text : str
        ``none``, ``cruise``, ``turn_left``, ``turn_right``, ``heading:DEG[,SPEED]``,
        ``waypoints:FILE``, ``hold:X,Y``, ``file:PATH``, a ``.yaml`` path or a packaged name.

    Returns
    -------
    MissionSpec
        The mission.

    Raises
    ------
    ConfigError
        Field ``mission`` (or ``mission.<field>`` for a file's content).

    Examples
    --------
    >>> m = parse_mission("heading:90,0.003")
    >>> m.kind, round(m.schedule[0].heading, 6), m.schedule[0].speed
    ('heading', 1.570796, 0.003)
    >>> parse_mission("hold:0.5,-0.25").waypoints[0]
    Waypoint(x=0.5, y=-0.25, radius=nan, speed=nan)
    >>> parse_mission("cruise").open_loop
    True
    """
    if not isinstance(text, str) or not text.strip():
        raise ConfigError("mission", f"must be one of {', '.join(PRESETS)}, goal, "
                          f"heading:DEG[,SPEED], waypoints:FILE, hold:X,Y or a mission file, got "
                          f"{text!r}")
    s = text.strip()
    if s in PRESETS or s == "goal":
        return MissionSpec(kind=s, name=s, source=s)
    head, sep, rest = s.partition(":")
    if sep and head == "heading":
        parts = [p.strip() for p in rest.split(",")]
        if not 1 <= len(parts) <= 2 or not parts[0]:
            raise ConfigError("mission", f"heading:DEG[,SPEED] (degrees ENU, m/s), got {s!r}")
        hd = _heading_deg("mission", parts[0])
        sp = _speed("mission", parts[1]) if len(parts) == 2 else NAN
        return MissionSpec(kind="heading", name=s, schedule=(HeadingStep(0.0, hd, sp),), source=s)
    if sep and head == "hold":
        parts = [p.strip() for p in rest.split(",")]
        if len(parts) != 2:
            raise ConfigError("mission", f"hold:X,Y (m in odom), got {s!r}")
        wp = Waypoint(_number("mission", parts[0], -MAX_DISTANCE, MAX_DISTANCE, "m"),
                      _number("mission", parts[1], -MAX_DISTANCE, MAX_DISTANCE, "m"))
        return MissionSpec(kind="hold", name=s, waypoints=(wp,), source=s)
    if sep and head == "waypoints":
        spec = load_mission_file(rest)
        if spec.kind != "waypoints":
            raise ConfigError("mission", f"{rest} is a {spec.kind} mission, not waypoints")
        return spec
    if sep and head == "file":
        return load_mission_file(rest)
    if s.endswith((".yaml", ".yml")):
        return load_mission_file(s)
    if sep:
        raise ConfigError("mission", f"unknown mission form {head!r}: use heading:, waypoints:, "
                          "hold: or file:")
    cand = missions_dir() / f"{s}.yaml"
    if cand.is_file():
        return load_mission_file(cand)
    names = sorted(p.stem for p in missions_dir().glob("*.yaml")) if missions_dir().is_dir() \
        else []
    raise ConfigError("mission", f"unknown mission {s!r}: one of {', '.join(PRESETS)}, goal, "
                      f"heading:DEG[,SPEED], waypoints:FILE, hold:X,Y, a .yaml file or a "
                      f"packaged mission ({', '.join(names) or 'none installed'})")


__all__ = ["ENDS", "KINDS", "PRESETS", "HeadingStep", "MissionSpec", "Waypoint",
           "load_mission_file", "mission_from_mapping", "missions_dir", "parse_mission"]
