"""Heading and speed control of the fish-fin vehicle on the vehicle model with surrogate fins.

Bands are derived from the gains and the model (the rate-limited slew plus five heading time
constants, the speed loop's bandwidth, the least thrust the fins can give), not fitted to the
runs. Speeds are what the default body reaches with the Gomphosus fin at 6 V, its pitch
proportional to the flap: from a fraction of a mm/s (the floor amplitude's thrust) to 8.4 mm/s;
the guidance cruises at 0.6 x the top speed (5.1 mm/s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from guidance_helpers import FISH, heading_error_deg, make_core, model_for, run, settle_time
from scipy.optimize import brentq

from ipmc_fin_ros.guidance import HeadingSpeedValue
from ipmc_fin_ros.vehicle import WaterCurrent, load_vehicle_params

BAND_DEG = 0.5


def test_heading_step_settles_in_the_predicted_time_without_overshoot_or_oscillation() -> None:
    """30 deg at t = 60 s at the cruise speed. The settling bound is the slew at the yaw-rate
    limit plus five heading time constants 1 / k_psi. At the cruise speed (5.1 mm/s with the
    pitch proportional to the flap) the demand k_psi x 30 deg is below the rate limit, so the
    step is in the heading loop's linear range: once the yaw-rate loop (w_r = 4 k_psi) has taken
    over, the heading error decays as exp(-k_psi t) (a rate loop that does not deliver its demand,
    or the wrong gain, changes that rate)."""
    core, tr = run("heading_step", 400.0)            # 0 deg, then 30 deg at t = 60 s
    g, m = core.gains, core.model
    e = heading_error_deg(tr, math.radians(30.0))
    after = tr.t >= 60.0
    r_lim = g.rate_limit_fraction * m.max_yaw_rate(core.cruise_speed)
    t_pred = 60.0 + math.radians(30.0 - BAND_DEG) / r_lim + 5.0 / g.heading_gain
    ts = settle_time(tr.t[after], e[after], BAND_DEG)
    assert 60.0 < ts <= t_pred, (ts, t_pred)
    # the linear range: the demand never reaches the limit, and the error decays at k_psi
    assert g.heading_gain * math.radians(30.0) < r_lim
    decay = after & (np.abs(e) < 10.0) & (np.abs(e) > 1.0)
    rate = -np.polyfit(tr.t[decay], np.log(np.abs(e[decay])), 1)[0]
    assert rate == pytest.approx(g.heading_gain, rel=0.15)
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
    """No reverse thrust: to slow down the fins go to the amplitude of least thrust at the speed
    (at cruising speeds a partly flapping fin, which drags: 0.3-0.5 a_max) and the body
    decelerates as (m + a_u) u_dot = 2 T_min(u) - X(u), which the model integrates; the guidance
    then holds the new speed."""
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


def test_speed_anti_windup_prevents_the_long_overshoot(tmp_path) -> None:
    """A setpoint 1.3 x the top speed (one the fins cannot give: the diagnostics warn) for 300 s,
    then 0.6 x the top speed, in one heading schedule (a new setpoint would reset the
    integrators). The fins sit at their largest thrust while the speed error persists: without
    anti-windup the speed integrator grows all that time and then holds the fins up for minutes
    after the lower setpoint; with it the body decelerates as the model's least thrust allows
    (M_u u' = 2 T_min(u) - X_d(u), integrated here) and the speed loop settles within three of
    its time constants 1 / w_u. (Near the top speed rather than above it, as under the earlier
    fixed pitch, the thrust margin is too small to wind the integrator up noticeably.)"""
    m = model_for(FISH)
    u1, u2 = 1.3 * m.max_speed(), 0.6 * m.max_speed()
    f = tmp_path / "steps.yaml"
    f.write_text(f"kind: heading\nschedule:\n  - {{t: 0.0, heading_deg: 0.0, speed: {u1}}}\n"
                 f"  - {{t: 300.0, heading_deg: 0.0, speed: {u2}}}\n")
    out = {}
    for aw in (True, False):
        core, tr = run(f"file:{f}", 700.0, anti_windup=aw)
        after = tr.t > 300.0
        err = (tr.u[after] - u2) / u2
        out[aw] = float(np.sum(err > 0.03) * 0.1)           # time above the new setpoint
        if aw:
            u, t_free = float(tr.u[np.searchsorted(tr.t, 300.0)]), 0.0
            while u > 1.03 * u2:
                u += 0.01 * (2 * m.thrust_range(u)[0] - m.surge_drag(u)) / m.surge_mass
                t_free += 0.01
            bound = t_free + 3.0 / core.gains.speed_bandwidth
    assert out[True] < bound
    assert out[False] > 3.0 * bound                          # what it prevents


def test_heading_anti_windup_after_a_saturated_turn() -> None:
    """A 120 deg turn from rest: k_psi x 120 deg is above the rate limit, and the Munk moment
    of the turn's sway needs the fins' counter-moment near their authority, so the allocation
    clips the moment during the turn. With back-calculation the turn ends within the band without
    overshoot; without it the yaw integrator winds up during the turn and, unwinding, carries the
    heading past 120 deg by more than ten bands. (Under the earlier fixed pitch the faster, wider
    turn spun out without anti-windup; with the pitch proportional to the flap the vehicle is
    3x slower, the Munk moment ~ u^2 9x smaller, and the wound-up integrator only overshoots.)"""
    out = {}
    for aw in (True, False):
        _, tr = run("heading:120", 900.0, anti_windup=aw)
        e = heading_error_deg(tr, math.radians(120.0))
        late = tr.t > 600.0
        out[aw] = (float(-np.min(e)), float(np.max(np.abs(e[late]))))
    assert out[True][0] < BAND_DEG and out[True][1] < 0.2 * BAND_DEG
    assert out[False][0] > 10.0 * BAND_DEG                   # what it prevents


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
    """The Munk moment of the sway is cancelled with the measured sway through the water.

    Linearised: at 1.5 x the speed where the bare body's divergence reaches the yaw loop's
    bandwidth the loop is stable only with the cancellation (Scarus, whose slow drive gives the
    lowest bandwidth). With the pitch proportional to the flap that speed (13 mm/s) is above
    every design's 6 V top speed (Scarus: 5.8 mm/s), so the stable speed is the top speed and
    the time-domain check is where a sway is large at a reachable speed: released at rest into a
    cross current of 0.35 x the top speed, the body meets the water broadside (v = -c through
    it) while it accelerates, and the cancellation answers the Munk moment at once, where the
    yaw-rate integral alone must first build it up: the heading error stays under half of what
    it reaches without."""
    s = model_for("scarus_frenatus")
    from ipmc_fin_ros.guidance.control import design_gains, yaw_loop_poles

    g = design_gains(s, 0.1)
    u_b = brentq(lambda u: s.directional_instability(u) - g.yaw_rate_bandwidth, 1e-4, 0.5)
    assert u_b > s.max_speed() and s.stable_speed(g.yaw_rate_bandwidth) == s.max_speed()
    u = 1.5 * u_b
    assert np.max(yaw_loop_poles(s, g, u, 0.1, munk_feedforward=True).real) < 0.0
    assert np.max(yaw_loop_poles(s, g, u, 0.1, munk_feedforward=False).real) > 0.0
    m = model_for(FISH)
    vp = load_vehicle_params().replace(current=WaterCurrent((0.0, 0.35 * m.max_speed())))
    worst = {}
    for ff in (True, False):
        _, tr = run("heading:0", 300.0, vehicle=vp, munk_feedforward=ff)
        worst[ff] = float(np.max(np.abs(heading_error_deg(tr, 0.0))))
    assert worst[True] < 0.5 * worst[False]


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
