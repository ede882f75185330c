"""The guidance's model of fins, drives and body against the physics core and the vehicle model;
allocation; the loops' stability."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from guidance_helpers import FISH, model_for

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.guidance.control import (
    LOOP_DELAY_TICKS,
    FinController,
    allocate,
    design_gains,
    yaw_loop_poles,
)
from ipmc_fin_ros.guidance.model import DECAY_FRACTION, guidance_model
from ipmc_fin_ros.physics import FinModel, load_design
from ipmc_fin_ros.vehicle import Vehicle3DOF, load_vehicle_params, terminal_speed

DESIGNS = ("baseline", "gomphosus_varius", "scarus_frenatus", "stethojulis_trilineata")


@pytest.mark.parametrize("design", DESIGNS)
def test_drive_model_is_the_physics_core_at_resonance(design: str) -> None:
    m = model_for(design)
    fm = FinModel(load_design(design))
    f_r, _, a_max = fm.peak_response(6.0)
    xi = fm.damping_ratios()[0]
    d = m.drive
    assert d.resonance_hz == pytest.approx(f_r, rel=1e-12)
    assert d.amplitude_max == pytest.approx(a_max, rel=1e-12)
    assert d.envelope_time_constant == pytest.approx(1.0 / (xi * 2 * math.pi * f_r), rel=1e-12)
    assert d.window == pytest.approx(2.0 / f_r) and d.decay_rate == pytest.approx(
        DECAY_FRACTION / d.envelope_time_constant)
    # the surrogate's voltage law: flap = atan(tan(a_max) V / V_lim) is the core's peak response
    for v in (0.5, 2.0, 4.5):
        assert math.atan(math.tan(a_max) * v / 6.0) == pytest.approx(fm.peak_response(v)[2],
                                                                      rel=1e-9)
    assert m.amplitude_cap == pytest.approx(0.98 * a_max)


def _blade(design: str, a: np.ndarray, u: np.ndarray, n_samples: int = 48) -> np.ndarray:
    m = model_for(design)
    fm = FinModel(load_design(design))
    f = m.thrust_map.frequency_hz
    return np.asarray(fm.blade_model().cycle_mean(a, f, u, n_samples=n_samples,
                                                  shape=fm.span_shape(f)).thrust)


def test_thrust_map_is_the_blade_model_at_its_nodes_and_within_each_cell() -> None:
    """At the tabulated (amplitude, speed) nodes the map is the blade model; between them the
    blade model's thrust is not smooth (each of the 20 elements steps where its flow stops
    reversing), so the honest check is that the interpolation stays within what the blade model
    gives over the cell (no overshoot, no extrapolation) and is exact along the rest column."""
    m = model_for(FISH)
    tm = m.thrust_map
    rng = np.random.default_rng(3)
    i = rng.integers(1, tm.amplitudes.size, 12)
    j = rng.integers(0, 30, 12)
    ref = _blade(FISH, tm.amplitudes[i], tm.speeds[j])
    got = np.array([tm.thrust_at(tm.amplitudes[a], tm.speeds[b]) for a, b in zip(i, j)])
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-15)
    top = float(np.max(tm.thrust[:, 0]))
    for _ in range(15):
        k = int(rng.integers(1, tm.amplitudes.size - 1))
        q = int(rng.integers(1, 30))
        a0, a1 = tm.amplitudes[k], tm.amplitudes[k + 1]
        u0, u1 = tm.speeds[q], tm.speeds[q + 1]
        aa, uu = np.meshgrid(np.linspace(a0, a1, 5), np.linspace(u0, u1, 5))
        true = _blade(FISH, aa.ravel(), uu.ravel())
        # the speed interpolation runs along the advance ratio, so the cell it draws from is the
        # amplitude range scaled by u_j / u (up to a factor 1.2 at this grid): allow that span
        a_lo, a_hi = a0 * u0 / u1, min(a1 * u1 / u0, tm.amplitudes[-1])
        wide = _blade(FISH, np.linspace(a_lo, a_hi, 9)[None, :].repeat(3, 0).ravel(),
                      np.repeat([u0, 0.5 * (u0 + u1), u1], 9))
        lo, hi = min(true.min(), wide.min()), max(true.max(), wide.max())
        got = np.array([tm.thrust_at(x, y) for x, y in zip(aa.ravel(), uu.ravel())])
        assert np.all(got >= lo - 1e-3 * top) and np.all(got <= hi + 1e-3 * top)
    # at rest the column is smooth in amplitude: linear interpolation is within 1 % of the top
    a = np.linspace(m.amplitude_floor, m.drive.amplitude_max, 37)
    got = np.array([tm.thrust_at(x, 0.0) for x in a])
    assert np.max(np.abs(got - _blade(FISH, a, 0.0 * a))) < 0.01 * top
    # the centre of thrust lies on the outer part of the span
    assert 0.5 < tm.centre_of_thrust / load_design(FISH).length < 1.0


def test_the_fish_fins_thrust_grows_with_the_flap_at_rest_and_dips_at_speed() -> None:
    """What the map must carry (docs/guidance.md section 1, docs/blade.md section 2): the pitch is
    passive twist proportional to the flap (10 deg at the 6 V resonant flap), so at rest the
    thrust of every fin -- the fish fins, whose pitch dominates, as the flap-dominated baseline
    strip -- grows with the amplitude from zero: both the stroke and the pitch scale with the
    flap and the forces are at least quadratic in them, so the floor amplitude (5 % of the
    largest) gives well under 1 % of the top thrust. (Under the earlier fixed 10 deg pitch the
    fish fins' floor gave over 30 % of it.) At a cruising speed the thrust is not monotone in the
    amplitude: a larger flap makes the flow over more elements reverse, which resets their lift
    and adds the stroke's drag, so it dips below the floor's before the largest flaps win."""
    fish, base = model_for(FISH), model_for("baseline")
    for m in (fish, base):
        t_floor, t_cap = (m.thrust_map.thrust_at(a, 0.0) for a in (m.amplitude_floor,
                                                                      m.amplitude_cap))
        assert 0.0 < t_floor < 0.01 * t_cap
        a = np.linspace(m.amplitude_floor, m.amplitude_cap, 50)
        assert np.all(np.diff([m.thrust_map.thrust_at(x, 0.0) for x in a]) > 0.0)
    u = 0.6 * fish.max_speed()
    col = fish.thrust_map.at_speed(u)
    lo, hi = col.bounds(fish.amplitude_floor, fish.amplitude_cap)
    assert lo < col.thrust(fish.amplitude_floor) < hi
    # the inverse returns, of the amplitudes giving a thrust, the one nearest the fin's (a thrust
    # between the dip's and the floor's is given on the falling and on the rising branch)
    t_mid = 0.5 * (col.thrust(fish.amplitude_floor) + lo)
    sols = [col.amplitude_for(t_mid, fish.amplitude_floor, fish.amplitude_cap, near)
            for near in (fish.amplitude_floor, fish.amplitude_cap)]
    for a in sols:
        assert col.thrust(a) == pytest.approx(t_mid, rel=1e-9)
    assert sols[0] < sols[1]


def test_a_steady_turn_of_the_model_is_a_steady_state_of_the_vehicle() -> None:
    """The guidance's turn model (sway from the centripetal force, the Munk moment, the yaw
    damping, the surge Coriolis force) against Fossen's 3-DOF vehicle it steers: with the forces
    the model says a steady turn needs, the vehicle stays in that turn."""
    m = model_for(FISH)
    vp = m.vehicle
    us = m.thrust_map.speeds
    u = float(us[np.argmin(np.abs(us - 0.6 * m.max_speed()))])   # a node of the rate table
    r = m.max_yaw_rate(u)
    v = m.steady_sway(u, r)
    assert v * r < 0                                        # skids outwards
    n_fin = m.turn_moment(u, r)
    x_fin = m.surge_drag(u) - m.sway_mass * v * r
    veh = Vehicle3DOF(vp)
    # FLU (u, v, r) -> FRD state; tau in FRD
    veh.set_state({"eta_ned": (0.0, 0.0, 0.0), "nu_frd": (u, -v, -r)})
    for _ in range(50):
        veh.step(0.1, tau_extra=(x_fin, 0.0, -n_fin))
    st = veh.state
    assert st.u == pytest.approx(u, rel=1e-6)
    assert st.v == pytest.approx(v, rel=1e-6)
    assert st.r == pytest.approx(r, rel=1e-6)
    # the turn at the largest steady rate needs all the fins' yaw authority
    assert abs(m.turn_moment(u, r)) == pytest.approx(m.yaw_authority(u), rel=1e-6)
    # above some speed and rate the Munk moment of the sway (~ u v, v ~ u r) outweighs the yaw
    # damping: at the top speed the fins steer against the turn. (With the pitch proportional to
    # the flap the cruise speed, 0.6 x the top, is 3x lower than under the earlier fixed pitch,
    # and there the damping still outweighs it.)
    u_top = float(us[np.argmin(np.abs(us - m.max_speed()))])
    r_top = m.max_yaw_rate(u_top)
    assert m.turn_moment(u_top, r_top) < 0.0 < m.yaw_damping(r_top)


def test_the_largest_yaw_rate_drops_where_the_munk_dip_outgrows_the_fins_and_is_not_smeared(
) -> None:
    """``max_yaw_rate(u)`` is the largest rate below which *every* steady turn is within the
    fins' authority. The turn moment ``N_d(r) - (a_u - a_v) u v_ss`` first dips (the Munk moment
    of the sway, ~ u^2 r, before the quadratic yaw damping takes over), and the dip deepens as
    ``u^2`` while the fins' authority falls with speed: above the speed where the dip reaches
    the authority the largest rate drops to the dip's first crossing (on G. varius, about 5.8
    mm/s under the proportional pitch: from ~0.17 to ~0.04 rad/s). The table must locate that
    jump: interpolating across it from the thrust map's speeds overstated the rate just above it
    by 2x (0.061 instead of 0.034 rad/s at 6 mm/s), which a rate limit then asked the fins for."""
    m = model_for(FISH)
    us = np.linspace(0.02, 1.0, 99) * m.max_speed()
    direct = np.array([m._max_rate_at(float(u)) for u in us])
    table = np.array([m.max_yaw_rate(float(u)) for u in us])
    # the table is the direct computation within its tolerance everywhere (jump included)
    assert np.max(np.abs(table - direct) / direct) < 0.03
    # the jump is physical: below it the dip stays within the authority, above it it does not
    rs = np.geomspace(1e-4, 1.0, 400)
    dip = np.array([min(m.turn_moment(float(u), float(r)) for r in rs) for u in us])
    auth = np.array([m.yaw_authority(float(u)) for u in us])
    inside = -dip < auth
    assert inside[0] and not inside[-1]
    k = int(np.argmin(inside))                           # first speed whose dip exceeds it
    assert inside[:k].all() and not inside[k:].any()
    assert direct[k] < 0.5 * direct[k - 1]               # the largest rate jumps down there
    # below the jump the turn is limited by the damping branch (the moment is +authority),
    # above it by the dip (the moment is -authority)
    for i, sign in ((k - 1, 1.0), (k, -1.0)):
        u = float(us[i])
        assert m.turn_moment(u, float(direct[i])) == pytest.approx(sign * auth[i], rel=1e-3)


def test_the_bare_body_is_directionally_unstable_at_the_rate_the_model_says() -> None:
    """Released straight at the cruise speed with a small yaw rate and no fins, the body turns
    away (the Munk moment of the sideslip the turn makes); the sideslip-yaw motion grows at the
    model's rate (the positive eigenvalue of the linearised sway-yaw equations)."""
    m = model_for(FISH)
    u = 0.6 * m.max_speed()
    lam = m.directional_instability(u)
    assert lam > 0.0
    veh = Vehicle3DOF(m.vehicle)
    veh.set_state({"eta_ned": (0.0, 0.0, 0.0), "nu_frd": (u, 0.0, 1e-7)})
    rs = []
    for _ in range(100):
        # hold the surge (the fins' thrust balancing the drag) to keep the linearisation's u
        veh.step(0.1, tau_extra=(m.surge_drag(veh.state.u), 0.0, 0.0))
        rs.append(abs(veh.state.r))
    growth = math.log(rs[-1] / rs[49]) / 5.0
    # the linearised sway-yaw equations from the same start (v = 0, r = r0): the growing and the
    # decaying mode together, exp(A t) x0 (the decaying one still shows in the first seconds)
    from scipy.linalg import expm

    yv = m.sway_drag(1e-7) / 1e-7
    j, mu, mv = m.yaw_inertia, m.surge_mass, m.sway_mass
    a = np.array([[-yv / mv, -mu * u / mv], [m.munk_coefficient * u / j, -m.yaw_slope(0.0) / j]])
    r5, r10 = (abs((expm(a * t) @ np.array([0.0, 1e-7]))[1]) for t in (5.0, 10.0))
    assert growth == pytest.approx(math.log(r10 / r5) / 5.0, rel=0.02)
    assert max(np.linalg.eigvals(a).real) == pytest.approx(lam, rel=1e-9)


