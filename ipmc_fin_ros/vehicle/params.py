"""Vehicle parameters (loaded and validated from ``config/vehicle.yaml``) and estimators for them.

Every number in the YAML file is an estimate [est]; its source is written next to it.  The helpers
here reproduce the estimates (prolate-spheroid added mass after Lamb, *Hydrodynamics* §373, 6th ed.
1932; inertia of a uniform spheroid) so the file can be checked and regenerated.  The drag is
either computed from the flow (section ``drag: {model: flow, ...}``, see
:mod:`ipmc_fin_ros.vehicle.drag`) or given as linear + quadratic coefficients (section
``damping``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ipmc_fin_ros import yamlio
from ipmc_fin_ros.config_paths import config_file
from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.vehicle.drag import FlowDrag

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class WaterCurrent:
    """A uniform, irrotational water current over ``odom`` (still water by default).

    The body is carried by the water: the vehicle integrates its velocity *relative to the water*
    through the hydrodynamic terms (added mass, Coriolis, damping) and moves over ground with the
    water's velocity added (Fossen 2011, sec. 10.3, "relative velocity" form for an irrotational
    current). Optionally each component wanders as a slow, seeded Ornstein-Uhlenbeck random walk
    around ``velocity``.

    Attributes
    ----------
    velocity : tuple
        Mean water velocity ``(east, north)`` in ``odom`` (ENU) [m/s].
    random_walk_std : float
        Stationary standard deviation of each component's wander [m/s] (0: constant current).
    random_walk_time_constant : float
        Correlation time of the wander [s] (> 0).
    seed : int
        Seed of the wander's random generator (the same seed and steps give the same current).
    """

    velocity: tuple[float, float] = (0.0, 0.0)
    random_walk_std: float = 0.0
    random_walk_time_constant: float = 300.0
    seed: int = 0

    def __post_init__(self) -> None:
        """Normalise and validate (raises :class:`ConfigError`)."""
        try:
            vel = tuple(float(x) for x in self.velocity)
        except (TypeError, ValueError):
            raise ConfigError("current.velocity", "must be [east, north] in m/s") from None
        if len(vel) != 2 or not all(math.isfinite(x) and abs(x) <= 5.0 for x in vel):
            raise ConfigError("current.velocity", "must be [east, north], each in [-5, 5] m/s")
        # + 0.0 turns a -0.0 from YAML into +0.0 (still water is exactly zero)
        object.__setattr__(self, "velocity", (vel[0] + 0.0, vel[1] + 0.0))
        _rng("current.random_walk.std", float(self.random_walk_std), 0.0, 5.0)
        _rng("current.random_walk.time_constant", float(self.random_walk_time_constant),
             1e-3, 1e9)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError("current.random_walk.seed", f"must be an integer >= 0, got "
                              f"{self.seed!r}")

    @property
    def active(self) -> bool:
        """Whether there is any current at all (non-zero mean or a wander)."""
        return self.velocity != (0.0, 0.0) or self.random_walk_std > 0.0

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> WaterCurrent:
        """Build from the ``current`` section of ``config/vehicle.yaml`` (``None``: still water)."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ConfigError("current", "must be a mapping (velocity, random_walk)")
        known = {"velocity", "random_walk"}
        for key in data:
            if key not in known:
                raise ConfigError(f"current.{key}", f"unknown key; known: {sorted(known)}")
        walk = data.get("random_walk") or {}
        if not isinstance(walk, Mapping):
            raise ConfigError("current.random_walk", "must be a mapping (std, time_constant, seed)")
        for key in walk:
            if key not in ("std", "time_constant", "seed"):
                raise ConfigError(f"current.random_walk.{key}",
                                  "unknown key; known: std, time_constant, seed")
        try:
            std = float(walk.get("std", 0.0))
            tc = float(walk.get("time_constant", 300.0))
        except (TypeError, ValueError):
            raise ConfigError("current.random_walk", "std and time_constant must be numbers"
                              ) from None
        return cls(velocity=tuple(data.get("velocity", (0.0, 0.0))),  # type: ignore[arg-type]
                   random_walk_std=std, random_walk_time_constant=tc,
                   seed=walk.get("seed", 0))


