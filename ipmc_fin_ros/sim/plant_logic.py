"""The pure part of ``fin_plant``: the amplifier's sine, sampled phase-continuously, and the wrench.

No rclpy. The node feeds the waveform it receives and the physics core's block outputs through
these and publishes the results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ipmc_fin_ros.errors import ConfigError


def samples_per_tick(step_period: float, state_period: float) -> int:
    """Number of ``FinState`` samples per clock tick.

    Parameters
    ----------
    step_period : float
        Clock tick [s].
    state_period : float
        ``FinState`` sample period [s].

    Returns
    -------
    int
        ``step_period / state_period``.

    Raises
    ------
    ConfigError
        If the tick is not a whole number (>= 1) of sample periods.
    """
    if not (state_period > 0 and step_period > 0):
        raise ConfigError("state_period", "state_period and step_period must be > 0 s")
    n = int(round(step_period / state_period))
    if n < 1 or abs(n * state_period - step_period) > 1e-9 * step_period:
        k = max(1, math.ceil(step_period / state_period - 1e-9))
        raise ConfigError("state_period", f"{state_period:g} s does not divide the tick "
                                          f"step_period {step_period:g} s into whole samples "
                                          f"(e.g. {step_period / k:g} s)")
    return n


@dataclass
class SineSource:
    """A sine generator whose phase is continuous across changes of frequency and amplitude.

    ``V(t) = offset + amplitude * sin(phase)``, ``d phase/dt = 2 pi frequency`` — what a function
    generator does when its settings change while it runs.
    """

    phase: float = 0.0

    def samples(self, amplitude: float, frequency: float, offset: float, dt: float, n: int
                ) -> NDArray[np.float64]:
        """Return the voltage at the ends of the next ``n`` steps of ``dt`` seconds [V].

        Non-finite settings give 0 V (a bad waveform never reaches the fin).
        """
        if not all(math.isfinite(v) for v in (amplitude, frequency, offset, dt)):
            amplitude = frequency = offset = 0.0
        phases = self.phase + 2.0 * math.pi * frequency * dt * np.arange(1, n + 1)
        if n:
            self.phase = float(phases[-1] % (2.0 * math.pi))
        return offset + amplitude * np.sin(phases)

    def value(self, amplitude: float, offset: float) -> float:
        """Voltage now [V]."""
        return offset + amplitude * math.sin(self.phase)


@dataclass(frozen=True)
class Wrench:
    """Force [N] and torque [N m] in the fin frame (axes parallel to ``base_link``, FLU)."""

    force: tuple[float, float, float]
    torque: tuple[float, float, float]


def fin_wrench(side: str, thrust: float, lift: float, thrust_moment: float,
               thrust_radius: float) -> Wrench:
    """Wrench of one fin about its root in its frame.

    Parameters
    ----------
    side : {'left', 'right'}
        The left fin's span points to +y, the right fin's to -y.
    thrust, lift : float
        Mean thrust (+x) and lift (+z) over the interval [N].
    thrust_moment : float
        Mean ``sum r dT`` about the root [N m] (exact yaw moment of the thrust distribution).
    thrust_radius : float
        Spanwise centre of thrust [m]; the lift is applied there for the roll moment.

    Returns
    -------
    Wrench
        ``r x F`` with ``r = (0, +-r, 0)``: yaw ``-(+-)thrust_moment``, roll ``(+-)r lift``.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    sign = 1.0 if side == "left" else -1.0
    return Wrench(force=(thrust, 0.0, lift),
                  torque=(sign * thrust_radius * lift, 0.0, -sign * thrust_moment))
