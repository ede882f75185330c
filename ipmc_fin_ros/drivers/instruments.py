"""SCPI command sets per instrument model, kept as data (``config/instruments/*.yaml``).

A command set names the commands a function generator needs for a sine drive: configure
sequence, per-field setters, output on/off, and queries with an optional regular expression
that extracts the number from the reply.  Templates use ``{ch}`` (channel number) and
``{value}`` (a number formatted with ``number_format``); the keep-alive commands also
``{cycles}`` (the burst length N).

Optional sections:

``keep_alive``
    The commands of a triggered burst of N cycles re-armed by the driver (see
    :class:`KeepAlive`), or ``{supported: false, reason: ...}`` for a family that cannot do
    it (the driver then refuses keep-alive with the reason).
``emulator``
    What a real instrument of the model answers (``idn``, ``onoff`` replies of the output
    query); :meth:`ipmc_fin_ros.testing.ScpiEmulator.for_model` uses it.

No rclpy here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ipmc_fin_ros import yamlio

from ..config_paths import candidate_config_dirs
from ..errors import ConfigError

AMPLITUDE_UNITS = ("VPP", "VRMS", "VPK")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def instrument_dirs() -> list[Path]:
    """Directories searched for ``<model>.yaml``, in order.

    ``<config>/instruments`` for each candidate configuration directory of
    :func:`ipmc_fin_ros.config_paths.candidate_config_dirs` (``IPMC_FIN_CONFIG_DIR``, the source
    tree, the colcon share directory, ``sys.prefix/share``).
    """
    return [d / "instruments" for d in candidate_config_dirs()]


def available_models() -> list[str]:
    """Names of the shipped command sets."""
    names: set[str] = set()
    for d in instrument_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


@dataclass(frozen=True)
class Query:
    """A query and how to extract its value.

    Parameters
    ----------
    query : str
        Query template, e.g. ``"SOUR{ch}:FREQ?"``.
    pattern : str or None
        Regular expression with one group holding the value; None means the whole reply.
    on, off : str or None
        (YAML keys ``on_reply`` / ``off_reply``; bare ``on``/``off`` are booleans in YAML 1.1.)
        For the output-state query: regular expressions (case-insensitive, searched in the
        reply) for "on" and "off"; defaults ``^(1|ON)$`` and ``^(0|OFF)$``.
    """

    query: str
    pattern: str | None = None
    on: str | None = None
    off: str | None = None

    def extract(self, reply: str) -> str:
        """Return the value part of ``reply``.

        Raises
        ------
        ValueError
            If the pattern does not match.
        """
        text = reply.strip()
        if self.pattern is None:
            return text
        m = re.search(self.pattern, text)
        if m is None:
            raise ValueError(f"reply {reply!r} does not match {self.pattern!r}")
        return m.group(1)

    def number(self, reply: str) -> float:
        """Parse the reply as a finite float.

        Raises
        ------
        ValueError
            If the reply is not a finite number.
        """
        text = self.extract(reply)
        if not re.fullmatch(_NUMBER, text):
            raise ValueError(f"reply {reply!r} is not a number")
        value = float(text)
        if not math.isfinite(value) or abs(value) >= 9.9e37:  # 9.9E37 is SCPI "not a number"
            raise ValueError(f"reply {reply!r} is not a finite number")
        return value

    def is_on(self, reply: str) -> bool:
        """Interpret an output-state reply.

        Raises
        ------
        ValueError
            If the reply is neither on nor a recognised off.
        """
        text = reply.strip()
        if re.search(self.on or r"^(1|ON)$", text, flags=re.IGNORECASE):
            return True
        if re.search(self.off or r"^(0|OFF)$", text, flags=re.IGNORECASE):
            return False
        raise ValueError(f"output-state reply {reply!r} is neither on nor off")


@dataclass(frozen=True)
class KeepAlive:
    """Commands of the keep-alive mode: a triggered burst of N cycles, re-armed by the driver.

    After N cycles without a new trigger the instrument stops at its idle level (the voltage
    at the burst's start phase, i.e. the offset for a 0 degree start), so the output stops by
    itself within N cycles of the last re-arm when the driving process dies.

    Parameters
    ----------
    configure : tuple of str
        Sent after the model's ``configure`` list; templates may use ``{ch}`` and ``{cycles}``.
    trigger : str
        The re-arm (one software trigger of this channel), e.g. ``"TRIG{ch}"``.
    state : Query or None
        Query of the burst state (``on_reply`` / ``off_reply`` as for the output query); the
        driver checks it is on after configure and at every read-back.
    cycles : Query or None
        Query of the burst count; checked against N like ``state``.
    benign_errors : tuple of str
        Error-queue codes (e.g. ``"-211"``, "Trigger ignored") that a re-arm arriving just
        before the end of a running burst may queue; they are not driver errors.
    max_cycles : int
        Largest N the instrument accepts.
    source : str
        Where the commands come from (manual, section), and what is estimated.
    """

    configure: tuple[str, ...]
    trigger: str
    state: Query | None = None
    cycles: Query | None = None
    benign_errors: tuple[str, ...] = ()
    max_cycles: int = 1_000_000
    source: str = ""


@dataclass(frozen=True)
class CommandSet:
    """A model's SCPI command set (see ``config/instruments/*.yaml``).

    Attributes are documented in the YAML files; amplitudes in ``limits`` are in
    ``amplitude_unit`` at the generator output into the configured (high-Z) load.
    """

    model: str
    description: str
    source: str
    dialect: str
    amplitude_unit: str
    number_format: str
    write_termination: str
    read_termination: str
    idn_pattern: str | None
    min_frequency: float
    max_frequency: float
    min_amplitude: float
    max_amplitude: float
    max_offset: float
    configure: tuple[str, ...]
    set_frequency: str
    set_amplitude: str
    set_offset: str
    output_on: str
    output_off: str
    identity: str
    error: str | None
    frequency: Query
    amplitude: Query
    offset: Query
    output: Query
    limit_queries: dict[str, Query] = field(default_factory=dict)
    path: str = ""
    keep_alive: KeepAlive | None = None
    keep_alive_unsupported: str = ""
    emulator: dict[str, Any] = field(default_factory=dict)

    def fmt(self, value: float) -> str:
        """Format a number as sent to the instrument."""
        return format(value, self.number_format)

    def render(self, template: str, channel: int, value: float | None = None,
               cycles: int | None = None) -> str:
        """Fill a template with the channel, an optional value and an optional burst count."""
        text = template.replace("{ch}", str(channel))
        if value is not None:
            text = text.replace("{value}", self.fmt(value))
        if cycles is not None:
            text = text.replace("{cycles}", str(int(cycles)))
        return text

    def to_unit(self, zero_to_peak: float) -> float:
        """Convert a sine's zero-to-peak amplitude [V] to ``amplitude_unit``."""
        if self.amplitude_unit == "VPP":
            return 2.0 * zero_to_peak
        if self.amplitude_unit == "VRMS":
            return zero_to_peak / math.sqrt(2.0)
        return zero_to_peak

    def from_unit(self, value: float) -> float:
        """Convert an amplitude in ``amplitude_unit`` to a sine's zero-to-peak [V]."""
        if self.amplitude_unit == "VPP":
            return 0.5 * value
        if self.amplitude_unit == "VRMS":
            return value * math.sqrt(2.0)
        return value


_TOP_KEYS = frozenset({"model", "description", "source", "dialect", "amplitude_unit",
                       "number_format", "write_termination", "read_termination", "idn_pattern",
                       "limits", "commands", "queries", "keep_alive", "emulator"})
_LIMIT_KEYS = frozenset({"min_frequency", "max_frequency", "min_amplitude", "max_amplitude",
                         "max_offset"})
_COMMAND_KEYS = frozenset({"configure", "set_frequency", "set_amplitude", "set_offset",
                           "output_on", "output_off"})
_QUERY_KEYS = frozenset({"identity", "error", "frequency", "amplitude", "offset", "output",
                         "limits"})
_KEEP_ALIVE_KEYS = frozenset({"supported", "reason", "source", "configure", "trigger", "queries",
                              "benign_errors", "max_cycles", "gap"})
_EMULATOR_KEYS = frozenset({"idn", "onoff"})


def _known(d: dict[Any, Any], allowed: frozenset[str], prefix: str) -> None:
    unknown = sorted(str(k) for k in d if k not in allowed)
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}",
                          f"unknown key; allowed: {', '.join(sorted(allowed))}")


