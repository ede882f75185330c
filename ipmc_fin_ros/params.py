"""Parameter schemas of the nodes: names, types, defaults, ranges, units, descriptions.

Pure Python (no rclpy). The nodes turn these specs into ROS parameter descriptors with ranges
(:mod:`ipmc_fin_ros.nodes.parameters`) and use :func:`validate` both at start-up and whenever a
parameter is set at run time, so a wrong value is rejected with the same clear reason everywhere.
``config/*.yaml`` files hold the defaults in ROS 2 parameter-file form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ipmc_fin_ros import yamlio
from ipmc_fin_ros.errors import ConfigError

Scalar = bool | int | float | str


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    Parameters
    ----------
    name : str
        Parameter name as seen by ROS (``ros2 param get``).
    default : bool, int, float, str or list of str
        Default value; its Python type is the parameter's type.
    description : str
        What the parameter does, with its SI unit.
    minimum, maximum : float, optional
        Inclusive range for numeric parameters.
    choices : tuple of str, optional
        Allowed values of a string parameter.
    read_only : bool
        Whether the parameter may only be set at start-up.
    allow_zero : bool
        For a numeric range whose minimum is positive: also accept exactly zero (used where zero
        means "off" or "automatic").
    """

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    allow_zero: bool = False
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> type:
        """Python type of the parameter (bool, int, float, str or list)."""
        return type(self.default)

    def range_text(self) -> str:
        """Human-readable allowed range."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.minimum is None and self.maximum is None:
            return f"any {self.kind.__name__}"
        lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
        hi = "inf" if self.maximum is None else f"{self.maximum:g}"
        zero = " or 0" if self.allow_zero else ""
        return f"[{lo}, {hi}]{zero}"


def validate(spec: ParamSpec, value: Any) -> Any:
    """Check ``value`` against ``spec`` and return it converted to the parameter's type.

    Parameters
    ----------
    spec : ParamSpec
        The parameter's schema.
    value : object
        Candidate value (from YAML, the command line or a ``set_parameters`` request).

    Returns
    -------
    object
        The value, as ``spec.kind`` (an int is accepted for a float parameter).

    Raises
    ------
    ConfigError
        Wrong type, non-finite number, out of range or not among the choices; the message names
        the parameter and the allowed range.
    """
    kind = spec.kind
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(spec.name, f"expected true/false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(spec.name,
                              f"expected an integer in {spec.range_text()}, got {value!r}")
        _check_range(spec, float(value))
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(spec.name, f"expected a number in {spec.range_text()}, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(spec.name, f"must be finite, in {spec.range_text()}, got {value!r}")
        _check_range(spec, v)
        return v
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(spec.name, f"expected a string, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise ConfigError(spec.name, f"must be {spec.range_text()}, got {value!r}")
        return value
    if kind is list:
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ConfigError(spec.name, f"expected a list of strings, got {value!r}")
        return list(value)
    raise ConfigError(spec.name, f"unsupported parameter type {kind.__name__}")


def _check_range(spec: ParamSpec, v: float) -> None:
    if spec.allow_zero and v == 0.0:
        return
    if spec.minimum is not None and v < spec.minimum:
        raise ConfigError(spec.name, f"{v:g} is below the allowed range {spec.range_text()}")
    if spec.maximum is not None and v > spec.maximum:
        raise ConfigError(spec.name, f"{v:g} is above the allowed range {spec.range_text()}")


def validate_all(specs: Sequence[ParamSpec], values: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a mapping of overrides against ``specs``; unknown names are refused.

    Parameters
    ----------
    specs : sequence of ParamSpec
        The node's schema.
    values : mapping
        Parameter name -> value.

    Returns
    -------
    dict
        Defaults updated with the validated overrides.
    """
    by_name = {s.name: s for s in specs}
    out = {s.name: s.default for s in specs}
    for key, val in values.items():
        if key in ("use_sim_time",):
            continue
        if key not in by_name:
            raise ConfigError(key, "unknown parameter; known: " + ", ".join(sorted(by_name)))
        out[key] = validate(by_name[key], val)
    return out


