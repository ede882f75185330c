"""Quasi-steady blade-element hydrodynamics of a flapping, pitching fin (Walker & Westneat 2000).

Model statement (``docs/blade.md`` derives every formula and lists the sources and deviations)
-----------------------------------------------------------------------------------------------
The fin, span ``L`` and chord ``c``, flaps about its root; the flapping axis is parallel to the
free stream (beta = 0). The span is cut into ``N`` elements of width ``dr = L/N`` with midpoints
``r_i = (i + 1/2) dr``. Per element, in the plane (x = swimming direction, s = stroke direction,
normal to the element's local span; +z of the fin frame at rest):

* **stroke kinematics** -- two forms:

  - *modal* (the beam's own deflected shape, default of the fin designs): the element moves with
    the beam's velocity ``w_t(r_i)``; ``v_s = w_t cos psi``, ``psi = atan(w'(r_i))`` the local
    slope, ``dv_s/dt = w_tt cos psi - w_t sin psi psi_dot`` (pass ``span=`` to
    :meth:`BladeElementModel.forces`, ``shape=`` to :meth:`BladeElementModel.cycle_mean`);
  - *rigid* (a rigid plate rotating by the flap angle ``phi``, the paper's form): ``v_s = r
    phi_dot``, ``dv_s/dt = r phi_ddot``, ``psi = phi``;

* **pitch** about the leading edge, driven by the flap; two laws (``pitch_law``):

  - ``"proportional"`` (the fin designs' default): passive, coupled twist that scales with the
    flap, ``theta = k (-phi_dot cos(chi) / w + phi sin(chi))``, ``k = theta0 / phi_ref``, ``w =
    2 pi f_ref`` -- linear in the flap; for ``phi = phi0 cos wt`` exactly ``theta = (phi0 /
    phi_ref) theta0 sin(wt + chi)``: ``theta0`` at the reference flap ``phi_ref``, half of it at
    half the flap, none without flap (and none without a reference frequency, ``f_ref = 0``);
  - ``"fixed"`` (the paper's prescribed kinematics, and the only law before): ``theta = theta0
    sin(Theta + chi)`` locked to the flap's instantaneous phase ``Theta = atan2(-phi_dot, w phi)``
    (for ``phi = phi0 cos wt`` exactly ``Theta = wt``): the full ``theta0`` at any non-zero flap.

  The two agree exactly for a sinusoidal flap of amplitude ``phi_ref``. The pitch phase ``chi``:
  ``chi = 0`` leads the leading edge into the stroke (feathering, the paper's pitch), ``chi = pi``
  reverses the sign; ``theta > 0`` tilts the leading edge towards ``-s``. Chord unit vector ``e_c =
  (cos th, -sin th)`` (towards the leading edge), normal ``e_n = (sin th, cos th)``;
* **circulatory force** from the velocity of the chord point ``xi_c c`` behind the leading edge
  (``xi_c = 3/4``: thin-aerofoil / Pistolesi point, so that the pitch-rate normal velocity
  ``xi_c c theta_dot`` is included), ``V_c = (U, v_s) + xi_c c theta_dot e_n``: chordwise ``v_x =
  U cos th - v_s sin th``, normal ``v_n = U sin th + v_s cos th + xi_c c theta_dot``; coefficients
  read at ``a = atan2(|v_n|, |v_x|)`` in [0, pi/2], lift sign ``sign(v_x v_n)``::

      dF_x + i dF_s = -(rho c dr / 2) |V_c| (Phi_D CD(a) + i Phi_L CLs(a)) (V_cx + i V_cs)

  with the Wagner factor ``Phi_L = Phi(s)`` on the lift and ``Phi_D = 1`` on the drag (option
  ``wagner_on_drag``);
* **Wagner function** (R. T. Jones) ``Phi(s) = 1 - 0.165 exp(-0.0455 s) - 0.335 exp(-0.3 s)``,
  ``s = (2/c) int |V_c| dt`` semichords since the last restart. The growth restarts where the
  relative flow on the element actually reverses: at a zero crossing of its stroke velocity
  ``v_s`` whose stroke-velocity amplitude ``sqrt(v_s^2 + (dv_s/dt / w)^2)`` exceeds the forward
  speed ``|U|`` -- then the flow direction swings by more than a right angle over the stroke
  (``V(mid-upstroke) . V(mid-downstroke) = U^2 - A^2 < 0``). Crossing interpolated inside the
  sample interval;
* **added mass** (2-D flat plate, ``m_n = rho pi c^2/4 dr``, ``I_a = rho pi c^4/128 dr`` about the
  mid-chord): the fluid impulse ``P = m_n v_nm e_n`` of the mid-chord normal velocity ``v_nm =
  U sin th + v_s cos th + (c/2) theta_dot`` gives ``F_a = -dP/dt = -m_n (dv_nm/dt e_n + v_nm
  theta_dot e_c)`` (this contains the ``(c/2) theta_ddot`` term) and the moment about the
  mid-chord ``M_a = I_a theta_ddot - m_n v_x v_nm`` (Munk); no Wagner factor;
* **outputs** (one fin): thrust ``sum dF_x`` (+ forward), lift ``sum cos(psi) dF_s`` (+ up),
  lateral ``-sum sin(psi) dF_s``, thrust moment ``sum r dF_x``; ``power`` = hydrodynamic input
  power of the actuator: flap power ``-sum dF_s v_s`` plus pitch power (each force times the
  velocity, relative to the body, of the chord point where it acts, plus ``M_a theta_dot``). With
  this bookkeeping ``power - thrust U = sum Phi_D CD rho c dr |V_c|^3 / 2 + d/dt(fluid kinetic
  energy) >= 0`` on average, so the Froude efficiency ``thrust U / power`` cannot exceed 1.

``blade_model="v1"`` is the model before issue 11, kept to reproduce earlier numbers: velocity at
the leading edge (``xi_c = 0``), Wagner restarted at every sign change of the flap rate and applied
to the drag too, added mass ``-rho pi c^2/4 dr dv_n/dt`` of the leading-edge normal velocity along
``e_n`` only, power = flap power only. Use it with the rigid kinematics.

Units: SI throughout (m, s, rad, N, W).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.physics.coefficients import (
    COEFFICIENT_SETS,
    ForceCoefficients,
    get_coefficients,
)

__all__ = [
    "BLADE_MODELS",
    "COEFFICIENT_SETS",
    "PITCH_LAWS",
    "BladeElementModel",
    "BladeForces",
    "CycleMean",
    "ElementForces",
    "ForceCoefficients",
    "SpanKinematics",
    "SpanShape",
    "WagnerState",
    "flap_angle_from_tip",
    "get_coefficients",
    "check_pitch_law",
    "pitch_from_flap",
    "pitch_kinematics",
    "wagner_jones",
]

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

#: Blade-model variants: ``"v2"`` (issue 11, default) and ``"v1"`` (the model before it).
BLADE_MODELS = ("v2", "v1")

#: Pitch laws: ``"proportional"`` (pitch scales with the flap) and ``"fixed"`` (full pitch
#: amplitude at any flap, locked to the flap's phase; the paper's prescribed kinematics).
PITCH_LAWS = ("proportional", "fixed")

_VARIANTS: dict[str, dict[str, object]] = {
    "v2": {
        "velocity_point": 0.75,
        "wagner_reset": "flow",
        "wagner_on_drag": False,
        "added_mass_form": "impulse",
        "pitch_power": True,
    },
    "v1": {
        "velocity_point": 0.0,
        "wagner_reset": "stroke",
        "wagner_on_drag": True,
        "added_mass_form": "leading_edge",
        "pitch_power": False,
    },
}

_RATE_EPS = 1.0e-12  # rad/s: below this root-sum-square flap "magnitude" the pitch is zero
_MAX_BATCH_CELLS = 2_000_000  # cycle_mean chunk size (batch x samples x elements doubles)
_S_PERIODIC = 1.0e9  # semichords "since a start long ago": Phi = 1 to rounding


def wagner_jones(s: npt.ArrayLike) -> FloatArray:
    """R. T. Jones' approximation of the Wagner function.

    Parameters
    ----------
    s : array_like
        Distance travelled since the start of the motion, in semichords (>= 0) [-].

    Returns
    -------
    ndarray
        ``Phi(s) = 1 - 0.165 exp(-0.0455 s) - 0.335 exp(-0.3 s)``; Phi(0) = 0.5, Phi(inf) = 1 [-].
    """
    s_arr = np.asarray(s, dtype=float)
    return np.asarray(1.0 - 0.165 * np.exp(-0.0455 * s_arr) - 0.335 * np.exp(-0.3 * s_arr))


def check_pitch_law(law: str, reference_flap: float | None) -> float:
    """Validate a pitch law and its reference flap; return the proportional gain ``k``.

    Parameters
    ----------
    law : {"proportional", "fixed"}
        The pitch law (module docstring).
    reference_flap : float or None
        Reference flap amplitude ``phi_ref`` [rad], in (0, pi/2); needed by ``"proportional"``,
        ignored by ``"fixed"``.

    Returns
    -------
    float
        ``1 / phi_ref`` [1/rad] for ``"proportional"`` (the gain per unit pitch amplitude), 0 for
        ``"fixed"``.

    Raises
    ------
    ipmc_fin_ros.errors.ConfigError
        Unknown law, or a missing / out-of-range reference flap for ``"proportional"``.
    """
    if law not in PITCH_LAWS:
        raise ConfigError("pitch_law", f"must be one of {PITCH_LAWS}, got {law!r}")
    if law == "fixed":
        return 0.0
    try:
        ref = float(reference_flap)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(
            "reference_flap", f"the proportional pitch law needs one in (0, pi/2) rad, got "
            f"{reference_flap!r}"
        ) from None
    if not (math.isfinite(ref) and 0.0 < ref < math.pi / 2):
        raise ConfigError("reference_flap", f"must be in (0, pi/2) rad, got {reference_flap!r}")
    return 1.0 / ref


def pitch_kinematics(
    phi: npt.ArrayLike,
    phi_dot: npt.ArrayLike,
    phi_ddot: npt.ArrayLike,
    phi_dddot: npt.ArrayLike,
    frequency_hz: float | npt.ArrayLike,
    amplitude: float,
    phase: float = 0.0,
    *,
    law: str = "fixed",
    reference_flap: float | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Pitch angle, rate and acceleration driven by the flap (the module docstring's two laws).

    ``law="proportional"``: ``theta = k (-phi_dot cos(chi) / w + phi sin(chi))``, ``k = theta0 /
    phi_ref``, ``w = 2 pi f``; ``theta_dot = k (-phi_ddot cos(chi) / w + phi_dot sin(chi))``,
    ``theta_ddot = k (-phi_dddot cos(chi) / w + phi_ddot sin(chi))`` (linear in the flap, exact
    derivatives). For ``phi = phi0 cos wt``: ``theta = (phi0 / phi_ref) theta0 sin(wt + chi)``
    exactly. All zero where ``f <= 0`` (no reference stroke rate: no pitch).

    ``law="fixed"``: ``theta = theta0 sin(Theta + chi)`` with ``Theta = atan2(-phi_dot, w phi)``.
    With ``a = phi_dot``, ``b = w phi``, ``m^2 = a^2 + b^2``: ``Theta_dot = (w a^2 - a' b) / m^2``,
    ``Theta_ddot = (w a a' - a'' b - Theta_dot 2 a (a' + w b)) / m^2``; ``theta_dot = theta0
    cos(Theta + chi) Theta_dot``, ``theta_ddot = theta0 (cos(Theta + chi) Theta_ddot - sin(Theta +
    chi) Theta_dot^2)``. For ``phi = phi0 cos wt``: ``theta = theta0 sin(wt + chi)`` exactly, for
    any amplitude. All zero where ``m`` < 1e-12 rad/s (no flap).

    Parameters
    ----------
    phi, phi_dot, phi_ddot, phi_dddot : array_like
        Flap angle [rad] and its first three time derivatives [rad/s, rad/s^2, rad/s^3].
    frequency_hz : float or array_like
        Reference (drive) frequency f [Hz].
    amplitude : float
        Pitch amplitude theta0 [rad] (at the reference flap for ``"proportional"``).
    phase : float
        Pitch phase chi [rad]: 0 = leading edge into the stroke (feathering), pi = reversed.
    law : {"fixed", "proportional"}
        Pitch law (default ``"fixed"``, the phase-locked law).
    reference_flap : float, optional
        Reference flap amplitude phi_ref [rad] of ``"proportional"`` (required there).

    Returns
    -------
    theta, theta_dot, theta_ddot : ndarray
        Pitch [rad] (positive = leading edge towards -s, nose down at phi = 0), rate [rad/s] and
        acceleration [rad/s^2].

    Raises
    ------
    ipmc_fin_ros.errors.ConfigError
        Unknown law, or ``"proportional"`` without a reference flap in (0, pi/2).
    """
    gain = check_pitch_law(law, reference_flap)
    cp, sp = math.cos(phase), math.sin(phase)
    if law == "proportional":
        k = amplitude * gain
        w = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
        ok = w > 0.0
        inv_w = np.where(ok, 1.0 / np.where(ok, w, 1.0), 0.0)
        kk = np.where(ok, k, 0.0)
        ci = cp * inv_w
        theta = kk * (-np.asarray(phi_dot, dtype=float) * ci + np.asarray(phi, dtype=float) * sp)
        theta_dot = kk * (
            -np.asarray(phi_ddot, dtype=float) * ci + np.asarray(phi_dot, dtype=float) * sp
        )
        theta_ddot = kk * (
            -np.asarray(phi_dddot, dtype=float) * ci + np.asarray(phi_ddot, dtype=float) * sp
        )
        return np.asarray(theta), np.asarray(theta_dot), np.asarray(theta_ddot)
    a = np.asarray(phi_dot, dtype=float)
    w = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
    b = w * np.asarray(phi, dtype=float)
    ad = np.asarray(phi_ddot, dtype=float)
    add = np.asarray(phi_dddot, dtype=float)
    m2 = a * a + b * b
    ok = m2 > _RATE_EPS * _RATE_EPS
    inv_m2 = np.where(ok, 1.0 / np.where(ok, m2, 1.0), 0.0)
    inv_m = np.sqrt(inv_m2)
    s_ = -a * inv_m
    c_ = b * inv_m
    th1 = (w * a * a - ad * b) * inv_m2
    th2 = (w * a * ad - add * b - th1 * 2.0 * a * (ad + w * b)) * inv_m2
    sin_p = s_ * cp + c_ * sp
    cos_p = c_ * cp - s_ * sp
    theta = amplitude * sin_p
    theta_dot = amplitude * cos_p * th1
    theta_ddot = amplitude * (cos_p * th2 - sin_p * th1 * th1)
    return np.asarray(theta), np.asarray(theta_dot), np.asarray(theta_ddot)


