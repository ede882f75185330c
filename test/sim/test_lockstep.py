"""Lockstep bookkeeping: steps run only with the previous tick's inputs, in any arrival order."""

import itertools
import random

import pytest

from ipmc_fin_ros.sim.lockstep import (
    InputChannel,
    StepSynchronizer,
    diagnostics_due,
    last_diagnostics_stamp,
)

MS = 1_000_000


def _run(events):
    sync = StepSynchronizer([InputChannel("a"), InputChannel("b")], lockstep=True)
    out = []
    for kind, name, stamp, msg in events:
        steps = sync.on_tick(stamp) if kind == "tick" else sync.on_input(name, stamp, msg)
        out.extend(steps)
    return out


def test_first_tick_needs_no_inputs_and_later_ticks_wait():
    sync = StepSynchronizer([InputChannel("a")], lockstep=True)
    assert [s[0] for s in sync.on_tick(0)] == [0]
    assert sync.on_tick(10 * MS) == []
    assert sync.waiting_for() == ["a"]
    # an input stamped with the wrong tick does not release the step
    assert sync.on_input("a", 5 * MS, "x") == []
    steps = sync.on_input("a", 0, "a0")
    assert [(s[0], s[1], s[2]["a"]) for s in steps] == [(10 * MS, 0, "a0")]


