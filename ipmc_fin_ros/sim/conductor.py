"""The bookkeeping of ``sim_clock`` without ROS: when to publish which tick, and its statistics.

:class:`ClockConductor` decides, from READY/DONE reports and the wall clock, which ticks
``sim_clock`` publishes: in lockstep, tick k+1 once every participant has finished tick k; in real
time, the ticks that wall time x factor has reached, counting every tick that a participant had not
finished when the next one was due (a step overrun) and the lateness of each tick's completion.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ipmc_fin_ros.errors import ConfigError


@dataclass(frozen=True)
class ParamEvent:
    """A run-time parameter change at simulated time ``t`` (``T:NODE:PARAM=VALUE``).

    It is applied between the ticks before and at ``t``: the step that ends at the first tick
    ``t_k >= t`` already runs with the new value (in lockstep the conductor holds tick k until
    the node has acknowledged the change, so the run stays deterministic).

    Parameters
    ----------
    t : float
        Simulated time [s].
    node : str
        Fully qualified node name.
    param : str
        Parameter name.
    value : bool, int, float or str
        New value.
    """

    t: float
    node: str
    param: str
    value: Any

    @classmethod
    def parse(cls, text: str) -> ParamEvent:
        """Parse ``T:NODE:PARAM=VALUE`` (VALUE as int, float, true/false or a string).

        Raises
        ------
        ConfigError
            On a malformed text or a time that is not a finite number >= 0.

        Examples
        --------
        >>> ParamEvent.parse("30:/fin/left/fin_plant:youngs_modulus=2.7e8")
        ParamEvent(t=30.0, node='/fin/left/fin_plant', param='youngs_modulus', value=270000000.0)
        """
        try:
            t, node, assign = text.split(":", 2)
            name, raw = assign.split("=", 1)
            tv = float(t)
        except ValueError:
            raise ConfigError("--event", f"expected T:NODE:PARAM=VALUE, got {text!r}") from None
        if not math.isfinite(tv) or tv < 0.0:
            raise ConfigError("--event", f"time must be a finite number >= 0 s, got {t!r}")
        if not name or not node:
            raise ConfigError("--event", f"expected T:NODE:PARAM=VALUE, got {text!r}")
        val: Any
        try:
            val = int(raw)
        except ValueError:
            try:
                val = float(raw)
            except ValueError:
                val = {"true": True, "false": False}.get(raw.lower(), raw)
        if not node.startswith("/"):
            node = "/" + node
        return cls(tv, node, name, val)

    def text(self) -> str:
        """The event as ``T:NODE:PARAM=VALUE``."""
        return f"{self.t:g}:{self.node}:{self.param}={self.value}"


@dataclass
class ClockConductor:
    """Tick scheduling of the simulated clock.

    Parameters
    ----------
    step_ns : int
        Tick period [ns].
    real_time_factor : float
        Simulated seconds per wall second; 0 = lockstep.
    participants : iterable of str
        Nodes that report every tick (waited for at each tick in lockstep).
    observers : iterable of str
        Nodes that must be READY before the first tick and then acknowledge ticks as they
        receive them (DONE) without being waited for at each tick: in lockstep the clock runs at
        most ``observer_lag`` ticks ahead of the slowest observer, so that an observer starved of
        CPU (fin_sim's monitor: the summary and the trajectory digest) never falls further
        behind than its readers' history holds and loses no sample.
    observer_lag : int
        Lockstep: ticks an observer may lag behind the clock (0: observers are not waited for).
    duration_ns : int
        Last simulated time to publish [ns]; 0 = no end.
    events : sequence of ParamEvent
        Run-time parameter changes. In lockstep, :meth:`on_done` holds the tick an event falls
        before (``holding``) until :meth:`events_done`; in real time :meth:`take_events` hands
        them out as their ticks are published.
    stall_timeout : float
        Lockstep: wall seconds a tick may go unacknowledged before :meth:`stalled` reports it.
    """

    step_ns: int
    real_time_factor: float
    participants: Iterable[str]
    observers: Iterable[str] = ()
    duration_ns: int = 0
    ready: set[str] = field(default_factory=set)
    done: dict[int, set[str]] = field(default_factory=dict)
    tick: int = -1
    started_wall: float | None = None
    due_wall: dict[int, float] = field(default_factory=dict)
    lateness: list[float] = field(default_factory=list)
    overruns: int = 0
    finished: bool = False
    last_progress: float = 0.0
    events: Sequence[ParamEvent] = ()
    stall_timeout: float = 5.0
    holding: int | None = None
    observer_lag: int = 0
    observed: dict[str, int] = field(default_factory=dict)
    waiting_observers: bool = False

    def __post_init__(self) -> None:
        self.participants = frozenset(self.participants)
        self.observers = frozenset(self.observers)
        if self.step_ns <= 0:
            raise ValueError("step_ns must be > 0")
        self._events = sorted(self.events, key=lambda e: e.t)
        self._fired: list[ParamEvent] = []

    # -- events -------------------------------------------------------------------------------
    def events_before(self, k: int) -> list[ParamEvent]:
        """Events not yet handed out that fall at or before tick ``k``'s time."""
        t = k * self.step_ns * 1e-9
        return [e for e in self._events if e.t <= t + 1e-12]

    def take_events(self, k: int) -> list[ParamEvent]:
        """Hand out (and forget) the events that fall at or before tick ``k``."""
        due = self.events_before(k)
        self._events = [e for e in self._events if e not in due]
        self._fired += due
        return due

    def events_done(self, now: float) -> list[int]:
        """Lockstep: the held tick's events are applied; return the tick to publish now."""
        k = self.holding
        if k is None:
            return []
        self.holding = None
        return self._publish(k, now)

    @property
    def lockstep(self) -> bool:
        """Whether ticks wait for every participant."""
        return self.real_time_factor == 0.0

    @property
    def everyone(self) -> frozenset[str]:
        """Participants and observers."""
        return frozenset(self.participants) | frozenset(self.observers)

    # -- events -------------------------------------------------------------------------------
    def on_ready(self, node: str, now: float) -> list[int]:
        """A node announced READY; return ``[0]`` when that completes the set (start)."""
        if node not in self.everyone:
            return []
        self.ready.add(node)
        if self.tick < 0 and self.ready >= self.everyone:
            self.started_wall = now
            self.last_progress = now
            return self._publish(0, now)
        return []

    def on_done(self, node: str, stamp_ns: int, now: float) -> list[int]:
        """A participant finished (an observer received) the tick stamped ``stamp_ns``.

        Returns the ticks to publish now.
        """
        if self.tick < 0:
            return []
        k = int(round(stamp_ns / self.step_ns))
        if node in self.observers and node not in self.participants:
            self.observed[node] = max(self.observed.get(node, -1), k)
            if self.waiting_observers and self._observers_allow(self.tick + 1):
                self.waiting_observers = False
                self.last_progress = now
                return self._next(now)
            return []
        if node not in self.participants:
            return []
        got = self.done.setdefault(k, set())
        got.add(node)
        if not got >= set(self.participants):
            return []
        del self.done[k]
        due = self.due_wall.pop(k, None)
        if due is not None:
            self.lateness.append(now - due)
        self.last_progress = now
        if self.lockstep and k == self.tick and not self.finished:
            if not self._observers_allow(k + 1):
                self.waiting_observers = True    # the next observer DONE releases the tick
                return []
            return self._next(now)
        return []

    def _observers_allow(self, k: int) -> bool:
        """Lockstep: whether every observer is close enough behind for tick ``k``."""
        if not (self.lockstep and self.observer_lag > 0):
            return True
        need = k - self.observer_lag
        return all(self.observed.get(o, -1) >= need for o in self.observers)

    def lagging(self) -> list[str]:
        """Observers the clock is waiting for (lockstep, ``observer_lag``)."""
        if not self.waiting_observers:
            return []
        need = self.tick + 1 - self.observer_lag
        return sorted(o for o in self.observers if self.observed.get(o, -1) < need)

    def due_ticks(self, now: float) -> list[int]:
        """Real time: the ticks wall time has reached (counting overruns); lockstep: none."""
        if self.lockstep or self.finished or self.started_wall is None:
            return []
        target = int((now - self.started_wall) * self.real_time_factor * 1e9 // self.step_ns)
        out: list[int] = []
        while self.tick < target and not self.finished:
            if self.tick in self.due_wall:    # not finished by everyone when the next is due
                self.overruns += 1
            out += self._next(now)
        # forget the bookkeeping of ticks that are very late (they count as overruns already)
        for k in [k for k in self.due_wall if k < self.tick - 1000]:
            del self.due_wall[k]
            self.done.pop(k, None)
        return out

    # -- queries ------------------------------------------------------------------------------
    def missing(self, k: int | None = None) -> list[str]:
        """Participants that have not finished tick ``k`` (default: the last published)."""
        k = self.tick if k is None else k
        if self.waiting_observers and k == self.tick:
            return []                  # every participant finished it; the observers hold it
        return sorted(set(self.participants) - self.done.get(k, set()))

    def not_ready(self) -> list[str]:
        """Nodes not READY yet."""
        return sorted(self.everyone - self.ready)

    def stats(self, now: float) -> dict[str, float]:
        """Simulated and wall time, achieved factor, overruns, lateness p50/p99 [ms]."""
        wall = (now - self.started_wall) if self.started_wall is not None else 0.0
        sim = max(self.tick, 0) * self.step_ns * 1e-9
        lat = np.asarray(self.lateness[-2000:]) if self.lateness else np.full(1, np.nan)
        return {"sim_time_s": sim, "wall_time_s": wall,
                "real_time_factor_achieved": sim / wall if wall > 0 else float("nan"),
                "ticks": float(self.tick + 1), "step_overruns": float(self.overruns),
                "lateness_p50_ms": float(np.percentile(lat, 50) * 1e3),
                "lateness_p99_ms": float(np.percentile(lat, 99) * 1e3)}

    # -- internals ----------------------------------------------------------------------------
    def stalled(self, now: float) -> str:
        """Lockstep: why the graph is stalled at wall time ``now`` ("" if it is not)."""
        if not self.lockstep or self.tick < 0 or self.finished or self.holding is not None:
            return ""
        if now - self.last_progress <= self.stall_timeout:
            return ""
        return (f"tick {self.tick} not acknowledged by "
                f"{', '.join(self.missing() or self.lagging())} for "
                f"{now - self.last_progress:.1f} s")

    def _next(self, now: float) -> list[int]:
        nxt = self.tick + 1
        if self.duration_ns > 0 and nxt * self.step_ns > self.duration_ns:
            self.finished = True
            return []
        if self.lockstep and self.events_before(nxt):
            self.holding = nxt            # the node applies them, then events_done()
            return []
        return self._publish(nxt, now)

    def _publish(self, k: int, now: float) -> list[int]:
        self.tick = k
        if not self.lockstep and self.started_wall is not None:
            self.due_wall[k] = self.started_wall + k * self.step_ns * 1e-9 / self.real_time_factor
        else:
            self.due_wall[k] = now
        return [k]