def pitch_from_flap(
    phi: npt.ArrayLike,
    phi_dot: npt.ArrayLike,
    phi_ddot: npt.ArrayLike,
    frequency_hz: float | npt.ArrayLike,
    amplitude: float,
    phase: float = 0.0,
    *,
    law: str = "fixed",
    reference_flap: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Pitch angle and rate driven by the flap (see :func:`pitch_kinematics`).

    Parameters
    ----------
    phi, phi_dot, phi_ddot : array_like
        Flap angle [rad], rate [rad/s], acceleration [rad/s^2].
    frequency_hz : float or array_like
        Reference (drive) frequency f [Hz]; ``w = 2 pi f``.
    amplitude : float
        Pitch amplitude theta0 [rad] (at the reference flap for ``"proportional"``).
    phase : float
        Pitch phase chi [rad] (0 = nose into the stroke).
    law : {"fixed", "proportional"}
        Pitch law (default ``"fixed"``).
    reference_flap : float, optional
        Reference flap amplitude phi_ref [rad] of ``"proportional"``.

    Returns
    -------
    theta, theta_dot : ndarray
        Pitch [rad] (positive = leading edge towards -s, nose down at phi = 0) and its rate [rad/s].
        For ``phi = phi0 cos wt`` and ``chi = 0``: ``theta = theta0 sin wt`` exactly (``"fixed"``;
        ``"proportional"`` at ``phi0 = phi_ref``, else scaled by ``phi0 / phi_ref``).
    """
    th, thd, _ = pitch_kinematics(
        phi, phi_dot, phi_ddot, 0.0, frequency_hz, amplitude, phase,
        law=law, reference_flap=reference_flap,
    )
    return th, thd


def flap_angle_from_tip(
    u: npt.ArrayLike, u_dot: npt.ArrayLike, u_ddot: npt.ArrayLike, u_dddot: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Flap angle ``phi = atan(u)``, ``u = w_tip / L``, and its first three time derivatives.

    Parameters
    ----------
    u, u_dot, u_ddot, u_dddot : array_like
        ``w_tip / L`` [-] and its derivatives [1/s, 1/s^2, 1/s^3].

    Returns
    -------
    phi, phi_dot, phi_ddot, phi_dddot : ndarray
        [rad], [rad/s], [rad/s^2], [rad/s^3] (chain rule with ``g = 1 / (1 + u^2)``).
    """
    u_ = np.asarray(u, dtype=float)
    u1 = np.asarray(u_dot, dtype=float)
    u2 = np.asarray(u_ddot, dtype=float)
    u3 = np.asarray(u_dddot, dtype=float)
    g = 1.0 / (1.0 + u_ * u_)
    g1 = -2.0 * u_ * u1 * g * g
    g2 = -2.0 * (u1 * u1 + u_ * u2) * g * g - 4.0 * u_ * u1 * g * g1
    return (
        np.arctan(u_),
        u1 * g,
        u2 * g + u1 * g1,
        u3 * g + 2.0 * u2 * g1 + u1 * g2,
    )


class WagnerState(NamedTuple):
    """Carry-over between consecutive :meth:`BladeElementModel.forces` blocks.

    Attributes
    ----------
    time : float
        Time of the last sample of the previous block [s].
    phi_dot : float
        Flap rate at that sample [rad/s] (v1 stroke-reversal detection).
    semichords : ndarray, shape (n_elements,)
        Semichords travelled since the last restart, per element [-].
    speed : ndarray, shape (n_elements,)
        Magnitude of the relative velocity per element at that sample [m/s] (trapezoid rule).
    stroke_velocity : ndarray, shape (n_elements,) or None
        Stroke velocity v_s per element at that sample [m/s] (v2 flow-reversal detection).
    impulse : ndarray, shape (2, n_elements) or None
        Added-mass impulse ``m_n v_nm e_n`` (x, s) per element at that sample [N s]
        (``added_mass_rate="difference"``).
    pitch_rate : float or None
        ``theta_dot`` at that sample [rad/s] (same).
    """

    time: float
    phi_dot: float
    semichords: FloatArray
    speed: FloatArray
    stroke_velocity: FloatArray | None = None
    impulse: FloatArray | None = None
    pitch_rate: float | None = None


class SpanKinematics(NamedTuple):
    """The beam's deflected shape at the element midpoints over a block, arrays (samples, N).

    Attributes
    ----------
    velocity : ndarray
        ``w_t(r_i)`` [m/s].
    acceleration : ndarray
        ``w_tt(r_i)`` [m/s^2].
    slope : ndarray
        ``w'(r_i)`` [-].
    slope_rate : ndarray
        ``w'_t(r_i)`` [1/s].
    """

    velocity: FloatArray
    acceleration: FloatArray
    slope: FloatArray
    slope_rate: FloatArray


@dataclass(frozen=True)
class SpanShape:
    """Harmonic deflected shape at the element midpoints, relative to the tip deflection.

    ``w(r_i, t) = Re(W0 deflection_i e^{i w t})`` and ``w'(r_i, t) = Re(W0 slope_i e^{i w t})`` for
    a tip deflection ``W0 cos(w t)``.

    Attributes
    ----------
    deflection : ndarray of complex, shape (..., N)
        ``w(r_i) / w(L)`` [-].
    slope : ndarray of complex, shape (..., N)
        ``w'(r_i) / w(L)`` [1/m].
    name : str
        Label (``"modal"``, ``"first_mode"``, ...).
    """

    deflection: ComplexArray
    slope: ComplexArray
    name: str = "modal"

    @classmethod
    def first_mode(cls, radius: npt.ArrayLike, length: float) -> SpanShape:
        """Shape of the first clamped-free Euler-Bernoulli mode (real, in phase along the span).

        Parameters
        ----------
        radius : array_like
            Element midpoints [m].
        length : float
            Span L [m].

        Returns
        -------
        SpanShape
            ``phi_1(r/L) / phi_1(1)`` and its slope.
        """
        from ipmc_fin_ros.physics.modes import mode_set

        ms = mode_set(1)
        xi = np.asarray(radius, dtype=float) / length
        tip = float(ms.tip[0])
        return cls(
            (ms.shape(xi)[..., 0] / tip).astype(complex),
            (ms.slope(xi)[..., 0] / (tip * length)).astype(complex),
            "first_mode",
        )

    @classmethod
    def straight(cls, radius: npt.ArrayLike, length: float) -> SpanShape:
        """A straight line ``w = r w_tip / L`` (the linearised rigid plate).

        Parameters
        ----------
        radius : array_like
            Element midpoints [m].
        length : float
            Span L [m].

        Returns
        -------
        SpanShape
            Deflection ``r / L``, slope ``1 / L``.
        """
        r = np.asarray(radius, dtype=float)
        return cls(
            (r / length).astype(complex), np.full(r.shape, 1.0 / length, complex), "straight"
        )


@dataclass(frozen=True)
class ElementForces:
    """Per-element detail of a :meth:`BladeElementModel.forces` call, arrays (time, element).

    Attributes
    ----------
    radius : ndarray, shape (n_elements,)
        Element midpoints r [m].
    alpha : ndarray
        Angle of attack ``atan2(v_n, v_x)`` in (-pi, pi] [rad].
    incidence : ndarray
        Folded incidence ``atan2(|v_n|, |v_x|)`` in [0, pi/2] where the coefficients are read [rad].
    v_x, v_n : ndarray
        Chordwise and normal velocity at the circulatory chord point through the water [m/s].
    wagner : ndarray
        Wagner factor Phi [-] (1 when the Wagner effect is switched off).
    semichords : ndarray
        Semichords travelled since the last restart [-].
    thrust, stroke_force : ndarray
        Force on each element along +x and along the stroke direction s [N].
    pitch : ndarray, shape (time,)
        Pitch angle theta [rad].
    stroke_velocity : ndarray
        Stroke velocity v_s of each element [m/s].
    """

    radius: FloatArray
    alpha: FloatArray
    incidence: FloatArray
    v_x: FloatArray
    v_n: FloatArray
    wagner: FloatArray
    semichords: FloatArray
    thrust: FloatArray
    stroke_force: FloatArray
    pitch: FloatArray
    stroke_velocity: FloatArray


class BladeForces(NamedTuple):
    """Forces of one fin over a block of time samples.

    Attributes
    ----------
    thrust : ndarray
        Force along the swimming direction, + forward [N].
    lift : ndarray
        Vertical force, + up [N].
    power : ndarray
        Hydrodynamic input power of the fin's motion (flap + pitch in v2, flap only in v1) [W].
    thrust_radius : ndarray
        Spanwise centre of thrust ``sum r dT / sum dT`` clipped to [0, L] (a thrust near 0 gives
        a bounded value); L/2 where the thrust is exactly 0 [m]. Use ``thrust_moment`` for
        moments.
    state : WagnerState
        Pass to the next block's ``forces`` call.
    lateral : ndarray
        Horizontal force along the span's outboard direction at phi = 0 [N].
    thrust_moment : ndarray
        ``sum r dT`` about the root, exact (use this for yaw moments) [N m].
    pitch : ndarray
        Pitch angle theta used [rad].
    coefficient_set : str
        Name of the force-coefficient set.
    elements : ElementForces or None
        Per-element detail when requested.
    pitch_power : ndarray or None
        The pitch part of ``power`` [W] (v2; None in v1).
    """

    thrust: FloatArray
    lift: FloatArray
    power: FloatArray
    thrust_radius: FloatArray
    state: WagnerState
    lateral: FloatArray
    thrust_moment: FloatArray
    pitch: FloatArray
    coefficient_set: str
    elements: ElementForces | None = None
    pitch_power: FloatArray | None = None


@dataclass(frozen=True)
class CycleMean:
    """Cycle means of one fin under a harmonic flap (rigid) or a harmonic deflected shape (modal).

    All arrays have the broadcast shape of (phi0, frequency_hz, speed) (0-d for scalars).

    Attributes
    ----------
    thrust, lift, lateral : ndarray
        Mean forces [N] (one fin; times 2 for the pair).
    power : ndarray
        Mean hydrodynamic input power [W].
    thrust_moment : ndarray
        Mean ``sum r dT`` about the root [N m].
    thrust_radius : ndarray
        ``thrust_moment / thrust`` clipped to [0, L] (L/2 where the mean thrust is exactly 0) [m].
    efficiency : ndarray
        Froude efficiency ``thrust * speed / power`` where thrust > 0 and power > 0, else NaN [-].
    thrust_max, thrust_min : ndarray
        Extremes of the instantaneous thrust over the cycle [N].
    phi0, frequency_hz, speed : ndarray
        The broadcast inputs [rad], [Hz], [m/s].
    coefficient_set : str
        Name of the force-coefficient set.
    n_samples : int
        Samples per cycle.
    pitch_power : ndarray
        Mean pitch part of ``power`` [W] (0 in v1).
    kinematics : str
        ``"rigid"`` or the span shape's name.
    """

    thrust: FloatArray
    lift: FloatArray
    power: FloatArray
    lateral: FloatArray
    thrust_moment: FloatArray
    thrust_radius: FloatArray
    efficiency: FloatArray
    thrust_max: FloatArray
    thrust_min: FloatArray
    phi0: FloatArray
    frequency_hz: FloatArray
    speed: FloatArray
    coefficient_set: str
    n_samples: int
    pitch_power: FloatArray | None = None
    kinematics: str = "rigid"


def _flat(x: npt.ArrayLike) -> FloatArray:
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.ndim == 1:
        return x
    return np.asarray(x, dtype=float).reshape(-1)


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ConfigError(name, f"must be a finite number > 0, got {value!r}")
    return v


def froude_efficiency(
    thrust: npt.ArrayLike, speed: npt.ArrayLike, power: npt.ArrayLike
) -> FloatArray:
    """``thrust * speed / power`` where thrust > 0 and power > 0 (else NaN) [-].

    Parameters
    ----------
    thrust : array_like
        Mean thrust [N].
    speed : array_like
        Forward speed [m/s].
    power : array_like
        Mean hydrodynamic input power [W].

    Returns
    -------
    ndarray
        Froude efficiency (0 in still water where the fin makes thrust).
    """
    t, u, p = np.broadcast_arrays(
        np.asarray(thrust, float), np.asarray(speed, float), np.asarray(power, float)
    )
    ok = (t > 0.0) & (p > 0.0)
    out = np.full(t.shape, np.nan)
    out[ok] = t[ok] * u[ok] / p[ok]
    return out


class BladeElementModel:
    """Quasi-steady blade-element model of one flapping, pitching fin (see the module docstring).

    Parameters
    ----------
    length : float
        Fin span L (root to tip) [m].
    chord : float
        Chord c [m].
    n_elements : int
        Number of spanwise elements N (midpoint rule).
    pitch_amplitude : float
        Pitch amplitude theta0 [rad], in [0, pi/2) (at the reference flap for the
        ``"proportional"`` law).
    coefficients : str or ForceCoefficients
        Force-coefficient set name (see ``COEFFICIENT_SETS``) or a set object.
    water_density : float
        Water density rho [kg/m^3].
    pitch_phase : float
        Pitch phase chi [rad] (0 = leading edge into the stroke; pi = reversed sign).
    pitch_law : {"fixed", "proportional"}
        Pitch law (module docstring): ``"fixed"`` (default here: the full ``theta0`` at any flap,
        the paper's prescribed kinematics) or ``"proportional"`` (``theta0`` at the reference
        flap, linear in the flap; the fin designs' default, :func:`blade_model_for
        <ipmc_fin_ros.physics.response.blade_model_for>`).
    reference_flap : float, optional
        Reference flap amplitude phi_ref [rad] of the ``"proportional"`` law, in (0, pi/2).
    blade_model : {"v2", "v1"}
        Variant; sets the defaults of the five options below (``docs/blade.md``).
    wagner : bool
        Apply the Wagner factor to the circulatory forces (default True).
    wagner_on_drag : bool, optional
        Apply it to the drag as well as the lift (v2: False, v1: True).
    added_mass : bool
        Include the added-mass force (default True).
    circulatory : bool
        Include the circulatory (lift/drag) forces (default True).
    velocity_point : float, optional
        Chord fraction behind the leading edge where the circulatory velocity is taken
        (v2: 0.75, the pitch-rate term; v1: 0, the leading edge), in [0, 1].
    wagner_reset : {"flow", "stroke"}, optional
        Restart the Wagner growth where the element's relative flow reverses (v2) or at every
        sign change of the flap rate (v1).
    added_mass_form : {"impulse", "leading_edge"}, optional
        Mid-chord impulse with rotation and moment (v2) or the leading-edge normal force (v1).
    pitch_power : bool, optional
        Include the pitch actuator's power in ``power`` (v2 True, v1 False).

    Raises
    ------
    ipmc_fin_ros.errors.ConfigError
        Non-positive sizes, bad element count, pitch amplitude outside [0, pi/2), unknown set or
        option, unknown pitch law or a proportional law without a reference flap in (0, pi/2).
    """

    def __init__(
        self,
        length: float,
        chord: float,
        n_elements: int,
        pitch_amplitude: float,
        coefficients: str | ForceCoefficients = "dickinson1999",
        water_density: float = 998.0,
        *,
        pitch_phase: float = 0.0,
        pitch_law: str = "fixed",
        reference_flap: float | None = None,
        blade_model: str = "v2",
        wagner: bool = True,
        wagner_on_drag: bool | None = None,
        added_mass: bool = True,
        circulatory: bool = True,
        velocity_point: float | None = None,
        wagner_reset: Literal["flow", "stroke"] | None = None,
        added_mass_form: Literal["impulse", "leading_edge"] | None = None,
        pitch_power: bool | None = None,
    ) -> None:
        self.length = _positive("length", length)
        self.chord = _positive("chord", chord)
        self.water_density = _positive("water_density", water_density)
        if isinstance(n_elements, bool) or int(n_elements) != n_elements or int(n_elements) < 1:
            raise ConfigError("n_elements", f"must be an integer >= 1, got {n_elements!r}")
        self.n_elements = int(n_elements)
        th0 = float(pitch_amplitude)
        if not (math.isfinite(th0) and 0.0 <= th0 < math.pi / 2):
            raise ConfigError(
                "pitch_amplitude", f"must be in [0, pi/2) rad, got {pitch_amplitude!r}"
            )
        self.pitch_amplitude = th0
        chi = float(pitch_phase)
        if not math.isfinite(chi):
            raise ConfigError("pitch_phase", f"must be a finite angle [rad], got {pitch_phase!r}")
        self.pitch_phase = chi
        gain = check_pitch_law(pitch_law, reference_flap)
        self.pitch_law = pitch_law
        self.reference_flap: float | None = None
        if gain != 0.0:
            self.reference_flap = float(reference_flap)  # type: ignore[arg-type]
        #: Pitch per flap angle of the proportional law, ``theta0 / phi_ref`` [-] (0 if fixed).
        self.pitch_gain = th0 * gain
        if blade_model not in _VARIANTS:
            raise ConfigError("blade_model", f"must be one of {BLADE_MODELS}, got {blade_model!r}")
        self.blade_model = blade_model
        dflt = _VARIANTS[blade_model]
        self.velocity_point = float(
            dflt["velocity_point"] if velocity_point is None else velocity_point  # type: ignore[arg-type]
        )
        if not (0.0 <= self.velocity_point <= 1.0):
            raise ConfigError("velocity_point", f"must be in [0, 1], got {velocity_point!r}")
        self.wagner_reset = str(dflt["wagner_reset"] if wagner_reset is None else wagner_reset)
        if self.wagner_reset not in ("flow", "stroke"):
            raise ConfigError("wagner_reset", f"must be 'flow' or 'stroke', got {wagner_reset!r}")
        self.added_mass_form = str(
            dflt["added_mass_form"] if added_mass_form is None else added_mass_form
        )
        if self.added_mass_form not in ("impulse", "leading_edge"):
            raise ConfigError(
                "added_mass_form", f"must be 'impulse' or 'leading_edge', got {added_mass_form!r}"
            )
        self.wagner_on_drag = bool(
            dflt["wagner_on_drag"] if wagner_on_drag is None else wagner_on_drag
        )
        self.pitch_power = bool(dflt["pitch_power"] if pitch_power is None else pitch_power)
        self.coefficients = get_coefficients(coefficients)
        self.coefficient_set = self.coefficients.name
        self.wagner = bool(wagner)
        self.added_mass = bool(added_mass)
        self.circulatory = bool(circulatory)

        n = self.n_elements
        dr = self.length / n
        self.dr = dr
        self.radius: FloatArray = (np.arange(n, dtype=float) + 0.5) * dr
        self._r = self.radius
        self._k = 0.5 * self.water_density * self.chord * dr  # circulatory, per |V|^2 coefficient
        self._ma = self.water_density * math.pi * self.chord**2 / 4.0 * dr  # added mass per element
        self._ia = self.water_density * math.pi * self.chord**4 / 128.0 * dr  # about mid-chord
        self._inv_c = 1.0 / self.chord
        self._xc = self.velocity_point * self.chord
        self._coef = self.coefficients.evaluate
        self._tril_cache: dict[int, FloatArray] = {}
        self._W = np.ascontiguousarray(np.stack([np.ones(n), self.radius], axis=1))  # (N, 2)

    # ------------------------------------------------------------------ core
    def _core(
        self,
        B: int,
        T: int,
        t: FloatArray,
        phi: FloatArray,
        phi_dot: FloatArray,
        phi_ddot: FloatArray,
        phi_dddot: FloatArray,
        U: float | FloatArray,
        f_hz: float | FloatArray,
        t_prev: FloatArray,
        pd_prev: FloatArray,
        vs_prev: FloatArray | None,
        s_prev: FloatArray,
        v_prev: FloatArray | None,
        span: SpanKinematics | None,
        want_elements: bool,
        am_prev: tuple[FloatArray, FloatArray] | None = None,
        am_difference: bool = False,
    ) -> tuple[dict[str, FloatArray], ElementForces | None]:
        """Vectorised model over a batch of B signals of T samples and N elements.

        Per-sample inputs are flat (B*T,) arrays, batch-major; ``U, f_hz``: float or (B*T,);
        ``t_prev, pd_prev``: (B,); ``vs_prev, s_prev``: (B, N); ``v_prev``: (B, N) or None (= the
        first sample's speed). ``span``: element arrays (B*T, N) of the modal kinematics, or None
        for the rigid plate. Returns flat (B*T,) arrays and the (B, N) carry-over ``s_last``,
        ``v_last``, ``vs_last``.
        """
        n = self.n_elements
        r = self._r
        Rw = B * T
        scalar_u = isinstance(U, float)
        Ucol: float | FloatArray = U if scalar_u else np.asarray(U)[:, None]
        out: dict[str, FloatArray] = {}
        v2_added = self.added_mass_form == "impulse"

        theta, theta_dot, theta_ddot = pitch_kinematics(
            phi,
            phi_dot,
            phi_ddot,
            phi_dddot,
            f_hz,
            self.pitch_amplitude,
            self.pitch_phase,
            law=self.pitch_law,
            reference_flap=self.reference_flap,
        )
        ct = np.cos(theta)
        st = np.sin(theta)

        # ---- stroke kinematics of the elements (rows = samples)
        if span is None:
            vs = np.multiply.outer(phi_dot, r)
            acc = np.multiply.outer(phi_ddot, r)
            cpsi: FloatArray = np.cos(phi)[:, None]
            spsi: FloatArray = np.sin(phi)[:, None]
        else:
            slope = span.slope
            cpsi = 1.0 / np.sqrt(1.0 + slope * slope)
            spsi = slope * cpsi
            vs = span.velocity * cpsi
            # d/dt (w_t cos psi) = w_tt cos psi - w_t sin psi psi_dot, psi_dot = w'_t cos^2 psi
            acc = span.acceleration * cpsi - span.velocity * spsi * span.slope_rate * cpsi * cpsi
        ctc = ct[:, None]
        stc = st[:, None]
        thdc = theta_dot[:, None]
        vx = (Ucol * ctc) - vs * stc  # chordwise velocity, every chord point
        vn_le = (Ucol * stc) + vs * ctc  # normal velocity of the leading edge
        if self._xc != 0.0:
            vn = vn_le + self._xc * thdc
            vcx = Ucol + (self._xc * theta_dot * st)[:, None]
            vcs = vs + (self._xc * theta_dot * ct)[:, None]
        else:
            vn = vn_le
            vcx = np.broadcast_to(Ucol, (Rw, 1)) if scalar_u else Ucol  # type: ignore[assignment]
            vcs = vs
        V = np.hypot(vx, vn)

        # ---- Wagner factor
        s_w: FloatArray | None = None
        phi_w: FloatArray | None = None
        if self.wagner:
            t2 = t.reshape(B, T)
            tp = np.empty_like(t2)
            tp[:, 0] = t_prev
            tp[:, 1:] = t2[:, :-1]
            dtc = (t2 - tp) * self._inv_c  # 0.5 (trapezoid) * 2/c
            V3 = V.reshape(B, T, n)
            inc = np.empty((B, T, n))
            np.add(V3[:, 1:], V3[:, :-1], out=inc[:, 1:])
            np.add(V3[:, 0], V3[:, 0] if v_prev is None else v_prev, out=inc[:, 0])
            inc *= dtc[..., None]
            if T <= 64:  # cumulative sum over time; a small matmul is cheaper than cumsum
                inc = np.matmul(self._tril(T), inc)
            else:
                np.cumsum(inc, axis=1, out=inc)
            rev, frac = self._restarts(B, T, phi_dot, pd_prev, vs, vs_prev, acc, U, f_hz)
            if rev is not None and frac is not None:
                # distance after the zero crossing at the restart sample (rectangle with V_k)
                part = (1.0 - frac) * (2.0 * dtc)[..., None] * V3
                part -= inc
                idx = np.where(rev, np.arange(T)[None, :, None], -1)
                last = np.maximum.accumulate(idx, axis=1)
                g = np.take_along_axis(part, np.maximum(last, 0), axis=1)
                inc += np.where(last >= 0, g, s_prev[:, None, :])
            else:
                inc += s_prev[:, None, :]
            s_w = inc.reshape(Rw, n)
            out["s_last"] = inc[:, -1, :]
            phi_w = wagner_jones(s_w)
        out["v_last"] = V.reshape(B, T, n)[:, -1, :]
        out["vs_last"] = vs.reshape(B, T, n)[:, -1, :]

        # ---- circulatory forces per element: (P + i Q)(V_cx + i V_cs)
        Fx = np.zeros((Rw, n))
        Fs = np.zeros((Rw, n))
        a: FloatArray | None = None
        pitch_pw = np.zeros(Rw)
        if self.circulatory or want_elements:
            a = np.arctan2(np.abs(vn), np.abs(vx))
            cl, cd = self._coef(a)
            cl = cl * np.sign(vx * vn)
            kv = V * -self._k
            P = cd * kv
            Q = cl * kv
            if phi_w is not None:
                Q *= phi_w
                if self.wagner_on_drag:
                    P *= phi_w
            if self.circulatory:
                Fx = P * vcx - Q * vcs
                Fs = P * vcs + Q * vcx
                if self.pitch_power and self._xc != 0.0:
                    # -F . (xi_c c theta_dot e_n)
                    fn = (Fx * stc + Fs * ctc).sum(axis=1)
                    pitch_pw -= self._xc * theta_dot * fn

        # ---- added mass
        if self.added_mass:
            dvn = (Ucol * (ct * theta_dot)[:, None]) + acc * ctc - vs * (st * theta_dot)[:, None]
            if v2_added and am_difference:
                # F_a = -dP/dt as a backward difference of the sampled impulse: the mean over a
                # periodic stretch is exactly zero whatever the kinematic derivatives' accuracy
                half_c = 0.5 * self.chord
                vnm = vn_le + half_c * thdc
                px = self._ma * vnm * stc
                ps = self._ma * vnm * ctc
                t3 = t.reshape(B, T)
                dtp = np.empty_like(t3)
                dtp[:, 0] = t3[:, 0] - t_prev
                dtp[:, 1:] = t3[:, 1:] - t3[:, :-1]
                inv = np.where(dtp > 0.0, 1.0 / np.where(dtp > 0.0, dtp, 1.0), 0.0).reshape(Rw)
                px3 = px.reshape(B, T, n)
                ps3 = ps.reshape(B, T, n)
                th3 = theta_dot.reshape(B, T)
                if am_prev is None:
                    p0x, p0s, th0p = px3[:, 0], ps3[:, 0], th3[:, 0]
                else:
                    p0x, p0s, th0p = am_prev[0][:, 0], am_prev[0][:, 1], am_prev[1]
                dpx = np.empty_like(px3)
                dps = np.empty_like(ps3)
                dpx[:, 0] = px3[:, 0] - p0x
                dpx[:, 1:] = px3[:, 1:] - px3[:, :-1]
                dps[:, 0] = ps3[:, 0] - p0s
                dps[:, 1:] = ps3[:, 1:] - ps3[:, :-1]
                dth = np.empty_like(th3)
                dth[:, 0] = th3[:, 0] - th0p
                dth[:, 1:] = th3[:, 1:] - th3[:, :-1]
                fax = dpx.reshape(Rw, n) * -inv[:, None]
                fas = dps.reshape(Rw, n) * -inv[:, None]
                Fx += fax
                Fs += fas
                out["am_last"] = np.stack([px3[:, -1], ps3[:, -1]], axis=1)
                out["thd_last"] = th3[:, -1].copy()
                if self.pitch_power:
                    fan = (fax * stc + fas * ctc).sum(axis=1)
                    svv = (vx * vnm).sum(axis=1)
                    thdd = dth.reshape(Rw) * inv
                    pitch_pw += theta_dot * (-half_c * fan + n * self._ia * thdd - self._ma * svv)
            elif v2_added:
                half_c = 0.5 * self.chord
                vnm = vn_le + half_c * thdc
                dvn += (half_c * theta_ddot)[:, None]
                # F_a = -m (dv_nm/dt e_n + v_nm theta_dot e_c)
                rot = vnm * thdc
                Fx -= self._ma * (dvn * stc + rot * ctc)
                Fs -= self._ma * (dvn * ctc - rot * stc)
                if self.pitch_power:
                    # -(c/2) theta_dot F_a.e_n + M_a theta_dot, M_a = I_a theta_ddot - m v_x v_nm
                    sdv = dvn.sum(axis=1)
                    svv = (vx * vnm).sum(axis=1)
                    pitch_pw += theta_dot * (
                        self._ma * half_c * sdv + n * self._ia * theta_ddot - self._ma * svv
                    )
            else:
                Fa = dvn * -self._ma
                Fx += Fa * stc
                Fs += Fa * ctc

        sums = Fx @ self._W  # (Rw, 2): sum F_x, sum r F_x
        thrust = sums[:, 0]
        moment = sums[:, 1]
        if span is None:
            fs_sum = Fs.sum(axis=1)
            lift = np.cos(phi) * fs_sum
            lat = -np.sin(phi) * fs_sum
        else:
            lift = (Fs * cpsi).sum(axis=1)
            lat = -(Fs * spsi).sum(axis=1)
        power = -(Fs * vs).sum(axis=1)
        if self.pitch_power:
            power = power + pitch_pw
            out["pitch_power"] = pitch_pw
        out["thrust"] = thrust
        out["moment"] = moment
        out["power"] = power
        out["lift"] = lift
        out["lateral"] = lat
        out["theta"] = theta
        out["thrust_radius"] = self._radius(thrust, moment)

        elem: ElementForces | None = None
        if want_elements:
            assert a is not None
            if s_w is None:
                s_w = np.zeros((Rw, n))
                phi_w = np.ones((Rw, n))
            assert phi_w is not None

            def bt(x: FloatArray) -> FloatArray:
                return x if B == 1 else x.reshape(B, T, *x.shape[1:])

            elem = ElementForces(
                radius=r.copy(),
                alpha=bt(np.arctan2(vn, vx)),
                incidence=bt(a),
                v_x=bt(np.asarray(vx)),
                v_n=bt(vn),
                wagner=bt(phi_w),
                semichords=bt(s_w),
                thrust=bt(Fx),
                stroke_force=bt(Fs),
                pitch=bt(theta),
                stroke_velocity=bt(vs),
            )
        return out, elem

    def _restarts(
        self,
        B: int,
        T: int,
        phi_dot: FloatArray,
        pd_prev: FloatArray,
        vs: FloatArray,
        vs_prev: FloatArray | None,
        acc: FloatArray,
        U: float | FloatArray,
        f_hz: float | FloatArray,
    ) -> tuple[npt.NDArray[np.bool_] | None, FloatArray | None]:
        """Restart samples and the fraction of their interval before the crossing, (B, T, N)."""
        n = self.n_elements
        if self.wagner_reset == "stroke":
            pd = phi_dot.reshape(B, T)
            up = pd >= 0.0
            if B == 1:  # cheap test: all samples (and the previous one) on the same stroke?
                u0 = bool(pd_prev[0] >= 0.0)
                if (
                    np.logical_and.reduce(up, axis=None)
                    if u0
                    else not np.logical_or.reduce(up, axis=None)
                ):
                    return None, None
            rev = np.empty_like(up)
            np.not_equal(up[:, 1:], up[:, :-1], out=rev[:, 1:])
            np.not_equal(up[:, 0], pd_prev >= 0.0, out=rev[:, 0])
            if not rev.any():
                return None, None
            pdp = np.empty_like(pd)
            pdp[:, 0] = pd_prev
            pdp[:, 1:] = pd[:, :-1]
            frac = np.divide(pdp, pdp - pd, out=np.zeros_like(pdp), where=rev)
            return np.broadcast_to(rev[..., None], (B, T, n)), frac[..., None]
        # "flow": per element, at a zero crossing of v_s whose amplitude exceeds |U|
        v3 = vs.reshape(B, T, n)
        up3 = v3 >= 0.0
        prev = v3[:, 0] if vs_prev is None else vs_prev
        rev3 = np.empty_like(up3)
        np.not_equal(up3[:, 1:], up3[:, :-1], out=rev3[:, 1:])
        np.not_equal(up3[:, 0], prev >= 0.0, out=rev3[:, 0])
        if not rev3.any():
            return None, None
        w = 2.0 * math.pi * (np.asarray(f_hz, dtype=float))
        u_abs = np.abs(np.asarray(U, dtype=float))
        if np.ndim(w) == 0:
            if float(w) > 0.0:
                amp2 = v3 * v3 + (acc.reshape(B, T, n) / float(w)) ** 2
                uu = u_abs.reshape(B, T, 1) if np.ndim(u_abs) else u_abs
                rev3 &= amp2 > uu * uu
        else:
            wr = w.reshape(B, T, 1)
            uu = u_abs.reshape(B, T, 1) if np.ndim(u_abs) else u_abs
            ok = wr > 0.0
            amp2 = v3 * v3 + (acc.reshape(B, T, n) / np.where(ok, wr, 1.0)) ** 2
            rev3 &= (amp2 > uu * uu) | ~ok
        if not rev3.any():
            return None, None
        vp = np.empty_like(v3)
        vp[:, 0] = prev
        vp[:, 1:] = v3[:, :-1]
        frac = np.divide(vp, vp - v3, out=np.zeros_like(vp), where=rev3)
        return rev3, frac

    def _radius(self, thrust: FloatArray, moment: FloatArray) -> FloatArray:
        """``moment / thrust`` clipped to [0, L]; L/2 where the thrust is exactly 0."""
        nz = thrust != 0.0
        rad = moment / np.where(nz, thrust, 1.0)
        np.maximum(rad, 0.0, out=rad)
        np.minimum(rad, self.length, out=rad)
        return np.where(nz, rad, 0.5 * self.length)

    def _tril(self, T: int) -> FloatArray:
        """Return the cached (T, T) lower-triangular ones: ``_tril(T) @ x`` sums over axis -2."""
        m = self._tril_cache.get(T)
        if m is None:
            m = np.tril(np.ones((T, T)))
            if len(self._tril_cache) < 64:
                self._tril_cache[T] = m
        return m

    # ------------------------------------------------------------------ API
    def forces(
        self,
        t: npt.ArrayLike,
        phi: npt.ArrayLike,
        phi_dot: npt.ArrayLike,
        phi_ddot: npt.ArrayLike,
        speed: float,
        frequency_hz: float,
        state: WagnerState | None = None,
        *,
        phi_dddot: npt.ArrayLike | None = None,
        span: SpanKinematics | None = None,
        return_elements: bool = False,
        added_mass_rate: Literal["analytic", "difference"] = "analytic",
    ) -> BladeForces:
        """Instantaneous forces of the fin over a block of time samples.

        Parameters
        ----------
        t : array_like, shape (n,)
            Sample times [s], increasing (equally spaced in normal use; the integration uses the
            actual differences).
        phi, phi_dot, phi_ddot : array_like, shape (n,)
            Flap angle [rad] (+ = tip up), rate [rad/s], acceleration [rad/s^2]: the pitch
            reference and, without ``span``, the rigid plate's rotation.
        speed : float
            Forward speed of the vehicle U = free stream [m/s].
        frequency_hz : float
            Drive / reference frequency [Hz] for the pitch law and the flow-reversal test (>= 0).
        state : WagnerState, optional
            ``state`` of the previous block; None starts from rest (impulsive start, s = 0).
        phi_dddot : array_like, shape (n,), optional
            Third derivative of the flap angle [rad/s^3] for the pitch acceleration; default
            ``-(2 pi f)^2 phi_dot`` (exact for a sinusoid at f).
        span : SpanKinematics, optional
            The beam's deflected shape at the element midpoints (modal kinematics); None = rigid.
        return_elements : bool
            Also return per-element arrays (slower; for analysis and tests).
        added_mass_rate : {"analytic", "difference"}
            v2 added mass ``-dP/dt`` from the analytic derivatives of the kinematics (default), or
            as the backward difference of the sampled impulse ``P`` between samples (exactly zero
            mean over a periodic stretch even where the given derivatives are not exactly those
            of the samples; the time-domain simulator uses it). ``state=None`` then assumes the
            impulse was constant before the first sample.

        Returns
        -------
        BladeForces
            Arrays of shape (n,); ``state`` for the next block. Chained blocks give the same result
            as one long call.

        Raises
        ------
        ipmc_fin_ros.errors.ConfigError
            Mismatched array lengths, empty block, bad state, non-finite speed or frequency.
        """
        tt = _flat(t)
        p = _flat(phi)
        pd = _flat(phi_dot)
        pdd = _flat(phi_ddot)
        m = tt.shape[0]
        if m == 0 or p.shape[0] != m or pd.shape[0] != m or pdd.shape[0] != m:
            raise ConfigError("forces", "t, phi, phi_dot, phi_ddot must be non-empty, same length")
        U = float(speed)
        f = float(frequency_hz)
        if not (math.isfinite(U) and math.isfinite(f) and f >= 0.0):
            raise ConfigError("forces", f"speed must be finite, frequency_hz >= 0 (got {U}, {f})")
        if phi_dddot is None:
            pddd = -((2.0 * math.pi * f) ** 2) * pd
        else:
            pddd = _flat(phi_dddot)
            if pddd.shape[0] != m:
                raise ConfigError("forces", "phi_dddot must have the length of t")
        n = self.n_elements
        if span is not None:
            for name, arr in zip(SpanKinematics._fields, span):
                if np.shape(arr) != (m, n):
                    raise ConfigError("span", f"{name} must have shape ({m}, {n})")
            span = SpanKinematics(*(np.asarray(x, dtype=float) for x in span))
        v_prev: FloatArray | None
        vs_prev: FloatArray | None
        if state is None:
            t_prev = tt[:1]
            pd_prev = pd[:1]
            s_prev = np.zeros((1, n))
            v_prev = None
            vs_prev = None
        else:
            if state.semichords.shape != (n,) or state.speed.shape != (n,):
                raise ConfigError("state", f"WagnerState is for another element count (need {n})")
            t_prev = np.array([state.time])
            pd_prev = np.array([state.phi_dot])
            s_prev = state.semichords[None, :]
            v_prev = state.speed[None, :]
            vs_prev = None if state.stroke_velocity is None else state.stroke_velocity[None, :]
        if added_mass_rate not in ("analytic", "difference"):
            raise ConfigError(
                "added_mass_rate", f"must be 'analytic' or 'difference', got {added_mass_rate!r}"
            )
        am_prev: tuple[FloatArray, FloatArray] | None = None
        if state is not None and state.impulse is not None and state.pitch_rate is not None:
            if np.shape(state.impulse) != (2, n):
                raise ConfigError("state", f"impulse must have shape (2, {n})")
            am_prev = (np.asarray(state.impulse)[None], np.array([state.pitch_rate]))
        if state is not None and tt[0] < state.time:
            raise ConfigError("t", f"block starts at {tt[0]} s, before the state's {state.time} s")
        out, elem = self._core(
            1,
            m,
            tt,
            p,
            pd,
            pdd,
            pddd,
            U,
            f,
            t_prev,
            pd_prev,
            vs_prev,
            s_prev,
            v_prev,
            span,
            return_elements,
            am_prev,
            added_mass_rate == "difference",
        )
        s_last = out["s_last"][0].copy() if "s_last" in out else np.zeros(n)
        new_state = WagnerState(
            float(tt[-1]),
            float(pd[-1]),
            s_last,
            out["v_last"][0].copy(),
            out["vs_last"][0].copy(),
            out["am_last"][0].copy() if "am_last" in out else None,
            float(out["thd_last"][0]) if "thd_last" in out else None,
        )
        return BladeForces(
            out["thrust"],
            out["lift"],
            out["power"],
            out["thrust_radius"],
            new_state,
            out["lateral"],
            out["moment"],
            out["theta"],
            self.coefficient_set,
            elem,
            out.get("pitch_power"),
        )

    def cycle_mean(
        self,
        phi0: npt.ArrayLike,
        frequency_hz: npt.ArrayLike,
        speed: npt.ArrayLike,
        n_samples: int = 200,
        *,
        shape: SpanShape | None = None,
    ) -> CycleMean:
        """Cycle means of one fin in the periodic state of a harmonic motion.

        Rigid plate (``shape=None``): flap ``phi = phi0 cos(2 pi f t)``. Modal (``shape`` given):
        tip deflection ``W0 cos(2 pi f t)`` with ``W0 = L tan(phi0)``, the elements on the complex
        shape, the pitch driven by ``phi = atan(w_tip / L)`` (the model's pitch law). Two cycles are
        computed at ``n_samples`` midpoint samples per cycle (``t_k = (k + 1/2) / (n f)``); the
        first settles the Wagner state (v2 starts it as if the motion had begun long ago, so that
        elements whose flow never reverses have Phi = 1; v1 starts from rest), the second is
        averaged (the rectangle rule on a periodic signal).

        Parameters
        ----------
        phi0 : array_like
            Flap amplitude [rad] (>= 0).
        frequency_hz : array_like
            Flap frequency [Hz] (> 0).
        speed : array_like
            Forward speed U [m/s].
        n_samples : int
            Samples per cycle (even, >= 8).
        shape : SpanShape, optional
            Deflected shape (arrays ``(..., N)`` broadcastable with the inputs); None = rigid.

        Returns
        -------
        CycleMean
            Arrays of the broadcast shape of the three inputs.

        Raises
        ------
        ipmc_fin_ros.errors.ConfigError
            Negative / non-finite amplitude, non-positive frequency, odd or too small n_samples,
            a shape of another element count.
        """
        if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 8:
            raise ConfigError("n_samples", f"must be an integer >= 8, got {n_samples!r}")
        ns = int(n_samples)
        if ns % 2:
            raise ConfigError("n_samples", f"must be even (symmetric strokes), got {ns}")
        N = self.n_elements
        arrays = [
            np.asarray(phi0, dtype=float),
            np.asarray(frequency_hz, dtype=float),
            np.asarray(speed, dtype=float),
        ]
        if shape is not None:
            dfl = np.asarray(shape.deflection, dtype=complex)
            slp = np.asarray(shape.slope, dtype=complex)
            if dfl.shape[-1:] != (N,) or slp.shape[-1:] != (N,):
                raise ConfigError("shape", f"span shape must have {N} elements on its last axis")
            bshape = np.broadcast_shapes(*(x.shape for x in arrays), dfl.shape[:-1], slp.shape[:-1])
        else:
            bshape = np.broadcast_shapes(*(x.shape for x in arrays))
        a0, f0, u0 = (np.broadcast_to(x, bshape) for x in arrays)
        A = a0.ravel().copy()
        F = f0.ravel().copy()
        Uv = u0.ravel().copy()
        if not np.all(np.isfinite(A) & (A >= 0.0) & (A < math.pi / 2)):
            raise ConfigError("phi0", "flap amplitude must be finite and in [0, pi/2) rad")
        if not np.all(np.isfinite(F) & (F > 0.0)):
            raise ConfigError("frequency_hz", "must be finite and > 0 Hz")
        if not np.all(np.isfinite(Uv)):
            raise ConfigError("speed", "must be finite [m/s]")
        if shape is not None:
            D = np.broadcast_to(dfl, bshape + (N,)).reshape(-1, N)
            Sl = np.broadcast_to(slp, bshape + (N,)).reshape(-1, N)

        nb = A.size
        res = {k: np.empty(nb) for k in ("T", "L", "P", "Y", "M", "Tmax", "Tmin", "PP")}
        tau = (np.arange(2 * ns, dtype=float) + 0.5) / ns  # in cycles
        ph = 2.0 * math.pi * tau
        cos_p = np.cos(ph)
        sin_p = np.sin(ph)
        e = np.exp(1j * ph)
        chunk = max(1, _MAX_BATCH_CELLS // (2 * ns * N * (3 if shape is not None else 1)))
        s_init = _S_PERIODIC if self.blade_model != "v1" else 0.0
        for i0 in range(0, nb, chunk):
            sl = slice(i0, min(nb, i0 + chunk))
            a = A[sl, None]
            f = F[sl, None]
            w = 2.0 * math.pi * f
            t = tau[None, :] / f
            span: SpanKinematics | None = None
            if shape is None:
                phi = a * cos_p
                phi_dot = -a * w * sin_p
                phi_ddot = -a * w * w * cos_p
                phi_dddot = a * w * w * w * sin_p
            else:
                u = np.tan(a)  # W0 / L
                phi, phi_dot, phi_ddot, phi_dddot = flap_angle_from_tip(
                    u * cos_p, -u * w * sin_p, -u * w * w * cos_p, u * w * w * w * sin_p
                )
                W0 = (u * self.length)[..., None]  # (b, 1, 1)
                ze = (D[sl] * W0[:, 0])[:, None, :] * e[None, :, None]  # (b, 2ns, N) complex
                zs = (Sl[sl] * W0[:, 0])[:, None, :] * e[None, :, None]
                wv = w[..., None]
                span = SpanKinematics(
                    np.ascontiguousarray((-(ze.imag) * wv).reshape(-1, N)),
                    np.ascontiguousarray((-(ze.real) * wv * wv).reshape(-1, N)),
                    np.ascontiguousarray(zs.real.reshape(-1, N)),
                    np.ascontiguousarray((-(zs.imag) * wv).reshape(-1, N)),
                )
            bsz = phi.shape[0]
            out, _ = self._core(
                bsz,
                2 * ns,
                t.ravel(),
                np.ascontiguousarray(phi.ravel()),
                np.ascontiguousarray(phi_dot.ravel()),
                np.ascontiguousarray(phi_ddot.ravel()),
                np.ascontiguousarray(phi_dddot.ravel()),
                np.repeat(Uv[sl], 2 * ns),
                np.repeat(F[sl], 2 * ns),
                t[:, 0],
                phi_dot[:, 0],
                None,
                np.full((bsz, N), s_init),
                None,
                span,
                False,
            )
            second = slice(ns, 2 * ns)
            thr = out["thrust"].reshape(bsz, -1)[:, second]
            res["T"][sl] = thr.mean(axis=1)
            res["Tmax"][sl] = thr.max(axis=1)
            res["Tmin"][sl] = thr.min(axis=1)
            res["L"][sl] = out["lift"].reshape(bsz, -1)[:, second].mean(axis=1)
            res["P"][sl] = out["power"].reshape(bsz, -1)[:, second].mean(axis=1)
            res["Y"][sl] = out["lateral"].reshape(bsz, -1)[:, second].mean(axis=1)
            res["M"][sl] = out["moment"].reshape(bsz, -1)[:, second].mean(axis=1)
            pp = out.get("pitch_power")
            res["PP"][sl] = 0.0 if pp is None else pp.reshape(bsz, -1)[:, second].mean(axis=1)
        radius = self._radius(res["T"], res["M"])
        power = res["P"]
        eff = froude_efficiency(res["T"], Uv, power)

        def shp(x: FloatArray) -> FloatArray:
            return np.asarray(x.reshape(bshape))

        return CycleMean(
            thrust=shp(res["T"]),
            lift=shp(res["L"]),
            power=shp(power),
            lateral=shp(res["Y"]),
            thrust_moment=shp(res["M"]),
            thrust_radius=shp(radius),
            efficiency=shp(eff),
            thrust_max=shp(res["Tmax"]),
            thrust_min=shp(res["Tmin"]),
            phi0=shp(A),
            frequency_hz=shp(F),
            speed=shp(Uv),
            coefficient_set=self.coefficient_set,
            n_samples=ns,
            pitch_power=shp(res["PP"]),
            kinematics="rigid" if shape is None else shape.name,
        )

    def __repr__(self) -> str:
        """Return a constructor-like representation."""
        return (
            f"BladeElementModel(length={self.length!r}, chord={self.chord!r}, "
            f"n_elements={self.n_elements}, pitch_amplitude={self.pitch_amplitude!r}, "
            f"coefficients={self.coefficient_set!r}, water_density={self.water_density!r}, "
            f"pitch_phase={self.pitch_phase!r}, pitch_law={self.pitch_law!r}, "
            f"reference_flap={self.reference_flap!r}, blade_model={self.blade_model!r})"
        )
