"""Lockstep bookkeeping shared by every stepped node (pure Python, no rclpy).

The simulated clock publishes ticks ``t_k``. A stepped node processes tick ``k`` once it holds, for
each of its inputs, the message stamped ``t_(k-1)`` (lockstep mode) — or simply the newest message
(real-time mode). It then advances its model over ``[t_(k-1), t_k]``, publishes its outputs stamped
``t_k`` and acknowledges. Because every node computes step ``k`` from exactly the outputs of step
``k-1``, two runs with the same parameters produce the same trajectories, whatever order DDS
delivers the messages in.

A *batch* input is a stream that a peer publishes several times per tick (``fin_plant`` publishes
one ``FinState`` per sample, e.g. ten per 100 ms tick): the step gets every message stamped after
the ones it has already had, up to ``t_(k-1)`` in lockstep — the peer publishes its burst in stamp
order and reliable DDS keeps the order of one writer, so the message stamped ``t_(k-1)`` arriving
means the whole burst has.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

#: Stepped nodes publish their diagnostics once per ``DIAGNOSTICS_PERIOD_NS`` of their time.
DIAGNOSTICS_PERIOD_NS = 1_000_000_000


def diagnostics_due(stamp_ns: int, last_ns: int | None) -> bool:
    """Whether a step stamped ``stamp_ns`` publishes the periodic diagnostics.

    The first step does, then the first one a period (less 1 ns) after the last that did. Only
    these steps count (a node's wall-clock fallback does not shift them), so the stamps of a
    lockstep run's diagnostics follow from its ticks alone: see :func:`last_diagnostics_stamp`.

    Parameters
    ----------
    stamp_ns : int
        The step [ns].
    last_ns : int or None
        The last step that published them [ns] (None: none yet).
    """
    return last_ns is None or stamp_ns - last_ns >= DIAGNOSTICS_PERIOD_NS - 1


def last_diagnostics_stamp(final_ns: int, step_ns: int) -> int:
    """Stamp [ns] of the last periodic diagnostics of a node stepped on every tick to ``final_ns``.

    Ticks are ``k * step_ns`` from 0.

    Examples
    --------
    >>> last_diagnostics_stamp(150_000_000_000, 100_000_000)
    150000000000
    >>> last_diagnostics_stamp(2_950_000_000, 300_000_000)  # diagnostics at 0, 1.2, 2.4 s
    2400000000
    """
    last = 0
    while True:
        nxt = -(-(last + DIAGNOSTICS_PERIOD_NS - 1) // step_ns) * step_ns
        if nxt > final_ns:
            return last
        last = nxt


@dataclass
class InputChannel:
    """Messages of one input topic, indexed by their stamp in integer nanoseconds.

    Parameters
    ----------
    name : str
        Topic (for diagnostics).
    required : bool
        Whether the node must wait for this input in lockstep mode.
    history : int
        How many stamps to keep. For a batch input this bounds the messages per step: more
        than ``history`` between two steps and the oldest are lost (counted in ``dropped``).
    batch : bool
        The step receives the list of every message not yet handed out (see the module
        docstring) instead of one message.

    Attributes
    ----------
    dropped : int
        Messages of a batch input that the history let go before a step had them.
    """

    name: str
    required: bool = True
    history: int = 256
    batch: bool = False
    _by_stamp: dict[int, Any] = field(default_factory=dict)
    _order: deque[int] = field(default_factory=deque)
    latest: Any = None
    latest_stamp: int | None = None
    received: int = 0
    consumed_stamp: int | None = None
    dropped: int = 0

    def add(self, stamp_ns: int, msg: Any) -> None:
        """Store ``msg`` under ``stamp_ns`` (a repeat of a stamp replaces the earlier message)."""
        self.received += 1
        if stamp_ns not in self._by_stamp:
            self._order.append(stamp_ns)
        self._by_stamp[stamp_ns] = msg
        if self.latest_stamp is None or stamp_ns >= self.latest_stamp:
            self.latest, self.latest_stamp = msg, stamp_ns
        while len(self._order) > self.history:
            old = self._order.popleft()
            if (self._by_stamp.pop(old, None) is not None and self.batch
                    and (self.consumed_stamp is None or old > self.consumed_stamp)):
                self.dropped += 1

    def get(self, stamp_ns: int) -> Any:
        """Message stamped exactly ``stamp_ns``, or ``None``."""
        return self._by_stamp.get(stamp_ns)

    def take_batch(self, upto_ns: int | None) -> list[Any]:
        """Messages stamped after the last batch and at most ``upto_ns`` (all if None), in order.

        They count as handed out: the next batch starts after them.
        """
        lo = self.consumed_stamp
        stamps = sorted(s for s in self._by_stamp
                        if (lo is None or s > lo) and (upto_ns is None or s <= upto_ns))
        if stamps:
            self.consumed_stamp = stamps[-1]
        return [self._by_stamp[s] for s in stamps]

    def discard_after(self, stamp_ns: int) -> int:
        """Forget messages stamped after ``stamp_ns``; return how many."""
        late = [s for s in self._by_stamp if s > stamp_ns]
        for s in late:
            del self._by_stamp[s]
        if late:
            self._order = deque(s for s in self._order if s <= stamp_ns)
            if self.latest_stamp is not None and self.latest_stamp > stamp_ns:
                keep = max(self._by_stamp, default=None)
                self.latest_stamp = keep
                self.latest = self._by_stamp[keep] if keep is not None else None
        return len(late)

    def discard_before(self, stamp_ns: int) -> None:
        """Forget messages older than ``stamp_ns``."""
        while self._order and self._order[0] < stamp_ns:
            self._by_stamp.pop(self._order.popleft(), None)


class StepSynchronizer:
    """Decide when a stepped node may process a clock tick, and with which inputs.

    Parameters
    ----------
    channels : iterable of InputChannel
        The node's inputs.
    lockstep : bool
        Lockstep (wait for inputs stamped with the previous tick) or real time (latest input).
    max_gap_ns : int, optional
        A tick more than this after the previous one, or any tick before it, is a clock jump:
        refused (not stepped; nothing simulates the gap) and counted in ``jumps`` with
        ``last_jump``. Once ticks continue regularly from the new time (the next tick within
        ``max_gap_ns`` of the refused one), the node re-anchors there (``reanchors``).
    horizon_ns : int, optional
        An input stamped more than this after the newest tick is refused (counted per input in
        ``refused_future``): a message from the future of the clock (another publisher's, a
        wrong clock) must never become "the latest input".

    Attributes
    ----------
    jumps, reanchors : int
        Clock jumps refused; re-anchorings after one.
    last_jump : tuple of int or None
        ``(previous tick, refused tick)`` of the last jump [ns].
    refused_future : dict of str to int
        Inputs refused for a stamp beyond the horizon, per input.

    Examples
    --------
    >>> sync = StepSynchronizer([InputChannel("/a")], lockstep=True)
    >>> sync.on_tick(0)            # the first tick needs no inputs
    [(0, None, {'/a': None})]
    >>> sync.on_tick(10)           # waits: no '/a' stamped 0 yet
    []
    >>> sync.on_input("/a", 0, "msg0")
    [(10, 0, {'/a': 'msg0'})]
    """

    def __init__(self, channels: Iterable[InputChannel], lockstep: bool = True, *,
                 max_gap_ns: int | None = None, horizon_ns: int | None = None) -> None:
        self.channels = {c.name: c for c in channels}
        self.lockstep = lockstep
        self.max_gap_ns = max_gap_ns
        self.horizon_ns = horizon_ns
        self.pending: deque[int] = deque()
        self.last_stamp: int | None = None
        self.steps = 0
        self.jumps = 0
        self.reanchors = 0
        self.last_jump: tuple[int, int] | None = None
        self._anchor: int | None = None
        self.refused_future: dict[str, int] = {n: 0 for n in self.channels}

    @property
    def newest_tick(self) -> int | None:
        """The newest tick accepted [ns] (pending or stepped), or None."""
        if self.pending:
            return self.pending[-1]
        return self.last_stamp

    @property
    def in_jump(self) -> bool:
        """Whether the last tick was refused as a jump and the clock has not settled since."""
        return self._anchor is not None

    def on_tick(self, stamp_ns: int) -> list[tuple[int, int | None, dict[str, Any]]]:
        """Register a clock tick; return the steps that can run now (none for a jump)."""
        newest = self.newest_tick
        if self._anchor is not None:
            gap = stamp_ns - self._anchor
            if 0 < gap <= (self.max_gap_ns or gap):
                # ticks continue regularly from the refused one: start again from there
                self.pending.clear()
                self.last_stamp = self._anchor
                self._anchor = None
                self.reanchors += 1
                for c in self.channels.values():
                    c.discard_before(self.last_stamp)
                self.pending.append(stamp_ns)
                return self._drain()
            if stamp_ns == self._anchor:
                return []
            self._refuse_jump(newest if newest is not None else self._anchor, stamp_ns)
            return []
        if newest is not None:
            if stamp_ns == newest or (stamp_ns < newest and self.max_gap_ns is None):
                return []  # repeated (or, without jump detection, backwards): ignored
            if stamp_ns < newest or (self.max_gap_ns is not None
                                     and stamp_ns - newest > self.max_gap_ns):
                self._refuse_jump(newest, stamp_ns)
                return []
        self.pending.append(stamp_ns)
        if self.horizon_ns is not None:
            limit = stamp_ns + self.horizon_ns
            for name, c in self.channels.items():
                self.refused_future[name] += c.discard_after(limit)
        return self._drain()

    def _refuse_jump(self, prev: int, stamp_ns: int) -> None:
        self.jumps += 1
        self.last_jump = (prev, stamp_ns)
        self._anchor = stamp_ns
        self.pending.clear()

    def on_input(self, name: str, stamp_ns: int, msg: Any) -> list[tuple[int, int | None, dict]]:
        """Register an input message; return the steps that can run now."""
        newest = self.newest_tick
        if (self.horizon_ns is not None and newest is not None
                and stamp_ns > newest + self.horizon_ns):
            self.refused_future[name] += 1
            return []
        self.channels[name].add(stamp_ns, msg)
        return self._drain() if self.pending else []

    def waiting_for(self) -> list[str]:
        """Inputs the next pending tick still waits for (for diagnostics)."""
        if not self.pending or self.last_stamp is None or not self.lockstep:
            return []
        return [n for n, c in self.channels.items()
                if c.required and c.get(self.last_stamp) is None]

    def _drain(self) -> list[tuple[int, int | None, dict[str, Any]]]:
        ready: list[tuple[int, int | None, dict[str, Any]]] = []
        while self.pending:
            stamp = self.pending[0]
            prev = self.last_stamp
            inputs: dict[str, Any]
            if not self.lockstep:  # real time: whatever is newest
                inputs = {n: (c.take_batch(None) if c.batch else c.latest)
                          for n, c in self.channels.items()}
            elif prev is None:
                # the first tick starts from the initial state: in lockstep no input is used
                # (whether a peer's first output has arrived yet is a race)
                inputs = {n: ([] if c.batch else None) for n, c in self.channels.items()}
            else:
                if any(c.required and c.get(prev) is None for c in self.channels.values()):
                    return ready
                inputs = {}
                for n, c in self.channels.items():
                    if c.batch:
                        inputs[n] = c.take_batch(prev)
                    else:
                        m = c.get(prev)
                        inputs[n] = m if m is not None else c.latest
            self.pending.popleft()
            self.last_stamp = stamp
            self.steps += 1
            if prev is not None:
                for c in self.channels.values():
                    c.discard_before(prev)
            ready.append((stamp, prev, inputs))
        return ready