@pytest.mark.parametrize("design", DESIGNS)
def test_speeds_follow_from_the_thrust_and_the_drag(design: str) -> None:
    """Top speed: the best amplitude's thrust against the drag; the open-loop cruise (both fins
    at the cap) is slower where the thrust falls with the flap. Slowest speed with the fins on:
    the least thrust against the drag -- near zero for every fin now that the pitch scales with
    the flap (at the 5 % floor amplitude the thrust is under 1 % of the top, the drag grows at
    least linearly with the speed: under a tenth of the top speed). Under the earlier fixed
    10 deg pitch the fish fins could not go slower than 4.6-8.5 mm/s, and reached 2.3-3.3 cm/s
    on the pitch of a barely flapping fin; now 5.8-8.6 mm/s, faster than the baseline strip."""
    m = model_for(design)
    vp = m.vehicle
    u_top = m.max_speed()
    assert m.surge_drag(u_top) == pytest.approx(2 * m.thrust_range(u_top)[1], rel=1e-6)
    cap = terminal_speed(vp, lambda u: 2 * m.thrust_map.thrust_at(m.amplitude_cap, u),
                         u_max=0.5)
    assert cap <= u_top * (1 + 1e-9)
    u_min = m.min_speed()
    assert m.surge_drag(u_min) == pytest.approx(2 * m.thrust_range(u_min)[0], rel=1e-6)
    if design == "baseline":
        # the README's thrust-drag balance of the default mission (1.9 mm/s)
        assert u_top == pytest.approx(1.9e-3, rel=0.05) and u_min < 0.2 * u_top
    else:
        assert 2.0 * model_for("baseline").max_speed() < u_top < 0.05 and u_min < 0.1 * u_top