def parse_current(text: str, base: WaterCurrent | None = None) -> WaterCurrent:
    """A water current from ``EAST,NORTH[,STD]`` [m/s] (``fin_sim --current``).

    The ``current`` parameter of ``vehicle_dynamics``; the random walk's time constant and seed
    come from ``base``.

    Parameters
    ----------
    text : str
        ``"east,north"`` or ``"east,north,std"``; empty: ``base`` unchanged.
    base : WaterCurrent, optional
        The vehicle file's current (default still water).

    Returns
    -------
    WaterCurrent
        The current.

    Raises
    ------
    ConfigError
        Field ``current``: not two or three numbers, or out of range.

    Examples
    --------
    >>> parse_current("0,0.003").velocity
    (0.0, 0.003)
    >>> parse_current("0.001,-0.002,0.0005").random_walk_std
    0.0005
    """
    base = base if base is not None else WaterCurrent()
    if not text.strip():
        return base
    parts = [p.strip() for p in text.split(",")]
    try:
        nums = [float(p) for p in parts]
    except ValueError:
        raise ConfigError("current", f"expected EAST,NORTH[,STD] in m/s, got {text!r}") from None
    if len(nums) not in (2, 3):
        raise ConfigError("current", f"expected EAST,NORTH[,STD] in m/s, got {text!r}")
    std = nums[2] if len(nums) == 3 else base.random_walk_std
    try:
        return WaterCurrent((nums[0], nums[1]), std, base.random_walk_time_constant, base.seed)
    except ConfigError as exc:
        raise ConfigError("current", exc.reason) from None


def lamb_k_factors(aspect_ratio: float) -> tuple[float, float, float]:
    """Lamb's added-mass coefficients of a prolate spheroid.

    Parameters
    ----------
    aspect_ratio : float
        Length / diameter ``a / b`` (>= 1; 1 is a sphere).

    Returns
    -------
    tuple
        ``(k1, k2, k_prime)``: axial and transverse added mass as fractions of the displaced mass,
        and the added moment of inertia about a transverse axis as a fraction of the displaced
        fluid's moment of inertia.  Sphere: ``(0.5, 0.5, 0)``.
    """
    if aspect_ratio < 1.0:
        raise ConfigError("body.aspect_ratio", "a prolate spheroid needs length >= diameter")
    if aspect_ratio - 1.0 < 1e-6:
        return 0.5, 0.5, 0.0
    e = math.sqrt(1.0 - 1.0 / aspect_ratio**2)
    lg = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e * e) / e**3 * (0.5 * lg - e)
    beta0 = 1.0 / e**2 - (1.0 - e * e) / (2.0 * e**3) * lg
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    kp = e**4 * (beta0 - alpha0) / (
        (2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * (beta0 - alpha0))
    )
    return k1, k2, kp


def prolate_spheroid_added_mass(
    length: float, diameter: float, fluid_density: float = 998.0
) -> tuple[float, float, float]:
    """Compute the added mass of a prolate spheroid in surge, sway and yaw.

    Parameters
    ----------
    length, diameter : float
        Spheroid length ``2a`` and diameter ``2b`` [m].
    fluid_density : float
        [kg/m^3].

    Returns
    -------
    tuple
        ``(a_u [kg], a_v [kg], a_r [kg m^2])`` = ``(-X_udot, -Y_vdot, -N_rdot)``.
    """
    a, b = 0.5 * length, 0.5 * diameter
    m_f = fluid_density * 4.0 / 3.0 * math.pi * a * b * b
    i_f = m_f * (a * a + b * b) / 5.0
    k1, k2, kp = lamb_k_factors(length / diameter)
    return k1 * m_f, k2 * m_f, kp * i_f


def spheroid_yaw_inertia(mass: float, length: float, diameter: float) -> float:
    """Compute the yaw inertia [kg m^2] of a uniform spheroid (transverse axis, through centre)."""
    a, b = 0.5 * length, 0.5 * diameter
    return mass * (a * a + b * b) / 5.0