def _random_delivery(rng, n_ticks):
    """An arrival order the protocol allows: ticks in order; an input stamped t_k arrives
    any time after tick k; tick k+1 reaches the node only after it could finish tick k, i.e.
    after both inputs stamped t_(k-1) arrived."""
    events = [("tick", None, 0, None)]
    waiting = []          # inputs published but not yet delivered
    next_tick = 1
    delivered = set()
    waiting += [("in", n, 0, f"{n}0") for n in "ab"]
    while next_tick < n_ticks or waiting:
        can_tick = next_tick < n_ticks and all(
            (n, next_tick - 1) in delivered for n in "ab")
        if can_tick and (not waiting or rng.random() < 0.4):
            events.append(("tick", None, next_tick * 10 * MS, None))
            if next_tick < n_ticks - 1:
                waiting += [("in", n, next_tick * 10 * MS, f"{n}{next_tick}") for n in "ab"]
            next_tick += 1
            continue
        if not waiting:
            break
        e = waiting.pop(rng.randrange(len(waiting)))
        delivered.add((e[1], e[2] // (10 * MS)))
        events.append(e)
    return events


def test_any_delivery_order_gives_the_same_steps():
    rng = random.Random(4)
    results = set()
    for _ in range(200):
        steps = _run(_random_delivery(rng, 5))
        results.add(tuple((s[0], s[1], s[2]["a"], s[2]["b"]) for s in steps))
    assert len(results) == 1
    (steps,) = results
    assert [s[0] for s in steps] == [0, 10 * MS, 20 * MS, 30 * MS, 40 * MS]
    # step k always sees exactly the inputs stamped t_(k-1)
    assert [s[2:] for s in steps[1:]] == [("a0", "b0"), ("a1", "b1"), ("a2", "b2"),
                                          ("a3", "b3")]


def test_real_time_mode_uses_latest_and_never_waits():
    sync = StepSynchronizer([InputChannel("a")], lockstep=False)
    sync.on_tick(0)
    assert [s[0] for s in sync.on_tick(10 * MS)] == [10 * MS]
    sync.on_input("a", 3 * MS, "late")
    (s,) = sync.on_tick(20 * MS)
    assert s[2]["a"] == "late"


def test_optional_input_does_not_block():
    sync = StepSynchronizer([InputChannel("a"), InputChannel("opt", required=False)])
    sync.on_tick(0)
    sync.on_tick(10 * MS)
    steps = sync.on_input("a", 0, "a0")
    assert len(steps) == 1 and steps[0][2]["opt"] is None


def test_repeated_or_backwards_ticks_are_ignored():
    sync = StepSynchronizer([InputChannel("a")])
    sync.on_tick(0)
    assert sync.on_tick(0) == []
    sync.on_input("a", 0, "x")
    sync.on_tick(10 * MS)
    assert sync.on_tick(5 * MS) == []
    assert sync.steps == 2


def test_history_is_bounded():
    ch = InputChannel("a", history=8)
    for k, _ in zip(range(100), itertools.count()):
        ch.add(k, k)
    assert ch.get(99) == 99 and ch.get(10) is None
    assert len(ch._by_stamp) == 8


def _burst(t_end, n, period):
    """The stamps of a peer's burst of ``n`` samples ending at ``t_end``."""
    return [t_end - (n - 1 - i) * period for i in range(n)]


def test_batch_input_hands_over_each_burst_whole_and_once():
    # a plant publishing 5 samples per 50 ms tick; the drive's step k gets the samples stamped
    # in (t_(k-2), t_(k-1)], released only by the last one of the burst
    tick, n, per = 50 * MS, 5, 10 * MS
    sync = StepSynchronizer([InputChannel("s", batch=True)], lockstep=True)
    assert sync.on_tick(0) == [(0, None, {"s": []})]
    assert sync.on_input("s", 0, "s@0") == []          # the tick-0 sample
    assert sync.on_tick(tick) == [(tick, 0, {"s": ["s@0"]})]
    assert sync.on_tick(2 * tick) == []
    stamps = _burst(tick, n, per)
    for st in stamps[:-1]:
        assert sync.on_input("s", st, f"s@{st // MS}") == []   # burst not complete yet
    steps = sync.on_input("s", stamps[-1], f"s@{stamps[-1] // MS}")
    assert steps == [(2 * tick, tick, {"s": [f"s@{st // MS}" for st in stamps]})]
    # early samples of the next burst are kept for the next step, not handed out now
    nxt = _burst(2 * tick, n, per)
    sync.on_input("s", nxt[0], "early")
    steps = sync.on_tick(3 * tick)
    assert steps == []
    for st in nxt[1:]:
        steps += sync.on_input("s", st, st)
    assert steps[0][2]["s"] == ["early"] + nxt[1:]


def test_batch_input_in_real_time_gets_everything_new():
    sync = StepSynchronizer([InputChannel("s", batch=True)], lockstep=False)
    for st in (1, 2, 3):
        sync.on_input("s", st * MS, st)
    assert sync.on_tick(10 * MS)[0][2]["s"] == [1, 2, 3]
    assert sync.on_tick(20 * MS)[0][2]["s"] == []       # nothing new: nothing repeated
    sync.on_input("s", 15 * MS, 15)
    assert sync.on_tick(30 * MS)[0][2]["s"] == [15]


def test_batch_input_counts_what_its_history_lets_go_unhanded():
    # a sensor faster than the history per step: the oldest new samples are lost and counted,
    # the step gets the newest ``history`` of them; samples already handed out are not counted
    sync = StepSynchronizer([InputChannel("s", batch=True, history=4),
                             InputChannel("n", history=4)],
                            lockstep=False)
    for st in range(1, 7):
        sync.on_input("s", st * MS, st)
    assert sync.channels["s"].dropped == 2
    assert sync.on_tick(10 * MS)[0][2]["s"] == [3, 4, 5, 6]
    for st in range(11, 15):     # four more: the history evicts four handed-out ones, no loss
        sync.on_input("s", st * MS, st)
    assert sync.channels["s"].dropped == 2
    for st in range(1, 10):      # a plain input evicting old stamps loses nothing it owes
        sync.on_input("n", st * MS, st)
    assert sync.channels["n"].dropped == 0


def test_batch_steps_do_not_depend_on_how_the_bursts_interleave_with_ticks():
    tick, n, per = 50 * MS, 5, 10 * MS
    ref = None
    rng = random.Random(3)
    for _trial in range(20):
        sync = StepSynchronizer([InputChannel("s", batch=True)], lockstep=True)
        events = [("tick", 0)]
        for k in range(1, 8):
            burst = [("in", st) for st in (_burst(0, 1, per) if k == 1 else
                                           _burst((k - 1) * tick, n, per))]
            # the tick may come before, inside or after the burst (never before the peer
            # finished the previous tick, which the burst's last sample stands for)
            pos = rng.randint(0, len(burst))
            events += burst[:pos] + [("tick", k * tick)] + burst[pos:]
        got = []
        for kind, st in events:
            got += sync.on_tick(st) if kind == "tick" else sync.on_input("s", st, st)
        if ref is None:
            ref = got
        assert got == ref
    assert [len(s[2]["s"]) for s in ref] == [0, 1] + [n] * 6


# -- the periodic diagnostics' stamps -----------------------------------------------------------
@pytest.mark.parametrize("step_ns", [10_000_000, 70_000_000, 100_000_000, 300_000_000,
                                     1_000_000_000])
@pytest.mark.parametrize("final_ns", [0, 950_000_000, 3_000_000_000, 12_345_000_000])
def test_last_diagnostics_stamp_is_where_a_stepped_node_last_publishes(step_ns, final_ns):
    last = None
    for k in range(final_ns // step_ns + 1):       # a node stepped on every tick to final_ns
        if diagnostics_due(k * step_ns, last):
            last = k * step_ns
    assert last == last_diagnostics_stamp(final_ns, step_ns)
    # and it is less than a period (plus a tick) before the end
    assert final_ns - last < 1_000_000_000 + step_ns