def test_allocation_meets_feasible_demands_and_gives_yaw_priority() -> None:
    lev = {"left": 0.05, "right": 0.06}
    rng = np.random.default_rng(11)
    for _ in range(500):
        lo = {s: float(rng.uniform(-1e-6, 2e-6)) for s in lev}
        hi = {s: lo[s] + float(rng.uniform(0.0, 2e-5)) for s in lev}
        x = float(rng.uniform(-2e-5, 5e-5))
        n = float(rng.uniform(-2e-6, 2e-6))
        a = allocate(lev, lo, hi, x, n)
        for s in lev:
            assert lo[s] - 1e-18 <= a.thrust[s] <= hi[s] + 1e-18
        n_lo = lev["right"] * lo["right"] - lev["left"] * hi["left"]
        n_hi = lev["right"] * hi["right"] - lev["left"] * lo["left"]
        if n_lo <= n <= n_hi:
            assert a.yaw_moment == pytest.approx(n, abs=1e-15) and not a.yaw_saturated
        else:
            assert a.yaw_saturated
            assert a.yaw_moment == pytest.approx(n_lo if n < n_lo else n_hi, abs=1e-15)
        if a.surge_saturated == 0:
            assert a.surge_force == pytest.approx(x, abs=1e-15)
        else:
            # surge clipped: one fin at a bound in the direction of the clip
            assert (a.surge_force > x) == (a.surge_saturated < 0)