def load_ros_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 parameter YAML file (``node: {ros__parameters: {...}}``).

    Parameters
    ----------
    path : str or Path
        The YAML file.

    Returns
    -------
    dict
        Node name (as written, e.g. ``fin_plant`` or ``/**``) -> parameters.

    Raises
    ------
    ConfigError
        Missing file, YAML syntax error, or a section without ``ros__parameters``.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError("params", f"no such parameter file: {p}")
    try:
        data = yamlio.safe_load(p.read_text(encoding="utf-8")) or {}
    except yamlio.YAMLError as exc:
        raise ConfigError("params", f"{p} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError("params", f"{p}: expected a mapping of node names")
    out: dict[str, dict[str, Any]] = {}
    for node, section in data.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ConfigError(f"params.{node}", "expected a 'ros__parameters' mapping")
        params = section["ros__parameters"] or {}
        if not isinstance(params, dict):
            raise ConfigError(f"params.{node}.ros__parameters", "expected a mapping")
        out[str(node)] = flatten(params)
    return out


def flatten(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested parameter mappings to dotted names as ROS 2 does (``a: {b: 1}`` -> a.b)."""
    out: dict[str, Any] = {}
    for key, val in params.items():
        name = f"{prefix}{key}"
        if isinstance(val, Mapping):
            out.update(flatten(val, name + "."))
        else:
            out[name] = val
    return out


# --------------------------------------------------------------------------------------------
# Schemas of the nodes
# --------------------------------------------------------------------------------------------

#: Parameters every stepped node has (``fin_plant``, ``fin_drive``, ``vehicle_dynamics``,
#: ``guidance``).
COMMON = (
    ParamSpec("step_period", 0.1,
              "tick period [s]: the period at which the nodes exchange commands, waveforms, "
              "wrenches and odometry; with use_sim_time false also the node's own control "
              "period on the wall clock", minimum=1e-4, maximum=1.0, read_only=True),
    ParamSpec("lockstep", False,
              "wait for every input of the previous tick before stepping (deterministic; needs "
              "use_sim_time and a sim_clock conductor); false: step with the latest inputs, "
              "on /clock ticks (use_sim_time true) or on the node's own wall-clock timer "
              "(use_sim_time false, the ROS default)", read_only=True),
    ParamSpec("vehicle_namespace", "",
              "namespace of the vehicle this node belongs to (e.g. /auv1); empty = derived from "
              "the node's namespace (/auv1/fin/left -> /auv1, /auv1/vehicle -> /auv1, "
              "/fin/left -> the default vehicle)", read_only=True),
    ParamSpec("max_clock_jump", 5,
              "a /clock tick more than this many step periods after the previous one (or any "
              "tick before it) is refused as a time jump: ERROR diagnostic, fins at 0 V, no "
              "simulation of the gap", minimum=2, maximum=1000, read_only=True),
)

FIN_PLANT = COMMON + (
    ParamSpec("side", "left", "which fin this node simulates", choices=("left", "right"),
              read_only=True),
    ParamSpec("design", "baseline",
              "fin design: baseline, gomphosus_varius, scarus_frenatus, stethojulis_trilineata or "
              "a YAML path", read_only=True),
    ParamSpec("state_period", 0.01,
              "FinState sample period [s]: one FinState per sample (step_period must be a whole "
              "multiple); the drive's controller sees the fin at this rate",
              minimum=1e-4, maximum=1.0, read_only=True),
    ParamSpec("substeps", 10,
              "physics steps per FinState sample (physics dt = state_period/substeps)",
              minimum=1, maximum=1000, read_only=True),
    ParamSpec("youngs_modulus", 0.0,
              "IPMC Young's modulus override [Pa]; 0 = the design's value (settable at run time)",
              minimum=1e6, maximum=1e11, allow_zero=True),
    ParamSpec("thickness", 0.0,
              "strip thickness override [m]; 0 = the design's value (settable at run time)",
              minimum=1e-5, maximum=5e-3, allow_zero=True),
    ParamSpec("coefficients", "",
              "blade-element force-coefficient set; empty = the design's", read_only=True),
    ParamSpec("use_vehicle_speed", True,
              "take the free-stream speed from the vehicle's odometry (false: speed_override)",
              read_only=True),
    ParamSpec("speed_override", 0.0, "free-stream speed when use_vehicle_speed is false [m/s]",
              minimum=-2.0, maximum=2.0),
    ParamSpec("amplifier_rail", 10.0,
              "rail of the simulated amplifier, zero-to-peak [V]: a waveform asking for more "
              "than amplitude + |offset| = rail is clipped to it and counted (default: the "
              "drive's hard maximum voltage limit)", minimum=0.1, maximum=100.0, read_only=True),
    ParamSpec("amplifier_current_limit", 2.5,
              "compliance of the simulated amplifier [A]: a sample that would draw more is "
              "current-limited (the voltage drops to what the limit allows), counted and "
              "reported; 0 = none", minimum=0.001, maximum=100.0, allow_zero=True,
              read_only=True),
)

#: The drive's safety limits (``limits.*``). The safety layer (:class:`~ipmc_fin_ros.drivers.
#: safety.SafetyLimits`) takes its hard maxima from these ranges: one schema for the parameter
#: descriptors, YAML validation and the limits enforced below the controller.
LIMITS = (
    ParamSpec("limits.voltage_limit", 3.0,
              "largest amplitude + |offset| at the IPMC [V]; hardware-safe default, the paper's "
              "6 V only by raising it", minimum=0.01, maximum=10.0),
    ParamSpec("limits.offset_limit", 0.5,
              "largest |DC offset| at the IPMC [V] (at most voltage_limit)", minimum=0.0,
              maximum=2.0),
    ParamSpec("limits.min_frequency", 0.1, "lowest drive frequency [Hz]", minimum=0.01,
              maximum=1000.0),
    ParamSpec("limits.max_frequency", 50.0, "highest drive frequency [Hz]", minimum=0.01,
              maximum=1000.0),
    ParamSpec("limits.command_timeout", 0.5,
              "no valid FinCommand for this long drives the output to 0 V [s] (wall clock; "
              "simulated time in lockstep)", minimum=0.01, maximum=60.0),
    ParamSpec("limits.measurement_timeout", 0.5,
              "no FinState sample for this long while driving is a fault: 0 V, then off, until "
              "samples return [s] (wall clock; simulated time in lockstep)",
              minimum=0.01, maximum=60.0),
    ParamSpec("limits.clock_timeout", 0.5,
              "use_sim_time: no /clock tick and no conductor heartbeat for this long is a lost "
              "time source: 0 V, then off, until it returns [s] (wall clock)",
              minimum=0.05, maximum=60.0),
    ParamSpec("limits.current_limit", 1.0,
              "largest measured drive current [A] (FinState.drive_current): beyond it the "
              "output holds 0 V until the next valid command; 0 disables (nothing is checked "
              "without a current measurement)", minimum=0.001, maximum=20.0, allow_zero=True),
    ParamSpec("limits.zero_retry_period", 1.0,
              "driver error: how often zeroing is retried until the instrument confirms [s] "
              "(wall clock)", minimum=0.01, maximum=60.0),
    ParamSpec("limits.readback_period", 1.0,
              "how often the instrument is read back to catch a hung instrument or a "
              "front-panel change [s] (wall clock); 0 disables", minimum=0.01, maximum=60.0,
              allow_zero=True),
)

FIN_DRIVE = COMMON + (
    ParamSpec("side", "left", "which fin this node drives", choices=("left", "right"),
              read_only=True),
    ParamSpec("autostart", True,
              "configure and activate the driver at start-up (false: wait for lifecycle "
              "transitions, the usual choice on hardware)", read_only=True),
    ParamSpec("command_lockstep", False,
              "lockstep only: take the guidance/mission command (auto_command) as a lockstep "
              "input stamped with every previous tick (set by fin_sim and the launch file when "
              "a mission runs)", read_only=True),
    ParamSpec("user_override_timeout", 5.0,
              "a FinCommand on `command` (a user's) overrides the guidance/mission command on "
              "`auto_command` for this long after the last one [s]",
              minimum=0.0, maximum=3600.0),
    ParamSpec("watchdog_period", 0.05,
              "period of the wall-clock safety timer (command, measurement and clock "
              "watchdogs, instrument read-back, zero retry, keep-alive, diagnostics) [s]",
              minimum=0.005, maximum=0.5, read_only=True),
    ParamSpec("driver", "simulated", "amplifier driver", choices=("simulated", "scpi"),
              read_only=True),
    ParamSpec("driver.resource", "",
              "VISA resource of the function generator, e.g. TCPIP0::192.0.2.10::5025::SOCKET",
              read_only=True),
    ParamSpec("driver.instrument", "generic_scpi",
              "command set: a name under config/instruments/ or a YAML path", read_only=True),
    ParamSpec("driver.amplifier_gain", 1.0,
              "power-amplifier voltage gain [V/V]; negative for an inverting stage (not 0)",
              minimum=-100.0, maximum=100.0, read_only=True),
    ParamSpec("driver.channel", 1, "generator output channel", minimum=1, maximum=4,
              read_only=True),
    ParamSpec("driver.current_sense_resource", "",
              "VISA resource of a SCPI meter reading the voltage across a current-sense "
              "resistor (empty: no meter; the sensing node's FinState.drive_current is used "
              "where it has one)", read_only=True),
    ParamSpec("driver.sense_resistance", 0.1, "current-sense resistance [ohm]",
              minimum=1e-4, maximum=100.0, read_only=True),
    ParamSpec("driver.current_sense_command", "MEAS:VOLT:AC?",
              "the meter's query for the RMS voltage across the sense resistor [V]",
              read_only=True),
    ParamSpec("driver.timeout", 0.5,
              "instrument I/O timeout [s]; every driver call can block this long when the "
              "instrument stops answering, so keep it short", minimum=0.01, maximum=30.0,
              read_only=True),
    ParamSpec("driver.keep_alive_cycles", 0,
              "scpi driver, keep-alive mode: the generator outputs triggered bursts of this "
              "many cycles, re-armed by the drive's wall-clock watchdog, so the output stops by "
              "itself within N cycles of the last re-arm (a killed or hung drive); 0 = off "
              "(continuous output, the generator keeps it after the drive dies). Models with a "
              "keep_alive section only (keysight_33500, rigol_dg1000z, siglent_sdg); the "
              "upper bound is the model's own", minimum=0, maximum=1_000_000, read_only=True),
    ParamSpec("driver.keep_alive_margin", 0.005,
              "keep-alive mode: time after the predicted end of a burst before its re-arm is "
              "sent [s] (covers the trigger's latency; a re-arm that arrives while the burst "
              "still runs is ignored by the instrument and costs a whole burst)",
              minimum=0.0, maximum=1.0, read_only=True),
) + LIMITS + (
    ParamSpec("controller.frequency_min", 0.5, "lower end of the resonance search [Hz]",
              minimum=0.01, maximum=1000.0, read_only=True),
    ParamSpec("controller.frequency_max", 10.0, "upper end of the resonance search [Hz]",
              minimum=0.01, maximum=1000.0, read_only=True),
    ParamSpec("controller.sweep_duration", 10.0, "identification sweep length [s]",
              minimum=0.5, maximum=600.0, read_only=True),
    ParamSpec("controller.identify_voltage", 0.0,
              "identification amplitude [V]; 0 = half the voltage limit", minimum=0.0,
              maximum=10.0, read_only=True),
    ParamSpec("controller.slew_rate", 5.0, "largest rate of change of the amplitude [V/s]",
              minimum=0.01, maximum=1000.0, read_only=True),
    ParamSpec("controller.pll_gain", 0.4, "phase-lock loop gain (0, 1]", minimum=1e-3,
              maximum=1.0, read_only=True),
    ParamSpec("controller.lock_tolerance", 0.06, "phase error counted as locked [rad]",
              minimum=1e-3, maximum=1.0, read_only=True),
    ParamSpec("controller.objective", "amplitude",
              "what the drive pursues: amplitude (the commanded flapping amplitude), max_thrust "
              "(the largest flapping the limits allow), thrust_per_watt (best thrust per watt; "
              "needs a measured current, else holds amplitude); a FinCommand's objective "
              "overrides it", choices=("amplitude", "max_thrust", "thrust_per_watt"),
              read_only=True),
    ParamSpec("controller.current_limit", 0.0,
              "controller's current amplitude limit [A]: the amplitude is cut to stay under it "
              "(needs a measured current); 0 = none", minimum=0.001, maximum=20.0,
              allow_zero=True, read_only=True),
    ParamSpec("controller.power_window", 1.0,
              "averaging window of the mean electrical power [s]", minimum=0.01,
              maximum=600.0, read_only=True),
    ParamSpec("controller.reidentify_period", 0.0,
              "re-identify the resonance every this many seconds [s]; 0 = only when the "
              "response drops", minimum=0.0, maximum=1e6, read_only=True),
)

VEHICLE = COMMON + (
    ParamSpec("vehicle_config", "", "vehicle parameter YAML; empty = config/vehicle.yaml",
              read_only=True),
    ParamSpec("fins", ["left", "right"], "fins whose wrenches drive the body", read_only=True),
    ParamSpec("frame_prefix", "",
              "prefix of the vehicle's frame names (REP 105 multi-robot: auv1/odom, "
              "auv1/base_link); empty = derived from the vehicle namespace", read_only=True),
    ParamSpec("publish_tf", True, "broadcast odom -> base_link on tf and the fin frames on "
              "tf_static (both in the vehicle namespace)", read_only=True),
    ParamSpec("current", "",
              "water current over odom: EAST,NORTH[,STD] [m/s] (STD: the random walk's "
              "stationary standard deviation, its time constant and seed from vehicle_config); "
              "empty = the current section of vehicle_config (default still water)",
              read_only=True),
)

SIM_CLOCK = (
    ParamSpec("step_period", 0.1, "tick period [s]", minimum=1e-4, maximum=1.0, read_only=True),
    ParamSpec("real_time_factor", 1.0,
              "simulated seconds per wall second; 0 = lockstep, as fast as possible",
              minimum=0.0, maximum=1000.0, read_only=True),
    ParamSpec("participants", [""],
              "fully qualified names of the stepped nodes to wait for", read_only=True),
    ParamSpec("observers", [""],
              "nodes (e.g. fin_sim's monitor) that must announce READY before the first tick "
              "and acknowledge the ticks they receive, without being waited for at each tick",
              read_only=True),
    ParamSpec("observer_lag", 20,
              "lockstep: ticks the clock may run ahead of the slowest observer (0: observers "
              "are not waited for); bounds an observer's backlog below its readers' history "
              "(1000 messages, 40 ticks of up to 25 FinState samples) so that it loses none",
              minimum=0, maximum=40, read_only=True),
    ParamSpec("duration", 0.0, "stop ticking after this simulated time [s]; 0 = run forever",
              minimum=0.0, maximum=1e7, read_only=True),
    ParamSpec("events", [""],
              "run-time parameter changes T:NODE:PARAM=VALUE, applied between the ticks before "
              "and at T (deterministic in lockstep)", read_only=True),
    ParamSpec("heartbeat_period", 0.1,
              "period of /sim/heartbeat on the wall clock [s]: the drives tell a paused "
              "lockstep clock (heartbeat alive) from a lost one", minimum=0.01, maximum=1.0,
              read_only=True),
    ParamSpec("stall_timeout", 5.0,
              "lockstep: a tick not acknowledged for this long (wall) is a stalled graph: the "
              "heartbeat says so and the drives go to 0 V [s]", minimum=0.1, maximum=3600.0,
              read_only=True),
    ParamSpec("ready_timeout", 60.0, "wall seconds to wait for every participant [s]",
              minimum=1.0, maximum=3600.0, read_only=True),
    ParamSpec("ack_timeout", 10.0,
              "lockstep: wall seconds to wait for a tick's acknowledgements before logging "
              "a stalled participant [s]", minimum=0.1, maximum=3600.0, read_only=True),
)


def specs_by_name(specs: Sequence[ParamSpec]) -> dict[str, ParamSpec]:
    """Index a schema by parameter name."""
    return {s.name: s for s in specs}

#: The guidance node (``<vehicle>/guidance``, :class:`~ipmc_fin_ros.guidance.GuidanceCore`): the
#: mission's fin commands at every tick. ``build_graph`` sets ``design``, ``voltage_limit`` and
#: ``vehicle_config`` from the vehicle's plants, drives and body, so the guidance's model is the
#: graph's. A zero for a bandwidth, gain, speed or distance means "derived from the models"
#: (docs/guidance.md).
GUIDANCE = COMMON + (
    ParamSpec("mission", "cruise",
              "cruise | turn_left | turn_right (open loop) | goal (wait for goal_pose or "
              "guidance/setpoint, fins off meanwhile) | heading:DEG[,SPEED] | waypoints:FILE | "
              "hold:X,Y | a mission file (path or config/missions/ name); none = goal",
              read_only=True),
    ParamSpec("mission_amplitude", 0.0698,
              "target flapping amplitude of the open-loop missions' commands [rad]",
              minimum=0.0, maximum=0.785),
    ParamSpec("mission_frequency", 0.0,
              "drive frequency of every command [Hz]; 0 = track resonance", minimum=0.0,
              maximum=1000.0),
    ParamSpec("mission_turn_ratio", 0.5,
              "amplitude of the inner fin relative to the outer one in turn_left / turn_right",
              minimum=0.0, maximum=1.0),
    ParamSpec("mission_objective", "",
              "objective sent with the commands: empty (the drives' controller.objective), "
              "amplitude, max_thrust or thrust_per_watt (closed loop: empty or amplitude)",
              choices=("", "amplitude", "max_thrust", "thrust_per_watt")),
    ParamSpec("fins", ["left", "right"], "fins the mission commands", read_only=True),
    ParamSpec("design", "baseline",
              "fin design of both fins (name or YAML), for the thrust and drive models "
              "(build_graph: the plants')", read_only=True),
    ParamSpec("vehicle_config", "",
              "vehicle parameter YAML of the body model; empty = config/vehicle.yaml "
              "(build_graph: the vehicle's)", read_only=True),
    ParamSpec("voltage_limit", 3.0,
              "the drives' limits.voltage_limit [V]: sets the largest amplitude at resonance "
              "(build_graph: the drives')", minimum=0.01, maximum=10.0, read_only=True),
    ParamSpec("amplitude_margin", 0.98,
              "largest commanded amplitude as a fraction of what the voltage limit allows",
              minimum=0.1, maximum=1.0, read_only=True),
    ParamSpec("amplitude_floor", 0.05,
              "smallest commanded amplitude while enabled, fraction of the largest (keeps the "
              "drives' phase lock)", minimum=0.0, maximum=0.5, read_only=True),
    ParamSpec("speed", 0.0,
              "cruise speed [m/s] (missions without a speed); 0 = cruise_fraction x the top "
              "speed, at most the speed where the body's directional divergence reaches the yaw "
              "loop's bandwidth", minimum=1e-5, maximum=2.0, allow_zero=True, read_only=True),
    ParamSpec("cruise_fraction", 0.6,
              "default cruise speed as a fraction of the straight-line top speed",
              minimum=0.05, maximum=1.0, read_only=True),
    ParamSpec("heading.bandwidth", 0.0,
              "yaw-rate loop natural frequency [rad/s]; 0 = 1 / (2.5 (actuator lag + loop delay))",
              minimum=1e-4, maximum=10.0, allow_zero=True, read_only=True),
    ParamSpec("heading.gain", 0.0,
              "yaw-rate demand per radian of heading error [1/s]; 0 = bandwidth / 4",
              minimum=1e-5, maximum=10.0, allow_zero=True, read_only=True),
    ParamSpec("heading.rate_limit_fraction", 0.6,
              "largest yaw-rate demand as a fraction of the largest steady yaw rate at the speed "
              "(0.6: the steady turn then needs 77 % of the fins' yaw authority, the rest is kept "
              "for the drives' overshoot and the blade model's steps)", minimum=0.05,
              maximum=2.0, read_only=True),
    ParamSpec("heading.integral", True, "integral action in the yaw-rate loop", read_only=True),
    ParamSpec("speed.bandwidth", 0.0,
              "speed loop natural frequency [rad/s]; 0 = min(3 / surge time constant at the "
              "cruise speed, heading.bandwidth / 5)", minimum=1e-5, maximum=10.0,
              allow_zero=True, read_only=True),
    ParamSpec("speed.integral", True, "integral action in the speed loop", read_only=True),
    ParamSpec("anti_windup", True,
              "back-calculation anti-windup of both integrators (off only for comparison)",
              read_only=True),
    ParamSpec("munk_feedforward", True,
              "cancel the Munk moment and the sway-yaw Coriolis force with the measured "
              "velocity through the water (off only for comparison)", read_only=True),
    ParamSpec("waypoint.acceptance_radius", 0.0,
              "acceptance radius of points without one [m]; 0 = the larger of the turning "
              "radius and 4 U / k_psi at the mission's speed", minimum=1e-3, maximum=100.0,
              allow_zero=True, read_only=True),
    ParamSpec("los.lookahead", 0.0,
              "line-of-sight lookahead distance [m]; 0 = the larger of the turning radius and "
              "4 U / k_psi at the mission's speed",
              minimum=1e-3, maximum=100.0, allow_zero=True, read_only=True),
    ParamSpec("los.integral_gain", 0.5,
              "ILOS integral gain sigma / U [-] (0 = plain line of sight, no crab learning)",
              minimum=0.0, maximum=10.0, read_only=True),
    ParamSpec("station.exit_factor", 2.0,
              "station keeping heads back to the point beyond this many acceptance radii",
              minimum=1.1, maximum=20.0, read_only=True),
)


def spec(name: str, specs: Sequence[ParamSpec] = LIMITS) -> ParamSpec:
    """The spec called ``name`` in ``specs`` (default: the drive's limits).

    Raises
    ------
    KeyError
        If there is none.
    """
    for s in specs:
        if s.name == name:
            return s
    raise KeyError(name)
