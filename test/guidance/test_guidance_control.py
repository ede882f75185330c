"""Heading and speed control of the fish-fin vehicle on the vehicle model with surrogate fins.

Bands are derived from the gains and the model (the rate-limited slew plus five heading time
constants, the speed loop's bandwidth, the least thrust the fins can give), not fitted to the
runs. Speeds are what the default body reaches with the Gomphosus fin: from 7.4 mm/s (the least
thrust of its pitching fins) to 2.6 cm/s; the guidance cruises at 0.6 x the top speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from guidance_helpers import FISH, heading_error_deg, make_core, model_for, run, settle_time

from ipmc_fin_ros.guidance import HeadingSpeedValue

BAND_DEG = 0.5


def test_heading_step_settles_in_the_predicted_time_without_overshoot_or_oscillation() -> None:
    core, tr = run("heading_step", 400.0)            # 0 deg, then 30 deg at t = 60 s
    g, m = core.gains, core.model
    e = heading_error_deg(tr, math.radians(30.0))
    after = tr.t >= 60.0
    # the slew at the yaw-rate limit at the speed it turns at, then the heading loop's approach
    mid = (tr.t > 70.0) & (tr.t < 110.0)
    u_turn = float(np.mean(tr.u[mid]))
    r_lim = g.rate_limit_fraction * m.max_yaw_rate(u_turn)
    t_pred = 60.0 + math.radians(30.0 - BAND_DEG) / r_lim + 5.0 / g.heading_gain
    ts = settle_time(tr.t[after], e[after], BAND_DEG)
    assert 60.0 < ts <= t_pred, (ts, t_pred)
    # the slew is at the yaw-rate limit (not slower: the rate loop delivers it)
    assert np.mean(tr.r[mid]) == pytest.approx(r_lim, rel=0.05)
    # no overshoot beyond the band, and no sustained oscillation once settled
    assert -np.min(e[after]) < BAND_DEG
    late = tr.t > ts + 50.0
    assert np.max(np.abs(e[late])) < 0.2 * BAND_DEG
    assert np.max(np.abs(tr.r[late])) < 0.1 * r_lim
    # before the step it held 0 deg
    before = (tr.t > 20.0) & (tr.t < 60.0)
    assert np.max(np.abs(np.degrees(tr.yaw[before]))) < 0.1 * BAND_DEG


@pytest.mark.parametrize("design", ["gomphosus_varius", "stethojulis_trilineata"])
def test_heading_step_on_the_fish_fins_settles(design: str) -> None:
    """From rest: the time the speed needs (three speed-loop time constants; the yaw-rate limit
    is higher while the vehicle is slower), the slew at the cruise speed's rate limit and five
    heading time constants. (Not the Scarus fin: its drive's envelope lags 2.4 s, its stable
    speed, 8.4 mm/s, is barely above the 4.6 mm/s its least thrust holds, and from rest its speed
    and heading swing: docs/guidance.md, open points.)"""
    core, tr = run("heading:20", 600.0, design=design)
    g, m = core.gains, core.model
    e = heading_error_deg(tr, math.radians(20.0))
    r_lim = g.rate_limit_fraction * m.max_yaw_rate(core.cruise_speed)
    t_pred = 3.0 / g.speed_bandwidth + math.radians(20.0) / r_lim + 5.0 / g.heading_gain
    assert settle_time(tr.t, e, BAND_DEG) <= t_pred
    assert -np.min(e) < BAND_DEG


def _feasible(fraction: float) -> float:
    core = make_core("heading:0")
    lo, hi = core.min_speed, min(core.max_speed, core.stable_speed)
    return lo + fraction * (hi - lo)


@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.9])
def test_speed_setpoint_is_held_within_the_band(fraction: float) -> None:
    """Setpoints across what the fins can hold (from the least thrust's speed to the top speed).
    The mean within 0.5 % after eight speed-loop time constants; every tick within that plus the
    swing the fins' thrust ripple drives: the instantaneous thrust oscillates at 2 f with the
    blade model's half peak-to-peak R (the map's ripple); its mean over a tick of n = 2 f dt
    periods is R |sin(pi n) / (pi n)| and, sampled at the tick, aliases to f_a = |2 f - 20 Hz|
    = 2.48 Hz: the two fins in phase swing the body by 2 R |sinc| / ((m + a_u) 2 pi f_a)."""
    u_d = _feasible(fraction)
    core, tr = run("heading:0", 300.0, speed=u_d)
    m = core.model
    err = (tr.u - u_d) / u_d
    late = tr.t > 8.0 / core.gains.speed_bandwidth
    f2 = 2.0 * m.drive.resonance_hz
    n = f2 * 0.1
    f_a = abs(f2 - round(f2 / 10.0) * 10.0)
    a_op = float(np.mean(tr.amplitude["left"][late]))
    ripple = m.thrust_map.ripple_at(a_op, u_d) * abs(math.sin(math.pi * n) / (math.pi * n))
    swing = 2.0 * ripple / (m.surge_mass * 2.0 * math.pi * f_a) / u_d
    assert abs(np.mean(err[late])) < 0.005
    assert np.max(np.abs(err[late])) < 0.005 + swing
    assert np.max(err) < 0.005 + swing              # no overshoot on the way up


def test_a_lower_speed_is_reached_with_the_least_thrust_without_undershoot() -> None:
    """Forward thrust at any amplitude: to slow down the fins go to the amplitude of least thrust
    at the speed (at cruising speeds the largest) and the body decelerates as (m + a_u) u_dot =
    2 T_min(u) - X(u), which the model integrates; the guidance then holds the new speed."""
    m = model_for(FISH)
    u1, u2 = _feasible(0.9), _feasible(0.2)
    core, tr = run("heading:0", 400.0, speed=u1,
                   events=((150.0, "setpoint", HeadingSpeedValue(0.0, u2)),))
    after = tr.t > 150.5
    # the model's deceleration, from when both fins flap at the least thrust's amplitude (the
    # commands reach the fins 0.4 s after the setpoint, the flap follows over the envelope's lag)
    col = m.thrust_map.at_speed(u1)
    t_min = col.bounds(m.amplitude_floor, m.amplitude_cap)[0]
    a_min = col.amplitude_for(t_min, m.amplitude_floor, m.amplitude_cap, m.amplitude_cap)
    there = (tr.t > 150.0) & (tr.amplitude["left"] > 0.95 * a_min) & (
        tr.amplitude["right"] > 0.95 * a_min)
    i0 = int(np.nonzero(there)[0][0])
    assert tr.t[i0] < 153.0
    u, t = float(tr.u[i0]), float(tr.t[i0])
    pred = {}
    while t < 175.0:
        u += 0.01 * (2 * m.thrust_range(u)[0] - m.surge_drag(u)) / m.surge_mass
        t += 0.01
        pred[round(t, 2)] = u
    checked = 0
    for t1 in (157.0, 160.0, 165.0):
        i = int(np.argmin(np.abs(tr.t - t1)))
        if pred[t1] > u2 * 1.05:                      # still decelerating freely
            assert tr.u[i] == pytest.approx(pred[t1], rel=0.05)
            checked += 1
    assert checked >= 2
    err = (tr.u[after] - u2) / u2
    assert np.min(err) > -0.03
    assert abs(np.mean(err[tr.t[after] > 330.0])) < 0.005


def test_speed_anti_windup_prevents_the_long_overshoot() -> None:
    """A setpoint near the top speed keeps the fins at their largest thrust for a minute:
    without anti-windup the integrator grows all that time and the speed overshoots."""
    u_d = 0.95 * min(model_for(FISH).max_speed(), make_core("heading:0").stable_speed)
    out = {}
    for aw in (True, False):
        _, tr = run("heading:0", 600.0, speed=u_d, anti_windup=aw)
        err = (tr.u - u_d) / u_d
        out[aw] = (float(np.max(err)), float(np.sum(err > 0.015) * 0.1))
    assert out[True][0] < 0.015 and out[True][1] == 0.0
    assert out[False][0] > 0.03 and out[False][1] > 30.0     # what it prevents


def test_heading_anti_windup_after_a_saturated_turn() -> None:
    """A 120 deg turn at the default rate limit (0.8 of the steady maximum): the Munk moment of
    the turn's sway needs the fins' counter-moment near their authority, so the allocation clips
    the moment for much of the turn. With back-calculation the turn ends within the band; without
    it the yaw integrator winds up during the turn, the fins cannot unwind it against the body's
    divergence, and the vehicle spins out (it does not come back to 120 deg)."""
    out = {}
    for aw in (True, False):
        _, tr = run("heading:120", 900.0, anti_windup=aw)
        e = heading_error_deg(tr, math.radians(120.0))
        late = tr.t > 600.0
        out[aw] = (float(-np.min(e)), float(np.max(np.abs(e[late]))))
    assert out[True][0] < BAND_DEG and out[True][1] < 0.2 * BAND_DEG
    assert out[False][1] > 90.0


def test_integral_action_removes_the_heading_error_of_an_unequal_pair_of_fins() -> None:
    """The left fin gives 30 % less thrust than the guidance's model (e.g. a stiffer or worn
    strip): a steady yaw moment the model does not know. Without integral action the heading
    settles at the error the cascade's stiffness predicts (no sway in the steady state, so no
    Munk moment); with it, at zero."""
    res = {}
    for integral in (True, False):
        core, tr = run("heading:0", 600.0, thrust_scale={"left": 0.7},
                       **{"heading.integral": integral})
        late = tr.t > 450.0
        res[integral] = (float(np.mean(heading_error_deg(tr, 0.0)[late])), core, tr)
    e_i, _, _ = res[True]
    e_p, core, tr = res[False]
    m = core.model
    late = tr.t > 450.0
    # the moment the model does not know: in the steady state (no turn, no sway) the fins' true
    # moment on the body is zero, so it is minus what the model says the commands give; the
    # cascade's stiffness (N_d' + J k_r) k_psi turns it into the heading offset
    u = tr.u[late]
    model_n = np.array([m.levers["right"] * m.thrust_map.thrust_at(ar, uu)
                        - m.levers["left"] * m.thrust_map.thrust_at(al, uu) for al, ar, uu in zip(
                            tr.amplitude_command["left"][late],
                            tr.amplitude_command["right"][late], u)])
    delta = -float(np.mean(model_n))
    assert delta > 0.0                    # the weak left fin turns the body counter-clockwise
    assert abs(float(np.mean(tr.r[late]))) < 1e-3 * core.gains.yaw_rate_limit   # no turn
    k_r, _ = core.controller.proportional_gains(0.0)
    e_pred = -math.degrees(delta / ((m.yaw_slope(0.0) + m.yaw_inertia * k_r)
                                    * core.gains.heading_gain))
    assert e_p == pytest.approx(e_pred, rel=0.15)
    assert abs(e_p) > 0.1
    assert abs(e_i) < 0.01 * abs(e_p)


def test_the_munk_feedforward_keeps_a_faster_body_in_hand() -> None:
    """The Munk moment of the sway is cancelled with the measured sway through the water. Where
    the guidance cruises (divergence at most the yaw loop's bandwidth) the loop is stable either
    way; at 1.5 x that divergence the linearised loop is stable only with the cancellation, and
    the Scarus fin (whose stable speed is 8.4 mm/s) told to hold 12.6 mm/s through a 30 deg step
    ends closer to its heading with it than without."""
    s = model_for("scarus_frenatus")
    from ipmc_fin_ros.guidance.control import design_gains, yaw_loop_poles

    g = design_gains(s, 0.1)
    u = 1.5 * s.stable_speed(g.yaw_rate_bandwidth)
    assert np.max(yaw_loop_poles(s, g, u, 0.1, munk_feedforward=True).real) < 0.0
    assert np.max(yaw_loop_poles(s, g, u, 0.1, munk_feedforward=False).real) > 0.0
    late = {}
    for ff in (True, False):
        _, tr = run("heading_step", 400.0, design="scarus_frenatus", speed=u, munk_feedforward=ff)
        e = heading_error_deg(tr, math.radians(30.0))
        late[ff] = float(np.max(np.abs(e[tr.t > 300.0])))
    assert late[True] < 0.5 * late[False]


def test_heading_setpoint_wraps_the_short_way_round() -> None:
    """From east to 170 deg is a left turn; to -170 deg a right turn (ENU, counter-clockwise
    positive): the yaw rate has the sign of the shorter way throughout the turn (from 5 s, when
    the fins' moment has built up, while the error exceeds 5 deg), and the turn ends there.
    (With the pitch proportional to the flap the vehicle cruises 3x slower and turns faster
    than under the earlier fixed pitch: the turn is over within 60 s, so the window is the
    turn's, not a fixed 60-120 s.)"""
    for target, sign in ((170.0, 1.0), (-170.0, -1.0)):
        _, tr = run(f"heading:{target}", 120.0)
        e = heading_error_deg(tr, math.radians(target))
        mid = (tr.t > 5.0) & (np.abs(e) > 5.0)
        assert np.count_nonzero(mid) > 100          # a turn of more than 10 s
        assert np.all(np.sign(tr.r[mid]) == sign)
        assert abs(e[-1]) < BAND_DEG