def _req(d: dict[str, Any], key: str, where: str) -> Any:
    if key not in d or d[key] is None:
        raise ConfigError(f"{where}.{key}", "missing")
    return d[key]


def _query(d: Any, where: str) -> Query:
    if isinstance(d, str):
        return Query(d)
    if not isinstance(d, dict) or "query" not in d:
        raise ConfigError(where, "must be a string or a mapping with 'query'")
    unknown = set(d) - {"query", "pattern", "on_reply", "off_reply"}
    if unknown:
        raise ConfigError(where, f"unknown keys {sorted(map(str, unknown))}")
    for key in ("pattern", "on_reply", "off_reply"):
        if d.get(key) is not None:
            try:
                re.compile(d[key])
            except re.error as exc:
                raise ConfigError(f"{where}.{key}", f"bad regular expression: {exc}") from None
    return Query(str(d["query"]), d.get("pattern"), d.get("on_reply"),
                 d.get("off_reply"))


def _keep_alive(d: Any) -> tuple[KeepAlive | None, str]:
    """Parse the ``keep_alive`` section: (commands or None, reason it is not supported)."""
    if d is None:
        return None, "the command set has no keep_alive section"
    if not isinstance(d, dict):
        raise ConfigError("keep_alive", "must be a mapping")
    _known(d, _KEEP_ALIVE_KEYS, "keep_alive.")
    if d.get("supported", True) is False:
        reason = str(d.get("reason") or "").strip()
        if not reason:
            raise ConfigError("keep_alive.reason", "say why the family cannot do keep-alive")
        return None, reason
    configure = d.get("configure") or []
    if not isinstance(configure, list) or not all(isinstance(c, str) for c in configure):
        raise ConfigError("keep_alive.configure", "must be a list of strings")
    trigger = _req(d, "trigger", "keep_alive")
    if not isinstance(trigger, str) or not trigger.strip():
        raise ConfigError("keep_alive.trigger", "must be a command string")
    queries = d.get("queries") or {}
    if not isinstance(queries, dict):
        raise ConfigError("keep_alive.queries", "must be a mapping")
    _known(queries, frozenset({"state", "cycles"}), "keep_alive.queries.")
    state = _query(queries["state"], "keep_alive.queries.state") if queries.get("state") \
        else None
    cycles = _query(queries["cycles"], "keep_alive.queries.cycles") if queries.get("cycles") \
        else None
    benign = d.get("benign_errors") or []
    if not isinstance(benign, list):
        raise ConfigError("keep_alive.benign_errors", "must be a list of error codes")
    max_cycles = d.get("max_cycles", 1_000_000)
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1:
        raise ConfigError("keep_alive.max_cycles", f"must be an integer >= 1, got {max_cycles!r}")
    return KeepAlive(tuple(configure), trigger, state, cycles,
                     tuple(str(c).strip() for c in benign), max_cycles,
                     str(d.get("source", ""))), ""


