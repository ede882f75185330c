"""Parameter schemas of the nodes: names, types, defaults, ranges, units, descriptions.

Pure Python (no rclpy). The nodes turn these specs into ROS parameter descriptors with ranges
(:mod:`ipmc_fin_ros.nodes.common`) and use :func:`validate` both at start-up and whenever a
parameter is set at run time, so a wrong value is rejected with the same clear reason everywhere.
``config/*.yaml`` files hold the defaults in ROS 2 parameter-file form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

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
        data = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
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

COMMON = (
    ParamSpec("step_period", 0.1, "tick period of the simulated clock [s]: the period at which "
              "the nodes exchange commands, waveforms, wrenches and odometry",
              minimum=1e-4, maximum=1.0, read_only=True),
    ParamSpec("lockstep", True,
              "wait for every input of the previous tick before stepping (deterministic); "
              "false: use the latest input (real-time mode)", read_only=True),
)

FIN_PLANT = COMMON + (
    ParamSpec("side", "left", "which fin this node simulates", choices=("left", "right"),
              read_only=True),
    ParamSpec("design", "baseline",
              "fin design: baseline, gomphosus_varius, scarus_frenatus, stethojulis_trilineata or "
              "a YAML path", read_only=True),
    ParamSpec("state_period", 0.01,
              "FinState sample period [s]: one FinState per sample, published in a burst at each "
              "tick (step_period must be a whole multiple); the drive's controller sees the fin "
              "at this rate", minimum=1e-4, maximum=1.0, read_only=True),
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
              "take the free-stream speed from /vehicle/odom (false: speed_override)",
              read_only=True),
    ParamSpec("speed_override", 0.0, "free-stream speed when use_vehicle_speed is false [m/s]",
              minimum=-2.0, maximum=2.0),
)

FIN_DRIVE = COMMON + (
    ParamSpec("side", "left", "which fin this node drives", choices=("left", "right"),
              read_only=True),
    ParamSpec("autostart", True,
              "configure and activate the driver at start-up (false: wait for lifecycle "
              "transitions, the usual choice on hardware)", read_only=True),
    ParamSpec("command_lockstep", False,
              "lockstep only: wait for a FinCommand stamped with every previous tick (set by "
              "fin_sim when sim_clock publishes the mission)", read_only=True),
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
    ParamSpec("driver.timeout", 0.5,
              "instrument I/O timeout [s]; every driver call can block this long when the "
              "instrument stops answering, so keep it short", minimum=0.01, maximum=30.0,
              read_only=True),
    ParamSpec("limits.voltage_limit", 3.0,
              "largest amplitude + |offset| at the IPMC [V]; hardware-safe default, the paper's "
              "6 V only by raising it", minimum=0.01, maximum=10.0),
    ParamSpec("limits.offset_limit", 0.5, "largest |DC offset| at the IPMC [V]", minimum=0.0,
              maximum=1.0),
    ParamSpec("limits.min_frequency", 0.1, "lowest drive frequency [Hz]", minimum=0.01,
              maximum=100.0),
    ParamSpec("limits.max_frequency", 50.0, "highest drive frequency [Hz]", minimum=0.1,
              maximum=200.0),
    ParamSpec("limits.command_timeout", 0.5,
              "a FinCommand older than this drives the output to 0 V [s]", minimum=0.01,
              maximum=60.0),
    ParamSpec("controller.frequency_min", 0.5, "lower end of the resonance search [Hz]",
              minimum=0.01, maximum=100.0, read_only=True),
    ParamSpec("controller.frequency_max", 10.0, "upper end of the resonance search [Hz]",
              minimum=0.1, maximum=200.0, read_only=True),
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
    ParamSpec("controller.reidentify_period", 0.0,
              "re-identify the resonance every this many seconds [s]; 0 = only when the "
              "response drops", minimum=0.0, maximum=1e6, read_only=True),
)

VEHICLE = COMMON + (
    ParamSpec("vehicle_config", "", "vehicle parameter YAML; empty = config/vehicle.yaml",
              read_only=True),
    ParamSpec("fins", ["left", "right"], "fins whose wrenches drive the body", read_only=True),
    ParamSpec("odom_frame", "odom", "world-fixed frame (ENU, REP 105)", read_only=True),
    ParamSpec("base_frame", "base_link", "body frame (FLU, REP 103)", read_only=True),
    ParamSpec("publish_tf", True, "broadcast odom -> base_link on /tf and the fin frames on "
              "/tf_static", read_only=True),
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
              "but are not waited for at each tick", read_only=True),
    ParamSpec("duration", 0.0, "stop ticking after this simulated time [s]; 0 = run forever",
              minimum=0.0, maximum=1e7, read_only=True),
    ParamSpec("mission", "none",
              "built-in mission published as FinCommands each tick: none (commands come from "
              "elsewhere), cruise, turn_left, turn_right",
              choices=("none", "cruise", "turn_left", "turn_right"), read_only=True),
    ParamSpec("mission_amplitude", 0.0698,
              "target flapping amplitude of the mission's commands [rad]",
              minimum=0.0, maximum=1.0),
    ParamSpec("mission_frequency", 0.0,
              "mission drive frequency [Hz]; 0 = track resonance", minimum=0.0, maximum=200.0),
    ParamSpec("mission_turn_ratio", 0.5,
              "amplitude of the inner fin relative to the outer one in a turn", minimum=0.0,
              maximum=1.0),
    ParamSpec("mission_fins", ["left", "right"], "fins the mission commands", read_only=True),
    ParamSpec("ready_timeout", 60.0, "wall seconds to wait for every participant [s]",
              minimum=1.0, maximum=3600.0, read_only=True),
    ParamSpec("ack_timeout", 10.0,
              "lockstep: wall seconds to wait for a tick's acknowledgements before reporting "
              "a stalled participant [s]", minimum=0.1, maximum=3600.0, read_only=True),
)


def specs_by_name(specs: Sequence[ParamSpec]) -> dict[str, ParamSpec]:
    """Index a schema by parameter name."""
    return {s.name: s for s in specs}