@dataclass(frozen=True)
class VehicleParams:
    """3-DOF vehicle parameters (SI).  Added masses are positive (``a_u = -X_udot``).

    Attributes
    ----------
    name : str
        Label.
    length, diameter : float
        Body length and diameter [m] (informative; the model uses the coefficients below).
    mass : float
        Rigid-body mass [kg].
    izz : float
        Rigid-body yaw moment of inertia about the body origin's z axis [kg m^2].
    x_g : float
        CG ahead of the body origin (``base_link``) [m].
    added_mass : tuple
        ``(a_u [kg], a_v [kg], a_r [kg m^2])``.
    linear_damping : tuple
        ``(X_u [N s/m], Y_v [N s/m], N_r [N m s/rad])``, all >= 0 (``linear_quadratic`` model).
    quadratic_damping : tuple
        ``(X_uu [N s^2/m^2], Y_vv [N s^2/m^2], N_rr [N m s^2/rad^2])``, all >= 0.
    flow_drag : FlowDrag or None
        Drag from the flow (Reynolds-number dependent skin friction, form and cross-flow drag of the
        spheroid ``length x diameter``); None = the ``linear_quadratic`` model.
    fins : Mapping
        Fin name -> root position ``(x, y, z)`` in ``base_link`` FLU [m].
    fluid_density : float
        [kg/m^3].
    current : WaterCurrent
        Water current over ``odom`` (default: still water).
    """

    mass: float
    izz: float
    added_mass: Vec3
    linear_damping: Vec3 = (0.0, 0.0, 0.0)
    quadratic_damping: Vec3 = (0.0, 0.0, 0.0)
    fins: Mapping[str, Vec3] = field(default_factory=dict)
    x_g: float = 0.0
    length: float = 0.15
    diameter: float = 0.05
    fluid_density: float = 998.0
    name: str = "vehicle"
    flow_drag: FlowDrag | None = None
    current: WaterCurrent = field(default_factory=WaterCurrent)

    def __post_init__(self) -> None:
        """Normalise tuples and validate."""
        object.__setattr__(self, "added_mass", _vec3("added_mass", self.added_mass))
        object.__setattr__(self, "linear_damping", _vec3("damping.linear", self.linear_damping))
        object.__setattr__(
            self, "quadratic_damping", _vec3("damping.quadratic", self.quadratic_damping)
        )
        object.__setattr__(
            self, "fins", {str(k): _vec3(f"fins.{k}", v) for k, v in dict(self.fins).items()}
        )
        self.validate()
        if self.flow_drag is not None:
            fd = self.flow_drag
            _rng("drag.viscosity", fd.viscosity, 1e-5, 1.0)
            _rng("drag.transition_reynolds", fd.transition_reynolds, 1e3, 1e8)
            _rng("drag.crossflow_end_factor", fd.crossflow_end_factor, 0.0, 2.0)
            _rng("drag.crossflow_viscous", fd.crossflow_viscous, 0.0, 100.0)
            if fd.form_factor is not None:
                _rng("drag.form_factor", fd.form_factor, 0.0, 10.0)
            object.__setattr__(
                self, "flow_drag", fd.bind(self.length, self.diameter, self.fluid_density)
            )

    @property
    def drag_model(self) -> str:
        """``"flow"`` or ``"linear_quadratic"``."""
        return "linear_quadratic" if self.flow_drag is None else "flow"

    def validate(self) -> None:
        """Raise :class:`ConfigError` (field and allowed range) for an implausible value."""
        _rng("body.mass", self.mass, 1e-4, 1e3)
        _rng("body.izz", self.izz, 1e-9, 1e3)
        _rng("body.length", self.length, 1e-3, 10.0)
        _rng("body.diameter", self.diameter, 1e-3, 10.0)
        _rng("fluid_density", self.fluid_density, 1.0, 2000.0)
        if not isinstance(self.current, WaterCurrent):
            raise ConfigError("current", "must be a WaterCurrent")
        if not math.isfinite(self.x_g) or abs(self.x_g) > self.length:
            raise ConfigError("body.x_g", "must be finite with |x_g| <= length")
        for name, vec in (("added_mass", self.added_mass), ("damping.linear", self.linear_damping),
                          ("damping.quadratic", self.quadratic_damping)):
            for axis, val in zip(("surge", "sway", "yaw"), vec):
                if not (math.isfinite(val) and val >= 0.0):
                    raise ConfigError(f"{name}.{axis}", f"must be finite and >= 0, got {val}")
        for k, p in self.fins.items():
            if any(abs(c) > self.length for c in p):
                raise ConfigError(f"fins.{k}", "fin root must lie within one body length")
        # the 3x3 mass matrix must be positive definite (x_g couples sway and yaw)
        m22 = self.mass + self.added_mass[1]
        m33 = self.izz + self.added_mass[2]
        if m22 * m33 - (self.mass * self.x_g) ** 2 <= 0.0:
            raise ConfigError("body.izz", "mass matrix not positive definite; increase izz")

    def replace(self, **kw: Any) -> VehicleParams:
        """Copy with fields changed (validated)."""
        return replace(self, **kw)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> VehicleParams:
        """Build from the nested mapping of ``config/vehicle.yaml``."""
        try:
            body = dict(data["body"])
            am = dict(data["added_mass"])
            drag_node = dict(data.get("drag", {}) or {})
            model = str(drag_node.get("model", "linear_quadratic"))
            dmp = dict(data["damping"]) if model == "linear_quadratic" else {}
            fins = dict(data.get("fins", {}))
        except (KeyError, TypeError) as exc:
            raise ConfigError(
                str(exc).strip("'"), "missing section (body, added_mass, damping or drag)"
            ) from None
        if model not in ("flow", "linear_quadratic"):
            raise ConfigError("drag.model", f"must be 'flow' or 'linear_quadratic', got {model!r}")
        flow: FlowDrag | None = None
        if model == "flow":
            kw: dict[str, float | None] = {}
            for key in ("viscosity", "form_factor", "transition_reynolds",
                        "crossflow_end_factor", "crossflow_viscous"):
                if key in drag_node and drag_node[key] is not None:
                    try:
                        kw[key] = float(drag_node[key])
                    except (TypeError, ValueError):
                        raise ConfigError(f"drag.{key}", "must be a number") from None
            flow = FlowDrag(**kw)  # type: ignore[arg-type]

        def axes(section: str, d: Mapping[str, Any]) -> Vec3:
            try:
                return (float(d["surge"]), float(d["sway"]), float(d["yaw"]))
            except KeyError as exc:
                raise ConfigError(f"{section}.{exc.args[0]}", "is required") from None
            except (TypeError, ValueError):
                raise ConfigError(section, "surge, sway, yaw must be numbers") from None

        def num(key: str, default: float | None = None) -> float:
            if key not in body:
                if default is None:
                    raise ConfigError(f"body.{key}", "is required")
                return default
            try:
                return float(body[key])
            except (TypeError, ValueError):
                raise ConfigError(f"body.{key}", "must be a number") from None

        return cls(
            name=str(data.get("name", "vehicle")),
            length=num("length"),
            diameter=num("diameter"),
            mass=num("mass"),
            izz=num("izz"),
            x_g=num("x_g", 0.0),
            fluid_density=float(data.get("fluid_density", 998.0)),
            added_mass=axes("added_mass", am),
            linear_damping=axes("damping.linear", dict(dmp.get("linear", {})))
            if flow is None else (0.0, 0.0, 0.0),
            quadratic_damping=axes("damping.quadratic", dict(dmp.get("quadratic", {})))
            if flow is None else (0.0, 0.0, 0.0),
            fins={k: _vec3(f"fins.{k}", v) for k, v in fins.items()},
            flow_drag=flow,
            current=WaterCurrent.from_mapping(data.get("current")),
        )


