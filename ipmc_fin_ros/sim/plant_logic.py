"""The pure part of ``fin_plant``: the amplifier's sine, sampled phase-continuously, and the wrench.

No rclpy. The node feeds the waveform it receives and the physics core's block outputs through
these and publishes the results.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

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
class SamplePacer:
    """Spread a tick's burst of samples over the following tick, in wall time (real-time mode).

    A plant computes a tick's ``n`` samples at once. In lockstep it publishes them together (the
    burst is the protocol). In real time a sensor would deliver them one per sample period, and
    tools that subscribe with a shallow best-effort queue (``ros2 topic hz`` uses depth 5) lose
    part of a burst of ten. So the first sample leaves at the tick and sample ``i`` at
    ``i * fraction * interval / n`` after it, where ``interval`` is the wall time between the last
    two ticks (which covers any real-time factor). The samples stay in stamp order, each is
    published once, and a burst never waits past the next tick: whatever is left goes out then,
    before the new one.

    Parameters
    ----------
    fraction : float
        Share of the tick interval the burst is spread over (0 < fraction <= 1).

    Examples
    --------
    >>> p = SamplePacer(fraction=0.8)
    >>> p.on_tick(0.0, ["a0", "a1"])       # first tick: no interval known yet, all at once
    ['a0', 'a1']
    >>> p.on_tick(0.1, ["b0", "b1", "b2", "b3"])
    ['b0']
    >>> round(p.spacing, 6)
    0.02
    >>> p.due(0.125), p.due(0.2)
    (['b1'], ['b2', 'b3'])
    """

    fraction: float = 0.8
    spacing: float = 0.0
    _queue: deque[tuple[float, Any]] = field(default_factory=deque)
    _last_tick: float | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.fraction <= 1.0:
            raise ValueError(f"fraction must be in (0, 1], got {self.fraction}")

    def on_tick(self, now: float, items: list[Any]) -> list[Any]:
        """Start pacing the burst ``items`` at wall time ``now`` [s]; return what to send now."""
        out = [item for _, item in self._queue]
        self._queue.clear()
        interval = None if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        if not items:
            return out
        if interval is None or interval <= 0.0 or len(items) == 1:
            self.spacing = 0.0
            return out + list(items)
        self.spacing = self.fraction * interval / len(items)
        for i, item in enumerate(items[1:], start=1):
            self._queue.append((now + i * self.spacing, item))
        return out + [items[0]]

    def due(self, now: float) -> list[Any]:
        """Samples whose time has come at wall time ``now`` [s] (a quarter spacing early is due)."""
        out = []
        slack = 0.25 * self.spacing
        while self._queue and self._queue[0][0] <= now + slack:
            out.append(self._queue.popleft()[1])
        return out

    @property
    def pending(self) -> int:
        """Samples still waiting."""
        return len(self._queue)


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
