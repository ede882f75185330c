"""Frequency-domain model of an IPMC fin in water (after Brunetto et al. 2008, paper eqs 7-12).

Per unit length, ``E I w'''' + c_v w_t + (rho A + m_a) w_tt = 0`` with the electro-active moment
``M = d(w) E b h V / 2`` uniform along the strip (it enters mode i through ``phi_i'(L)``).
``m_a = m_d Gamma_r(w)`` and ``c_v = m_d w Gamma_i(w)`` are evaluated at every drive frequency,
so the response is the exact harmonic solution of the truncated modal model with
frequency-dependent hydrodynamic loading. Mode i (``beta_i = (beta_i L) / L``)::

    q_i / M = phi_i'(1) / (L^2 [E I beta_i^4 - w^2 (rho A + m_a) + j w c_v])

equivalent to the paper's ``H_i(w) = 1 / (1 - (w/w_i,f)^2 + 2 j xi_i w/w_i,f)`` with::

    w_i,f = w_i,vac (1 + m_a/(rho A))^-1/2,     xi_i = c_v / (2 (rho A + m_a) w_i,f).

**Damping (paper eq 11).** As printed, eq 11 divides ``c_v`` by ``rho A`` alone; for the
baseline strip that gives xi ~ 1.5 (no resonance peak), contradicting the paper's own figures.
Here the modal mass includes the added mass (``rho A + m_a``), giving xi ~ 0.12 for the baseline.

**Static correction.** A uniform moment converges slowly in the modal series (3 modes: 1.4 %
low static tip deflection). With ``static_correction`` (default) the quasi-static residual of the
truncated modes, ``M (L^2/EI) (xi^2/2 - sum_i phi_i(xi) phi_i'(1) / (beta_i L)^4)``, is added,
so the low-frequency limit is exactly ``w_tip = M L^2 / (2 E I)`` for any number of modes
(against the exact continuum solution: 2e-6 relative at 2.8 Hz with 3 modes).

Everything here broadcasts over frequency and over batches of designs (NumPy arrays for any
parameter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.physics.coupling import active_moment, coupling_d
from ipmc_fin_ros.physics.design import FinDesign, check_frequency, check_voltage
from ipmc_fin_ros.physics.hydro import displaced_mass_per_length, hydrodynamic_function
from ipmc_fin_ros.physics.modes import mode_set

__all__ = [
    "FinModel",
    "FrequencyResponse",
    "batch_natural_frequency",
    "batch_span_shape",
    "blade_model_for",
    "model_reference_flap",
    "batch_resonance",
    "batch_tip_response",
    "design_arrays",
]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def design_arrays(design: FinDesign) -> dict[str, Any]:
    """Keyword arguments of the ``batch_*`` functions for one design.

    Parameters
    ----------
    design : FinDesign
        The design.

    Returns
    -------
    dict
        ``length, chord, thickness, youngs_modulus, density, d0, corner_frequency, order,
        water_density, water_viscosity, n_modes, hydro, static_correction`` (``d0`` includes the
        thickness law).
    """
    return {
        "length": design.length,
        "chord": design.chord,
        "thickness": design.thickness,
        "youngs_modulus": design.youngs_modulus,
        "density": design.density,
        "d0": design.coupling_d0_effective(),
        "corner_frequency": design.coupling.corner_frequency,
        "order": design.coupling.order,
        "water_density": design.water.density,
        "water_viscosity": design.water.viscosity,
        "n_modes": design.n_modes,
        "hydro": design.hydro_function,
        "static_correction": design.static_correction,
    }


def _modal_flexibility(
    freq: NDArray[np.float64],
    length: Any,
    chord: Any,
    thickness: Any,
    youngs_modulus: Any,
    density: Any,
    water_density: float,
    water_viscosity: float,
    n_modes: int,
    hydro: str,
) -> tuple[NDArray[np.complex128], Any, Any]:
    """Return ``q_i / M`` with a trailing mode axis, ``EI`` and ``L`` (broadcast arrays)."""
    ms = mode_set(int(n_modes))
    L = np.asarray(length, float)
    b = np.asarray(chord, float)
    h = np.asarray(thickness, float)
    ei = np.asarray(youngs_modulus, float) * b * h**3 / 12.0
    gamma = hydrodynamic_function(hydro, freq, b, water_density, water_viscosity)
    w = 2.0 * np.pi * freq
    md = displaced_mass_per_length(b, water_density)
    m = np.asarray(density, float) * b * h + md * gamma.real
    c = md * w * gamma.imag
    k = ei[..., None] * ms.beta_l**4 / (L[..., None] ** 4)
    den = k - (w * w * m)[..., None] + 1j * (w * c)[..., None]
    return ms.tip_slope / (L[..., None] ** 2 * den), ei, L


def batch_tip_response(
    frequency_hz: ArrayLike,
    *,
    length: ArrayLike,
    chord: ArrayLike,
    thickness: ArrayLike,
    youngs_modulus: ArrayLike,
    density: ArrayLike,
    d0: ArrayLike,
    corner_frequency: ArrayLike,
    order: ArrayLike = 1.0,
    voltage: ArrayLike = 1.0,
    water_density: float = 998.0,
    water_viscosity: float = 1.0e-3,
    n_modes: int = 3,
    hydro: str = "sader",
    static_correction: bool = True,
) -> NDArray[np.complex128]:
    """Complex tip deflection amplitude [m], broadcast over frequency and design parameters.

    Parameters
    ----------
    frequency_hz : array_like
        Drive frequency [Hz] (> 0).
    length, chord, thickness : array_like
        L, b, h [m].
    youngs_modulus : array_like
        E [Pa].
    density : array_like
        rho [kg/m^3].
    d0 : array_like
        Low-frequency coupling [m/V] (include any thickness law).
    corner_frequency : array_like
        f_c [Hz].
    order : array_like
        alpha [-].
    voltage : array_like
        Drive amplitude V0 [V].
    water_density, water_viscosity : float
        rho_f [kg/m^3], mu_f [Pa s].
    n_modes : int
        Number of modes.
    hydro : {'sader', 'four_coefficient'}
        Hydrodynamic function.
    static_correction : bool
        Add the truncated modes' quasi-static residual.

    Returns
    -------
    ndarray of complex
        ``w(L)`` [m], phase relative to the voltage.
    """
    f = np.asarray(frequency_hz, dtype=float)
    flex, ei, L = _modal_flexibility(
        f,
        length,
        chord,
        thickness,
        youngs_modulus,
        density,
        water_density,
        water_viscosity,
        n_modes,
        hydro,
    )
    ms = mode_set(int(n_modes))
    tip = flex @ ms.tip.astype(complex)
    if static_correction:
        tip = tip + L**2 / ei * (0.5 - float(ms.moment_tip_gain.sum()))
    d = coupling_d(f, d0, corner_frequency, order)
    moment = active_moment(d, youngs_modulus, chord, thickness, voltage)
    return np.asarray(tip * moment, dtype=complex)


def batch_natural_frequency(
    *,
    length: ArrayLike,
    chord: ArrayLike,
    thickness: ArrayLike,
    youngs_modulus: ArrayLike,
    density: ArrayLike,
    water_density: float = 998.0,
    water_viscosity: float = 1.0e-3,
    n_modes: int = 3,
    hydro: str = "sader",
    tol: float = 1e-12,
    max_iter: int = 200,
    **_: Any,
) -> NDArray[np.float64]:
    """Wet natural frequencies [Hz], fixed point ``w = w_i,vac (1 + m_d Gamma_r(w)/(rho A))^-1/2``.

    Parameters
    ----------
    length, chord, thickness, youngs_modulus, density : array_like
        As in :func:`batch_tip_response`.
    water_density, water_viscosity : float
        Fluid.
    n_modes : int
        Number of modes (trailing axis of the result).
    hydro : str
        Hydrodynamic function.
    tol : float
        Relative convergence tolerance.
    max_iter : int
        Iteration limit.
    **_
        Ignored (lets callers pass :func:`design_arrays` output).

    Returns
    -------
    ndarray
        Shape ``broadcast(params) + (n_modes,)`` [Hz].
    """
    ms = mode_set(int(n_modes))
    L = np.asarray(length, float)[..., None]
    b = np.asarray(chord, float)[..., None]
    h = np.asarray(thickness, float)[..., None]
    rho_a = np.asarray(density, float)[..., None] * b * h
    ei = np.asarray(youngs_modulus, float)[..., None] * b * h**3 / 12.0
    f_vac = ms.beta_l**2 / L**2 * np.sqrt(ei / rho_a) / (2.0 * np.pi)
    md = displaced_mass_per_length(b, water_density)
    f = f_vac * np.ones(np.broadcast(L, b, h, rho_a, ei, f_vac).shape)
    for _it in range(max_iter):
        g = hydrodynamic_function(hydro, f, b, water_density, water_viscosity)
        f_new = f_vac / np.sqrt(1.0 + md * g.real / rho_a)
        if np.all(np.abs(f_new - f) <= tol * f_new):
            f = f_new
            break
        f = f_new
    return np.asarray(f, dtype=float)


def batch_resonance(
    *,
    n_iter: int = 60,
    **params: Any,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Resonance (peak of ``|w_tip / V|`` near the first mode) by vectorised golden-section search.

    Parameters
    ----------
    n_iter : int
        Golden-section iterations (60 gives ~1e-12 relative bracket).
    **params
        Keyword arguments of :func:`batch_tip_response` except ``frequency_hz`` and ``voltage``.

    Returns
    -------
    frequency_hz : ndarray
        Resonance frequency [Hz] (the lower bracket end, ``0.02 f_1``, if the response has no peak).
    tip_per_volt : ndarray
        ``|w_tip| / V`` at the resonance [m/V].
    """
    f1 = batch_natural_frequency(**params)[..., 0]
    lo = 0.02 * f1
    hi = 1.6 * f1
    p = {k: v for k, v in params.items() if k not in ("tol", "max_iter")}

    def neg(fr: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(-np.abs(batch_tip_response(fr, voltage=1.0, **p)), dtype=float)

    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    g1, g2 = neg(x1), neg(x2)
    for _ in range(n_iter):
        left = g1 < g2  # minimum in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        nx1 = np.where(left, hi - _GOLDEN * (hi - lo), x2)
        nx2 = np.where(left, x1, lo + _GOLDEN * (hi - lo))
        new = np.where(left, nx1, nx2)
        gn = neg(new)
        g1, g2 = np.where(left, gn, g2), np.where(left, g1, gn)
        x1, x2 = nx1, nx2
    fr = 0.5 * (lo + hi)
    return np.asarray(fr, float), -neg(fr)


@dataclass(frozen=True)
class FrequencyResponse:
    """Harmonic response of a fin to ``V0 cos(w t)``; complex amplitudes, phase vs the voltage.

    Attributes
    ----------
    frequency_hz : ndarray
        Drive frequencies [Hz], shape ``(nf,)``.
    voltage : float
        Amplitude V0 [V].
    tip_deflection : ndarray of complex
        ``w(L)`` [m], ``(nf,)``.
    flapping_angle : ndarray
        Flapping-angle amplitude ``atan(|w(L)| / L)`` [rad], ``(nf,)``.
    coupling : ndarray of complex
        ``d(w)`` [m/V], ``(nf,)``.
    active_moment : ndarray of complex
        Electro-active moment ``M = d E b h V0 / 2`` [N m], ``(nf,)``.
    x : ndarray
        Span positions [m], ``(nx,)``.
    shape : ndarray of complex
        Deflected shape ``w(x)`` [m], ``(nf, nx)``.
    bending_moment : ndarray of complex
        Elastic bending moment ``E I w''(x)`` [N m], ``(nf, nx)``.
    modal_amplitudes : ndarray of complex
        ``q_i`` [m], ``(nf, n_modes)``.
    slope : ndarray of complex
        Slope ``w'(x)`` [-], ``(nf, nx)``.
    """

    frequency_hz: NDArray[np.float64]
    voltage: float
    tip_deflection: NDArray[np.complex128]
    flapping_angle: NDArray[np.float64]
    coupling: NDArray[np.complex128]
    active_moment: NDArray[np.complex128]
    x: NDArray[np.float64]
    shape: NDArray[np.complex128]
    bending_moment: NDArray[np.complex128]
    modal_amplitudes: NDArray[np.complex128]
    slope: NDArray[np.complex128] | None = None


class FinModel:
    """Frequency-domain model of one fin.

    Parameters
    ----------
    design : FinDesign
        The fin.
    """

    def __init__(self, design: FinDesign) -> None:
        self.design = design.validate()
        self._params = design_arrays(design)
        self._modes = mode_set(design.n_modes)
        self._bem: Any = None

    # ------------------------------------------------------------------ structural
    def hydrodynamic_function(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """Gamma(f) for this fin's width and water [-] (``Gamma_i > 0``)."""
        d = self.design
        return hydrodynamic_function(
            d.hydro_function, frequency_hz, d.chord, d.water.density, d.water.viscosity
        )

    def vacuum_natural_frequencies(self) -> NDArray[np.float64]:
        """In-vacuo natural frequencies ``(beta_i L)^2/L^2 sqrt(EI/(rho A)) / 2 pi`` [Hz]."""
        d = self.design
        return np.asarray(
            self._modes.beta_l**2
            / d.length**2
            * np.sqrt(d.flexural_rigidity / d.mass_per_length)
            / (2.0 * np.pi),
            dtype=float,
        )

    def natural_frequencies(self) -> NDArray[np.float64]:
        """Wet natural frequencies [Hz] (fixed point ``w = w_i,f(Gamma(w))``), ``(n_modes,)``."""
        return batch_natural_frequency(**self._params)

    def damping_ratios(self) -> NDArray[np.float64]:
        """Modal damping ratios ``xi_i = c_v / (2 (rho A + m_a) w_i,f)`` at ``w_i,f`` [-].

        The modal mass includes the added mass (paper eq 11 as printed omits it; see module doc).
        """
        d = self.design
        f = self.natural_frequencies()
        g = self.hydrodynamic_function(f)
        md = float(displaced_mass_per_length(d.chord, d.water.density))
        w = 2.0 * np.pi * f
        return np.asarray(
            md * w * g.imag / (2.0 * (d.mass_per_length + md * g.real) * w), dtype=float
        )

    def resonance_frequency(self) -> float:
        """Frequency of the peak of ``|w_tip / V|`` near the first mode [Hz]."""
        fr, _ = batch_resonance(**self._params)
        return float(fr)

    def peak_response(self, voltage: float | None = None) -> tuple[float, float, float]:
        """Resonance, peak tip deflection and flapping angle.

        Parameters
        ----------
        voltage : float, optional
            Amplitude [V]; default ``design.drive_voltage``.

        Returns
        -------
        frequency_hz : float
            Resonance [Hz].
        tip_deflection : float
            Peak ``|w(L)|`` [m].
        flapping_angle : float
            ``atan(|w(L)| / L)`` [rad].
        """
        v = self.design.drive_voltage if voltage is None else float(voltage)
        check_voltage(v, self.design)
        fr, g = batch_resonance(**self._params)
        tip = float(g) * abs(v)
        return float(fr), tip, float(np.arctan(tip / self.design.length))

    def frequency_response(
        self,
        frequency_hz: ArrayLike,
        voltage: float | None = None,
        x: ArrayLike | None = None,
    ) -> FrequencyResponse:
        """Harmonic response at the given frequencies.

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies [Hz], in ``(0, design.max_frequency]``.
        voltage : float, optional
            Amplitude V0 [V]; default ``design.drive_voltage``.
        x : array_like, optional
            Span positions [m] for shape and bending moment; default 31 points over ``[0, L]``.

        Returns
        -------
        FrequencyResponse
            Complex amplitudes.

        Raises
        ------
        ConfigError
            Frequency or voltage out of range.
        """
        d = self.design
        v = d.drive_voltage if voltage is None else float(voltage)
        check_voltage(v, d)
        check_frequency(frequency_hz, d)
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        xs = np.linspace(0.0, d.length, 31) if x is None else np.atleast_1d(np.asarray(x, float))
        if np.any(xs < 0) or np.any(xs > d.length * (1 + 1e-12)):
            raise ConfigError("x", f"positions must be in [0, L = {d.length:g}] m")
        p = self._params
        flex, ei, L = _modal_flexibility(
            f,
            d.length,
            d.chord,
            d.thickness,
            d.youngs_modulus,
            d.density,
            d.water.density,
            d.water.viscosity,
            d.n_modes,
            d.hydro_function,
        )
        dd = coupling_d(f, p["d0"], p["corner_frequency"], p["order"])
        moment = active_moment(dd, d.youngs_modulus, d.chord, d.thickness, v)
        q = flex * moment[:, None]
        xi = xs / d.length
        phi = self._modes.shape(xi)  # (nx, n)
        curv = self._modes.curvature(xi) / d.length**2
        slp = self._modes.slope(xi) / d.length
        shape = q @ phi.T
        bend = ei * (q @ curv.T)
        slope = q @ slp.T
        if d.static_correction:
            g = self._modes.tip_slope / self._modes.beta_l**4
            res_w = d.length**2 / ei * (0.5 * xi**2 - phi @ g)
            res_s = d.length / ei * (xi - self._modes.slope(xi) @ g)
            res_c = (1.0 - self._modes.curvature(xi) @ g) / ei
            shape = shape + moment[:, None] * res_w[None, :]
            slope = slope + moment[:, None] * res_s[None, :]
            bend = bend + ei * moment[:, None] * res_c[None, :]
        tip = batch_tip_response(f, voltage=v, **p)
        return FrequencyResponse(
            frequency_hz=f,
            voltage=v,
            tip_deflection=tip,
            flapping_angle=np.arctan(np.abs(tip) / d.length),
            coupling=dd,
            active_moment=moment,
            x=xs,
            shape=shape,
            bending_moment=bend,
            modal_amplitudes=q,
            slope=slope,
        )

    # ------------------------------------------------------------------ hydrodynamic
    def blade_model(self) -> Any:
        """Return the blade-element model of this fin (cached; :func:`blade_model_for`)."""
        if self._bem is None:
            self._bem = blade_model_for(self.design)
        return self._bem

    def span_shape(self, frequency_hz: float) -> Any:
        """Deflected shape at the blade elements relative to the tip, at one drive frequency.

        Parameters
        ----------
        frequency_hz : float
            Drive frequency [Hz].

        Returns
        -------
        ipmc_fin_ros.physics.blade.SpanShape
            ``w(r_i) / w(L)`` and ``w'(r_i) / w(L)`` (complex, from the modal sum with the static
            correction), or None for the ``'rigid'`` kinematics.
        """
        if self.design.kinematics == "rigid":
            return None
        from ipmc_fin_ros.physics.blade import SpanShape

        r = self.blade_model().radius
        fr = self.frequency_response([float(frequency_hz)], 1.0, x=np.append(r, self.design.length))
        assert fr.slope is not None
        tip = fr.shape[0, -1]
        return SpanShape(fr.shape[0, :-1] / tip, fr.slope[0, :-1] / tip, "modal")

    def mean_forces(
        self,
        speed: ArrayLike,
        voltage: float | None = None,
        frequency: float | None = None,
        n_samples: int = 200,
    ) -> Any:
        """Cycle means of ONE fin (thrust, lift, power, Froude efficiency, ...) at forward speed(s).

        The fin is driven by ``voltage cos(2 pi frequency t)``; the flap amplitude (and with the
        ``'modal'`` kinematics the deflected shape) comes from the frequency response.

        Parameters
        ----------
        speed : array_like
            Forward speed U [m/s].
        voltage : float, optional
            Drive amplitude [V]; default ``design.drive_voltage``.
        frequency : float, optional
            Drive frequency [Hz]; default the resonance.
        n_samples : int
            Samples per cycle for the blade model.

        Returns
        -------
        ipmc_fin_ros.physics.blade.CycleMean
            Arrays of the shape of ``speed``.
        """
        v = self.design.drive_voltage if voltage is None else float(voltage)
        f = self.resonance_frequency() if frequency is None else float(frequency)
        phi0 = float(self.frequency_response([f], v).flapping_angle[0])
        bem = self.blade_model()
        sp = np.asarray(speed, dtype=float)
        return bem.cycle_mean(phi0, f, sp, n_samples=n_samples, shape=self.span_shape(f))

    def mean_thrust(
        self,
        speed: ArrayLike,
        voltage: float | None = None,
        frequency: float | None = None,
        n_samples: int = 200,
    ) -> NDArray[np.float64]:
        """Cycle-mean thrust of ONE fin [N] at forward speed(s), harmonic drive at ``frequency``.

        Parameters
        ----------
        speed : array_like
            Forward speed U [m/s] (>= 0).
        voltage : float, optional
            Drive amplitude [V]; default ``design.drive_voltage``.
        frequency : float, optional
            Drive frequency [Hz]; default the resonance.
        n_samples : int
            Samples per cycle for the blade model.

        Returns
        -------
        ndarray
            Mean thrust [N], same shape as ``speed`` (multiply by 2 for the pair of fins).
        """
        cm = self.mean_forces(speed, voltage, frequency, n_samples)
        return np.asarray(cm.thrust, dtype=float)


def model_reference_flap(design: FinDesign, voltage: float = 6.0) -> float:
    """The design's own flap amplitude at its resonance for a drive amplitude [rad].

    ``atan(|w_tip| / L)`` at the peak of ``|w_tip / V|`` near the first mode
    (:meth:`FinModel.peak_response`), for ``voltage`` (default 6 V, the paper's operating point,
    whatever the design's ``max_voltage``). The shipped designs' ``reference_flap`` is this value
    (their proportional pitch law then pitches by ``pitch_amplitude`` at 6 V at resonance).

    Parameters
    ----------
    design : FinDesign
        The fin.
    voltage : float
        Drive amplitude [V] (> 0).

    Returns
    -------
    float
        Flap amplitude [rad].

    Raises
    ------
    ConfigError
        A non-positive or non-finite voltage.
    """
    v = float(voltage)
    if not (math.isfinite(v) and v > 0.0):
        raise ConfigError("voltage", f"must be a finite number > 0 V, got {voltage!r}")
    _, gain = batch_resonance(**design_arrays(design.validate()))
    return float(np.arctan(float(gain) * v / design.length))


def blade_model_for(design: FinDesign, **overrides: Any) -> Any:
    """The blade-element model of a design (planform, pitch law, coefficients, variant, water).

    Parameters
    ----------
    design : FinDesign
        The fin.
    **overrides
        Keyword arguments of :class:`~ipmc_fin_ros.physics.blade.BladeElementModel` to change.

    Returns
    -------
    ipmc_fin_ros.physics.blade.BladeElementModel
        The model.
    """
    from ipmc_fin_ros.physics.blade import BladeElementModel

    kw: dict[str, Any] = {
        "length": design.length,
        "chord": design.chord,
        "n_elements": design.n_elements,
        "pitch_amplitude": design.pitch_amplitude,
        "coefficients": design.force_coefficients,
        "water_density": design.water.density,
        "pitch_phase": design.pitch_phase,
        "pitch_law": design.pitch_law,
        "reference_flap": design.reference_flap,
        "blade_model": design.blade_model,
    }
    kw.update(overrides)
    return BladeElementModel(**kw)


def batch_span_shape(
    frequency_hz: ArrayLike,
    xi: ArrayLike,
    *,
    length: ArrayLike,
    chord: ArrayLike,
    thickness: ArrayLike,
    youngs_modulus: ArrayLike,
    density: ArrayLike,
    water_density: float = 998.0,
    water_viscosity: float = 1.0e-3,
    n_modes: int = 3,
    hydro: str = "sader",
    static_correction: bool = True,
    **_: Any,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Deflected shape relative to the tip under a uniform moment, broadcast over designs.

    Parameters
    ----------
    frequency_hz : array_like
        Drive frequency [Hz], broadcast with the design parameters.
    xi : array_like, shape (N,)
        Span positions ``x / L`` [-].
    length, chord, thickness, youngs_modulus, density : array_like
        As in :func:`batch_tip_response`.
    water_density, water_viscosity : float
        Fluid.
    n_modes : int
        Number of modes.
    hydro : str
        Hydrodynamic function.
    static_correction : bool
        Add the truncated modes' quasi-static residual.
    **_
        Ignored (lets callers pass :func:`design_arrays` output).

    Returns
    -------
    deflection, slope : ndarray of complex, shape ``broadcast + (N,)``
        ``w(x) / w(L)`` [-] and ``w'(x) / w(L)`` [1/m] (the coupling d(w) cancels).
    """
    f = np.asarray(frequency_hz, dtype=float)
    flex, ei, L = _modal_flexibility(
        f,
        length,
        chord,
        thickness,
        youngs_modulus,
        density,
        water_density,
        water_viscosity,
        n_modes,
        hydro,
    )
    ms = mode_set(int(n_modes))
    x = np.asarray(xi, dtype=float)
    phi = ms.shape(x)  # (N, n)
    dphi = ms.slope(x)
    Lx = np.asarray(L, float)[..., None]
    eix = np.asarray(ei, float)[..., None]
    w = flex @ phi.T  # (..., N) per unit moment
    ws = flex @ dphi.T / Lx
    tip = flex @ ms.tip.astype(complex)
    if static_correction:
        g = ms.tip_slope / ms.beta_l**4
        w = w + Lx**2 / eix * (0.5 * x**2 - phi @ g)
        ws = ws + Lx / eix * (x - dphi @ g)
        tip = tip + np.asarray(L, float) ** 2 / np.asarray(ei, float) * (
            0.5 - float(ms.moment_tip_gain.sum())
        )
    return np.asarray(w / tip[..., None]), np.asarray(ws / tip[..., None])
