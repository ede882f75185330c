"""Time-domain simulator: steady state, exactness of ZOH, state round trip, stability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ipmc_fin_ros.physics import FinModel, FinSimulator


def _steady_phasor(sim: FinSimulator, f: float, v0: float, cycles_settle: int, cycles_fit: int):
    """Drive V0 cos(2 pi f t) (sampled at the step midpoints, held) and fit the last cycles."""
    dt = sim.dt
    n_settle = int(round(cycles_settle / f / dt))
    n_fit = int(round(cycles_fit / f / dt))
    k = np.arange(n_settle + n_fit)
    v = v0 * np.cos(2 * math.pi * f * (k + 0.5) * dt)
    blk = sim.step_block(v)
    t, y = blk.time[n_settle:], blk.tip_deflection[n_settle:]
    x = np.column_stack([np.cos(2 * math.pi * f * t), np.sin(2 * math.pi * f * t)])
    a, b = np.linalg.lstsq(x, y, rcond=None)[0]
    return complex(a, -b), blk


@pytest.mark.parametrize(("f", "order"), [(2.8, 1.0), (6.0, 1.0), (2.8, 0.6)])
def test_sine_steady_state_equals_frequency_response(baseline, f: float, order: float) -> None:
    d = baseline.replace(order=order)
    sim = FinSimulator(d, dt=2e-4, reference_frequency=f, blade=False)
    got, _ = _steady_phasor(sim, f, 6.0, cycles_settle=60, cycles_fit=10)
    want = complex(FinModel(d).frequency_response([f], 6.0).tip_deflection[0])
    # residual: midpoint-held sine (O((w dt)^2)) and the decayed transient
    assert abs(got / want - 1) < 1e-4


def test_default_reference_is_first_wet_mode(baseline) -> None:
    sim = FinSimulator(baseline, dt=1e-3, blade=False)
    assert sim.reference_frequency == pytest.approx(FinModel(baseline).natural_frequencies()[0])


@pytest.mark.parametrize("n", [20, 100, 700])   # recursion, one tick-sized block, 256-blocks
def test_block_equals_single_steps(baseline, n: int) -> None:
    rng = np.random.default_rng(1)
    v = rng.uniform(-6, 6, n)
    a = FinSimulator(baseline, dt=1e-3)
    b = FinSimulator(baseline, dt=1e-3)
    blk = a.step_block(v, speed=0.1)
    singles = [b.step(x, speed=0.1) for x in v]
    np.testing.assert_allclose(
        blk.tip_deflection, [s.tip_deflection for s in singles], rtol=1e-9, atol=1e-15
    )
    np.testing.assert_allclose(blk.thrust, [s.thrust for s in singles], rtol=1e-7, atol=1e-13)
    assert blk.time[-1] == pytest.approx(n * 1e-3)


def test_linear_in_voltage_time_domain(baseline) -> None:
    v = np.sin(np.linspace(0, 40, 3000))
    a = FinSimulator(baseline, dt=1e-3, blade=False).step_block(2 * v)
    b = FinSimulator(baseline, dt=1e-3, blade=False).step_block(6 * v)
    np.testing.assert_allclose(b.tip_deflection, 3 * a.tip_deflection, rtol=1e-10, atol=1e-16)


def test_state_round_trip_is_bit_exact(baseline) -> None:
    sim = FinSimulator(baseline, dt=1e-3)
    f = sim.reference_frequency
    v = 6 * np.cos(2 * math.pi * f * np.arange(1500) * 1e-3)
    sim.step_block(v[:700], speed=0.2)
    st = sim.get_state()
    first = sim.step_block(v[700:], speed=0.2)
    s1 = sim.step(3.0, 0.2)
    sim.set_state(st)
    second = sim.step_block(v[700:], speed=0.2)
    s2 = sim.step(3.0, 0.2)
    for k in (
        "time",
        "tip_deflection",
        "tip_velocity",
        "flapping_angle",
        "thrust",
        "lift",
        "power",
        "thrust_radius",
        "thrust_moment",
    ):
        assert np.array_equal(getattr(first, k), getattr(second, k)), k
    assert s1 == s2
    # the state is a copy: mutating it does not change the simulator
    st["x"][:] = 1.0
    assert not np.array_equal(sim.get_state()["x"], st["x"])


@pytest.mark.parametrize("dt", [1.0, 50.0, 1e4])
def test_zoh_stable_and_exact_at_huge_dt(baseline, dt: float) -> None:
    sim = FinSimulator(baseline, dt=dt, blade=False)
    ad, _ = sim.discrete_matrices
    assert np.max(np.abs(np.linalg.eigvals(ad))) < 1.0
    # one step of a held voltage reaches the static deflection M L^2 / (2 E I), M = d0 E b h V / 2
    d = baseline
    v = 6.0
    m = d.coupling.d0 * d.youngs_modulus * d.chord * d.thickness * v / 2
    static = m * d.length**2 / (2 * d.flexural_rigidity)
    if dt >= 50.0:
        s = sim.step(v)
        assert s.tip_deflection == pytest.approx(static, rel=1e-6)
    blk = sim.step_block(np.full(50, v))
    assert np.all(np.isfinite(blk.tip_deflection))
    assert np.max(np.abs(blk.tip_deflection)) < 2 * static


def test_set_design_keeps_modal_state(baseline) -> None:
    sim = FinSimulator(baseline, dt=1e-3, blade=False)
    sim.step_block(6 * np.cos(np.arange(400) * 0.02))
    x0 = sim.get_state()["x"]
    n = baseline.n_modes
    sim.set_design(baseline.replace(youngs_modulus=1.3 * baseline.youngs_modulus, thickness=0.2e-3))
    x1 = sim.get_state()["x"]
    np.testing.assert_array_equal(x1[: 2 * n], x0[: 2 * n])
    # the new stiffness governs what follows: free decay oscillates at the new wet frequency
    fn_new = FinModel(sim.design).natural_frequencies()[0]
    sim.set_reference_frequency(fn_new)
    blk = sim.step_block(np.zeros(4000))
    y = blk.tip_deflection
    zc = np.nonzero(np.diff(np.sign(y)) != 0)[0]
    period = 2 * np.mean(np.diff(zc)) * sim.dt
    xi = FinModel(sim.design).damping_ratios()[0]
    assert 1 / period == pytest.approx(fn_new * math.sqrt(1 - xi**2), rel=0.02)


def test_set_design_changes_blade_planform(baseline) -> None:
    sim = FinSimulator(baseline, dt=1e-3)
    sim.step_block(np.full(50, 3.0))
    sim.set_design(baseline.replace(length=0.04))
    s = sim.step(3.0, 0.1)
    assert np.isfinite(s.thrust) and 0.0 <= s.thrust_radius <= 0.04


def test_set_parameters_only_controllable(baseline) -> None:
    from ipmc_fin_ros.errors import ConfigError

    sim = FinSimulator(baseline, dt=1e-3, blade=False)
    sim.set_parameters(thickness=0.3e-3, youngs_modulus=0.3e9, length=0.035)
    assert (sim.design.thickness, sim.design.youngs_modulus, sim.design.length) == (
        0.3e-3,
        0.3e9,
        0.035,
    )
    with pytest.raises(ConfigError, match="chord"):
        sim.set_parameters(chord=0.01)
    with pytest.raises(ConfigError, match="thickness"):
        sim.set_parameters(thickness=-1.0)


@pytest.mark.parametrize("speed", [0.0, 0.05])
def test_time_domain_mean_thrust_matches_cycle_mean(baseline, speed: float) -> None:
    # steady sine drive at resonance: the blade forces along the simulated flap average to the
    # blade model's cycle mean for the harmonic flap of the frequency-response amplitude
    m = FinModel(baseline)
    f = m.resonance_frequency()
    n_cyc = 400
    sim = FinSimulator(baseline, dt=1.0 / (f * n_cyc), reference_frequency=f)
    k = np.arange(70 * n_cyc)
    blk = sim.step_block(6.0 * np.cos(2 * math.pi * f * (k + 0.5) * sim.dt), speed)
    thrust_td = float(np.mean(blk.thrust[-10 * n_cyc :]))
    thrust_fd = float(m.mean_thrust(speed, 6.0, f))
    assert abs(thrust_fd) > 1e-7
    assert thrust_td == pytest.approx(thrust_fd, rel=0.02)
