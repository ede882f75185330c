"""The process graph of a simulation run: which node runs in which process with which parameters.

Pure Python: builds the node list and merges parameter files, validating every value against the
nodes' schemas before anything starts, so a wrong parameter stops ``fin_sim`` with one clear line.
Used by ``fin_sim`` and mirrored by ``launch/fin_sim.launch.py``.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.params import (
    FIN_DRIVE,
    FIN_PLANT,
    SIM_CLOCK,
    VEHICLE,
    ParamSpec,
    load_ros_params_file,
    specs_by_name,
    validate_all,
)
from ipmc_fin_ros.sim.plant_logic import samples_per_tick


@dataclass
class NodeProcess:
    """One node to start in its own process.

    Parameters
    ----------
    executable : str
        Package executable (``lib/ipmc_fin_ros/<executable>``).
    module : str
        Python module holding ``main``.
    name : str
        Node name.
    namespace : str
        Node namespace (``/`` for none).
    params : dict
        Validated parameters (``use_sim_time`` added for stepped nodes).
    """

    executable: str
    module: str
    name: str
    namespace: str
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def fqn(self) -> str:
        """Fully qualified node name."""
        ns = self.namespace.rstrip("/")
        return f"{ns}/{self.name}" if ns else f"/{self.name}"


SCHEMAS: dict[str, Sequence[ParamSpec]] = {
    "fin_plant": FIN_PLANT,
    "fin_drive": FIN_DRIVE,
    "vehicle_dynamics": VEHICLE,
    "sim_clock": SIM_CLOCK,
}


def _matching_sections(files: Sequence[Mapping[str, dict[str, Any]]], proc: NodeProcess
                       ) -> dict[str, Any]:
    """Merge the sections of ROS parameter files that apply to ``proc`` (later files win).

    A section applies when its key is ``/**``, the node name, ``/**/<name>``, the fully qualified
    name, or a ``fnmatch`` pattern matching the fully qualified name.
    """
    out: dict[str, Any] = {}
    for data in files:
        for key, params in data.items():
            k = key if key.startswith("/") else "/**/" + key
            if k in ("/**", f"/**/{proc.name}", proc.fqn) or fnmatch.fnmatchcase(
                    proc.fqn, k.replace("/**/", "*/").replace("/**", "*")):
                out.update(params)
    return out


def build_graph(*, design: str, duration: float, real_time_factor: float,
                step_period: float | None, sides: Sequence[str] = ("left", "right"),
                mission: str = "cruise", mission_amplitude: float | None = None,
                mission_frequency: float = 0.0, params_files: Sequence[str | Path] = (),
                default_params: str | Path | None = None,
                observers: Sequence[str] = ()) -> list[NodeProcess]:
    """Return the processes of a run, parameters merged and validated.

    Parameters
    ----------
    design : str
        Fin design name or YAML path, for every fin.
    duration : float
        Simulated seconds to run [s] (0 = until stopped).
    real_time_factor : float
        Simulated seconds per wall second; 0 = lockstep.
    step_period : float or None
        Clock tick [s], for every node; None = the ``sim_clock`` section of the parameter files
        (default 0.1 s).
    sides : sequence of str
        Fins of the vehicle.
    mission, mission_amplitude, mission_frequency
        Built-in mission (see :class:`ipmc_fin_ros.sim.mission.Mission`); amplitude [rad],
        frequency [Hz] (0 = track resonance). ``mission_amplitude=None`` keeps the parameter
        files' value.
    params_files : sequence of path
        User parameter files (ROS 2 format), applied after ``default_params``.
    default_params : path, optional
        The package's defaults (``config/fin_sim.yaml``).

    Returns
    -------
    list of NodeProcess
        In start order: plants, drives, vehicle, clock.

    Raises
    ------
    ConfigError
        Any parameter of any node out of its schema, or an unreadable file.
    """
    lockstep = real_time_factor == 0.0
    procs: list[NodeProcess] = []
    for side in sides:
        procs.append(NodeProcess("fin_plant", "ipmc_fin_ros.nodes.fin_plant", "fin_plant",
                                 f"/fin/{side}", {"side": side, "design": design}))
    for side in sides:
        procs.append(NodeProcess("fin_drive", "ipmc_fin_ros.nodes.fin_drive", "fin_drive",
                                 f"/fin/{side}", {"side": side,
                                                  "command_lockstep": lockstep
                                                  and mission != "none"}))
    procs.append(NodeProcess("vehicle_dynamics", "ipmc_fin_ros.nodes.vehicle_dynamics",
                             "vehicle_dynamics", "/vehicle", {"fins": list(sides)}))
    clock = NodeProcess("sim_clock", "ipmc_fin_ros.nodes.sim_clock", "sim_clock", "/", {
        "real_time_factor": float(real_time_factor), "duration": float(duration),
        "mission": mission, "mission_frequency": float(mission_frequency),
        "mission_fins": list(sides)})
    if mission_amplitude is not None:
        clock.params["mission_amplitude"] = float(mission_amplitude)
    procs.append(clock)

    files = []
    if default_params is not None:
        files.append(load_ros_params_file(default_params))
    files += [load_ros_params_file(f) for f in params_files]
    stepped = [p.fqn for p in procs if p.executable != "sim_clock"]
    if step_period is None:
        step_period = _matching_sections(files, clock).get(
            "step_period", specs_by_name(SIM_CLOCK)["step_period"].default)
    for proc in procs:
        merged = _matching_sections(files, proc)
        merged.update(proc.params)            # the command line wins over files
        merged["step_period"] = float(step_period)
        if proc.executable != "sim_clock":
            merged["lockstep"] = lockstep
        else:
            merged["participants"] = stepped
            merged["observers"] = list(observers) or [""]
        merged.pop("use_sim_time", None)
        schema = SCHEMAS[proc.executable]
        try:
            proc.params = validate_all(schema, merged)
            if proc.executable == "fin_plant":
                samples_per_tick(proc.params["step_period"], proc.params["state_period"])
        except ConfigError as exc:
            raise ConfigError(f"{proc.fqn}.{exc.field}", exc.reason) from None
        if proc.executable != "sim_clock":
            proc.params["use_sim_time"] = True
    return procs


def write_params_file(proc: NodeProcess, path: str | Path) -> Path:
    """Write ``proc.params`` as a ROS 2 parameter file for its fully qualified name."""
    p = Path(path)
    p.write_text(yaml.safe_dump({proc.fqn: {"ros__parameters": proc.params}}, sort_keys=True),
                 encoding="utf-8")
    return p