def _damping(poles: np.ndarray) -> float:
    return float(np.min(-poles.real / np.abs(poles)))


@pytest.mark.parametrize("design", DESIGNS)
def test_the_linearised_sway_yaw_heading_loop_is_stable_at_the_cruise_speed(design: str) -> None:
    """Body (with the Munk moment), drive lag, 3.5-tick delay and the heading / yaw-rate loops at
    the rules' gains, at the guidance's cruise speed (0.6 x the top speed, at most where the
    body's divergence reaches the yaw loop's bandwidth): every pole in the left half plane, with
    a damping ratio of at least 0.3."""
    from guidance_helpers import make_core

    core = make_core("heading:0", design)
    poles = yaw_loop_poles(core.model, core.gains, core.cruise_speed, 0.1)
    assert np.max(poles.real) < 0.0 and _damping(poles) >= 0.3, (poles, core.cruise_speed)
    # the speed loop (PI on M_u s + X'): phase margin >= 60 deg with the actuator
    m, g = core.model, core.gains
    _, k_u = FinController(m, g).proportional_gains(0.0, core.cruise_speed)
    num, den = control.pade(LOOP_DELAY_TICKS * 0.1, 3)
    act = control.tf(num, den) * control.tf([1.0], [m.drive.lag, 1.0])
    mu = m.surge_mass
    loop = (control.tf([mu * k_u, mu * g.speed_bandwidth**2], [1.0, 0.0]) * act
            * control.tf([1.0], [mu, m.surge_slope(core.cruise_speed)]))
    _, pm, _, _ = control.margin(loop)
    assert pm >= 60.0, pm


