"""The pure core of ``fin_plant``: one simulated IPMC fin on the one step contract (no rclpy).

:class:`PlantCore` steps the physics core's time-domain model
(:class:`~ipmc_fin_ros.physics.FinSimulator`) under the waveform the simulated amplifier applies
and the vehicle's forward speed, and returns the fin's samples and its wrench:

* inputs: ``drive`` (:class:`~ipmc_fin_ros.sim.values.WaveformValue`, the amplifier's output for
  the tick) and, with ``use_vehicle_speed``, ``water_velocity`` (:class:`~ipmc_fin_ros.sim.values.
  WaterVelocityValue`, topic ``vehicle/water_velocity`` in the vehicle namespace: the body's
  surge through the water, the fin's free stream — over ground it would be wrong in a current);
* outputs: ``state``, the samples of the tick as ``(stamp_ns, FinSampleValue)`` (one per
  ``state_period``, the tick's own last), and ``wrench``
  (:class:`~ipmc_fin_ros.sim.values.WrenchValue`), the force averaged over the tick and its
  moment about the fin root.

The simulated rig refuses what a real one could not do: a non-finite waveform gives 0 V and is
counted; ``amplitude + |offset|`` beyond the amplifier's rail is clipped to the rail and counted;
and the amplifier's output stage has a current limit (compliance,
:class:`~ipmc_fin_ros.physics.electrical.CurrentLimitedAmplifier`): a sample at which the strip
would draw more is current-limited, counted and reported. The strip's current (its RC-line model)
is published in every sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ipmc_fin_ros.core import OK, WARN, Diagnostic, Port, StepCore
from ipmc_fin_ros.physics import FinDesign, FinSimulator
from ipmc_fin_ros.sim.plant_logic import SineSource, fin_wrench, samples_per_tick
from ipmc_fin_ros.sim.values import (
    FinSampleValue,
    WaterVelocityValue,
    WaveformValue,
    WrenchValue,
)

#: Relative change of the drive frequency that triggers a re-discretisation: Gamma(w) and the
#: fluid damping are evaluated at the drive frequency, and re-discretising costs a matrix
#: exponential; Gamma changes by about 0.2 % for a 0.5 % change of frequency here.
REFERENCE_TOLERANCE = 0.005


def apply_rail(amplitude: float, offset: float, rail: float) -> tuple[float, float, bool]:
    """Clip a sine's amplitude and offset so that ``amplitude + |offset| <= rail``.

    The offset is kept if it fits (clipped to the rail otherwise), the amplitude takes what is
    left: what an amplifier whose output saturates at its rails can deliver.

    Parameters
    ----------
    amplitude, offset : float
        Requested zero-to-peak amplitude and DC offset [V].
    rail : float
        The amplifier's rail [V].

    Returns
    -------
    tuple
        ``(amplitude, offset, clipped)``.

    Examples
    --------
    >>> apply_rail(100.0, 5.0, 10.0)
    (5.0, 5.0, True)
    >>> apply_rail(2.0, -0.5, 10.0)
    (2.0, -0.5, False)
    """
    if abs(amplitude) + abs(offset) <= rail:
        return amplitude, offset, False
    off = math.copysign(min(abs(offset), rail), offset)
    amp = max(0.0, min(abs(amplitude), rail - abs(off)))
    return amp, off, True


class PlantCore(StepCore):
    """One simulated fin (see the module docstring).

    Parameters
    ----------
    design : FinDesign
        The fin (with any run-time overrides already applied).
    side : {'left', 'right'}
        Which fin: sets the sign of its yaw moment.
    step_period : float
        The tick [s].
    state_period : float
        One sample every this many seconds [s] (a whole fraction of the tick).
    substeps : int
        Physics steps per sample.
    use_vehicle_speed : bool
        Take the free stream from ``water_velocity`` (else ``speed_override``).
    speed_override : float
        Free-stream speed when ``use_vehicle_speed`` is false [m/s].
    rail : float
        The simulated amplifier's rail [V].
    current_limit : float
        The simulated amplifier's compliance [A] (``inf``: none).
    """

    def __init__(self, design: FinDesign, side: str = "left", *, step_period: float = 0.1,
                 state_period: float = 0.01, substeps: int = 10, use_vehicle_speed: bool = True,
                 speed_override: float = 0.0, rail: float = 10.0,
                 current_limit: float = math.inf) -> None:
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        self.side = side
        self.design = design
        self.step_period = float(step_period)
        self.state_period = float(state_period)
        self.substeps = int(substeps)
        self.samples = samples_per_tick(self.step_period, self.state_period)
        self.dt = self.state_period / self.substeps
        self.sim = FinSimulator(design, self.dt)
        self.source = SineSource()  # the amplifier's sine, phase-continuous across ticks
        self.ref_freq = 0.0
        self.waveform = WaveformValue()
        self.use_vehicle_speed = bool(use_vehicle_speed)
        self.speed_override = float(speed_override)
        self.speed = 0.0 if use_vehicle_speed else self.speed_override
        self.rail = float(rail)
        from ipmc_fin_ros.physics.electrical import CurrentLimitedAmplifier

        self.amplifier = CurrentLimitedAmplifier(rails=(-self.rail, self.rail),
                                                 current_limit=float(current_limit))
        self.last: dict[str, float] = {}
        self.bad_waveforms = 0
        self.rail_clips = 0
        self.steps = 0
        self.applied = (0.0, 0.0, 0.0)
        ports = [Port("drive", "drive", "DriveWaveform")]
        if use_vehicle_speed:
            ports.append(Port("water_velocity", "vehicle/water_velocity", "TwistStamped",
                              scope="vehicle"))
        self.inputs = tuple(ports)
        self.outputs = (Port("state", "state", "FinState", batch=True),
                        Port("wrench", "wrench", "WrenchStamped"))

    # -- run-time changes ---------------------------------------------------------------------
    def set_design(self, design: FinDesign) -> None:
        """Rebuild the model for ``design`` keeping its modal state (run-time parameter change)."""
        self.sim.set_design(design)
        if self.ref_freq > 0:
            self.sim.set_reference_frequency(self.ref_freq)
        self.design = design

    def set_speed_override(self, speed: float) -> None:
        """Free-stream speed used when ``use_vehicle_speed`` is false [m/s]."""
        self.speed_override = float(speed)

    # -- the tick -----------------------------------------------------------------------------
    def step(self, now_ns: int, dt: float, inputs: Mapping[str, Any]) -> dict[str, Any]:
        """Advance the fin over ``[now_ns - dt, now_ns]`` under the previous tick's waveform.

        Returns
        -------
        dict
            ``state``: list of ``(stamp_ns, FinSampleValue)``; ``wrench``: ``WrenchValue``.
        """
        wf = inputs.get("drive")
        if isinstance(wf, WaveformValue):
            self.waveform = wf
        water = inputs.get("water_velocity")
        if self.use_vehicle_speed:
            if isinstance(water, WaterVelocityValue):
                self.speed = float(water.u)      # body FLU surge through the water
        else:
            self.speed = self.speed_override
        on = bool(self.waveform.output_enabled)
        amp = float(self.waveform.amplitude) if on else 0.0
        freq = float(self.waveform.frequency) if on else 0.0
        off = float(self.waveform.offset) if on else 0.0
        if not all(math.isfinite(v) for v in (amp, freq, off)) or amp < 0.0 or freq < 0.0:
            amp = freq = off = 0.0   # a bad waveform never reaches the fin
            self.bad_waveforms += 1
        amp, off, clipped = apply_rail(amp, off, self.rail)
        if clipped:
            self.rail_clips += 1
        self.applied = (amp, freq, off)
        if freq > 0.0 and (self.ref_freq <= 0.0
                           or abs(freq / self.ref_freq - 1.0) > REFERENCE_TOLERANCE):
            self.sim.set_reference_frequency(freq)
            self.ref_freq = freq

        # samples of this tick: round(dt / state_period) (dt is the tick; a real-time graph
        # that lost a tick steps over two), each `substeps` physics steps long
        n_samp = max(1, int(round(dt / self.state_period))) if dt > 0 else 0
        if n_samp:
            sub = self.substeps
            sub_dt = dt / (n_samp * sub)
            if abs(sub_dt - self.dt) > 1e-12:
                self.dt = sub_dt
                self.sim = self._rebuild_sim(sub_dt)
            volts = self.source.samples(amp, freq, off, sub_dt, n_samp * sub)
            circuit = getattr(self.sim, "circuit", None)
            if circuit is not None:
                volts = self.amplifier.apply(volts, circuit).voltage   # compliance
            block = self.sim.step_block(volts, self.speed)
            # the tick's means and the samples at the ends of its sample periods; sum / n is
            # what np.mean computes (the same pairwise sum), for a quarter of its overhead
            n_all = n_samp * sub
            thrust = np.asarray(block.thrust)
            thrust_mean = float(thrust.sum()) / n_all
            lift_mean = float(np.asarray(block.lift).sum()) / n_all
            radius = float(np.asarray(block.thrust_radius).sum()) / n_all
            moment = float(np.asarray(block.thrust_moment).sum()) / n_all   # sum r dT
            current = getattr(block, "current", None)
            columns = np.array((block.voltage, block.tip_deflection, block.tip_velocity,
                                block.flapping_angle, block.thrust, block.lift, block.power,
                                np.full(n_all, math.nan) if current is None else current))
            volt_c, defl_c, vel_c, phi_c, thr_c, lift_c, pow_c, cur_c = (
                columns[:, sub - 1::sub].tolist())      # the last step of each sample period
            mthr_c = (thrust.reshape(n_samp, sub).sum(axis=1) / sub).tolist()
            dt_ns = int(round(dt * 1e9))
            prev_ns = now_ns - dt_ns
            stamps = [prev_ns + (dt_ns * (j + 1)) // n_samp for j in range(n_samp)]
            stamps[-1] = now_ns
        else:
            row = {"voltage": self.source.value(amp, off), "tip_deflection": 0.0,
                   "tip_velocity": 0.0, "flapping_angle": 0.0, "thrust": 0.0, "lift": 0.0,
                   "power": 0.0, "mean_thrust": 0.0, "current": math.nan}
            if self.last:
                row.update({k: self.last[k] for k in row
                            if k not in ("voltage", "mean_thrust", "current")})
            thrust_mean = lift_mean = radius = moment = 0.0
            stamps = [now_ns]
            volt_c, defl_c, vel_c, phi_c, thr_c, lift_c, pow_c, cur_c, mthr_c = (
                [row[k]] for k in ("voltage", "tip_deflection", "tip_velocity",
                                   "flapping_angle", "thrust", "lift", "power", "current",
                                   "mean_thrust"))
        self.last = {"voltage": volt_c[-1], "tip_deflection": defl_c[-1],
                     "tip_velocity": vel_c[-1], "flapping_angle": phi_c[-1],
                     "thrust": thr_c[-1], "lift": lift_c[-1], "power": pow_c[-1],
                     "mean_thrust": mthr_c[-1], "current": cur_c[-1]}

        speed = self.speed
        samples = [(t_ns, FinSampleValue(v, amp, freq, off, c, d, dv, ph, th, li, pw, mt, speed))
                   for t_ns, v, c, d, dv, ph, th, li, pw, mt in zip(
                       stamps, volt_c, cur_c, defl_c, vel_c, phi_c, thr_c, lift_c, pow_c,
                       mthr_c)]
        wr = fin_wrench(self.side, thrust_mean, lift_mean, moment, radius)
        self.steps += 1
        return {"state": samples, "wrench": WrenchValue(force=wr.force, torque=wr.torque)}

    def _rebuild_sim(self, dt: float) -> FinSimulator:
        state = self.sim.get_state()
        sim = FinSimulator(self.design, dt)
        try:
            sim.set_state(state)
        except (ValueError, KeyError):
            pass
        if self.ref_freq > 0:
            sim.set_reference_frequency(self.ref_freq)
        return sim

    def marker(self, namespace: str = "", stations: int = 11) -> Any:
        """The fin's deflected shape now, as a :class:`~ipmc_fin_ros.viz.MarkerSpec`."""
        from ipmc_fin_ros.viz import fin_marker, profile_from_state

        xi = np.linspace(0.0, 1.0, stations)
        w = profile_from_state(self.design, self.sim.state_vector,
                               self.sim.state_space_model.moment_gain, xi)
        return fin_marker(self.design, self.side, w, namespace=namespace)

    # -- diagnostics --------------------------------------------------------------------------
    def diagnostics(self, now_ns: int) -> list[Diagnostic]:
        """The ``fin plant`` status: the model, what it refused, the drive it applied."""
        level, msg = OK, "running"
        notes = []
        if self.bad_waveforms:
            notes.append(f"{self.bad_waveforms} non-finite or negative waveforms refused")
        if self.rail_clips:
            notes.append(f"{self.rail_clips} ticks clipped at the {self.rail:g} V rail")
        amp_stage = self.amplifier
        if amp_stage.clip_events:
            notes.append(f"current limit {amp_stage.current_limit:g} A reached "
                         f"{amp_stage.clip_events} times ({amp_stage.clipped_steps} steps "
                         "current-limited)")
        if notes:
            level, msg = WARN, "running; " + "; ".join(notes)
        amp, freq, off = self.applied
        return [Diagnostic("fin plant", level, msg, {
            "design": self.design.name, "youngs_modulus_pa": float(self.design.youngs_modulus),
            "thickness_m": float(self.design.thickness),
            "force_coefficients": self.design.force_coefficients,
            "drive_frequency_hz": freq, "drive_amplitude_v": amp, "drive_offset_v": off,
            "amplifier_rail_v": self.rail, "rail_clips": self.rail_clips,
            "amplifier_current_limit_a": self.amplifier.current_limit,
            "current_limit_events": self.amplifier.clip_events,
            "current_limited_steps": self.amplifier.clipped_steps,
            "drive_current_a": float(self.last.get("current", math.nan)),
            "forward_speed_m_s": self.speed, "steps": self.steps,
            "non_finite_waveforms": self.bad_waveforms})]


__all__ = ["REFERENCE_TOLERANCE", "PlantCore", "apply_rail"]
