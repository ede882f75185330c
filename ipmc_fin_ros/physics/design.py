"""Fin designs: the data a fin model needs, loaded from YAML and validated.

A design file (``config/designs/<name>.yaml``) gives the planform, the material (a name in
``config/materials.yaml``, whose calibrated values are taken from ``config/calibration.yaml``), the
water, the kinematics and the model resolution. Every number may be written plainly or as a mapping
``{value: ..., unit: ..., status: paper|lit|est|calibrated, source: "..."}``; the status and source
of every value end up in :attr:`FinDesign.provenance`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ipmc_fin_ros import yamlio
from ipmc_fin_ros.config_paths import config_dir
from ipmc_fin_ros.errors import ConfigError

__all__ = [
    "BLADE_MODEL_NAMES",
    "CONTROLLABLE_PARAMETERS",
    "Coupling",
    "DESIGN_NAMES",
    "Electrical",
    "FinDesign",
    "KINEMATICS",
    "PITCH_LAW_NAMES",
    "RANGES",
    "REFERENCE_FLAP_VOLTAGE",
    "Water",
    "available_designs",
    "check_frequency",
    "check_voltage",
    "load_design",
]

#: The designs shipped in ``config/designs``.
DESIGN_NAMES = ("baseline", "gomphosus_varius", "scarus_frenatus", "stethojulis_trilineata")

#: Parameters the ROS plant may change at run time (``FinSimulator.set_design``).
CONTROLLABLE_PARAMETERS = ("youngs_modulus", "thickness", "length")

#: Allowed ranges ``(low, high, unit)``, inclusive, for validated scalar fields.
RANGES: dict[str, tuple[float, float, str]] = {
    "length": (1.0e-3, 1.0, "m"),
    "chord": (1.0e-4, 0.5, "m"),
    "thickness": (1.0e-5, 5.0e-3, "m"),
    "youngs_modulus": (1.0e5, 1.0e12, "Pa"),
    "density": (100.0, 30000.0, "kg/m^3"),
    "pitch_amplitude": (0.0, math.radians(80.0), "rad"),
    "pitch_phase": (-2.0 * math.pi, 2.0 * math.pi, "rad"),
    "reference_flap": (math.radians(0.01), math.radians(60.0), "rad"),
    "coupling.d0": (1.0e-15, 1.0e-3, "m/V"),
    "coupling.corner_frequency": (1.0e-3, 1.0e5, "Hz"),
    "coupling.order": (0.1, 4.0, "-"),
    "coupling.thickness_exponent": (-5.0, 5.0, "-"),
    "coupling.reference_thickness": (1.0e-5, 5.0e-3, "m"),
    "water.density": (500.0, 2000.0, "kg/m^3"),
    "water.viscosity": (1.0e-5, 1.0, "Pa s"),
    "drive_voltage": (0.0, 100.0, "V"),
    "max_voltage": (1.0e-3, 100.0, "V"),
    "max_frequency": (1.0e-2, 1.0e5, "Hz"),
    "n_modes": (1, 30, "-"),
    "n_elements": (1, 2000, "-"),
    # electrical model of the strip (ipmc_fin_ros.physics.electrical)
    "electrical.capacitance_per_area": (1.0e-3, 1.0e4, "F/m^2"),
    "electrical.sheet_resistance": (1.0e-4, 1.0e4, "ohm/sq"),
    "electrical.ion_resistivity": (1.0e-4, 1.0e6, "ohm m"),
    "electrical.leakage_resistivity": (1.0e-2, 1.0e12, "ohm m"),
    "electrical.contact_resistance": (0.0, 1.0e4, "ohm"),
    "electrical.n_sections": (1, 200, "-"),
}

_HYDRO = ("sader", "four_coefficient")

#: Blade-element kinematics: the beam's own deflected shape (``"modal"``) or a rigid plate.
KINEMATICS = ("modal", "rigid")
#: Blade-element model variants (``ipmc_fin_ros.physics.blade.BLADE_MODELS``).
BLADE_MODEL_NAMES = ("v2", "v1")
#: Pitch laws (``ipmc_fin_ros.physics.blade.PITCH_LAWS``): the pitch scales with the flap
#: (``"proportional"``, default) or is the full amplitude at any flap (``"fixed"``).
PITCH_LAW_NAMES = ("proportional", "fixed")
#: Drive amplitude [V] whose resonant flap is a design's reference flap when the file gives none
#: (the paper's operating point: 10 deg pitch at the 6 V resonance).
REFERENCE_FLAP_VOLTAGE = 6.0


@dataclass(frozen=True)
class Coupling:
    """Electromechanical coupling ``d(w) = d0 (h/h_ref)^p / (1 + j w/w_c)^alpha``.

    Attributes
    ----------
    d0 : float
        Low-frequency coupling [m/V] in the convention ``M = d E b h V / 2``.
    corner_frequency : float
        ``w_c / (2 pi)`` [Hz].
    order : float
        ``alpha`` [-]; 1 = first-order low-pass, non-integer = fractional.
    thickness_exponent : float
        ``p`` of the optional thickness law ``d(h) = d0 (h / h_ref)^p`` [-]; 0 = fixed ``d``
        (default).
    reference_thickness : float
        ``h_ref`` [m] at which ``d = d0``.
    """

    d0: float
    corner_frequency: float
    order: float = 1.0
    thickness_exponent: float = 0.0
    reference_thickness: float = 0.18e-3


@dataclass(frozen=True)
class Electrical:
    """Electrical parameters of the strip, scaled by planform and thickness (per area / sheet).

    The strip is a distributed RC line (:mod:`ipmc_fin_ros.physics.electrical`): two electrodes of
    sheet resistance ``R_s`` along the span, and through the thickness, per unit area, the ionic
    resistance ``rho_i h`` in series with the double-layer capacitance ``C_a``, which is shunted
    by the leakage (faradaic / electronic) resistance ``rho_l h``.

    Attributes
    ----------
    capacitance_per_area : float
        Double-layer capacitance per electrode area ``C_a`` [F/m^2] (the two interfaces in
        series), independent of the thickness.
    sheet_resistance : float
        Sheet resistance of ONE electrode ``R_s`` [ohm/sq].
    ion_resistivity : float
        Through-thickness ionic resistivity ``rho_i`` [ohm m], in series with ``C_a``.
    leakage_resistivity : float
        Through-thickness leakage resistivity ``rho_l`` [ohm m], in parallel with ``C_a``.
    contact_resistance : float
        Lumped resistance of the clamp contacts and leads [ohm].
    n_sections : int
        Sections of the time-domain ladder.
    """

    capacitance_per_area: float
    sheet_resistance: float
    ion_resistivity: float
    leakage_resistivity: float
    contact_resistance: float = 0.0
    n_sections: int = 12


@dataclass(frozen=True)
class Water:
    """Fluid properties.

    Attributes
    ----------
    density : float
        rho_f [kg/m^3].
    viscosity : float
        mu_f [Pa s].
    """

    density: float = 998.0
    viscosity: float = 1.0e-3


@dataclass(frozen=True)
class FinDesign:
    """A rectangular IPMC fin, its material, the water and the model resolution.

    Attributes
    ----------
    name : str
        Design name.
    length : float
        Span / beam length L [m].
    chord : float
        Chord c = beam width b [m].
    thickness : float
        h [m].
    youngs_modulus : float
        E [Pa].
    density : float
        IPMC density rho [kg/m^3].
    coupling : Coupling
        d(w).
    pitch_amplitude : float
        Pitch amplitude theta0 [rad] (``"proportional"``: at the reference flap).
    pitch_phase : float
        Pitch phase chi [rad]: ``theta = theta0 sin(wt + chi)`` for the flap ``phi0 cos wt``
        (``"proportional"``: times ``phi0 / phi_ref``); 0 = leading edge into the stroke
        (feathering), pi = the opposite sign.
    pitch_law : str
        ``'proportional'`` (default: passive, coupled twist, linear in the flap; ``theta0`` at
        ``reference_flap``) or ``'fixed'`` (``theta0`` at any non-zero flap, locked to its phase;
        the paper's prescribed kinematics, kept for comparison). ``docs/blade.md`` section 2.
    reference_flap : float
        Flap amplitude phi_ref [rad] at which the proportional law pitches by ``pitch_amplitude``
        (the shipped designs: their own flap at 6 V at resonance). A changed beam keeps the gain
        ``theta0 / phi_ref`` (pitch per flap), not the 10 deg. Unused by ``'fixed'``.
    kinematics : str
        Blade-element kinematics: ``'modal'`` (the beam's own deflected shape, default) or
        ``'rigid'`` (a rigid plate rotating by ``atan(w_tip / L)``, the paper's form).
    blade_model : str
        ``'v2'`` (default) or ``'v1'`` (the blade model before issue 11, for comparison).
    n_modes : int
        Number of beam modes.
    n_elements : int
        Number of blade elements.
    water : Water
        Fluid.
    hydro_function : str
        ``'sader'`` or ``'four_coefficient'``.
    force_coefficients : str
        Name of the blade-element force-coefficient set.
    static_correction : bool
        Add the quasi-static residual of the truncated modes (exact low-frequency limit).
    drive_voltage : float
        Default drive amplitude [V].
    max_voltage : float
        Largest accepted drive amplitude [V].
    max_frequency : float
        Largest accepted drive frequency [Hz].
    electrical : Electrical or None
        Electrical model parameters (``None``: the design has no ``electrical:`` section and no
        current is modelled).
    provenance : Mapping[str, str]
        ``field -> "status: source"`` for every value read from configuration.
    """

    name: str
    length: float
    chord: float
    thickness: float
    youngs_modulus: float
    density: float
    coupling: Coupling
    pitch_amplitude: float = math.radians(10.0)
    pitch_phase: float = 0.0
    pitch_law: str = "proportional"
    reference_flap: float = math.radians(4.0)
    kinematics: str = "modal"
    blade_model: str = "v2"
    n_modes: int = 3
    n_elements: int = 20
    water: Water = field(default_factory=Water)
    hydro_function: str = "sader"
    force_coefficients: str = "dickinson1999"
    static_correction: bool = True
    drive_voltage: float = 6.0
    max_voltage: float = 10.0
    max_frequency: float = 1000.0
    electrical: Electrical | None = None
    provenance: Mapping[str, str] = field(default_factory=dict, compare=False)

    def replace(self, **changes: Any) -> FinDesign:
        """Return a validated copy with fields changed.

        Parameters
        ----------
        **changes
            Top-level fields (``thickness=...``), coupling fields (``d0=``, ``corner_frequency=``,
            ``order=``, ``thickness_exponent=``, ``reference_thickness=``) or water fields
            (``water_density=``, ``water_viscosity=``).

        Returns
        -------
        FinDesign
            The changed design.

        Raises
        ------
        ConfigError
            If a field is unknown or a value is out of range.
        """
        top: dict[str, Any] = {}
        cpl: dict[str, Any] = {}
        wat: dict[str, Any] = {}
        cfields = {f.name for f in dataclasses.fields(Coupling)}
        tfields = {f.name for f in dataclasses.fields(FinDesign)}
        for key, val in changes.items():
            if key in cfields:
                cpl[key] = val
            elif key in ("water_density", "water_viscosity"):
                wat[key.split("_", 1)[1]] = val
            elif key in tfields:
                top[key] = val
            else:
                raise ConfigError(key, "unknown design field")
        if cpl:
            top["coupling"] = dataclasses.replace(top.get("coupling", self.coupling), **cpl)
        if wat:
            top["water"] = dataclasses.replace(top.get("water", self.water), **wat)
        out = dataclasses.replace(self, **top)
        out.validate()
        return out

    def validate(self) -> FinDesign:
        """Check every field; return ``self``.

        Returns
        -------
        FinDesign
            ``self``.

        Raises
        ------
        ConfigError
            Naming the field and the allowed range.
        """
        values: dict[str, Any] = {
            "length": self.length,
            "chord": self.chord,
            "thickness": self.thickness,
            "youngs_modulus": self.youngs_modulus,
            "density": self.density,
            "pitch_amplitude": self.pitch_amplitude,
            "pitch_phase": self.pitch_phase,
            "reference_flap": self.reference_flap,
            "coupling.d0": self.coupling.d0,
            "coupling.corner_frequency": self.coupling.corner_frequency,
            "coupling.order": self.coupling.order,
            "coupling.thickness_exponent": self.coupling.thickness_exponent,
            "coupling.reference_thickness": self.coupling.reference_thickness,
            "water.density": self.water.density,
            "water.viscosity": self.water.viscosity,
            "drive_voltage": self.drive_voltage,
            "max_voltage": self.max_voltage,
            "max_frequency": self.max_frequency,
            "n_modes": self.n_modes,
            "n_elements": self.n_elements,
        }
        for key, val in values.items():
            _check_range(key, val)
        if self.electrical is not None:
            for f in dataclasses.fields(Electrical):
                values[f"electrical.{f.name}"] = getattr(self.electrical, f.name)
                _check_range(f"electrical.{f.name}", values[f"electrical.{f.name}"])
        for key in ("n_modes", "n_elements", "electrical.n_sections"):
            if key in values and int(values[key]) != values[key]:
                raise ConfigError(key, f"must be an integer, got {values[key]!r}")
        if self.drive_voltage > self.max_voltage:
            raise ConfigError(
                "drive_voltage",
                f"must be in [0, max_voltage = {self.max_voltage:g}] V, got {self.drive_voltage:g}",
            )
        if self.hydro_function not in _HYDRO:
            raise ConfigError(
                "hydro_function", f"must be one of {_HYDRO}, got {self.hydro_function!r}"
            )
        if self.pitch_law not in PITCH_LAW_NAMES:
            raise ConfigError(
                "pitch_law", f"must be one of {PITCH_LAW_NAMES}, got {self.pitch_law!r}"
            )
        if self.kinematics not in KINEMATICS:
            raise ConfigError("kinematics", f"must be one of {KINEMATICS}, got {self.kinematics!r}")
        if self.blade_model not in BLADE_MODEL_NAMES:
            raise ConfigError(
                "blade_model", f"must be one of {BLADE_MODEL_NAMES}, got {self.blade_model!r}"
            )
        if not isinstance(self.force_coefficients, str) or not self.force_coefficients:
            raise ConfigError("force_coefficients", "must be the name of a coefficient set")
        names = _coefficient_names()
        if names is not None and self.force_coefficients not in names:
            raise ConfigError(
                "force_coefficients",
                f"must be one of {sorted(names)}, got {self.force_coefficients!r}",
            )
        return self

    @property
    def second_moment(self) -> float:
        """``I = b h^3 / 12`` [m^4]."""
        return self.chord * self.thickness**3 / 12.0

    @property
    def flexural_rigidity(self) -> float:
        """``E I`` [N m^2]."""
        return self.youngs_modulus * self.second_moment

    @property
    def mass_per_length(self) -> float:
        """``rho b h`` [kg/m]."""
        return self.density * self.chord * self.thickness

    def coupling_d0_effective(self) -> float:
        """``d0 (h / h_ref)^p`` [m/V], the low-frequency coupling at this thickness."""
        c = self.coupling
        return float(c.d0 * (self.thickness / c.reference_thickness) ** c.thickness_exponent)

    def summary(self) -> dict[str, Any]:
        """Plain-dict view of the numeric fields (SI), for JSON output."""
        d = dataclasses.asdict(self)
        d["provenance"] = dict(self.provenance)
        return d


def _coefficient_names() -> set[str] | None:
    try:
        from ipmc_fin_ros.physics.blade import COEFFICIENT_SETS
    except Exception:  # noqa: BLE001 - blade model not available yet
        return None
    return set(COEFFICIENT_SETS)


def _check_range(key: str, val: Any) -> None:
    lo, hi, unit = RANGES[key]
    try:
        x = float(val)
    except (TypeError, ValueError):
        raise ConfigError(
            key, f"must be a number in [{lo:g}, {hi:g}] {unit}, got {val!r}"
        ) from None
    if isinstance(val, bool) or not math.isfinite(x) or x < lo or x > hi:
        raise ConfigError(key, f"must be a finite number in [{lo:g}, {hi:g}] {unit}, got {val!r}")


def check_frequency(frequency_hz: Any, design: FinDesign, field_name: str = "frequency") -> None:
    """Raise :class:`ConfigError` unless every frequency is in ``(0, design.max_frequency]`` Hz.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies [Hz].
    design : FinDesign
        Supplies ``max_frequency``.
    field_name : str
        Name used in the error.
    """
    import numpy as np

    try:
        f = np.asarray(frequency_hz, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field_name, "must be a number in (0, max_frequency] Hz") from None
    if (
        f.size == 0
        or not np.all(np.isfinite(f))
        or np.any(f <= 0)
        or np.any(f > design.max_frequency)
    ):
        raise ConfigError(
            field_name,
            f"must be finite and in (0, {design.max_frequency:g}] Hz, got {frequency_hz!r}",
        )


def check_voltage(voltage: Any, design: FinDesign, field_name: str = "voltage") -> None:
    """Raise :class:`ConfigError` unless every amplitude is in ``[0, design.max_voltage]`` V.

    Parameters
    ----------
    voltage : array_like
        Voltage amplitudes (or instantaneous voltages, by magnitude) [V].
    design : FinDesign
        Supplies ``max_voltage``.
    field_name : str
        Name used in the error.
    """
    import numpy as np

    try:
        v = np.abs(np.asarray(voltage, dtype=float))
    except (TypeError, ValueError):
        raise ConfigError(field_name, "must be a number") from None
    if not np.all(np.isfinite(v)) or np.any(v > design.max_voltage):
        raise ConfigError(
            field_name, f"must be finite with |V| <= {design.max_voltage:g} V, got {voltage!r}"
        )


# --------------------------------------------------------------------------------------- loading


def available_designs() -> list[str]:
    """Names of the design files in ``config/designs``."""
    d = config_dir() / "designs"
    return sorted(p.stem for p in d.glob("*.yaml"))


def _read_yaml(path: Path, field_name: str) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as fh:
            data = yamlio.safe_load(fh)
    except FileNotFoundError:
        raise ConfigError(field_name, f"file not found: {path}") from None
    except yamlio.YAMLError as exc:
        raise ConfigError(field_name, f"invalid YAML in {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(field_name, f"{path} must contain a mapping")
    return data


def _value(node: Any, key: str, prov: dict[str, str], default_status: str = "unstated") -> Any:
    """Unwrap ``{value:, status:, source:}`` or a plain value; record provenance."""
    if isinstance(node, Mapping):
        if "value" not in node:
            raise ConfigError(key, "mapping must have a 'value' entry")
        status = str(node.get("status", default_status))
        source = str(node.get("source", ""))
        prov[key] = f"{status}: {source}" if source else status
        return node["value"]
    prov[key] = default_status
    return node


def _require(node: Mapping[str, Any], key: str, path: str) -> Any:
    if key not in node:
        raise ConfigError(f"{path}{key}", "missing required field")
    return node[key]


def _load_calibration(cfg: Path) -> dict[str, Any] | None:
    p = cfg / "calibration.yaml"
    if not p.is_file():
        return None
    return _read_yaml(p, "calibration")


def load_design(name_or_path: str, *, use_calibration: bool = True) -> FinDesign:
    """Load and validate a design by name (``config/designs/<name>.yaml``) or by YAML path.

    Parameters
    ----------
    name_or_path : str
        ``'baseline'``, ``'gomphosus_varius'``, ``'scarus_frenatus'``, ``'stethojulis_trilineata'``
        or a path to a YAML file.
    use_calibration : bool
        Take material values marked ``calibrated: true`` from ``config/calibration.yaml`` (default);
        ``False`` keeps the starting estimates in ``materials.yaml`` (used by the calibration).

    Returns
    -------
    FinDesign
        The validated design.

    Raises
    ------
    ConfigError
        Unknown design, missing field, non-finite or out-of-range value (the message names the
        field and the allowed range).
    """
    cfg = config_dir()
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        path = p
    else:
        path = cfg / "designs" / f"{name_or_path}.yaml"
        if not path.is_file():
            raise ConfigError(
                "design", f"unknown design {name_or_path!r}; available: {available_designs()}"
            )
    data = _read_yaml(path, "design")
    prov: dict[str, str] = {}

    name = str(data.get("name", path.stem))
    geom = _require(data, "geometry", "")
    if not isinstance(geom, Mapping):
        raise ConfigError("geometry", "must be a mapping with length, chord, thickness")
    geo = {
        k: _value(_require(geom, k, "geometry."), k, prov) for k in ("length", "chord", "thickness")
    }

    # material: a name in materials.yaml, or an inline mapping; inline keys override
    mat_node = _require(data, "material", "")
    materials = _read_yaml(cfg / "materials.yaml", "materials")
    if isinstance(mat_node, str):
        lib = materials.get("materials", {})
        if mat_node not in lib:
            raise ConfigError(
                "material", f"unknown material {mat_node!r}; available: {sorted(lib)}"
            )
        mat_name, mat = mat_node, dict(lib[mat_node])
    elif isinstance(mat_node, Mapping):
        mat_name, mat = str(mat_node.get("name", "inline")), dict(mat_node)
    else:
        raise ConfigError("material", "must be a material name or a mapping")
    for k, v in dict(data.get("material_overrides", {}) or {}).items():
        if k == "coupling" and isinstance(v, Mapping):
            mat["coupling"] = {**dict(mat.get("coupling", {})), **dict(v)}
        else:
            mat[k] = v

    calib = _load_calibration(cfg) if use_calibration else None
    fitted: dict[str, Any] = {}
    calib_tag = ""
    if calib is not None and calib.get("material") == mat_name:
        fitted = dict(calib.get("fitted", {}) or {})
        calib_tag = f"calibrated: config/calibration.yaml ({calib.get('date', 'undated')})"

    def mat_value(node: Any, key: str) -> Any:
        v = _value(node, key, prov)
        short = key.split(".")[-1]
        if isinstance(node, Mapping) and node.get("calibrated") and short in fitted:
            v = fitted[short]
            prov[key] = calib_tag
        return v

    e_mod = mat_value(_require(mat, "youngs_modulus", "material."), "youngs_modulus")
    rho = mat_value(_require(mat, "density", "material."), "density")
    cnode = _require(mat, "coupling", "material.")
    if not isinstance(cnode, Mapping):
        raise ConfigError("material.coupling", "must be a mapping")
    cvals = {
        "d0": mat_value(_require(cnode, "d0", "material.coupling."), "coupling.d0"),
        "corner_frequency": mat_value(
            _require(cnode, "corner_frequency", "material.coupling."), "coupling.corner_frequency"
        ),
    }
    for k, dflt in (("order", 1.0), ("thickness_exponent", 0.0), ("reference_thickness", 0.18e-3)):
        cvals[k] = mat_value(cnode[k], f"coupling.{k}") if k in cnode else dflt

    water_node = data.get("water", "fresh_water")
    if isinstance(water_node, str):
        fluids = materials.get("fluids", {})
        if water_node not in fluids:
            raise ConfigError("water", f"unknown fluid {water_node!r}; available: {sorted(fluids)}")
        water_node = fluids[water_node]
    if not isinstance(water_node, Mapping):
        raise ConfigError("water", "must be a fluid name or a mapping")
    water = Water(
        density=_to_float(
            _value(_require(water_node, "density", "water."), "water.density", prov),
            "water.density",
        ),
        viscosity=_to_float(
            _value(_require(water_node, "viscosity", "water."), "water.viscosity", prov),
            "water.viscosity",
        ),
    )

    kin = dict(data.get("kinematics", {}) or {})
    if "pitch_amplitude_deg" in kin:
        pitch = math.radians(
            _to_float(
                _value(kin["pitch_amplitude_deg"], "pitch_amplitude", prov), "pitch_amplitude"
            )
        )
    else:
        pitch = math.radians(10.0)
        prov["pitch_amplitude"] = "paper: default 10 deg"
    if "pitch_phase_deg" in kin:
        pitch_phase = math.radians(
            _to_float(_value(kin["pitch_phase_deg"], "pitch_phase", prov), "pitch_phase")
        )
    else:
        pitch_phase = 0.0
        prov["pitch_phase"] = "est: default 0 deg (quadrature, nose into the stroke; physics.md)"
    kinematics = str(_value(kin["shape"], "kinematics", prov)) if "shape" in kin else "modal"
    if "pitch_law" in kin:
        pitch_law = str(_value(kin["pitch_law"], "pitch_law", prov))
    else:
        pitch_law = "proportional"
        prov["pitch_law"] = "est: default proportional (passive twist scales with the flap)"
    ref_flap: float | None = None
    if "reference_flap_deg" in kin:
        ref_flap = math.radians(
            _to_float(_value(kin["reference_flap_deg"], "reference_flap", prov), "reference_flap")
        )

    model = dict(data.get("model", {}) or {})
    drive = dict(data.get("drive", {}) or {})

    def _opt(node: Mapping[str, Any], key: str, dflt: Any, pkey: str) -> Any:
        return _value(node[key], pkey, prov) if key in node else dflt

    electrical = _load_electrical(data.get("electrical"), prov)

    design = FinDesign(
        name=name,
        length=_to_float(geo["length"], "length"),
        chord=_to_float(geo["chord"], "chord"),
        thickness=_to_float(geo["thickness"], "thickness"),
        youngs_modulus=_to_float(e_mod, "youngs_modulus"),
        density=_to_float(rho, "density"),
        coupling=Coupling(**{k: _to_float(v, f"coupling.{k}") for k, v in cvals.items()}),
        pitch_amplitude=pitch,
        pitch_phase=pitch_phase,
        pitch_law=pitch_law,
        kinematics=kinematics,
        blade_model=str(model.get("blade_model", "v2")),
        n_modes=_to_int(model.get("n_modes", 3), "n_modes"),
        n_elements=_to_int(model.get("n_elements", 20), "n_elements"),
        water=water,
        hydro_function=str(model.get("hydro_function", "sader")),
        force_coefficients=str(model.get("force_coefficients", "dickinson1999")),
        static_correction=bool(model.get("static_correction", True)),
        drive_voltage=_to_float(_opt(drive, "voltage", 6.0, "drive_voltage"), "drive_voltage"),
        max_voltage=_to_float(_opt(drive, "max_voltage", 10.0, "max_voltage"), "max_voltage"),
        max_frequency=_to_float(
            _opt(drive, "max_frequency", 1000.0, "max_frequency"), "max_frequency"
        ),
        electrical=electrical,
        provenance=prov,
    )
    if ref_flap is None:
        # no reference flap in the file: the design's own resonant flap at 6 V (the value the
        # shipped files state; test_design checks them against it)
        from ipmc_fin_ros.physics.response import model_reference_flap

        ref_flap = model_reference_flap(design.validate())
        prov["reference_flap"] = (
            f"est: computed at load, the model's resonant flap at {REFERENCE_FLAP_VOLTAGE:g} V "
            f"({math.degrees(ref_flap):.4g} deg; response.model_reference_flap)"
        )
    return dataclasses.replace(design, reference_flap=ref_flap).validate()


def _load_electrical(node: Any, prov: dict[str, str]) -> Electrical | None:
    """Parse the optional ``electrical:`` section of a design file."""
    if node is None:
        return None
    if not isinstance(node, Mapping):
        raise ConfigError("electrical", "must be a mapping of electrical parameters")
    known = {f.name for f in dataclasses.fields(Electrical)}
    for key in node:
        if key not in known:
            raise ConfigError(f"electrical.{key}", f"unknown field; known: {sorted(known)}")
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(Electrical):
        key = f"electrical.{f.name}"
        if f.name in node:
            val = _value(node[f.name], key, prov)
            kw[f.name] = _to_int(val, key) if f.name == "n_sections" else _to_float(val, key)
        elif f.default is dataclasses.MISSING:
            raise ConfigError(key, "missing required field")
    return Electrical(**kw)


def _to_float(val: Any, key: str) -> float:
    if isinstance(val, bool):
        raise ConfigError(key, f"must be a number, got {val!r}")
    try:
        x = float(val)
    except (TypeError, ValueError):
        lo, hi, unit = RANGES.get(key, (float("nan"), float("nan"), ""))
        raise ConfigError(
            key, f"must be a number in [{lo:g}, {hi:g}] {unit}, got {val!r}"
        ) from None
    if not math.isfinite(x):
        lo, hi, unit = RANGES.get(key, (float("nan"), float("nan"), ""))
        raise ConfigError(key, f"must be a finite number in [{lo:g}, {hi:g}] {unit}, got {val!r}")
    return x


def _to_int(val: Any, key: str) -> int:
    x = _to_float(val, key)
    if int(x) != x:
        raise ConfigError(key, f"must be an integer, got {val!r}")
    return int(x)