def test_the_stability_checks_can_fail() -> None:
    """The same loop with the yaw bandwidth four times the rule's is unstable; and the Scarus fin
    (its drive's envelope lags 2.4 s) on a body well above the speed where the body's divergence
    reaches the yaw loop's bandwidth (3x; the divergence grows with the speed) is too. With the
    pitch proportional to the flap the Scarus vehicle's top speed (5.8 mm/s) is below that speed,
    so its stable speed is its top speed; under the earlier fixed pitch it cruised at 2.3x it."""
    from scipy.optimize import brentq

    m = model_for(FISH)
    u = 0.6 * m.max_speed()
    g0 = design_gains(m, 0.1, operating_speed=u)
    g = design_gains(m, 0.1, yaw_rate_bandwidth=4 * g0.yaw_rate_bandwidth, operating_speed=u)
    assert np.max(yaw_loop_poles(m, g, u, 0.1).real) > 0.0
    s = model_for("scarus_frenatus")
    gs = design_gains(s, 0.1)
    bw = gs.yaw_rate_bandwidth
    u_div = brentq(lambda x: s.directional_instability(x) - bw, 1e-6, 1.0)
    assert s.stable_speed(bw) == pytest.approx(min(u_div, s.max_speed()), rel=1e-6)
    assert np.max(yaw_loop_poles(s, gs, 0.6 * s.max_speed(), 0.1).real) < 0.0
    assert np.max(yaw_loop_poles(s, gs, 3.0 * u_div, 0.1).real) > 0.0


def test_model_refuses_a_vehicle_without_a_left_and_right_fin() -> None:
    vp = load_vehicle_params()
    with pytest.raises(ConfigError) as ei:
        guidance_model(load_design(FISH), vp.replace(fins={"left": (0.0, 0.03, 0.0)}), 6.0)
    assert ei.value.field == "fins.right"
    with pytest.raises(ConfigError) as ei:
        guidance_model(load_design(FISH), vp.replace(
            fins={"left": (0.0, -0.03, 0.0), "right": (0.0, -0.03, 0.0)}), 6.0)
    assert ei.value.field == "fins.left"
    with pytest.raises(ConfigError):
        guidance_model(load_design(FISH), vp, 6.0, amplitude_margin=1.5)