def default_vehicle_yaml() -> Path:
    """Path of the packaged ``vehicle.yaml``.

    Resolved like every other configuration file (:func:`ipmc_fin_ros.config_paths.config_dir`:
    ``IPMC_FIN_CONFIG_DIR``, the source tree, the ament share directory (colcon), ``sys.prefix``).
    """
    return config_file("vehicle.yaml")


def load_vehicle_params(path: str | Path | None = None) -> VehicleParams:
    """Load and validate vehicle parameters from YAML (default: the packaged file).

    Raises
    ------
    ConfigError
        Missing file, YAML syntax error, missing field or out-of-range value.
    """
    p = Path(path) if path is not None else default_vehicle_yaml()
    try:
        data = yamlio.safe_load(p.read_text())
    except OSError as exc:
        raise ConfigError("vehicle", f"cannot read {p}: {exc.strerror}") from None
    except yamlio.YAMLError as exc:
        raise ConfigError("vehicle", f"{p} is not valid YAML: {exc}") from None
    if not isinstance(data, Mapping):
        raise ConfigError("vehicle", f"{p} must contain a mapping")
    return VehicleParams.from_mapping(data)


def _vec3(name: str, v: Any) -> Vec3:
    try:
        vals = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ConfigError(name, "must be a list of 3 numbers") from None
    if len(vals) != 3 or not all(math.isfinite(x) for x in vals):
        raise ConfigError(name, "must be a list of 3 finite numbers")
    return (vals[0], vals[1], vals[2])


def _rng(name: str, v: float, lo: float, hi: float) -> None:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
        raise ConfigError(name, f"must be in [{lo:g}, {hi:g}], got {v!r}")
