"""The fins, drives and body as the guidance sees them, derived from the physics and vehicle models.

Three pieces, all computed once when the guidance starts:

* :class:`DriveModel` — one fin with its drive, as the drive presents it: the drive tracks the
  resonance and sets the voltage for the commanded flapping amplitude, so the guidance commands an
  *amplitude*. Its limits and lags come from :class:`~ipmc_fin_ros.physics.FinModel`: the largest
  amplitude the voltage limit allows at resonance, the flapping envelope's time constant
  ``1 / (xi w_r)`` of the first wet mode, the drive's lock-in window (two periods) and its
  voltage slew rate.
* :class:`ThrustMap` — the cycle-mean thrust and thrust moment of one fin flapping at resonance,
  tabulated over amplitude and forward speed by the blade-element model
  (:meth:`~ipmc_fin_ros.physics.blade.BladeElementModel.cycle_mean`) as it is: the design's pitch
  is passive twist proportional to the flap (``pitch_law: proportional``, ``docs/blade.md`` §2:
  the design's 10 deg at its 6 V resonant flap, nothing without flap), so at rest the thrust
  grows with the amplitude (about as its 2.4-2.8th power) and a fin at the floor amplitude barely
  thrusts; at speed a slowly flapping fin drags (negative thrust) and the thrust need not be
  monotone in the amplitude everywhere (where the flow over the fin stops reversing), so the
  inverse returns the amplitude nearest a given one (:meth:`SpeedColumn.amplitude_for`).
* :class:`GuidanceModel` — the two fins on the body: the surge force and yaw moment they can
  produce (forward and backward thrust within what the amplitudes give at the speed; the yaw moment
  of a fin about the body origin is its thrust times the lever ``|y_root| + r_T``, with ``r_T`` the
  spanwise centre of thrust), the body's surge, sway and yaw masses and drag
  (:class:`~ipmc_fin_ros.vehicle.VehicleParams`) and their coupling — the Munk moment
  ``(a_u - a_v) u v`` that turns a bare body broadside (directionally unstable) and the sway a turn
  makes — and what follows: the top speed, the slowest straight speed the fins allow, the largest
  steady yaw rate at each speed and the turning radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.physics import FinModel
from ipmc_fin_ros.physics.design import FinDesign
from ipmc_fin_ros.vehicle import VehicleParams, drag_force, surge_drag, terminal_speed

Array = NDArray[np.float64]

#: Reference cycles per lock-in window of the drive (``ResonanceConfig.lockin_cycles``).
LOCKIN_CYCLES = 2
#: The drive's default voltage slew rate [V/s] (``controller.slew_rate``).
SLEW_RATE = 5.0
#: Safe rate of decrease of the commanded amplitude, as a multiple of ``1 / tau_envelope``
#: [-]: faster drops let the fin's ring-down dominate the drive's phase measurement and the drive
#: re-identifies its resonance (measured on the in-process drive and fin, docs/guidance.md).
DECAY_FRACTION = 0.25
#: Smallest tabulated non-zero amplitude, as a fraction of the largest [-]: below it the map holds
#: the value there (zero is the still fin). With the pitch proportional to the flap the thrust there
#: is ~1e-7 of the largest, so the hold changes nothing the guidance commands (its floor is 5 %).
MIN_AMPLITUDE_FRACTION = 1e-3
#: Largest relative error of the linear interpolation of the yaw-rate table at an interval's
#: midpoint or quarter points before the interval is halved [-]
#: (:meth:`GuidanceModel.max_yaw_rate`).
RATE_TABLE_TOLERANCE = 0.02
#: Narrowest interval of the yaw-rate table, relative to its speed [-]: the width to which a jump
#: of the largest yaw rate is located.
RATE_TABLE_RESOLUTION = 1e-3


@dataclass(frozen=True)
class DriveModel:
    """One fin with its resonance-tracking drive, as seen by the guidance.

    Attributes
    ----------
    design : str
        Fin design name.
    resonance_hz : float
        Resonance the drive locks to [Hz].
    damping_ratio : float
        First wet mode's damping ratio [-].
    envelope_time_constant : float
        ``1 / (xi 2 pi f_r)``: the flapping amplitude follows a change of the voltage amplitude at
        resonance as a first-order lag with this time constant [s].
    gain : float
        Flapping amplitude per volt at resonance [rad/V] (small-angle slope).
    voltage_limit : float
        The drive's voltage limit [V].
    amplitude_max : float
        Largest flapping amplitude the voltage limit allows at resonance [rad].
    window : float
        The drive's lock-in window (it updates the voltage once per window) [s].
    slew_rate : float
        The drive's voltage slew rate [V/s].
    decay_rate : float
        Largest safe relative rate of decrease of the amplitude command [1/s].
    """

    design: str
    resonance_hz: float
    damping_ratio: float
    envelope_time_constant: float
    gain: float
    voltage_limit: float
    amplitude_max: float
    window: float
    slew_rate: float
    decay_rate: float

    @property
    def lag(self) -> float:
        """Effective first-order lag of the amplitude response [s]: envelope + half a window."""
        return self.envelope_time_constant + 0.5 * self.window


def drive_model(design: FinDesign, voltage_limit: float, slew_rate: float = SLEW_RATE,
                lockin_cycles: int = LOCKIN_CYCLES) -> DriveModel:
    """Derive the fin-plus-drive model of ``design`` from the physics core.

    Parameters
    ----------
    design : FinDesign
        The fin.
    voltage_limit : float
        The drive's voltage limit [V] (``limits.voltage_limit``).
    slew_rate : float
        The drive's slew rate [V/s].
    lockin_cycles : int
        Reference cycles per lock-in window.

    Returns
    -------
    DriveModel
        Limits and lags.

    Raises
    ------
    ConfigError
        A non-positive voltage limit or slew rate.
    """
    if not (math.isfinite(voltage_limit) and voltage_limit > 0):
        raise ConfigError("voltage_limit", f"must be > 0 V, got {voltage_limit!r}")
    if not (math.isfinite(slew_rate) and slew_rate > 0):
        raise ConfigError("slew_rate", f"must be > 0 V/s, got {slew_rate!r}")
    fm = FinModel(design)
    f_r, _, a_max = fm.peak_response(voltage_limit)
    _, _, a_1v = fm.peak_response(1.0)
    xi = float(fm.damping_ratios()[0])
    tau = 1.0 / (xi * 2.0 * math.pi * f_r)
    return DriveModel(design=design.name, resonance_hz=float(f_r), damping_ratio=xi,
                      envelope_time_constant=tau, gain=float(a_1v), voltage_limit=voltage_limit,
                      amplitude_max=float(a_max), window=lockin_cycles / f_r,
                      slew_rate=slew_rate, decay_rate=DECAY_FRACTION / tau)


class SpeedColumn:
    """Thrust, moment and ripple against amplitude at one speed (plain-float interpolation).

    The amplitudes are ``0`` (the still fin) and then evenly spaced from the smallest tabulated
    non-zero amplitude ``a_1``; below ``a_1`` every non-zero amplitude has the value at ``a_1``
    (a tiny flap), between nodes the values are linear in the amplitude.

    Parameters
    ----------
    amplitudes : ndarray
        ``0, a_1, ..., a_max`` [rad] (evenly spaced from ``a_1``).
    thrust, moment, ripple : ndarray
        Columns of :class:`ThrustMap` at the speed [N], [N m], [N].
    """

    def __init__(self, amplitudes: Array, thrust: Array, moment: Array, ripple: Array) -> None:
        self._a = [float(v) for v in amplitudes]
        self._a1 = self._a[1]
        self._da = self._a[2] - self._a[1]
        self._cols = ([float(v) for v in thrust], [float(v) for v in moment],
                      [float(v) for v in ripple])

    def _where(self, amplitude: float) -> tuple[int, float]:
        a = min(max(amplitude, self._a1), self._a[-1])
        i = min(max(int((a - self._a1) / self._da) + 1, 1), len(self._a) - 2)
        return i, (a - self._a[i]) / self._da

    def values(self, amplitude: float) -> tuple[float, float, float]:
        """``(thrust [N], moment [N m], ripple [N])`` at ``amplitude`` [rad] (clamped)."""
        t, m, r = self._cols
        if amplitude <= 0.0:
            return t[0], m[0], r[0]
        i, w = self._where(amplitude)
        return (t[i] + w * (t[i + 1] - t[i]), m[i] + w * (m[i + 1] - m[i]),
                r[i] + w * (r[i + 1] - r[i]))

    def thrust(self, amplitude: float) -> float:
        """Thrust [N] at ``amplitude`` [rad] (clamped)."""
        t = self._cols[0]
        if amplitude <= 0.0:
            return t[0]
        i, w = self._where(amplitude)
        return t[i] + w * (t[i + 1] - t[i])

    def _nodes(self, a_lo: float, a_hi: float) -> list[tuple[float, float]]:
        """``(a, T)`` at ``a_lo``, at every node strictly between, and at ``a_hi``."""
        a_lo = min(max(a_lo, self._a1), self._a[-1])
        a_hi = min(max(a_hi, a_lo), self._a[-1])
        pts = [(a_lo, self.thrust(a_lo))]
        t = self._cols[0]
        for i in range(1, len(self._a)):
            if a_lo < self._a[i] < a_hi:
                pts.append((self._a[i], t[i]))
        if a_hi > a_lo:
            pts.append((a_hi, self.thrust(a_hi)))
        return pts

    def bounds(self, a_lo: float, a_hi: float) -> tuple[float, float]:
        """Least and largest thrust [N] over the amplitudes ``[a_lo, a_hi]`` [rad].

        Examples
        --------
        >>> c = SpeedColumn(np.array([0.0, 0.1, 0.2, 0.3]), np.array([0.0, 1.0, 3.0, 2.0]),
        ...                 np.zeros(4), np.zeros(4))
        >>> c.bounds(0.1, 0.3), c.bounds(0.25, 0.3)
        ((1.0, 3.0), (2.0, 2.5))
        """
        ts = [t for _, t in self._nodes(a_lo, a_hi)]
        return min(ts), max(ts)

    def amplitude_for(self, thrust: float, a_lo: float, a_hi: float, near: float) -> float:
        """The amplitude in ``[a_lo, a_hi]`` giving ``thrust`` [N] that is nearest ``near`` [rad].

        The map need not be monotone, so ``thrust`` may be given at several amplitudes: the one
        closest to ``near`` (the amplitude the fin has now) is chosen, so the command moves as
        little as it can. A thrust beyond what the window gives is clipped to the window's least
        or largest (again the nearest amplitude giving it).

        Examples
        --------
        >>> c = SpeedColumn(np.array([0.0, 0.1, 0.2, 0.3]), np.array([0.0, 1.0, 3.0, 2.0]),
        ...                 np.zeros(4), np.zeros(4))
        >>> [round(c.amplitude_for(2.5, 0.1, 0.3, near), 6) for near in (0.1, 0.3)]
        [0.175, 0.25]
        >>> round(c.amplitude_for(9.0, 0.1, 0.3, 0.1), 6)
        0.2
        """
        pts = self._nodes(a_lo, a_hi)
        if len(pts) == 1:
            return pts[0][0]
        ts = [t for _, t in pts]
        lo, hi = min(ts), max(ts)
        x = min(max(thrust, lo), hi)
        best, dist = pts[0][0], math.inf
        for (a0, t0), (a1, t1) in zip(pts[:-1], pts[1:]):
            if min(t0, t1) <= x <= max(t0, t1):
                a = a0 if t1 == t0 else a0 + (x - t0) / (t1 - t0) * (a1 - a0)
                d = abs(a - near)
                if d < dist:
                    best, dist = a, d
        return best


@dataclass(frozen=True)
class ThrustMap:
    """Cycle-mean thrust and thrust moment of one fin at resonance over amplitude and speed.

    Attributes
    ----------
    amplitudes : ndarray
        Flapping amplitudes [rad], ``(na,)``: 0 (the still fin), then evenly spaced from a small
        non-zero amplitude to a little beyond the drive's largest (the interpolation in speed
        reaches there).
    speeds : ndarray
        Forward speeds [m/s], ``(nu,)``, from 0.
    thrust : ndarray
        Mean thrust [N], ``(na, nu)``, the blade model's (not monotone in the amplitude at
        every speed).
    moment : ndarray
        Mean ``sum r dT`` about the fin root [N m], ``(na, nu)``.
    ripple : ndarray
        Half the peak-to-peak of the instantaneous thrust over a cycle [N], ``(na, nu)`` (it
        oscillates at twice the flapping frequency).
    frequency_hz : float
        Flapping frequency (the resonance) [Hz].
    coefficient_set : str
        Force-coefficient set of the blade model.
    """

    amplitudes: Array
    speeds: Array
    thrust: Array
    moment: Array
    ripple: Array
    frequency_hz: float
    coefficient_set: str

    def at_speed(self, speed: float) -> SpeedColumn:
        """The table at one speed [m/s], for fast scalar look-ups.

        Between two tabulated speeds ``u_j < u < u_j+1`` the value at amplitude ``a`` is
        interpolated linearly in speed between the columns' values at the same *advance ratio*
        ``u / (a omega L)``, i.e. at the amplitudes ``a u_j / u`` and ``a u_j+1 / u``: where the
        flow over the fin stops reversing (the thrust's steep steps) moves with ``u / a``, and
        interpolating along it keeps the steps in place (on the Gomphosus fin it halves the
        interpolation error against the blade model). Amplitudes beyond the table are clamped.
        """
        u = self.speeds
        s = min(max(float(speed), 0.0), float(u[-1]))
        j = min(int(np.searchsorted(u, s, side="right")) - 1, u.size - 2)
        w = (s - u[j]) / (u[j + 1] - u[j])
        a = self.amplitudes
        if j == 0 or s <= 0.0:
            cols = [(1.0 - w) * tab[:, j] + w * tab[:, j + 1]
                    for tab in (self.thrust, self.moment, self.ripple)]
        else:
            a0, a1 = a[1:] * (u[j] / s), a[1:] * (u[j + 1] / s)
            cols = []
            for tab in (self.thrust, self.moment, self.ripple):
                c = np.empty(a.size)
                c[0] = (1.0 - w) * tab[0, j] + w * tab[0, j + 1]
                c[1:] = ((1.0 - w) * np.interp(a0, a[1:], tab[1:, j])
                         + w * np.interp(a1, a[1:], tab[1:, j + 1]))
                cols.append(c)
        return SpeedColumn(a, cols[0], cols[1], cols[2])

    def thrust_at(self, amplitude: float, speed: float) -> float:
        """Mean thrust [N] at ``amplitude`` [rad] and forward ``speed`` [m/s] (clamped)."""
        return self.at_speed(speed).thrust(amplitude)

    def moment_at(self, amplitude: float, speed: float) -> float:
        """Mean thrust moment ``sum r dT`` about the root [N m] (as :meth:`thrust_at`)."""
        return self.at_speed(speed).values(amplitude)[1]

    def ripple_at(self, amplitude: float, speed: float) -> float:
        """Half peak-to-peak of the instantaneous thrust [N] (as :meth:`thrust_at`)."""
        return self.at_speed(speed).values(amplitude)[2]

    @property
    def centre_of_thrust(self) -> float:
        """Spanwise centre of thrust ``M / T`` at the largest tabulated amplitude, at rest [m]."""
        return float(self.moment[-1, 0] / self.thrust[-1, 0])


def thrust_map(design: FinDesign, amplitude_max: float, frequency_hz: float,
               speed_max: float | None = None, n_amplitudes: int = 41, n_speeds: int = 41,
               n_samples: int = 48) -> ThrustMap:
    """Tabulate the blade-element model's cycle means for one fin at ``frequency_hz``.

    Parameters
    ----------
    design : FinDesign
        The fin (its blade model, kinematics and force coefficients).
    amplitude_max : float
        Largest amplitude of the table [rad] (the drive's limit).
    frequency_hz : float
        Flapping frequency [Hz] (the resonance).
    speed_max : float, optional
        Largest speed of the table [m/s]; default 0.5 m/s. The speeds are spaced
        logarithmically from 0.1 mm/s (and 0): the thrust changes most at the mm/s to cm/s the
        vehicle reaches, and need not fall monotonically with speed (the blade model's thrust dips
        where the flow over the fin stops reversing), so the table covers the whole range.
    n_amplitudes, n_speeds : int
        Table size (amplitudes: 0 and ``n_amplitudes - 1`` from ``1e-3 a_max`` to ``a_max``
        times the ratio of two tabulated speeds).
    n_samples : int
        Samples per cycle of the blade model.

    Returns
    -------
    ThrustMap
        The table.
    """
    if not (math.isfinite(amplitude_max) and amplitude_max > 0):
        raise ConfigError("amplitude_max", f"must be > 0 rad, got {amplitude_max!r}")
    model = FinModel(design)
    bem = model.blade_model()
    shape = model.span_shape(frequency_hz)       # the design's kinematics, as the plant has them
    if speed_max is None:
        speed_max = 0.5
    u = np.concatenate([[0.0], np.geomspace(min(1e-4, speed_max), speed_max, n_speeds - 1)])
    # the speed interpolation looks the amplitudes up at a u_j+1 / u (ThrustMap.at_speed): the
    # table reaches that far beyond the largest amplitude
    top = amplitude_max * float(u[2] / u[1])
    a = np.concatenate([[0.0], np.linspace(MIN_AMPLITUDE_FRACTION * amplitude_max, top,
                                           n_amplitudes - 1)])
    cm = bem.cycle_mean(a[:, None], frequency_hz, u[None, :], n_samples=n_samples, shape=shape)
    ripple = 0.5 * (np.asarray(cm.thrust_max) - np.asarray(cm.thrust_min))
    return ThrustMap(amplitudes=a, speeds=u, thrust=np.asarray(cm.thrust, dtype=float),
                     moment=np.asarray(cm.thrust_moment, dtype=float), ripple=ripple,
                     frequency_hz=float(frequency_hz), coefficient_set=str(cm.coefficient_set))


@dataclass(frozen=True)
class GuidanceModel:
    """The two fins on the body: what forces and rates the guidance can ask for.

    Attributes
    ----------
    drive : DriveModel
        Both fins' drive (the same design on both sides).
    thrust_map : ThrustMap
        One fin's thrust at resonance.
    vehicle : VehicleParams
        The body.
    amplitude_cap : float
        Largest amplitude the guidance commands [rad] (``amplitude_margin`` x the drive's limit).
    amplitude_floor : float
        Smallest amplitude it commands while enabled [rad] (keeps the drives' phase lock).
    levers : dict
        ``'left'`` / ``'right'`` -> yaw lever ``|y_root| + r_T`` [m]: yaw moment per newton of
        thrust (counter-clockwise for the right fin, clockwise for the left).
    """

    drive: DriveModel
    thrust_map: ThrustMap
    vehicle: VehicleParams
    amplitude_cap: float
    amplitude_floor: float
    levers: dict[str, float]
    _rates: dict[str, Array] = field(default_factory=dict, compare=False, repr=False)

    # -------------------------------------------------------------- body
    @property
    def surge_mass(self) -> float:
        """``m + a_u`` [kg]."""
        return self.vehicle.mass + self.vehicle.added_mass[0]

    @property
    def sway_mass(self) -> float:
        """``m + a_v`` [kg]."""
        return self.vehicle.mass + self.vehicle.added_mass[1]

    @property
    def yaw_inertia(self) -> float:
        """``I_z + a_r`` [kg m^2]."""
        return self.vehicle.izz + self.vehicle.added_mass[2]

    @property
    def munk_coefficient(self) -> float:
        """``a_u - a_v`` [kg]: the Munk moment is ``(a_u - a_v) u v`` (FLU; < 0 for a long body).

        With ``v`` the sway a turn makes (outwards), it turns the body further into the turn: the
        bare body is directionally unstable.
        """
        return self.vehicle.added_mass[0] - self.vehicle.added_mass[1]

    def surge_drag(self, u: float) -> float:
        """Steady surge drag at surge speed ``u`` through the water [m/s] [N]."""
        return surge_drag(self.vehicle, u)

    def sway_drag(self, v: float) -> float:
        """Sway drag at sway speed ``v`` through the water [m/s] [N]."""
        return drag_force(self.vehicle, 0.0, float(v), 0.0)[1]

    def yaw_damping(self, r: float) -> float:
        """Yaw damping moment ``N_d(r)`` at yaw rate ``r`` [rad/s] [N m] (odd in ``r``)."""
        return drag_force(self.vehicle, 0.0, 0.0, float(r))[2]

    def surge_slope(self, u: float) -> float:
        """``d X_d / du`` at ``u`` [N s/m] (one-sided at 0: the Stokes slope)."""
        h = max(1e-7, 1e-3 * abs(u))
        if abs(u) <= h:
            return (self.surge_drag(h) - self.surge_drag(0.0)) / h
        return (self.surge_drag(u + h) - self.surge_drag(u - h)) / (2 * h)

    def yaw_slope(self, r: float) -> float:
        """``d N_d / dr`` at ``r`` [N m s/rad] (0 at rest for the flow model: no linear term)."""
        h = max(1e-8, 1e-3 * abs(r))
        if abs(r) <= h:
            return (self.yaw_damping(h) - self.yaw_damping(0.0)) / h
        return (self.yaw_damping(r + h) - self.yaw_damping(r - h)) / (2 * h)

    def surge_time_constant(self, u: float) -> float:
        """Surge time constant ``(m + a_u) / (d X_d / du)`` at ``u`` [s]."""
        return self.surge_mass / max(self.surge_slope(u), 1e-15)

    def yaw_time_constant(self, r: float = 0.0) -> float:
        """Yaw-rate time constant ``(I_z + a_r) / (d N_d / dr)`` at ``r`` [s] (inf without one)."""
        s = self.yaw_slope(r)
        return self.yaw_inertia / s if s > 0 else math.inf

    def steady_sway(self, u: float, r: float) -> float:
        """Sway velocity of a steady turn, ``Y_d(v) = -(m + a_u) u r`` [m/s] (FLU, outwards)."""
        f = -self.surge_mass * u * r
        if f == 0.0:
            return 0.0
        hi = 1e-3
        while abs(self.sway_drag(math.copysign(hi, f))) < abs(f) and hi < 10.0:
            hi *= 2.0
        return math.copysign(brentq(lambda v: self.sway_drag(v) - abs(f), 0.0, hi,
                                    xtol=1e-14, rtol=1e-12), f)

    def turn_moment(self, u: float, r: float) -> float:
        """Fin yaw moment a steady turn at ``(u, r)`` needs: ``N_d(r) - (a_u - a_v) u v_ss`` [N m].

        The Munk moment of the turn's outward sway helps the turn, so a turn above some rate
        needs the fins to steer against it.
        """
        return self.yaw_damping(r) - self.munk_coefficient * u * self.steady_sway(u, r)

    # -------------------------------------------------------------- fins
    def thrust_range(self, speed: float, a_lo: float | None = None,
                     a_hi: float | None = None) -> tuple[float, float]:
        """One fin's least and largest thrust over the amplitudes ``[a_lo, a_hi]`` at ``speed`` [N].

        Default window: the floor to the cap.
        """
        lo = self.amplitude_floor if a_lo is None else a_lo
        hi = self.amplitude_cap if a_hi is None else a_hi
        return self.thrust_map.at_speed(max(speed, 0.0)).bounds(lo, hi)

    def yaw_authority(self, speed: float) -> float:
        """Largest fin yaw moment at ``speed``: one fin at its largest thrust, one at its least."""
        lo, hi = self.thrust_range(speed)
        return min(self.levers.values()) * (hi - lo)

    def max_speed(self) -> float:
        """Straight-line top speed: both fins at their largest thrust, thrust = drag [m/s]."""
        return terminal_speed(self.vehicle, lambda u: 2.0 * self.thrust_range(max(u, 0.0))[1],
                              u_max=float(self.thrust_map.speeds[-1]))

    def min_speed(self) -> float:
        """Slowest steady straight speed while the fins flap: both at their least thrust [m/s].

        0 when the least thrust at rest is not positive. With the pitch proportional to the
        flap the fish fins at the floor amplitude thrust ~1e-3 of their largest: a fraction of a
        mm/s (under the earlier fixed pitch it was 7.4 mm/s on G. varius).
        """
        return terminal_speed(self.vehicle, lambda u: 2.0 * self.thrust_range(max(u, 0.0))[0],
                              u_max=float(self.thrust_map.speeds[-1]))

    def _rate_table(self) -> tuple[Array, Array]:
        """``(u, r_max(u))`` on the thrust map's speeds, refined where linear interpolation errs.

        ``r_max(u)`` has a jump (see :meth:`max_yaw_rate`): interpolating across it between two
        tabulated speeds would overstate the rate just above the jump (by 2x on the G. varius
        fin). Every interval whose midpoint or quarter points differ from the linear interpolation
        by more than :data:`RATE_TABLE_TOLERANCE` of the rate is halved, down to
        :data:`RATE_TABLE_RESOLUTION`, so the jump is located to that width and the table
        elsewhere is within the tolerance (about 150 rates instead of 24: 0.6 s once).
        """
        if "u" not in self._rates:
            u_top = self.max_speed()
            us = self.thrust_map.speeds
            nodes = [(float(u), self._max_rate_at(float(u)))
                     for u in us[us <= 1.5 * max(u_top, 1e-4)]]
            table = [nodes[0]]
            known: dict[float, float] = {}   # a halved interval's quarter point is its half's mid
            for (u0, r0), (u1, r1) in zip(nodes[:-1], nodes[1:]):
                table.extend(self._refine(u0, r0, u1, r1, known)[1:])
            self._rates["u"] = np.array([u for u, _ in table])
            self._rates["r"] = np.array([r for _, r in table])
        return self._rates["u"], self._rates["r"]

    def _refine(self, u0: float, r0: float, u1: float, r1: float, known: dict[float, float]
                ) -> list[tuple[float, float]]:
        """``[(u0, r0), ..., (u1, r1)]`` with midpoints inserted where interpolation errs.

        ``known`` holds the rates already computed (speed -> rate), shared by the recursion.
        """
        if u1 - u0 <= RATE_TABLE_RESOLUTION * max(u1, 1e-6):
            return [(u0, r0), (u1, r1)]
        # the midpoint and the quarter points (a curve with an inflection can pass the midpoint)
        pts = [(u0 + f * (u1 - u0), f) for f in (0.25, 0.5, 0.75)]
        rs = []
        for u, _ in pts:
            if u not in known:
                known[u] = self._max_rate_at(u)
            rs.append(known[u])
        um, rm = pts[1][0], rs[1]
        if all(abs(r - (r0 + f * (r1 - r0))) <= RATE_TABLE_TOLERANCE * max(abs(r), 1e-9)
               for (_, f), r in zip(pts, rs)):
            return [(u0, r0), (um, rm), (u1, r1)]
        return (self._refine(u0, r0, um, rm, known)[:-1]
                + self._refine(um, rm, u1, r1, known))

    def _max_rate_at(self, u: float) -> float:
        auth = self.yaw_authority(u)
        if auth <= 0.0:
            return 0.0
        last = 0.0
        for r in np.geomspace(1e-5, 2.0, 120):
            if abs(self.turn_moment(u, float(r))) > auth:
                lo, hi = last, float(r)
                for _ in range(30):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if abs(self.turn_moment(u, mid)) <= auth else (lo, mid)
                return lo
            last = float(r)
        return last

    def max_yaw_rate(self, speed: float) -> float:
        """Largest steady yaw rate at surge ``speed`` through the water [rad/s].

        The largest ``r`` such that every steady turn up to it needs a fin moment
        (:meth:`turn_moment`: yaw damping less the Munk moment of the turn's sway) within the yaw
        authority at that speed (:meth:`yaw_authority`). The turn moment first dips below zero
        (the Munk moment ~ ``u^2 r`` before the quadratic damping takes over) and the dip deepens
        with speed while the authority falls: above the speed where the dip reaches the
        authority (G. varius: about 5.8 mm/s) the rate is the dip's first crossing, well below the
        damping branch's (0.04 against 0.17 rad/s there): ``r_max(u)`` jumps down. Turns between
        the two branches cannot be held (the Munk moment outruns the fins), so the lower is the
        rate a controller can sweep through. Tabulated on the thrust map's speeds, refined where
        linear interpolation errs (the jump located to 0.1 %, :meth:`_rate_table`).
        """
        us, rs = self._rate_table()
        return float(np.interp(max(speed, 0.0), us, rs))

    def min_turn_radius(self, speed: float) -> float:
        """Radius of the tightest steady turn at ``speed``, ``speed / max_yaw_rate(speed)`` [m]."""
        r = self.max_yaw_rate(speed)
        return speed / r if r > 0 else math.inf

    def directional_instability(self, speed: float) -> float:
        """Growth rate of the bare body's sway-yaw motion at ``speed``, fins still [1/s].

        The positive eigenvalue of the linearised sway-yaw equations, ``M_v v' = -M_u u r - Y_v v``,
        ``J r' = (a_u - a_v) u v - N_r r`` (0 when the body is stable).
        """
        yv = self.sway_drag(1e-7) / 1e-7
        nr = self.yaw_slope(0.0)
        a = np.array([[-yv / self.sway_mass, -self.surge_mass * speed / self.sway_mass],
                      [self.munk_coefficient * speed / self.yaw_inertia, -nr / self.yaw_inertia]])
        return max(0.0, float(np.max(np.linalg.eigvals(a).real)))

    def stable_speed(self, bandwidth: float) -> float:
        """Largest speed at which the bare body's divergence stays below ``bandwidth`` [m/s].

        The speed where :meth:`directional_instability` equals the yaw loop's ``bandwidth``
        [rad/s] (the top speed if it never does): faster, the Munk moment turns the body away
        sooner than the fins' lagging moment can answer (the linearised sway-yaw loop of
        docs/guidance.md loses its damping there).
        """
        u_top = self.max_speed()
        if self.directional_instability(u_top) <= bandwidth:
            return u_top
        return float(brentq(lambda u: self.directional_instability(u) - bandwidth, 0.0, u_top,
                            xtol=1e-9))

    def summary(self, cruise_speed: float | None = None) -> dict[str, float]:
        """The derived figures (SI), for diagnostics and documentation.

        Parameters
        ----------
        cruise_speed : float, optional
            Speed for the turn figures [m/s] (default: 0.6 x the top speed).
        """
        u_top = self.max_speed()
        uc = 0.6 * u_top if cruise_speed is None else cruise_speed
        return {
            "resonance_hz": self.drive.resonance_hz,
            "amplitude_max_rad": self.drive.amplitude_max,
            "amplitude_cap_rad": self.amplitude_cap,
            "amplitude_floor_rad": self.amplitude_floor,
            "envelope_time_constant_s": self.drive.envelope_time_constant,
            "drive_window_s": self.drive.window,
            "thrust_max_at_rest_n": self.thrust_range(0.0)[1],
            "thrust_min_at_rest_n": self.thrust_range(0.0)[0],
            "centre_of_thrust_m": self.thrust_map.centre_of_thrust,
            "lever_m": min(self.levers.values()),
            "max_speed_m_s": u_top,
            "min_speed_m_s": self.min_speed(),
            "cruise_speed_m_s": uc,
            "max_yaw_rate_at_cruise_rad_s": self.max_yaw_rate(uc),
            "min_turn_radius_at_cruise_m": self.min_turn_radius(uc),
            "yaw_authority_at_cruise_n_m": self.yaw_authority(uc),
            "directional_instability_at_cruise_1_s": self.directional_instability(uc),
            "surge_time_constant_at_cruise_s": self.surge_time_constant(uc),
            "surge_time_constant_at_rest_s": self.surge_time_constant(0.0),
        }


def guidance_model(design: FinDesign, vehicle: VehicleParams, voltage_limit: float,
                   amplitude_margin: float = 0.98, floor_fraction: float = 0.05,
                   slew_rate: float = SLEW_RATE) -> GuidanceModel:
    """Build the :class:`GuidanceModel` of two ``design`` fins on ``vehicle``.

    Parameters
    ----------
    design : FinDesign
        Both fins' design.
    vehicle : VehicleParams
        The body; must define fins ``left`` (at +y) and ``right`` (at -y).
    voltage_limit : float
        The drives' voltage limit [V].
    amplitude_margin : float
        Fraction of the drive's largest amplitude the guidance commands at most, in (0, 1].
    floor_fraction : float
        Smallest commanded amplitude while enabled, as a fraction of the largest, in [0, 0.5].
    slew_rate : float
        The drives' slew rate [V/s].

    Returns
    -------
    GuidanceModel
        The model.

    Raises
    ------
    ConfigError
        Missing or misplaced fins, margins out of range.
    """
    if not 0.0 < amplitude_margin <= 1.0:
        raise ConfigError("amplitude_margin", f"must be in (0, 1], got {amplitude_margin!r}")
    if not 0.0 <= floor_fraction <= 0.5:
        raise ConfigError("amplitude_floor", f"must be in [0, 0.5], got {floor_fraction!r}")
    for side, sign in (("left", 1.0), ("right", -1.0)):
        if side not in vehicle.fins:
            raise ConfigError(f"fins.{side}", "the guidance needs a left and a right fin")
        if sign * vehicle.fins[side][1] <= 0.0:
            where = "+y" if sign > 0 else "-y"
            raise ConfigError(f"fins.{side}", f"the {side} fin must be at {where}")
    dm = drive_model(design, voltage_limit, slew_rate)
    tm = thrust_map(design, dm.amplitude_max, dm.resonance_hz)
    r_t = tm.centre_of_thrust
    levers = {s: abs(vehicle.fins[s][1]) + r_t for s in ("left", "right")}
    return GuidanceModel(drive=dm, thrust_map=tm, vehicle=vehicle,
                         amplitude_cap=amplitude_margin * dm.amplitude_max,
                         amplitude_floor=max(floor_fraction, MIN_AMPLITUDE_FRACTION)
                         * dm.amplitude_max, levers=levers)


__all__ = ["DECAY_FRACTION", "LOCKIN_CYCLES", "MIN_AMPLITUDE_FRACTION", "RATE_TABLE_RESOLUTION",
           "RATE_TABLE_TOLERANCE", "SLEW_RATE",
           "DriveModel", "GuidanceModel", "SpeedColumn", "ThrustMap", "drive_model",
           "guidance_model", "thrust_map"]
