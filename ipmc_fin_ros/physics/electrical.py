"""Electrical model of the IPMC strip: a distributed RC transmission line, its ladder and its power.

The strip (span L, chord b, thickness h) is two electrodes, each of sheet resistance ``R_s``, on a
hydrated ionomer. Per unit length of span the line has (the family of control-oriented IPMC
circuit models with distributed surface resistance: Chen & Tan 2008, IEEE/ASME Trans.
Mechatronics 13(5):519, "A control-oriented and physics-based model for ionic polymer-metal
composite actuators"; the RC delay line of Punning, Kruusmaa & Aabloo 2007, Sens. Actuators A
133(1):200; the distributed RC line of Bao, Bar-Cohen & Lih 2002, Proc. SPIE 4695; Shahinpoor &
Kim 2001, Smart Mater. Struct. 10:819; Bonomo et al. 2007, Smart Mater. Struct. 16:1)::

    series      r      = 2 R_s / b                [ohm/m]   (current out along one electrode,
                                                              back along the other)
    shunt       z_i    = rho_i h / b              [ohm m]   ionic (bulk) resistance, in series with
                c      = C_a b                    [F/m]     the double-layer capacitance, which is
                z_l    = rho_l h / b              [ohm m]   shunted by the leakage (faradaic) path

(a Randles cell per unit area, as in the lumped IPMC circuits of Porfiri 2008, J. Appl. Phys.
104:104915 — bulk resistance ~ h, capacitance independent of h — and Cha, Aureli & Porfiri 2012,
J. Appl. Phys. 111:124901 — series resistance, capacitance parallel to a faradaic element), plus a
lumped contact resistance ``R_c`` at the clamp. Shunt admittance per length
``y(s) = 1 / (z_i + 1 / (s c + 1/z_l))``; the tip end is open, so the input impedance is the
transmission-line closed form::

    Z(s) = R_c + Z_0 coth(gamma L),     gamma = sqrt(r y),  Z_0 = sqrt(r / y)

Limits: DC (``s -> 0``) the leakage path ``y = 1/(z_i + z_l)``; high frequency (``s -> inf``) the
capacitors short and the electrodes are shunted by the ionic resistance only, ``y = 1/z_i``
(for an ion path of negligible resistance: the contact resistance alone).

Time domain: an N-section ladder (node k at ``(k + 1/2) L/N``; series ``R_c + r L/(2N)`` to the
first node, ``r L/N`` between nodes), state = the N capacitor voltages, discretised exactly for a
first-order hold of the voltage samples (linear between samples; see :class:`CircuitStepper` for
why not a zero-order hold). The state matrix is symmetric (equal section capacitances, reciprocal
resistive network), so the ladder is stepped in its real modal coordinates, exactly.

The coupling to the mechanics is ONE-WAY: the electro-active moment of the structural model is
driven by the applied voltage through its calibrated ``d(w)``; the circuit is not loaded by the
motion (no back-EMF). The circuit's energy balance is therefore exact on its own —
electrical energy in = energy stored in the double layers + dissipated in the resistors — and
the mechanical (hydrodynamic) power is reported beside it, as a fraction of the electrical power
(the electromechanical efficiency), not subtracted from it. The neglected back-action is of the
order of that fraction.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm
from scipy.optimize import brentq

from ipmc_fin_ros.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from ipmc_fin_ros.physics.design import Electrical, FinDesign

__all__ = [
    "AmplifierOutput",
    "CircuitStepper",
    "CurrentLimitedAmplifier",
    "LadderStateSpace",
    "StripCircuit",
    "consistent_ion_resistivity",
    "cycle_mean_power",
    "instantaneous_power",
    "ladder_energy_terms",
    "ladder_impedance",
    "ladder_state_space",
    "strip_circuit",
]

_SERIES_SMALL = 1e-4


@dataclass(frozen=True)
class StripCircuit:
    """Distributed line parameters of one strip (fields may be NumPy arrays; they broadcast).

    Attributes
    ----------
    r : float or ndarray
        Series resistance of the electrode pair per unit length [ohm/m].
    c : float or ndarray
        Double-layer capacitance per unit length [F/m].
    z_ion : float or ndarray
        Ionic resistance times length [ohm m] (in series with the capacitance).
    z_leak : float or ndarray
        Leakage resistance times length [ohm m] (in parallel with the capacitance).
    length : float or ndarray
        Span L [m].
    contact_resistance : float or ndarray
        Lumped clamp/lead resistance R_c [ohm].
    """

    r: Any
    c: Any
    z_ion: Any
    z_leak: Any
    length: Any
    contact_resistance: Any = 0.0

    # ------------------------------------------------------------------ shunt
    def shunt_admittance(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Shunt admittance per unit length ``y(s)`` [S/m] at complex frequency ``s`` [rad/s]."""
        s = np.asarray(s, dtype=complex)
        return np.asarray(1.0 / (self.z_ion + 1.0 / (s * self.c + 1.0 / self.z_leak)))

    # ------------------------------------------------------------------ impedance
    def line_impedance(self, y: ArrayLike) -> NDArray[np.complex128]:
        """``Z_0 coth(gamma L)`` [ohm] of the line for a shunt admittance per length ``y`` [S/m]."""
        y = np.asarray(y, dtype=complex)
        u = np.sqrt(self.r * y + 0j) * self.length  # gamma L, Re >= 0
        small = np.abs(u) < _SERIES_SMALL
        us = np.where(small, 1.0, u)
        e2 = np.exp(-2.0 * us)
        # Z_0 coth(u) = (r L / u) coth(u); series for small u: 1/(y L) + r L/3 - r^2 y L^3/45
        big = self.r * self.length / us * (1.0 + e2) / (1.0 - e2)
        ys = np.where(small, y, 1.0)
        ser = (
            1.0 / (ys * self.length)
            + self.r * self.length / 3.0
            - self.r**2 * ys * self.length**3 / 45.0
        )
        return np.asarray(np.where(small, ser, big), dtype=complex)

    def impedance(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """Input impedance ``Z(j w)`` of the strip at the clamp [ohm] (transmission-line form).

        Parameters
        ----------
        frequency_hz : array_like
            f [Hz] (>= 0; 0 gives the DC resistance).

        Returns
        -------
        ndarray of complex
            Z [ohm], broadcast over the frequency and the line parameters.
        """
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        return np.asarray(
            self.contact_resistance + self.line_impedance(self.shunt_admittance(s)), dtype=complex
        )

    def admittance(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """``1 / Z(j w)`` [S]."""
        return np.asarray(1.0 / self.impedance(frequency_hz))

    def dc_resistance(self) -> Any:
        """DC limit of the impedance [ohm]: the leakage path, ``y = 1/(z_ion + z_leak)``."""
        return self.contact_resistance + np.real(
            self.line_impedance(1.0 / (np.asarray(self.z_ion) + self.z_leak))
        )

    def high_frequency_resistance(self) -> Any:
        """High-frequency limit [ohm]: capacitors shorted, electrodes shunted by ``z_ion`` alone."""
        return self.contact_resistance + np.real(self.line_impedance(1.0 / np.asarray(self.z_ion)))

    # ------------------------------------------------------------------ totals
    @property
    def capacitance(self) -> Any:
        """Total double-layer capacitance ``c L`` [F]."""
        return self.c * self.length

    @property
    def electrode_resistance(self) -> Any:
        """End-to-end resistance of the electrode pair ``r L`` [ohm] (both electrodes)."""
        return self.r * self.length

    @property
    def ion_resistance(self) -> Any:
        """Total through-thickness ionic resistance ``z_ion / L`` [ohm]."""
        return self.z_ion / self.length

    @property
    def leakage_resistance(self) -> Any:
        """Total through-thickness leakage resistance ``z_leak / L`` [ohm]."""
        return self.z_leak / self.length

    # ------------------------------------------------------------------ charge
    def charge_transfer(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """Span-mean double-layer voltage per applied voltage, ``mean_x v_C(x) / V`` [-].

        The mean charge stored in the double layers is ``c L`` times this. Along the line the
        electrode voltage is ``V_in cosh(gamma (L - x)) / cosh(gamma L)``, and the capacitor takes
        the fraction ``z_par / (z_ion + z_par)`` of it (``z_par = 1/(s c + 1/z_leak)``), so::

            H_q = Z_line / (R_c + Z_line) * tanh(gamma L) / (gamma L) * z_par / (z_ion + z_par)

        Parameters
        ----------
        frequency_hz : array_like
            f [Hz] (>= 0).

        Returns
        -------
        ndarray of complex
            ``H_q`` [-] (just below 1 at DC because of the leakage).
        """
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        y = self.shunt_admittance(s)
        zl = self.line_impedance(y)
        u = np.sqrt(self.r * y + 0j) * self.length
        small = np.abs(u) < _SERIES_SMALL
        us = np.where(small, 1.0, u)
        mean = np.where(small, 1.0 - u * u / 3.0, np.tanh(us) / us)
        zpar = 1.0 / (s * self.c + 1.0 / self.z_leak)
        return np.asarray(
            zl / (self.contact_resistance + zl) * mean * zpar / (self.z_ion + zpar), dtype=complex
        )

    def charge_delay(self) -> float:
        """Low-frequency delay of the mean double-layer charge, ``-d arg(H_q) / dw`` at 0 [s].

        For a first-order low-pass ``1/(1 + j w tau)`` it is ``tau``. Here it is the sum of the
        bulk charging time ``(R_ion || R_leak) C`` and the electrodes' distribution time (about
        ``r c L^2 / 3``), plus a contact term: it grows with every resistance, so it defines a
        unique equivalent corner (:meth:`charging_corner_frequency`).

        Returns
        -------
        float
            tau_q [s] (scalar circuit only).
        """
        df = 1e-6  # Hz; the phase is odd in f, so arg(H_q(df)) / (2 pi df) is O(df^2) exact
        h = complex(np.asarray(self.charge_transfer(df)).ravel()[0])
        return -math.atan2(h.imag, h.real) / (2.0 * math.pi * df)

    def charging_corner_frequency(self) -> float:
        """Equivalent first-order corner of the mean double-layer charge, ``1/(2 pi tau_q)`` [Hz].

        For perfect electrodes and no leakage it is ``1 / (2 pi (rho_i h) C_a)``. Compare with the
        coupling's corner ``f_c`` of ``d(w)`` (the moment follows the charge).

        Returns
        -------
        float
            f_q [Hz].
        """
        return 1.0 / (2.0 * math.pi * self.charge_delay())


def strip_circuit(
    design: FinDesign | None = None,
    *,
    electrical: Electrical | None = None,
    length: ArrayLike | None = None,
    chord: ArrayLike | None = None,
    thickness: ArrayLike | None = None,
) -> StripCircuit:
    """Line parameters of a strip from its planform, thickness and electrical parameters.

    Parameters
    ----------
    design : FinDesign, optional
        Supplies the planform, thickness and ``design.electrical``.
    electrical : Electrical, optional
        Overrides ``design.electrical``.
    length, chord, thickness : array_like, optional
        Override the design's [m] (arrays broadcast: for design sweeps).

    Returns
    -------
    StripCircuit
        The distributed line.

    Raises
    ------
    ConfigError
        If no electrical parameters are available.
    """
    el = electrical if electrical is not None else (design.electrical if design else None)
    if el is None:
        raise ConfigError(
            "electrical", "the design has no electrical section (see config/designs/baseline.yaml)"
        )
    L = np.asarray(length if length is not None else design.length, float)  # type: ignore[union-attr]
    b = np.asarray(chord if chord is not None else design.chord, float)  # type: ignore[union-attr]
    h = np.asarray(
        thickness if thickness is not None else design.thickness, float  # type: ignore[union-attr]
    )

    def out(x: NDArray[np.float64]) -> Any:
        return float(x) if x.ndim == 0 else x

    return StripCircuit(
        r=out(2.0 * el.sheet_resistance / b),
        c=out(el.capacitance_per_area * b),
        z_ion=out(el.ion_resistivity * h / b),
        z_leak=out(el.leakage_resistivity * h / b),
        length=out(L),
        contact_resistance=float(el.contact_resistance),
    )


def consistent_ion_resistivity(design: FinDesign, target_hz: float | None = None) -> float:
    """Ionic resistivity [ohm m] that puts the strip's charging corner at ``target_hz``.

    Solves ``StripCircuit.charging_corner_frequency() = target`` for ``rho_i`` with the other
    electrical parameters of ``design`` fixed (the charge delay grows monotonically with
    ``rho_i``, so the solution is unique). Default target: the coupling's corner frequency
    ``design.coupling.corner_frequency`` (the consistency of the circuit with ``d(w)``).

    Parameters
    ----------
    design : FinDesign
        With an ``electrical`` section.
    target_hz : float, optional
        Target corner [Hz].

    Returns
    -------
    float
        rho_i [ohm m]; NaN if even ``rho_i -> 0`` leaves the corner below the target (the
        electrode resistance alone is too slow).
    """
    import dataclasses

    el = design.electrical
    if el is None:
        raise ConfigError("electrical", "the design has no electrical section")
    target = design.coupling.corner_frequency if target_hz is None else float(target_hz)

    def err(logrho: float) -> float:
        e2 = dataclasses.replace(el, ion_resistivity=10.0**logrho)
        return math.log(strip_circuit(design, electrical=e2).charging_corner_frequency() / target)

    lo, hi = -8.0, 6.0
    if err(lo) < 0.0:
        return math.nan
    return float(10.0 ** brentq(err, lo, hi, xtol=1e-13))


# ----------------------------------------------------------------------------- ladder


@dataclass(frozen=True)
class LadderStateSpace:
    """Continuous state space of the N-section ladder.

    ``x' = a x + b V``, current into the strip ``I = c x + d V``; ``x`` = capacitor voltages [V].
    Node voltages ``e = m_x x + m_v V``.

    Attributes
    ----------
    a, b, c : ndarray
        ``(n, n)``, ``(n,)``, ``(n,)``.
    d : float
        Direct feedthrough [S].
    m_x, m_v : ndarray
        ``(n, n)``, ``(n,)``: node voltages.
    capacitance : float
        Section capacitance ``c L / N`` [F].
    series : ndarray
        Series resistances ``(n,)`` [ohm]: source-to-node-0 (contact + half section), then
        between nodes.
    r_ion, r_leak : float
        Section ionic and leakage resistances [ohm].
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: float
    m_x: NDArray[np.float64]
    m_v: NDArray[np.float64]
    capacitance: float
    series: NDArray[np.float64]
    r_ion: float
    r_leak: float

    @property
    def n(self) -> int:
        """Number of sections."""
        return int(self.b.size)

    def admittance(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """Input admittance ``c (jw - a)^-1 b + d`` of the ladder [S]."""
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        eye = np.eye(self.n)
        vals = [
            complex(self.c @ np.linalg.solve(2j * np.pi * fi * eye - self.a, self.b)) + self.d
            for fi in f.ravel()
        ]
        return np.asarray(vals, dtype=complex).reshape(f.shape)


def ladder_state_space(circuit: StripCircuit, n_sections: int) -> LadderStateSpace:
    """Build the N-section ladder of a (scalar) strip circuit (see module docstring).

    Parameters
    ----------
    circuit : StripCircuit
        Scalar line parameters.
    n_sections : int
        N (>= 1).

    Returns
    -------
    LadderStateSpace
        The model.
    """
    n = int(n_sections)
    if n < 1:
        raise ConfigError("electrical.n_sections", f"must be >= 1, got {n_sections!r}")
    L = float(circuit.length)
    dx = L / n
    cap = float(circuit.c) * dx
    ri = float(circuit.z_ion) / dx
    rl = float(circuit.z_leak) / dx
    series = np.full(n, float(circuit.r) * dx)
    series[0] = float(circuit.contact_resistance) + 0.5 * float(circuit.r) * dx
    if series[0] <= 0.0:
        raise ConfigError("electrical", "the series resistance to the first node must be > 0")
    g = 1.0 / series
    gm = np.zeros((n, n))
    for k in range(n):
        gm[k, k] += g[k] + 1.0 / ri
        if k + 1 < n:
            gm[k, k] += g[k + 1]
            gm[k, k + 1] -= g[k + 1]
            gm[k + 1, k] -= g[k + 1]
    ginv = np.linalg.inv(gm)
    m_x = np.asarray(ginv / ri, dtype=float)
    m_v = ginv[:, 0] * g[0]
    a = ((m_x - np.eye(n)) / ri - np.eye(n) / rl) / cap
    a = 0.5 * (a + a.T)  # symmetric in exact arithmetic
    b = m_v / (ri * cap)
    c = -g[0] * m_x[0, :]
    d = float(g[0] * (1.0 - m_v[0]))
    return LadderStateSpace(a, b, c, d, m_x, m_v, cap, series, ri, rl)


def ladder_impedance(circuit: StripCircuit, n_sections: int, frequency_hz: ArrayLike) -> Any:
    """Input impedance of the N-section ladder by direct recursion from the open tip [ohm].

    Independent of :func:`ladder_state_space` (used to check it): ``Z_k = Z_sh || (r dx +
    Z_{k+1})`` from the last node back, then ``R_c + r dx / 2 + Z_0``.

    Parameters
    ----------
    circuit : StripCircuit
        Line parameters (may broadcast).
    n_sections : int
        N.
    frequency_hz : array_like
        f [Hz].

    Returns
    -------
    ndarray of complex
        Z [ohm].
    """
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    dx = circuit.length / n_sections
    zsh = circuit.z_ion / dx + 1.0 / (s * circuit.c * dx + dx / circuit.z_leak)
    z = zsh
    for _ in range(n_sections - 1):
        z = 1.0 / (1.0 / zsh + 1.0 / (circuit.r * dx + z))
    return np.asarray(circuit.contact_resistance + 0.5 * circuit.r * dx + z, dtype=complex)


def ladder_energy_terms(
    ss: LadderStateSpace,
    dt: float,
    x0: ArrayLike,
    voltages: ArrayLike,
    v_prev: float = 0.0,
) -> dict[str, NDArray[np.float64]]:
    """Exact energies of each step of the first-order-hold input (Van Loan integrals).

    Over step ``i`` the voltage goes linearly from ``voltages[i-1]`` (``v_prev`` for the first)
    to ``voltages[i]``, as in :class:`CircuitStepper`. The integrals of the quadratic forms
    (power in, power dissipated in each resistor class) are evaluated exactly with the matrix
    exponential of the augmented system ``[x; V; dV/dt]`` (Van Loan 1978, IEEE Trans. Autom.
    Control 23:395).

    Parameters
    ----------
    ss : LadderStateSpace
        The ladder.
    dt : float
        Step [s].
    x0 : array_like
        Initial capacitor voltages [V].
    voltages : array_like
        Voltage at the end of each step [V], ``(n,)``.
    v_prev : float
        Voltage at the start of the first step [V].

    Returns
    -------
    dict of ndarray
        Per step [J]: ``input`` (``int V I dt``), ``series`` (electrodes + contact), ``ion``,
        ``leakage``, ``stored`` (change of ``sum C v^2 / 2``); and ``x``, the final state.
    """
    n = ss.n
    nz = n + 2  # z = [x; V; dV/dt]
    f = np.zeros((nz, nz))
    f[:n, :n] = ss.a
    f[:n, n] = ss.b
    f[n, n + 1] = 1.0
    cz = np.concatenate([ss.c, [ss.d, 0.0]])
    ez = np.hstack([ss.m_x, ss.m_v[:, None], np.zeros((n, 1))])  # node voltages e = ez z
    src = np.zeros(nz)
    src[n] = 1.0
    drops = np.vstack([src - ez[0]] + [ez[k - 1] - ez[k] for k in range(1, n)])
    xz = np.hstack([np.eye(n), np.zeros((n, 2))])
    forms = {
        "input": 0.5 * (np.outer(src, cz) + np.outer(cz, src)),
        "series": drops.T @ np.diag(1.0 / ss.series) @ drops,
        "ion": (ez - xz).T @ (ez - xz) / ss.r_ion,
        "leakage": xz.T @ xz / ss.r_leak,
    }
    grams: dict[str, NDArray[np.float64]] = {}
    for key, q in forms.items():
        big = np.zeros((2 * nz, 2 * nz))
        big[:nz, :nz] = -f.T
        big[:nz, nz:] = q
        big[nz:, nz:] = f
        e = expm(big * dt)
        grams[key] = e[nz:, nz:].T @ e[:nz, nz:]
    phi = expm(f * dt)
    v = np.asarray(voltages, dtype=float).ravel()
    x = np.asarray(x0, dtype=float).copy()
    vp = float(v_prev)
    out = {k: np.empty(v.size) for k in (*forms, "stored")}
    for i, vi in enumerate(v):
        z = np.concatenate([x, [vp, (vi - vp) / dt]])
        for key, gm in grams.items():
            out[key][i] = float(z @ gm @ z)
        z1 = phi @ z
        out["stored"][i] = 0.5 * ss.capacitance * float(z1[:n] @ z1[:n] - x @ x)
        x = z1[:n]
        vp = vi
    out["x"] = x
    return out


# ----------------------------------------------------------------------------- stepping


class CircuitStepper:
    """Exact time stepping of the strip's ladder; returns the current for a voltage sequence.

    The input is a first-order hold: each value ``V_i`` is the voltage at the END of step ``i``,
    and over the step the voltage goes linearly from ``V_(i-1)`` to ``V_i``. The discretisation is
    exact for that piecewise-linear input (any ``dt`` is stable). Output ``i`` is the current at
    the end of step ``i``, when the voltage is ``V_i``.

    Why not the zero-order hold of the mechanical simulator: the strip's resistive path (the
    ``d`` feedthrough, ~1/(3 ohm) for the baseline) passes every step of a staircase as a current
    spike that a real amplifier's smooth output does not draw — at 1 ms steps a 6 V, 2.8 Hz
    staircase puts a +-8 % sawtooth on the baseline's current (+-30 % for the 22 Hz fish fin). The
    mechanical model (a low-pass) is insensitive to the hold.

    Parameters
    ----------
    circuit : StripCircuit
        Scalar line parameters.
    dt : float
        Step [s] (> 0).
    n_sections : int
        Ladder sections.

    Notes
    -----
    The state matrix is symmetric, so the ladder is stepped in its modal coordinates ``xi =
    Q^T x`` (``a = Q diag(lam) Q^T``): per mode ``xi' = lam xi + beta V`` and, exactly for a
    linear ``V`` over the step, ``xi_(i+1) = p xi_i + (g0 - g1) V_(i-1) + g1 V_i`` with
    ``p = e^(lam dt)``, ``g0 = (p - 1)/lam``, ``g1 = (p - 1 - lam dt)/(lam^2 dt)`` (times
    ``beta``): one first-order recursion per mode (``scipy.signal.lfilter``) for long blocks,
    precomputed block maps (a Toeplitz matrix of the current's impulse response, cached per
    block size) for blocks of up to 512 steps, plain recursion below 8.
    """

    def __init__(self, circuit: StripCircuit, dt: float, n_sections: int) -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", f"must be a finite number > 0 s, got {dt!r}")
        self.dt = float(dt)
        self.circuit = circuit
        self.ss = ladder_state_space(circuit, n_sections)
        lam, q = np.linalg.eigh(self.ss.a)
        self._q = q
        x = lam * self.dt
        p = np.exp(x)
        small = np.abs(x) < 1e-6
        xs = np.where(small, -1.0, x)
        g0 = np.where(small, self.dt * (1.0 + x / 2.0), (p - 1.0) / xs * self.dt)
        g1 = np.where(small, self.dt * (0.5 + x / 6.0), (p - 1.0 - xs) / (xs * xs) * self.dt)
        bq = q.T @ self.ss.b
        self._pole = p
        self._b1 = g1 * bq  # weight of V_i (end of step)
        self._b0 = (g0 - g1) * bq  # weight of V_(i-1) (start of step)
        self._cm = self.ss.c @ q
        # end-of-step current = cm . (p xi + b0 V_(i-1)) + gain * V_i
        self.end_gain = float(self._cm @ self._b1) + self.ss.d
        self._xi = np.zeros(self.ss.n)
        self._v_prev = 0.0
        self._blocks: dict[int, tuple[NDArray[np.float64], ...]] = {}
        # the last predict(): (voltages, state it started from, v_prev, currents, final state)
        self._pred: tuple[Any, ...] | None = None

    # ------------------------------------------------------------------ state
    @property
    def n_sections(self) -> int:
        """Number of ladder sections."""
        return self.ss.n

    @property
    def state(self) -> NDArray[np.float64]:
        """``[capacitor voltages..., last voltage]`` [V] (copy)."""
        return np.concatenate([self._q @ self._xi, [self._v_prev]])

    @state.setter
    def state(self, x: ArrayLike) -> None:
        xv = np.asarray(x, dtype=float).ravel()
        if xv.shape != (self.ss.n + 1,):
            raise ConfigError(
                "circuit_state", f"must have shape ({self.ss.n + 1},), got {xv.shape}"
            )
        self._xi = self._q.T @ xv[:-1]
        self._v_prev = float(xv[-1])

    @property
    def capacitor_voltages(self) -> NDArray[np.float64]:
        """Double-layer voltages of the sections [V] (copy)."""
        return np.asarray(self._q @ self._xi)

    @property
    def last_voltage(self) -> float:
        """Voltage at the end of the last step [V]."""
        return self._v_prev

    def get_state(self) -> dict[str, Any]:
        """Exact state (modal coordinates and the last voltage), for :meth:`set_state`."""
        return {"modal": self._xi.copy(), "last_voltage": self._v_prev}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` (bit-exact round trip)."""
        xi = np.asarray(state["modal"], dtype=float).ravel()
        if xi.shape != (self.ss.n,):
            raise ConfigError("circuit_state", f"must have {self.ss.n} modes, got {xi.shape}")
        self._xi = xi.copy()
        self._v_prev = float(state["last_voltage"])

    def reset(self) -> None:
        """Discharge the strip (all capacitor voltages and the last voltage 0)."""
        self._xi = np.zeros(self.ss.n)
        self._v_prev = 0.0

    def stored_energy(self) -> float:
        """``sum C v_k^2 / 2`` [J]."""
        return 0.5 * self.ss.capacitance * float(self._xi @ self._xi)

    # ------------------------------------------------------------------ stepping
    def _run(
        self, v: NDArray[np.float64], xi0: NDArray[np.float64], v_prev: float
    ) -> NDArray[np.float64]:
        """Modal states after each step, ``(n_sections, len(v))``."""
        from scipy.signal import lfilter  # imported here: scipy.signal costs ~1 s to import

        out = np.empty((self.ss.n, v.size))
        for j in range(self.ss.n):
            out[j] = lfilter(
                [self._b1[j], self._b0[j]],
                [1.0, -self._pole[j]],
                v,
                zi=[self._pole[j] * xi0[j] + self._b0[j] * v_prev],
            )[0]
        return out

    def _block_maps(self, n: int) -> tuple[NDArray[np.float64], ...]:
        """Maps of a block of ``n`` steps, cached per size.

        ``I = O xi0 + T w`` and ``xi_n = p^n xi0 + W w`` with ``w = [V_prev, V_0, ..., V_(n-1)]``.
        """
        got = self._blocks.get(n)
        if got is not None:
            return got
        p, cm = self._pole, self._cm
        pw = p[None, :] ** np.arange(n + 1)[:, None]  # (n+1, N): p^l
        h0 = pw @ (cm * self._b0)
        h1 = pw @ (cm * self._b1)
        o = pw[1:] * cm  # (n, N)
        lag = np.arange(n)[:, None] - np.arange(n + 1)[None, :]  # i - j
        t = np.where(lag >= 0, h0[np.clip(lag, 0, n)], 0.0)
        t += np.where((lag + 1 >= 0) & (np.arange(n + 1)[None, :] >= 1), h1[np.clip(lag + 1, 0, n)],
                      0.0)
        t[np.arange(n), np.arange(n) + 1] += self.ss.d
        w = np.zeros((self.ss.n, n + 1))
        w[:, :n] += (pw[n - 1 :: -1] * self._b0).T  # p^(n-1-j) b0, j < n
        w[:, 1:] += (pw[n - 1 :: -1] * self._b1).T  # p^(n-j) b1, j >= 1
        got = (o, np.ascontiguousarray(t), pw[n].copy(), w)
        if len(self._blocks) > 16:
            self._blocks.clear()
        self._blocks[n] = got
        return got

    def _advance(self, v: NDArray[np.float64], commit: bool) -> NDArray[np.float64]:
        out, xi = self._advance_from(v, self._xi, self._v_prev)
        if commit and v.size:
            self._xi, self._v_prev = xi, float(v[-1])
        return out

    def _advance_from(
        self, v: NDArray[np.float64], xi0: NDArray[np.float64], v_prev: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Currents of ``v`` from the state ``(xi0, v_prev)`` and the final modal state."""
        n = v.size
        if n == 0:
            return np.empty(0), xi0
        if n < 8:  # short blocks: plain recursion
            out = np.empty(n)
            xi, vp = xi0, v_prev
            for i in range(n):
                xi = self._pole * xi + self._b0 * vp + self._b1 * v[i]
                vp = float(v[i])
                out[i] = float(self._cm @ xi) + self.ss.d * vp
        elif n <= 512:  # cached block maps (two small matrix products)
            o, t, pn, wm = self._block_maps(n)
            w = np.concatenate([[v_prev], v])
            out = o @ xi0 + t @ w
            xi = pn * xi0 + wm @ w
        else:  # long blocks: one first-order recursion per mode
            xs = self._run(v, xi0, v_prev)
            out = self._cm @ xs + self.ss.d * v
            xi = xs[:, -1].copy()
        return np.asarray(out), xi

    def predict(self, voltages: ArrayLike) -> NDArray[np.float64]:
        """Currents at the end of each step for a voltage sequence, without advancing [A].

        The last prediction is remembered: a :meth:`step_block` with the same voltages from the
        same state (what the amplifier's :meth:`CurrentLimitedAmplifier.apply` and then the
        simulator's step do every tick) reuses it instead of computing it again.
        """
        v = np.asarray(voltages, dtype=float).ravel()
        xi0, vp0 = self._xi, self._v_prev
        out, xi = self._advance_from(v, xi0, vp0)
        if v.size:
            self._pred = (v.copy(), xi0, vp0, out.copy(), xi)
        return out

    def step_block(self, voltages: ArrayLike) -> NDArray[np.float64]:
        """Advance ``len(voltages)`` steps; return the current at the end of each [A].

        Parameters
        ----------
        voltages : array_like
            Voltage at the end of each step [V] (linear in between).

        Returns
        -------
        ndarray
            Current [A].
        """
        v = np.asarray(voltages, dtype=float).ravel()
        pred = self._pred
        if (
            pred is not None
            and pred[1] is self._xi
            and pred[2] == self._v_prev
            and pred[0].shape == v.shape
            and np.array_equal(pred[0], v)
        ):
            self._pred = None
            self._xi, self._v_prev = pred[4], float(v[-1])
            return pred[3].copy()
        return self._advance(v, commit=True)

    def step(self, voltage: float) -> float:
        """Advance one step to ``voltage`` [V]; return the current at its end [A]."""
        return float(self.step_block(np.array([float(voltage)]))[0])

    def free_current(self) -> float:
        """End-of-step current of the next step for a next voltage of 0 V [A].

        The next end-of-step current is ``free_current() + end_gain * V_next`` (affine in the
        next voltage): what a current limit needs.
        """
        return float(self._cm @ (self._pole * self._xi + self._b0 * self._v_prev))

    def advance_state(self, voltage: float) -> None:
        """Advance the state one step to ``voltage`` [V] (no output)."""
        self._xi = self._pole * self._xi + self._b0 * self._v_prev + self._b1 * float(voltage)
        self._v_prev = float(voltage)

    def copy(self) -> CircuitStepper:
        """An independent copy (same matrices, own state)."""
        other = copy.copy(self)
        other._xi = self._xi.copy()
        return other


# ----------------------------------------------------------------------------- amplifier


@dataclass(frozen=True)
class AmplifierOutput:
    """What the amplifier's output stage did over a block of steps.

    Attributes
    ----------
    voltage : ndarray
        Voltage applied to the strip at the end of each step [V].
    current : ndarray
        Strip current at the end of each step [A].
    clipped : ndarray of bool
        The step was current-limited (its voltage moved so that ``|I| = limit``).
    railed : ndarray of bool
        The commanded voltage was beyond a supply rail.
    """

    voltage: NDArray[np.float64]
    current: NDArray[np.float64]
    clipped: NDArray[np.bool_]
    railed: NDArray[np.bool_]


@dataclass
class CurrentLimitedAmplifier:
    """Output stage of the simulated amplifier: supply rails and a current limit (compliance).

    Each commanded sample is clipped to the rails; if the strip would then draw more than the
    limit at that sample, the stage moves the voltage to the value at which the current equals
    the limit (below the command for +limit, above it for -limit: a charged strip discharging
    into the source is limited too) — a current-limited (compliance) source. Every such step is
    counted (:attr:`clipped_steps`), and every start of a run of them (:attr:`clip_events`).
    The limit holds at every sample; between samples (the voltage is linear in between) the
    current is smooth and stays within the limit to ``O(dt^2)``.

    Parameters
    ----------
    rails : tuple of float
        ``(v_min, v_max)`` [V], ``v_min < 0 < v_max``.
    current_limit : float
        Compliance [A] (> 0; ``inf`` = none).
    """

    rails: tuple[float, float] = (-10.0, 10.0)
    current_limit: float = math.inf
    clipped_steps: int = field(default=0, init=False)
    clip_events: int = field(default=0, init=False)
    railed_steps: int = field(default=0, init=False)
    _last_clipped: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        """Validate (raises :class:`ConfigError`)."""
        try:
            lo, hi = (float(x) for x in self.rails)
        except (TypeError, ValueError):
            raise ConfigError("amplifier.rails", f"must be (v_min, v_max), got "
                                                 f"{self.rails!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0.0 < hi):
            raise ConfigError("amplifier.rails", f"must be finite with v_min < 0 < v_max, got "
                                                 f"{self.rails!r}")
        self.rails = (lo, hi)
        lim = float(self.current_limit)
        if not lim > 0.0:
            raise ConfigError("amplifier.current_limit", f"must be > 0 A (inf: none), got "
                                                         f"{self.current_limit!r}")
        self.current_limit = lim

    def reset_counters(self) -> None:
        """Zero the clip counters."""
        self.clipped_steps = self.clip_events = self.railed_steps = 0
        self._last_clipped = False

    def apply(self, commanded: ArrayLike, circuit: CircuitStepper) -> AmplifierOutput:
        """Decide the applied voltages for a block; the circuit's state is NOT advanced.

        Advance the strip afterwards with exactly ``out.voltage`` (``FinSimulator.step_block``
        or ``circuit.step_block``): its currents then equal ``out.current``.

        Parameters
        ----------
        commanded : array_like
            Commanded voltage at the end of each step [V].
        circuit : CircuitStepper
            The strip's circuit (its present state is used, not changed).

        Returns
        -------
        AmplifierOutput
            Applied voltages, currents and flags.
        """
        cmd = np.asarray(commanded, dtype=float).ravel()
        lo, hi = self.rails
        v = np.minimum(np.maximum(cmd, lo), hi)  # np.clip, without its wrapper's overhead
        railed = v != cmd
        lim = self.current_limit
        cur = circuit.predict(v)
        clipped = np.zeros(v.size, dtype=bool)
        over = np.nonzero(np.abs(cur) > lim)[0] if lim < math.inf else clipped[:0]
        if over.size:
            k0 = int(over[0])
            sim = circuit.copy()
            sim.step_block(v[:k0])
            g = circuit.end_gain
            for k in range(k0, v.size):
                i0 = sim.free_current()
                vk = min(max(v[k], (-lim - i0) / g, lo), (lim - i0) / g, hi)
                if vk != v[k]:
                    clipped[k] = True
                    v[k] = vk
                sim.advance_state(vk)
            cur = circuit.predict(v)
        n_clip = int(np.count_nonzero(clipped))
        self.clipped_steps += n_clip
        self.railed_steps += int(np.count_nonzero(railed))
        if n_clip:
            starts = clipped & ~np.concatenate([[self._last_clipped], clipped[:-1]])
            self.clip_events += int(np.count_nonzero(starts))
        if v.size:
            self._last_clipped = bool(clipped[-1])
        return AmplifierOutput(voltage=v, current=np.asarray(cur), clipped=clipped, railed=railed)


# ----------------------------------------------------------------------------- power


def instantaneous_power(voltage: ArrayLike, current: ArrayLike) -> NDArray[np.float64]:
    """Electrical power ``V I`` [W] delivered to the strip (positive into the strip)."""
    return np.asarray(np.asarray(voltage, float) * np.asarray(current, float))


def cycle_mean_power(
    time: ArrayLike, voltage: ArrayLike, current: ArrayLike, frequency_hz: float
) -> float:
    """Mean electrical power [W] over the largest whole number of drive cycles at the end.

    Parameters
    ----------
    time : array_like
        Sample times [s], uniformly spaced.
    voltage, current : array_like
        Samples [V], [A].
    frequency_hz : float
        Drive frequency [Hz] (> 0).

    Returns
    -------
    float
        Mean of ``V I`` over whole cycles [W] (NaN if less than one cycle, or a NaN current).
    """
    t = np.asarray(time, dtype=float)
    p = instantaneous_power(voltage, current)
    if t.size < 2 or not frequency_hz > 0:
        return math.nan
    dt = float(t[1] - t[0])
    per = 1.0 / frequency_hz
    n_cyc = math.floor((t[-1] - t[0] + dt) / per + 1e-9)
    if n_cyc < 1:
        return math.nan
    k = int(round(n_cyc * per / dt))
    return float(np.mean(p[-k:]))
