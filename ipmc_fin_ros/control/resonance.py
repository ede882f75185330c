"""Resonance-tracking drive controller for one IPMC fin.

The controller sees only what hardware gives: the measured instantaneous drive voltage and flapping
angle, sampled at the same instants (about 100 Hz).  It knows nothing about the plant's parameters.

States (``DriveSetpoint.mode``):

``idle``
    disabled; the voltage amplitude ramps to zero at the slew limit.
``identify``
    (1) log chirp over ``[frequency_min, frequency_max]`` at the identification voltage, then an
    ARX / instrumental-variable fit and its peak (python-control); (2) three settled stepped-sine
    points around that peak, lock-in demodulated, a local second-order fit of ``1/H`` -> peak
    frequency, peak gain and the phase of ``H = flap / voltage`` at the peak (repeated, shifted or
    narrowed, if the points do not bracket the peak or are too wide for the measured bandwidth).
``lock``
    phase-locked loop: once per lock-in window (``lockin_cycles`` reference cycles) the frequency is
    updated ``f <- f exp(k e / |dphi/dlnf|)``, ``e = wrap(arg H - phase_at_peak)``; an integrator in
    frequency, so a step in the plant's natural frequency is tracked with zero steady-state error.
    If ``|H|`` falls below ``reidentify_ratio`` of the locked gain for ``reidentify_windows``
    windows, or the frequency sits on a band edge, or ``reidentify_period`` elapses, the controller
    re-identifies.
``fixed``
    drive exactly the commanded frequency; amplitude control only.

Amplitude: the voltage amplitude is ``target / G`` where ``G`` is the (smoothed) measured ``|H|``
at the current frequency, clipped at ``voltage_limit`` (``saturated`` when clipping), and every
change of the output amplitude is slew-limited (``slew_rate`` V/s).

Objectives (``ResonanceConfig.objective``, or per command: ``set_command(..., objective=...)``):

``amplitude`` (default)
    the commanded flap amplitude at the resonance (the peak of ``|H|``), as above.
``max_thrust``
    the largest thrust the limits allow: the frequency that maximises the thrust proxy
    ``(w |H|)^2`` (quasi-steady thrust grows as the flap velocity squared) and the largest
    amplitude within ``voltage_limit`` and, when the current is measured, ``current_limit``.
    The commanded amplitude is ignored.
``thrust_per_watt``
    the commanded flap amplitude at the frequency that maximises the thrust proxy per watt,
    ``(w |H|)^2 / Re(Y)`` with ``Y = I / V`` the measured admittance (the ratio does not depend on
    the voltage in a linear plant, so only the frequency is chosen). It needs the measured
    current: when any identification point lacks it (NaN current, e.g. hardware without a sense
    resistor) the controller FALLS BACK to ``amplitude`` and reports ``objective_fallback``.

The optimum is located on the local models fitted to the stepped-sine points (``1/H`` quadratic
in ``jw``, ``Re Y`` quadratic in f); the lock then holds the phase of ``H`` measured at that
frequency, so the loop follows the optimum when the fin's resonance moves.

:class:`ElectricalPowerMeter` is the running mean electrical power for diagnostics.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple

import numpy as np

from ipmc_fin_ros.control.identify import (
    PeakEstimate,
    etfe_peak,
    fit_arx_auto,
    local_resonance_fit,
    model_peak,
    resample_uniform,
)
from ipmc_fin_ros.control.lockin import LockInWindow
from ipmc_fin_ros.errors import ConfigError

TWO_PI = 2.0 * math.pi

#: Drive objectives (see the module docstring).
OBJECTIVES = ("amplitude", "max_thrust", "thrust_per_watt")


def wrap_angle(a: float) -> float:
    """Wrap an angle to ``(-pi, pi]`` [rad]."""
    w = math.fmod(a + math.pi, TWO_PI)
    if w <= 0.0:
        w += TWO_PI
    return w - math.pi


@dataclass(frozen=True)
class ResonanceConfig:
    """Controller settings (no plant parameters).

    Attributes
    ----------
    voltage_limit : float
        Largest drive amplitude the controller will ever command [V] (> 0).
    frequency_min, frequency_max : float
        Search / tracking band [Hz], ``0 < min < max``; keep ``frequency_max`` <= sample rate / 8.
    slew_rate : float
        Maximum rate of change of the commanded voltage amplitude [V/s].
    identify_voltage : float
        Amplitude of the identification chirp [V]; ``<= 0`` means half of ``voltage_limit``.
    sweep_duration : float
        Duration of the identification chirp [s].
    arx_order : int
        Highest order of the ARX models fitted to the chirp (orders 2..arx_order are tried, the
        best by AIC is kept).
    lockin_cycles : int
        Reference cycles per lock-in window (>= 1).
    settle_time_constants : float
        Settling before a stepped-sine measurement, in time constants ``Q / (pi f)``.
    refine_iterations : int
        Maximum number of 3-point refinement rounds.
    pll_gain : float
        Fraction of the one-window (dead-beat) phase correction applied per window, in (0, 1].
    gain_smoothing : float
        Weight of a new ``|H|`` measurement in the smoothed gain used for amplitude, in (0, 1].
    lock_tolerance : float
        Phase error under which the loop counts as locked [rad].
    lock_windows : int
        Consecutive windows within ``lock_tolerance`` before ``locked`` is reported.
    reidentify_ratio : float
        Re-identify when ``|H|`` < ratio x locked gain for ``reidentify_windows`` windows while
        the phase error is under 0.5 rad (4 x as many windows when it is larger: the loop is
        still moving).
    reidentify_windows : int
        See ``reidentify_ratio``.
    reidentify_period : float
        Periodic re-identification interval while locked [s]; 0 disables it.
    offset : float
        DC offset of the drive [V] (0: IPMC electrolysis grows with DC).
    objective : str
        Default drive objective, one of :data:`OBJECTIVES` (a command may override it).
    current_limit : float
        Largest current amplitude the controller will ask for [A] (``inf``: none); used only
        when the current is measured (the driver's own limit stays below it).
    power_window : float
        Averaging window of the mean electrical power [s].
    """

    voltage_limit: float
    frequency_min: float = 0.5
    frequency_max: float = 10.0
    slew_rate: float = 5.0
    identify_voltage: float = 0.0
    sweep_duration: float = 10.0
    arx_order: int = 6
    lockin_cycles: int = 2
    settle_time_constants: float = 3.0
    refine_iterations: int = 3
    pll_gain: float = 0.4
    gain_smoothing: float = 0.5
    lock_tolerance: float = 0.06
    lock_windows: int = 2
    reidentify_ratio: float = 0.5
    reidentify_windows: int = 6
    reidentify_period: float = 0.0
    offset: float = 0.0
    objective: str = "amplitude"
    current_limit: float = math.inf
    power_window: float = 1.0

    def __post_init__(self) -> None:
        """Validate (raises :class:`ConfigError`)."""
        self.validate()

    def validate(self) -> None:
        """Check every field; raise :class:`ConfigError` naming the field and its range."""
        def pos(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(name, f"must be a finite number > 0, got {v!r}")

        for name in ("voltage_limit", "frequency_min", "frequency_max", "slew_rate",
                     "sweep_duration", "settle_time_constants", "lock_tolerance"):
            pos(name)
        if self.frequency_max <= self.frequency_min:
            raise ConfigError("frequency_max", "must be greater than frequency_min")
        for name in ("arx_order", "lockin_cycles", "refine_iterations", "lock_windows",
                     "reidentify_windows"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ConfigError(name, f"must be an integer >= 1, got {v!r}")
        if not 2 <= self.arx_order <= 10:
            raise ConfigError("arx_order", "must be in 2..10")
        for name in ("pll_gain", "gain_smoothing"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 < v <= 1.0):
                raise ConfigError(name, f"must be in (0, 1], got {v!r}")
        if not 0.0 < self.reidentify_ratio < 1.0:
            raise ConfigError("reidentify_ratio", "must be in (0, 1)")
        if not (math.isfinite(self.reidentify_period) and self.reidentify_period >= 0.0):
            raise ConfigError("reidentify_period", "must be >= 0 (0 disables)")
        if not math.isfinite(self.identify_voltage) or self.identify_voltage > self.voltage_limit:
            raise ConfigError("identify_voltage", "must be <= voltage_limit (<= 0: half the limit)")
        if not math.isfinite(self.offset) or abs(self.offset) >= self.voltage_limit:
            raise ConfigError("offset", "must satisfy |offset| < voltage_limit")
        if self.objective not in OBJECTIVES:
            raise ConfigError("objective", f"must be one of {OBJECTIVES}, got {self.objective!r}")
        if not (isinstance(self.current_limit, (int, float)) and self.current_limit > 0):
            raise ConfigError("current_limit", f"must be > 0 A (inf: none), got "
                                               f"{self.current_limit!r}")
        pos("power_window")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> ResonanceConfig:
        """Build from a mapping (YAML / ROS parameters); unknown keys raise :class:`ConfigError`."""
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ConfigError(str(key), f"unknown controller setting; known: {sorted(known)}")
        if "voltage_limit" not in data:
            raise ConfigError("voltage_limit", "is required")
        kw: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in data:
                v = data[f.name]
                if f.type in ("str", str):
                    kw[f.name] = str(v)
                else:
                    try:
                        kw[f.name] = int(v) if f.type in ("int", int) else float(v)
                    except (TypeError, ValueError):
                        raise ConfigError(f.name, f"must be a number, got {v!r}") from None
        return cls(**kw)

    def replace(self, **kw: Any) -> ResonanceConfig:
        """Return a copy with some fields changed (validated)."""
        return replace(self, **kw)


class DriveSetpoint(NamedTuple):
    """What the controller asks the amplifier to produce, plus its status.

    Immutable; a named tuple rather than a frozen dataclass because the controller makes one
    per sample (a frozen dataclass of 15 fields costs 3.7 us to build here, a named tuple
    well under 1 us).

    Attributes
    ----------
    amplitude : float
        Sine amplitude of the drive voltage [V] (0 <= amplitude <= voltage_limit).
    frequency : float
        Drive frequency [Hz].
    offset : float
        DC offset [V].
    mode : str
        ``'idle'``, ``'identify'``, ``'lock'`` or ``'fixed'``.
    locked : bool
        Phase loop settled on the resonance.
    saturated : bool
        The target flap amplitude needs more than ``voltage_limit``.
    resonance_estimate : float
        Current resonance estimate [Hz] (nan until known).
    gain : float
        Measured ``|flap / voltage|`` at the current frequency [rad/V] (nan until known).
    phase : float
        Measured ``arg(flap / voltage)`` at the current frequency [rad] (nan until known).
    objective : str
        The objective being pursued (``'amplitude'`` after a fallback).
    objective_fallback : bool
        The commanded objective could not be pursued (``thrust_per_watt`` without a measured
        current) and ``amplitude`` is used instead.
    electrical_power : float
        Mean electrical power [W]: in ``lock`` / ``fixed``, the harmonic power of the last
        lock-in window (whole reference cycles, ``m_v m_i + Re(X_v X_i*)/2``); otherwise the
        running mean ``mean(V I)`` over ``power_window`` (:class:`ElectricalPowerMeter`). NaN
        when the current is not measured.
    current_amplitude : float
        Measured current amplitude at the drive frequency [A] (nan if not measured).
    thrust_per_watt_proxy : float
        Measured ``(w |H|)^2 / Re(Y)`` at the current frequency: the flap rate squared per watt
        of mean electrical power, ``(w theta_0)^2 / P`` [rad^2 s^-2 W^-1] (voltage-independent;
        nan without current).
    current_limited : bool
        The amplitude was cut to keep the current amplitude under ``current_limit``.
    """

    amplitude: float
    frequency: float
    offset: float
    mode: str
    locked: bool
    saturated: bool
    resonance_estimate: float
    gain: float
    phase: float
    objective: str = "amplitude"
    objective_fallback: bool = False
    electrical_power: float = math.nan
    current_amplitude: float = math.nan
    thrust_per_watt_proxy: float = math.nan
    current_limited: bool = False


class ElectricalPowerMeter:
    """Running mean electrical power ``mean(V I)`` over a sliding time window [W].

    Each sample's power is weighted by the time since the previous sample (irregular sampling
    is fine). Samples with a non-finite current (not measured) are skipped and counted.

    Parameters
    ----------
    window : float
        Averaging window [s] (> 0).

    Examples
    --------
    >>> m = ElectricalPowerMeter(window=1.0)
    >>> for k in range(201):
    ...     m.update(0.01 * k, 2.0, 0.5)
    >>> round(m.mean_power, 12), round(m.energy, 12)
    (1.0, 2.0)
    >>> m.update(2.01, 2.0, float("nan")); m.unmeasured
    1
    """

    def __init__(self, window: float = 1.0) -> None:
        if not (math.isfinite(window) and window > 0):
            raise ConfigError("power_window", f"must be > 0 s, got {window!r}")
        self.window = float(window)
        self.reset()

    def reset(self) -> None:
        """Forget all samples and the accumulated energy."""
        self._buf: deque[tuple[float, float, float]] = deque()
        self._sum_e = 0.0
        self._sum_t = 0.0
        self._t_prev = math.nan
        self.energy = 0.0
        self.unmeasured = 0
        self.samples = 0

    def update(self, t: float, voltage: float, current: float) -> None:
        """Add one sample: time [s], voltage [V], current [A] (NaN: not measured)."""
        t = float(t)
        t_prev = self._t_prev
        dt = 0.0 if t_prev != t_prev else max(t - t_prev, 0.0)   # NaN: the first sample
        self._t_prev = t
        self.samples += 1
        p = float(voltage) * float(current)
        if not math.isfinite(p):
            self.unmeasured += 1
            return
        if dt <= 0.0:
            return
        e = p * dt
        buf = self._buf
        buf.append((t, e, dt))
        self._sum_e += e
        self._sum_t += dt
        self.energy += e
        t_old = t - self.window + 1e-12
        while buf and buf[0][0] <= t_old:
            _, e, d = buf.popleft()
            self._sum_e -= e
            self._sum_t -= d

    @property
    def mean_power(self) -> float:
        """Mean power over the window [W] (nan without a measured sample in it)."""
        return self._sum_e / self._sum_t if self._sum_t > 0 else math.nan


def objective_optimum(
    freq_hz: Any, h: Any, y: Any, objective: str, n_grid: int = 2001
) -> tuple[float, float, float, float, bool]:
    """Frequency in the span of the measured points that maximises an objective's proxy.

    Local models: ``1/H ~= c0 + c1 jw + c2 (jw)^2`` (as :func:`local_resonance_fit`) and
    ``Re Y ~= a0 + a1 f + a2 f^2`` (least squares; with three points, the interpolant).

    Parameters
    ----------
    freq_hz : array_like
        Measured frequencies [Hz] (at least 3 distinct).
    h : array_like
        Complex gains ``flap / voltage`` [rad/V].
    y : array_like
        Complex admittances ``current / voltage`` [S] (used by ``thrust_per_watt``).
    objective : str
        ``'max_thrust'`` (``(w |H|)^2``) or ``'thrust_per_watt'`` (``(w |H|)^2 / Re Y``).
    n_grid : int
        Grid points over the measured span.

    Returns
    -------
    frequency : float
        Optimum [Hz].
    phase : float
        ``arg H`` there [rad].
    phase_slope : float
        ``d arg H / d ln f`` there [rad].
    gain : float
        ``|H|`` there [rad/V].
    interior : bool
        The optimum lies strictly inside the measured span.
    """
    f = np.asarray(freq_hz, dtype=float)
    hh = np.asarray(h, dtype=complex)
    w0 = 2.0 * np.pi * float(np.mean(f))
    jw = 1j * 2.0 * np.pi * f / w0
    a = np.column_stack([np.ones_like(jw), jw, jw**2])
    wgt = np.abs(hh)
    coef, *_ = np.linalg.lstsq(a * wgt[:, None], (1.0 / hh) * wgt, rcond=None)
    fg = np.linspace(float(f.min()), float(f.max()), n_grid)
    hg = 1.0 / (coef[0] + coef[1] * (1j * 2.0 * np.pi * fg / w0)
                + coef[2] * (1j * 2.0 * np.pi * fg / w0) ** 2)
    proxy = (2.0 * np.pi * fg * np.abs(hg)) ** 2
    if objective == "thrust_per_watt":
        g = np.real(np.asarray(y, dtype=complex))
        x = f / float(np.mean(f))
        deg = min(2, f.size - 1)
        gc = np.polyfit(x, g, deg)
        gg = np.polyval(gc, fg / float(np.mean(f)))
        proxy = np.where(gg > 0, proxy / np.where(gg > 0, gg, 1.0), -np.inf)
    elif objective != "max_thrust":
        raise ConfigError("objective", f"no proxy for {objective!r}")
    i = int(np.argmax(proxy))
    ph = np.unwrap(np.angle(hg))
    j = min(max(i, 1), n_grid - 2)
    slope = float((ph[j + 1] - ph[j - 1]) / math.log(fg[j + 1] / fg[j - 1]))
    return float(fg[i]), float(np.angle(hg[i])), slope, float(abs(hg[i])), 0 < i < n_grid - 1


class ResonanceController:
    """Find and track a fin's resonance and hold a flap-angle amplitude (see module docstring).

    Call :meth:`update` once per sample (about 100 Hz; irregular intervals are tolerated), with
    the sample's time [s], the measured drive voltage [V] and the measured flapping angle [rad], and
    send the returned :class:`DriveSetpoint` to the amplifier.
    """

    def __init__(self, config: ResonanceConfig) -> None:
        config.validate()
        self.config = config
        self.power_meter = ElectricalPowerMeter(config.power_window)
        self.reset()

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Forget everything (identification, lock, command); output goes to 0 V at once."""
        c = self.config
        self._enable = False
        self._target = 0.0
        self._fixed_hz = 0.0
        self._mode = "idle"
        self._t_prev = math.nan
        self._phase = 0.0
        self._freq = c.frequency_min
        self._amp_out = 0.0
        self._amp_cmd = 0.0
        self._window = LockInWindow()
        self._gain = math.nan
        self._h_phase = math.nan
        self._saturated = False
        self._locked = False
        self._lock_count = 0
        # identification
        self._stage = ""
        self._sweep_t0 = 0.0
        self._rec_t: list[float] = []
        self._rec_v: list[float] = []
        self._rec_y: list[float] = []
        self._model: PeakEstimate | None = None
        self._points: list[tuple[float, complex]] = []
        self._points_y: dict[float, complex] = {}
        self._plan: list[float] = []
        self._refine_round = 0
        self._round_delta = 0.1
        self._q_settle = math.nan
        self._settle_until = 0.0
        # lock
        self._f_peak = math.nan
        self._phi_peak = math.nan
        self._slope = math.nan
        self._gain_peak = math.nan
        self._low_count = 0.0
        self._edge_count = 0
        self._lock_t0 = 0.0
        self.identification_log: list[dict[str, float]] = []
        # objectives, current
        self._objective = self.config.objective
        self._active_objective = "amplitude"
        self._fallback = False
        self._obj_rounds = 0
        self._f_res = math.nan
        self._res_ratio = 1.0  # resonance / lock frequency, from the identification
        self._iwin = LockInWindow()
        self._admittance = complex(math.nan, math.nan)
        self._p_window = math.nan
        self._current_limited = False
        self.power_meter.reset()

    def set_command(
        self,
        enable: bool,
        amplitude_rad: float,
        frequency_hz: float,
        objective: str | None = None,
    ) -> None:
        """Set the target.

        Parameters
        ----------
        enable : bool
            Drive on (False: ramp the voltage to zero, keep what was learnt).
        amplitude_rad : float
            Target flapping-angle amplitude [rad] (>= 0; ignored by ``max_thrust``).
        frequency_hz : float
            Drive frequency [Hz]; 0 means find and track the resonance (or the objective's
            optimum).  A non-zero value must lie in ``[frequency_min, frequency_max]``.
        objective : str, optional
            One of :data:`OBJECTIVES`; ``None`` or ``''`` keeps the configured one.
        """
        if objective and objective not in OBJECTIVES:
            raise ConfigError("objective", f"must be one of {OBJECTIVES}, got {objective!r}")
        if not (math.isfinite(amplitude_rad) and amplitude_rad >= 0.0):
            raise ConfigError("amplitude", f"must be a finite angle >= 0 rad, got {amplitude_rad}")
        c = self.config
        if not math.isfinite(frequency_hz) or (
            frequency_hz != 0.0 and not c.frequency_min <= frequency_hz <= c.frequency_max
        ):
            raise ConfigError(
                "frequency",
                f"must be 0 (track resonance) or in [{c.frequency_min}, {c.frequency_max}] Hz",
            )
        self._target = float(amplitude_rad)
        was = (self._enable, self._fixed_hz)
        self._enable = bool(enable)
        self._fixed_hz = float(frequency_hz)
        new_obj = objective or self.config.objective
        changed = new_obj != self._objective
        self._objective = new_obj
        if changed and self._enable and self._fixed_hz == 0.0 and not math.isnan(self._f_res):
            self._enter_refine(self._f_res)  # re-measure the optimum around the resonance
            return
        if (self._enable, self._fixed_hz) == was and self._mode != "idle":
            if self._mode == "lock" and self._target > 0.0:
                self._amp_cmd = self._amplitude_for(self._gain)
            return
        if not self._enable:
            self._mode = "idle"
            self._locked = False
        elif self._fixed_hz > 0.0:
            self._enter_fixed()
        elif not math.isnan(self._f_peak):
            self._enter_lock(self._f_peak)
        else:
            self._enter_identify()

    @property
    def mode(self) -> str:
        """Current mode (``'idle'``, ``'identify'``, ``'lock'``, ``'fixed'``)."""
        return self._mode

    @property
    def objective(self) -> str:
        """The commanded objective (see :attr:`DriveSetpoint.objective` for the active one)."""
        return self._objective

    def update(
        self,
        t: float,
        drive_voltage: float,
        flapping_angle: float,
        drive_current: float = math.nan,
    ) -> DriveSetpoint:
        """Process one sample and return the setpoint for the next interval.

        Parameters
        ----------
        t : float
            Sample time [s] (increasing).
        drive_voltage : float
            Measured instantaneous drive voltage at ``t`` [V].
        flapping_angle : float
            Measured flapping angle at ``t`` [rad].
        drive_current : float
            Measured instantaneous strip current at ``t`` [A]; NaN when not measured.

        Returns
        -------
        DriveSetpoint
            Amplitude [V], frequency [Hz], offset [V] and status.
        """
        self.feed(t, drive_voltage, flapping_angle, drive_current)
        return self.setpoint()

    def feed(
        self,
        t: float,
        drive_voltage: float,
        flapping_angle: float,
        drive_current: float = math.nan,
    ) -> None:
        """Process one sample like :meth:`update`, without building the setpoint.

        A caller that acts once per tick on many samples feeds each and asks for
        :meth:`setpoint` once: the same result as :meth:`update` on each, for less.
        """
        t_prev = self._t_prev
        dt = 0.0 if t_prev != t_prev else max(t - t_prev, 0.0)   # NaN: the first sample
        self._t_prev = t
        # the sample was produced at the frequency output during the last interval
        phase = self._phase + TWO_PI * self._freq * dt
        self._phase = phase
        v = float(drive_voltage)
        y = float(flapping_angle)
        cur = float(drive_current)
        self.power_meter.update(t, v, cur)
        if not (math.isfinite(v) and math.isfinite(y)):
            self._advance_output(dt)
            return
        mode = self._mode
        windowed = mode == "lock" or mode == "fixed"
        if math.isfinite(cur) and (windowed or mode == "identify"):
            self._iwin.add(phase, v, cur)
        if windowed:
            win = self._window
            win.add(phase, v, y)
            if win.cycles >= self.config.lockin_cycles:
                self._end_window(t)
        elif mode == "identify":
            self._update_identify(t, v, y)
        self._advance_output(dt)

    # ------------------------------------------------------------------ helpers
    def _identify_voltage(self) -> float:
        c = self.config
        return c.identify_voltage if c.identify_voltage > 0.0 else 0.5 * c.voltage_limit

    def _settle_time(self, f: float) -> float:
        q = self._q_settle
        if not (math.isfinite(q) and q > 0.0):
            q = self._model.quality if self._model is not None else math.nan
        if not (math.isfinite(q) and 0.3 < q < 30.0):
            q = 10.0                       # unknown / implausible: assume a sharp resonance
        q = min(max(q, 0.5), 30.0)
        return self.config.settle_time_constants * q / (math.pi * f)

    def _current_cap(self) -> float:
        """Largest voltage amplitude [V] the current limit allows (inf if unknown)."""
        ya = abs(self._admittance)
        if math.isfinite(self.config.current_limit) and math.isfinite(ya) and ya > 0.0:
            return self.config.current_limit / ya
        return math.inf

    def _amplitude_for(self, gain: float) -> float:
        c = self.config
        cap = min(c.voltage_limit, self._current_cap())
        if self._mode == "lock" and self._active_objective == "max_thrust":
            self._saturated = False
            self._current_limited = cap < c.voltage_limit
            return cap
        if not (math.isfinite(gain) and gain > 0.0):
            return min(self._amp_cmd if self._amp_cmd > 0 else self._identify_voltage(), cap)
        need = self._target / gain
        self._saturated = need > cap * (1.0 + 1e-9)
        self._current_limited = need > cap * (1.0 + 1e-9) and cap < c.voltage_limit
        return min(need, cap)

    def _advance_output(self, dt: float) -> None:
        """Slew the output amplitude towards its goal over ``dt`` [s] (once per sample)."""
        c = self.config
        goal = self._amp_cmd if self._enable and self._mode != "idle" else 0.0
        goal = min(max(goal, 0.0), c.voltage_limit)
        step = c.slew_rate * dt
        self._amp_out += min(max(goal - self._amp_out, -step), step)
        if self._mode == "idle":
            self._saturated = False

    def setpoint(self) -> DriveSetpoint:
        """The setpoint for the next interval, after the samples fed so far."""
        c = self.config
        ya = self._admittance
        gain = self._gain
        tpw = math.nan
        if math.isfinite(ya.real) and ya.real > 0 and math.isfinite(gain):
            tpw = (TWO_PI * self._freq * gain) ** 2 / ya.real
        res = self._f_peak
        if self._active_objective != "amplitude" and math.isfinite(res):
            res = self._f_peak * self._res_ratio  # the resonance, moved with the lock
        return DriveSetpoint(
            amplitude=self._amp_out,
            frequency=self._freq,
            offset=c.offset if self._mode != "idle" or self._amp_out > 0.0 else 0.0,
            mode=self._mode,
            locked=self._locked,
            saturated=self._saturated,
            resonance_estimate=res,
            gain=self._gain,
            phase=self._h_phase,
            objective=self._active_objective if self._mode == "lock" else self._objective,
            objective_fallback=self._fallback,
            electrical_power=(
                self._p_window
                if self._mode in ("lock", "fixed") and math.isfinite(self._p_window)
                else self.power_meter.mean_power
            ),
            current_amplitude=abs(ya) * self._amp_out if math.isfinite(abs(ya)) else math.nan,
            thrust_per_watt_proxy=tpw,
            current_limited=self._current_limited,
        )

    def _new_window(self) -> None:
        self._window.reset()
        self._iwin.reset()

    def _window_admittance(self) -> complex:
        """``I / V`` phasor ratio of the current window (nan if the current was not measured).

        Also sets the window's harmonic mean power ``m_v m_i + Re(X_v conj(X_i)) / 2`` [W].
        """
        self._p_window = math.nan
        if self._iwin.n_samples < max(4, self._window.n_samples // 2):
            return complex(math.nan, math.nan)
        xv, xi, mv, mi = self._iwin.phasors()
        if not (abs(xv) > 1e-6 * self.config.voltage_limit) or not np.isfinite(xi):
            return complex(math.nan, math.nan)
        self._p_window = mv * mi + 0.5 * (xv * xi.conjugate()).real
        return complex(xi / xv)

    # ------------------------------------------------------------------ identify
    def _enter_identify(self) -> None:
        self._mode = "identify"
        self._stage = "sweep"
        self._locked = False
        self._lock_count = 0
        self._saturated = False
        self._rec_t, self._rec_v, self._rec_y = [], [], []
        self._sweep_t0 = math.nan
        self._freq = self.config.frequency_min
        self._amp_cmd = self._identify_voltage()
        self._model = None
        self._q_settle = math.nan
        self._points = []
        self._points_y = {}
        self._plan = []
        self._refine_round = 0
        self._obj_rounds = 0

    def _update_identify(self, t: float, v: float, y: float) -> None:
        c = self.config
        if self._stage == "sweep":
            if math.isnan(self._sweep_t0):
                self._sweep_t0 = t
            self._rec_t.append(t)
            self._rec_v.append(v)
            self._rec_y.append(y)
            tau = (t - self._sweep_t0) / c.sweep_duration
            if tau < 1.0:
                self._freq = c.frequency_min * (c.frequency_max / c.frequency_min) ** tau
                return
            self._finish_sweep(t)
            return
        # stepped-sine refinement
        if self._amp_out != self._amp_cmd:
            # settling restarts once the amplitude ramp has finished
            self._settle_until = max(self._settle_until, t + self._settle_time(self._freq))
            self._new_window()
            return
        if t < self._settle_until:
            return
        self._window.add(self._phase, v, y)
        if self._window.cycles < c.lockin_cycles:
            return
        xv, xy, _, _ = self._window.phasors()
        ya = self._window_admittance()
        self._new_window()
        if not (abs(xv) > 1e-6 * c.voltage_limit) or not np.isfinite(xy):
            self._settle_until = t
            return
        h = xy / xv
        self._points.append((self._freq, h))
        self._points_y[self._freq] = ya
        if math.isfinite(ya.real):
            self._admittance = ya
        self._gain = abs(h)
        self._h_phase = math.atan2(h.imag, h.real)
        self._next_point(t)

    def _finish_sweep(self, t: float) -> None:
        c = self.config
        tt = np.asarray(self._rec_t)
        dt, (vv, yy) = resample_uniform(tt, np.asarray(self._rec_v), np.asarray(self._rec_y))
        self._rec_t, self._rec_v, self._rec_y = [], [], []
        est: PeakEstimate | None
        try:
            model = fit_arx_auto(vv, yy, dt, max_order=c.arx_order)
            est = model_peak(model, c.frequency_min, c.frequency_max)
            if not (est.interior and math.isfinite(est.gain) and est.gain > 0):
                est = None
        except (ValueError, np.linalg.LinAlgError):
            est = None
        if est is None:
            try:
                est = etfe_peak(vv, yy, dt, c.frequency_min, c.frequency_max)
            except ValueError:
                est = None
        if est is None:
            f_mid = math.sqrt(c.frequency_min * c.frequency_max)
            est = PeakEstimate(f_mid, math.nan, math.nan, math.nan, math.nan, False)
        self._model = est
        self.identification_log.append(
            {"t": t, "model_frequency": est.frequency, "model_gain": est.gain,
             "model_quality": est.quality}
        )
        self._stage = "refine"
        self._start_round(est.frequency, est.quality, t)

    def _enter_refine(self, f_center: float) -> None:
        """Stepped-sine refinement around a known resonance (no chirp), e.g. a new objective."""
        self._mode = "identify"
        self._stage = "refine"
        self._locked = False
        self._lock_count = 0
        self._saturated = False
        self._points = []
        self._points_y = {}
        self._plan = []
        self._refine_round = 0
        self._obj_rounds = 0
        q = self._q_settle if math.isfinite(self._q_settle) else (
            self._model.quality if self._model is not None else math.nan)
        self._start_round(f_center, q, self._t_prev if math.isfinite(self._t_prev) else 0.0)

    def _objective_target(self, t: float) -> bool:
        """Move the lock target from the resonance to the objective's optimum.

        Returns True when more points were planned (the identification continues).
        """
        self._active_objective = "amplitude"
        self._fallback = False
        self._res_ratio = 1.0
        obj = self._objective
        if obj == "amplitude":
            return False
        pts = sorted(self._points, key=lambda p: p[0])
        fs = np.array([p[0] for p in pts])
        hs = np.array([p[1] for p in pts])
        ys = np.array([self._points_y.get(p[0], complex(math.nan, math.nan)) for p in pts])
        if obj == "thrust_per_watt" and not np.all(np.isfinite(ys)):
            self._fallback = True  # no measured current: pursue the amplitude at resonance
            self.identification_log.append({"t": t, "objective_fallback": 1.0})
            return False
        # the points nearest the resonance (at most 5) carry the local models
        order = np.argsort(np.abs(np.log(fs / self._f_peak)))[:5]
        f_opt, ph, slope, gain, interior = objective_optimum(fs[order], hs[order], ys[order], obj)
        c = self.config
        at_edge = f_opt <= c.frequency_min * 1.0001 or f_opt >= c.frequency_max * 0.9999
        if not interior and not at_edge and self._obj_rounds < c.refine_iterations:
            # the optimum is at the end of the measured span: one more point beyond it
            self._obj_rounds += 1
            span = float(fs[order].max() / fs[order].min())
            step = max(math.sqrt(span), 1.03)
            f_next = f_opt * step if f_opt >= fs[order].max() else f_opt / step
            self._plan = [min(max(f_next, c.frequency_min), c.frequency_max)]
            self._next_point(t)
            return True
        if not (math.isfinite(slope) and slope < -0.05):
            slope = self._slope
        self._res_ratio = self._f_peak / f_opt
        self._f_peak = f_opt
        self._phi_peak = wrap_angle(ph)
        self._slope = slope
        self._gain_peak = gain
        self._gain = gain
        self._h_phase = ph
        self._active_objective = obj
        self.identification_log.append(
            {"t": t, "objective_frequency": f_opt, "objective_phase": ph, "objective_gain": gain}
        )
        return False

    def _start_round(self, f_center: float, quality: float, t: float) -> None:
        c = self.config
        q = quality if math.isfinite(quality) and quality > 0 else 3.0
        delta = min(max(0.5 / q, 0.03), 0.25)
        r = 1.0 + delta
        # high, low, then the centre last: the move into lock is then the smallest
        cand = [f_center * r, f_center / r, f_center]
        done = {round(f, 9) for f, _ in self._points}
        self._plan = [
            min(max(f, c.frequency_min), c.frequency_max)
            for f in cand if round(f, 9) not in done
        ]
        self._refine_round += 1
        self._round_delta = delta
        self._next_point(t)

    def _goto(self, f: float, t: float) -> None:
        self._freq = f
        gain = self._model.gain if self._model is not None else math.nan
        if self._points:
            # nearest measured point is a better gain estimate than the model
            gain = abs(min(self._points, key=lambda p: abs(math.log(p[0] / f)))[1])
        if self._target > 0.0 and math.isfinite(gain):
            self._amp_cmd = self._amplitude_for(gain)
        else:
            self._amp_cmd = self._identify_voltage()
        self._settle_until = t + self._settle_time(f)
        self._new_window()

    def _next_point(self, t: float) -> None:
        if self._plan:
            self._goto(self._plan.pop(0), t)
            return
        c = self.config
        pts = sorted(self._points, key=lambda p: p[0])
        fs = np.array([p[0] for p in pts])
        hs = np.array([p[1] for p in pts])
        # local fit on the points nearest the best one (at most 5)
        i = int(np.argmax(np.abs(hs)))
        order = np.argsort(np.abs(np.log(fs / fs[i])))[:5]
        est = local_resonance_fit(fs[order], hs[order])
        span_lo, span_hi = float(fs[order].min()), float(fs[order].max())
        at_band_edge = (est.frequency <= c.frequency_min * 1.0001
                        or est.frequency >= c.frequency_max * 0.9999)
        if not est.interior and not at_band_edge and self._refine_round < c.refine_iterations:
            q = self._model.quality if self._model is not None else math.nan
            if not (math.isfinite(q) and q > 0.5):
                q = 2.0
            f_next = est.frequency * (1.0 + 0.5 / q if est.frequency >= span_hi else 1.0)
            if est.frequency <= span_lo:
                f_next = est.frequency / (1.0 + 0.5 / q if math.isfinite(q) else 1.1)
            self._start_round(min(max(f_next, c.frequency_min), c.frequency_max), q, t)
            return
        q_local = est.quality
        if math.isfinite(q_local) and q_local > 0.3:
            self._q_settle = q_local
        wanted = min(max(0.5 / q_local, 0.03), 0.25) if math.isfinite(q_local) and q_local > 0 \
            else self._round_delta
        if (est.interior and self._round_delta > 1.6 * wanted
                and self._refine_round < c.refine_iterations):
            # the bracket was much wider than the measured bandwidth: once more, closer
            self._start_round(est.frequency, q_local, t)
            return
        slope = est.phase_slope
        q_model = self._model.quality if self._model is not None else math.nan
        if not (math.isfinite(slope) and slope < -0.2):
            slope = -2.0 * q_model if math.isfinite(q_model) and q_model > 0.1 else -4.0
        self._f_peak = est.frequency
        self._f_res = est.frequency
        self._phi_peak = wrap_angle(est.phase)
        self._slope = slope
        self._gain_peak = est.gain
        self._gain = est.gain
        self._h_phase = est.phase
        self.identification_log.append(
            {"t": t, "peak_frequency": self._f_peak, "peak_gain": self._gain_peak,
             "peak_phase": self._phi_peak, "phase_slope": slope, "local_quality": est.quality}
        )
        if self._objective_target(t):
            return
        self._enter_lock(self._f_peak, t)

    # ------------------------------------------------------------------ lock / fixed
    def _enter_lock(self, f: float, t: float | None = None) -> None:
        self._mode = "lock"
        self._freq = f
        self._locked = False
        self._lock_count = 0
        self._low_count = 0.0
        self._edge_count = 0
        self._lock_t0 = self._t_prev if t is None else t
        if math.isfinite(self._gain_peak):
            self._gain = self._gain_peak
        wants = self._target > 0 or self._active_objective == "max_thrust"
        self._amp_cmd = self._amplitude_for(self._gain) if wants else 0.0
        self._new_window()

    def _enter_fixed(self) -> None:
        self._mode = "fixed"
        self._freq = self._fixed_hz
        self._locked = False
        self._gain = math.nan
        self._h_phase = math.nan
        if self._amp_cmd <= 0.0:
            self._amp_cmd = min(self._identify_voltage(), self.config.voltage_limit)
        self._new_window()

    def _end_window(self, t: float) -> None:
        c = self.config
        xv, xy, _, _ = self._window.phasors()
        ya = self._window_admittance()
        if math.isfinite(ya.real):
            self._admittance = ya
        self._new_window()
        if not (abs(xv) > 1e-6 * c.voltage_limit and np.isfinite(xy)):
            if self._target > 0.0 and self._amp_cmd <= 0.0:
                self._amp_cmd = min(self._identify_voltage(), c.voltage_limit)
            return
        h = xy / xv
        mag = abs(h)
        self._h_phase = math.atan2(h.imag, h.real)
        k = c.gain_smoothing
        self._gain = mag if not math.isfinite(self._gain) else self._gain + k * (mag - self._gain)
        if self._mode == "lock":
            self._pll_step(t, mag)
            if self._mode != "lock":
                return
        wants = self._target > 0.0 or (
            self._mode == "lock" and self._active_objective == "max_thrust")
        self._amp_cmd = self._amplitude_for(self._gain) if wants else 0.0

    def _pll_step(self, t: float, mag: float) -> None:
        c = self.config
        err = wrap_angle(self._h_phase - self._phi_peak)
        slope = abs(self._slope)
        step = c.pll_gain * err / slope
        step = min(max(step, -0.2), 0.2)
        f = self._freq * math.exp(step)
        f = min(max(f, c.frequency_min), c.frequency_max)
        self._freq = f
        if abs(err) < c.lock_tolerance:
            self._lock_count += 1
        else:
            self._lock_count = 0
            self._locked = False
        if self._lock_count >= c.lock_windows:
            self._locked = True
            self._f_peak = f
            if self._active_objective != "amplitude":
                self._f_res = f * self._res_ratio
            # the locked gain is the peak gain: follow it slowly
            self._gain_peak = self._gain if not math.isfinite(self._gain_peak) else \
                self._gain_peak + 0.2 * (self._gain - self._gain_peak)
        # fallbacks
        if math.isfinite(self._gain_peak) and mag < c.reidentify_ratio * self._gain_peak:
            # low gain with the phase held: the plant changed shape, the phase target is stale.
            # Low gain far from the phase target: the loop is still moving; give it 4x longer.
            self._low_count += 1.0 if abs(err) < 0.5 else 0.25
        else:
            self._low_count = 0.0
        on_edge = f <= c.frequency_min * 1.0001 or f >= c.frequency_max * 0.9999
        self._edge_count = self._edge_count + 1 if on_edge else 0
        if math.isnan(self._lock_t0):
            self._lock_t0 = t
        periodic = c.reidentify_period > 0.0 and t - self._lock_t0 >= c.reidentify_period
        if (self._low_count >= c.reidentify_windows or self._edge_count >= c.reidentify_windows
                or periodic):
            self.identification_log.append({"t": t, "reidentify": 1.0})
            self._f_peak = math.nan
            self._f_res = math.nan
            self._enter_identify()