def _emulator(d: Any) -> dict[str, Any]:
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise ConfigError("emulator", "must be a mapping")
    _known(d, _EMULATOR_KEYS, "emulator.")
    out: dict[str, Any] = {}
    if "idn" in d:
        out["idn"] = str(d["idn"])
    if "onoff" in d:
        onoff = d["onoff"]
        if not (isinstance(onoff, list) and len(onoff) == 2):
            raise ConfigError("emulator.onoff", "must be a list [on_reply, off_reply]")
        out["onoff"] = (str(onoff[0]), str(onoff[1]))
    return out


def load_command_set(name_or_path: str | Path) -> CommandSet:
    """Load a command set by model name (``config/instruments/<name>.yaml``) or path.

    Parameters
    ----------
    name_or_path : str or Path
        A model name such as ``"keysight_33500"`` or a YAML file path.

    Returns
    -------
    CommandSet

    Raises
    ------
    ConfigError
        If the file is missing or a field is invalid.
    """
    path = Path(name_or_path)
    if not path.suffix:
        for d in instrument_dirs():
            if (d / f"{name_or_path}.yaml").is_file():
                path = d / f"{name_or_path}.yaml"
                break
        else:
            raise ConfigError("model", f"unknown instrument {name_or_path!r}; "
                              f"known: {available_models()} or a YAML path")
    if not path.is_file():
        raise ConfigError("model", f"no such instrument file {str(path)!r}")
    try:
        data = yamlio.safe_load(path.read_text())
    except yamlio.YAMLError as exc:
        raise ConfigError("model", f"{path}: invalid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError("model", f"{path}: top level must be a mapping")
    _known(data, _TOP_KEYS, "")
    unit = str(data.get("amplitude_unit", "VPP")).upper()
    if unit not in AMPLITUDE_UNITS:
        raise ConfigError("amplitude_unit", f"{unit!r}; allowed: {AMPLITUDE_UNITS}")
    lim = _req(data, "limits", "instrument")
    cmd = _req(data, "commands", "instrument")
    qry = _req(data, "queries", "instrument")
    for section, keys, name in ((lim, _LIMIT_KEYS, "limits."), (cmd, _COMMAND_KEYS, "commands."),
                                (qry, _QUERY_KEYS, "queries.")):
        if not isinstance(section, dict):
            raise ConfigError(name.rstrip("."), "must be a mapping")
        _known(section, keys, name)
    numbers = {}
    for key in ("min_frequency", "max_frequency", "min_amplitude", "max_amplitude", "max_offset"):
        value = _req(lim, key, "limits")
        if isinstance(value, str):  # YAML 1.1 reads 1.0e6 (no exponent sign) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value < 0):
            raise ConfigError(f"limits.{key}", f"must be a finite number >= 0, got {value!r}")
        numbers[key] = float(value)
    if numbers["min_frequency"] >= numbers["max_frequency"]:
        raise ConfigError("limits.min_frequency", "must be < limits.max_frequency")
    if not 0 < numbers["min_amplitude"] < numbers["max_amplitude"]:
        raise ConfigError("limits.min_amplitude", "must be > 0 and < limits.max_amplitude")
    fmt = str(data.get("number_format", ".10g"))
    try:
        format(1.5, fmt)
    except ValueError:
        raise ConfigError("number_format", f"bad format spec {fmt!r}") from None
    configure = cmd.get("configure") or []
    if not isinstance(configure, list) or not all(isinstance(c, str) for c in configure):
        raise ConfigError("commands.configure", "must be a list of strings")
    limit_queries = {}
    for key, q in (qry.get("limits") or {}).items():
        if key not in _LIMIT_KEYS:
            raise ConfigError(f"queries.limits.{key}", "unknown limit")
        limit_queries[key] = _query(q, f"queries.limits.{key}")
    keep_alive, unsupported = _keep_alive(data.get("keep_alive"))
    return CommandSet(
        model=str(data.get("model", path.stem)),
        description=str(data.get("description", "")),
        source=str(data.get("source", "")),
        dialect=str(data.get("dialect", "scpi")),
        amplitude_unit=unit,
        number_format=fmt,
        write_termination=str(data.get("write_termination", "\n")),
        read_termination=str(data.get("read_termination", "\n")),
        idn_pattern=data.get("idn_pattern"),
        configure=tuple(configure),
        set_frequency=str(_req(cmd, "set_frequency", "commands")),
        set_amplitude=str(_req(cmd, "set_amplitude", "commands")),
        set_offset=str(_req(cmd, "set_offset", "commands")),
        output_on=str(_req(cmd, "output_on", "commands")),
        output_off=str(_req(cmd, "output_off", "commands")),
        identity=str(qry.get("identity", "*IDN?")),
        error=qry.get("error"),
        frequency=_query(_req(qry, "frequency", "queries"), "queries.frequency"),
        amplitude=_query(_req(qry, "amplitude", "queries"), "queries.amplitude"),
        offset=_query(_req(qry, "offset", "queries"), "queries.offset"),
        output=_query(_req(qry, "output", "queries"), "queries.output"),
        limit_queries=limit_queries,
        path=str(path),
        keep_alive=keep_alive,
        keep_alive_unsupported=unsupported,
        emulator=_emulator(data.get("emulator")),
        **numbers,
    )
