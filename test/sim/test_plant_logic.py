"""fin_plant's pure logic: phase-continuous sine source, the fin wrench (r x F), sample pacing."""

import math

import numpy as np
import pytest

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.sim.plant_logic import SamplePacer, SineSource, fin_wrench, samples_per_tick


def test_sine_is_phase_continuous_across_blocks_and_frequency_changes():
    src = SineSource()
    a = src.samples(2.0, 3.0, 0.1, 1e-3, 10)
    b = src.samples(2.0, 3.0, 0.1, 1e-3, 10)
    t = 1e-3 * np.arange(1, 21)
    assert np.allclose(np.concatenate([a, b]), 0.1 + 2.0 * np.sin(2 * math.pi * 3.0 * t))
    # a frequency change keeps the phase: no jump in voltage larger than one step's slope
    phase_before = src.phase
    c = src.samples(2.0, 5.0, 0.1, 1e-3, 1)
    assert c[0] == pytest.approx(0.1 + 2.0 * math.sin(phase_before + 2 * math.pi * 5.0 * 1e-3))


def test_non_finite_settings_give_zero_volts():
    src = SineSource()
    assert np.all(src.samples(math.nan, 3.0, 0.0, 1e-3, 5) == 0.0)
    assert np.all(src.samples(1.0, math.inf, 0.0, 1e-3, 5) == 0.0)


def test_wrench_is_r_cross_f_for_each_side():
    left = fin_wrench("left", thrust=2.0, lift=0.5, thrust_moment=0.04, thrust_radius=0.02)
    right = fin_wrench("right", thrust=2.0, lift=0.5, thrust_moment=0.04, thrust_radius=0.02)
    assert left.force == right.force == (2.0, 0.0, 0.5)
    # left span at +y: r x F with r = (0, 0.02, 0), F = (2, 0, 0.5) -> (0.01, 0, -0.04)
    r = np.array([0.0, 0.02, 0.0])
    expected = np.cross(r, [2.0, 0.0, 0.5])
    assert np.allclose(left.torque, expected)
    assert np.allclose(right.torque, np.cross(-r, [2.0, 0.0, 0.5]))
    # a symmetric pair has no net yaw or roll moment
    assert left.torque[2] + right.torque[2] == 0.0 and left.torque[0] + right.torque[0] == 0.0
    with pytest.raises(ValueError):
        fin_wrench("middle", 1, 0, 0, 0)


@pytest.mark.parametrize(("tick", "period", "n"), [(0.1, 0.01, 10), (0.05, 0.01, 5),
                                                   (0.01, 0.01, 1), (0.1, 0.1 / 23, 23)])
def test_samples_per_tick_whole_fractions(tick, period, n):
    assert samples_per_tick(tick, period) == n


@pytest.mark.parametrize(("tick", "period"), [(0.1, 0.03), (0.01, 0.02), (0.015, 0.01)])
def test_samples_per_tick_refuses_what_does_not_divide_and_proposes_a_period(tick, period):
    with pytest.raises(ConfigError) as exc:
        samples_per_tick(tick, period)
    assert exc.value.field == "state_period"
    assert "does not divide" in str(exc.value)
    # the proposed period divides the tick
    proposed = float(str(exc.value).split("(e.g. ")[1].split(" s)")[0])
    assert samples_per_tick(tick, proposed) >= 1


def test_sample_pacer_streams_each_burst_over_the_next_tick_in_order():
    p = SamplePacer(fraction=0.8)
    assert p.on_tick(10.0, list(range(10))) == list(range(10))   # no interval known yet
    sent, t = [], 10.1
    sent += p.on_tick(t, list(range(10, 20)))
    assert sent == [10] and p.spacing == pytest.approx(0.008)
    # a timer firing every spacing releases one sample each time, the last at 72 ms
    times = []
    while p.pending:
        t += p.spacing
        out = p.due(t)
        sent += out
        times += [t] * len(out)
    assert sent == list(range(10, 20))
    assert times[-1] - 10.1 == pytest.approx(0.072)


def test_sample_pacer_follows_the_tick_interval_and_never_holds_a_burst_past_a_tick():
    p = SamplePacer(fraction=0.8)
    p.on_tick(0.0, ["x"])
    p.on_tick(0.05, list("abcde"))          # real-time factor 2: ticks 50 ms apart
    assert p.spacing == pytest.approx(0.008)
    assert p.due(0.0581) == ["b"]
    # the next tick comes before the rest left (a stalled timer): they go first, in order
    assert p.on_tick(0.1, list("fgh")) == ["c", "d", "e", "f"]
    assert p.due(1.0) == ["g", "h"] and p.pending == 0
    assert p.on_tick(1.1, ["single"]) == ["single"]        # one sample per tick: no pacing
    with pytest.raises(ValueError):
        SamplePacer(fraction=0.0)
