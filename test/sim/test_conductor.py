"""sim_clock scheduling (ClockConductor): lockstep waits for everyone, real time counts overruns."""

import pytest

from ipmc_fin_ros.sim.conductor import ClockConductor

MS = 1_000_000


def lockstep(duration_ms=30):
    return ClockConductor(step_ns=10 * MS, real_time_factor=0.0, participants=["a", "b"],
                          observers=["mon"], duration_ns=duration_ms * MS)


def test_no_tick_until_every_participant_and_observer_is_ready():
    c = lockstep()
    assert c.on_ready("a", 0.0) == [] and c.on_ready("b", 0.0) == []
    assert c.not_ready() == ["mon"]
    assert c.on_ready("stranger", 0.0) == []
    assert c.on_ready("mon", 0.1) == [0]
    assert c.on_ready("a", 0.2) == []          # READY again after the start: nothing


def test_lockstep_publishes_the_next_tick_only_when_all_participants_are_done():
    c = lockstep(duration_ms=30)
    for n in ("a", "b", "mon"):
        c.on_ready(n, 0.0)
    assert c.on_done("a", 0, 0.01) == []
    assert c.on_done("a", 0, 0.011) == []      # a duplicate changes nothing
    assert c.missing() == ["b"]
    assert c.on_done("mon", 0, 0.012) == []    # observers are not participants
    assert c.on_done("b", 0, 0.02) == [1]
    out = []
    for k in (1, 2, 3):
        c.on_done("b", k * 10 * MS, 0.0)
        out += c.on_done("a", k * 10 * MS, 0.0)
    # ticks 0..3 cover the 30 ms duration; tick 4 would pass it
    assert out == [2, 3] and c.finished
    assert c.stats(1.0)["ticks"] == 4


def test_real_time_ticks_follow_wall_time_and_count_overruns():
    c = ClockConductor(step_ns=10 * MS, real_time_factor=2.0, participants=["a"])
    assert c.on_ready("a", 100.0) == [0]
    # tick 0 completes 1 ms after it was due
    c.on_done("a", 0, 100.001)
    # wall 12 ms later at x2 = 24 ms simulated: ticks 1 and 2 are due
    assert c.due_ticks(100.012) == [1, 2]
    # tick 1 was still unfinished when tick 2 was published: one overrun
    assert c.overruns == 1
    c.on_done("a", 20 * MS, 100.013)            # tick 2 done 3 ms after its due time (10 ms)
    c.on_done("a", 10 * MS, 100.014)            # tick 1 done late (due at 5 ms)
    assert c.due_ticks(100.0149) == []          # 29.8 ms simulated: tick 3 not due yet
    assert c.due_ticks(100.0151) == [3]         # 30.2 ms simulated
    assert c.overruns == 1
    st = c.stats(100.0151)
    assert st["lateness_p50_ms"] == pytest.approx(3.0, abs=1e-6)
    assert sorted(round(x * 1e3, 6) for x in c.lateness) == [1.0, 3.0, 9.0]


def test_lockstep_has_no_wall_clock_ticks():
    c = lockstep()
    for n in ("a", "b", "mon"):
        c.on_ready(n, 0.0)
    assert c.due_ticks(1e6) == []
    with pytest.raises(ValueError):
        ClockConductor(step_ns=0, real_time_factor=0.0, participants=[])


def test_lockstep_runs_at_most_observer_lag_ticks_ahead_of_an_observer():
    """A starved observer (fin_sim's monitor) holds the clock instead of losing samples."""
    c = ClockConductor(step_ns=10 * MS, real_time_factor=0.0, participants=["a"],
                       observers=["mon"], observer_lag=3)
    for n in ("a", "mon"):
        c.on_ready(n, 0.0)
    published = [0]
    for k in range(2):          # ticks 1, 2: at most 3 ahead of the observer (nothing yet: -1)
        published += c.on_done("a", k * 10 * MS, 0.0)
    assert published == [0, 1, 2]
    assert c.on_done("a", 2 * 10 * MS, 0.0) == []   # tick 3 would be 4 ahead: held
    assert c.waiting_observers and c.lagging() == ["mon"] and c.missing() == []
    assert c.on_done("mon", 0, 0.0) == [3]          # the observer got tick 0: released
    assert c.on_done("a", 3 * 10 * MS, 0.0) == []   # tick 4 needs the observer at tick 1
    assert c.on_done("mon", 3 * 10 * MS, 0.0) == [4]
    # without a lag the observer is never waited for
    free = ClockConductor(step_ns=10 * MS, real_time_factor=0.0, participants=["a"],
                          observers=["mon"])
    for n in ("a", "mon"):
        free.on_ready(n, 0.0)
    assert [t for k in range(10) for t in free.on_done("a", k * 10 * MS, 0.0)] == list(
        range(1, 11))


def test_a_stall_names_the_observer_the_clock_waits_for():
    c = ClockConductor(step_ns=10 * MS, real_time_factor=0.0, participants=["a"],
                       observers=["mon"], observer_lag=1, stall_timeout=1.0)
    for n in ("a", "mon"):
        c.on_ready(n, 0.0)
    c.on_done("a", 0, 0.0)
    assert c.on_done("a", 10 * MS, 0.0) == []
    assert "mon" in c.stalled(5.0)
