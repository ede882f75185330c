"""Waypoints, a cross current, station keeping (fish fin, default body, surrogate fins)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from guidance_helpers import heading_error_deg, model_for, run

from ipmc_fin_ros.guidance import waypoint_arrivals
from ipmc_fin_ros.vehicle import WaterCurrent, load_vehicle_params

FISH_CAP = model_for("gomphosus_varius").amplitude_cap
#: The Gomphosus vehicle's model top speed [m/s] (8.4 mm/s at 6 V): the currents below are
#: fractions of it (a current the fins cannot swim against cannot be held or crossed).
FISH_TOP = model_for("gomphosus_varius").max_speed()


def current(east: float, north: float) -> object:
    return load_vehicle_params().replace(current=WaterCurrent((east, north)))


def test_three_point_mission_reaches_every_point_then_stops() -> None:
    """``config/missions/triangle`` (1.5 m legs at the cruise speed, the default acceptance
    radius): 5.1 m at 5.1 mm/s is some 1000 s. The default radius is the larger of the turning
    radius and 4 U / k_psi (the path loop a factor four below the heading loop): at the fish
    fin's 5.1 mm/s the latter, 19 cm (with the 5 cm turning radius the vehicle weaved -50..+65 deg
    about the legs and passed the second point outside its radius)."""
    core, tr = run("triangle", 1300.0)
    wps = core.waypoints()
    u = core.cruise_speed
    r = max(core.turn_radius(u), 4.0 * u / core.gains.heading_gain)
    assert r > 3.0 * core.turn_radius(u)
    assert wps == [(1.5, 0.0, r), (1.5, 1.5, r), (0.0, 0.0, r)]
    res = waypoint_arrivals(tr.t, tr.x, tr.y, wps)
    assert [r["reached"] for r in res] == [True, True, True]
    assert all(r["miss_distance_m"] < r["radius_m"] for r in res)
    times = [r["arrival_time_s"] for r in res]
    assert times == sorted(times)
    # the guidance's own account agrees with the track's
    arr = core.arrivals()
    assert [a["reached"] for a in arr] == [True, True, True]
    np.testing.assert_allclose([a["time_s"] for a in arr], times, atol=0.25)
    # after the last point the fins are off (end: stop)
    after = tr.t > times[-1] + 1.0
    assert np.all(tr.amplitude_command["left"][after] == 0.0)
    assert np.all(tr.amplitude_command["right"][after] == 0.0)


def test_waypoints_are_reached_in_a_cross_current_after_the_drives_identify() -> None:
    """A cross current of a fifth of the cruise speed (1 mm/s across the 5.1 mm/s first leg)
    and 15 s without thrust while the drives identify their resonance: still every point within
    its radius."""
    c = 0.2 * 0.6 * FISH_TOP                                # the cruise speed: 0.6 x the top
    core, tr = run("two_points", 600.0, vehicle=current(0.0, c), start_delay=15.0)
    assert core.cruise_speed == pytest.approx(0.6 * FISH_TOP)
    res = waypoint_arrivals(tr.t, tr.x, tr.y, core.waypoints())
    assert [r["reached"] for r in res] == [True, True]
    # while the drives were silent the water carried the body sideways, through its sway drag
    # alone: M_v v_r' = -Y(v_r) from v_r = -c (at rest over ground), drift = int (c + v_r) dt
    m = core.model
    v_r, y = -c, 0.0
    for _ in range(1500):
        y += 0.01 * (c + v_r)
        v_r -= 0.01 * m.sway_drag(v_r) / m.sway_mass
    i = int(np.argmin(np.abs(tr.t - 15.0)))
    assert tr.y[i] == pytest.approx(y, rel=0.05)


def test_cross_current_heading_holds_where_the_open_loop_mission_drifts() -> None:
    """Released at rest over ground into a 3 mm/s cross current, the body feels the Munk moment
    while the water accelerates it sideways, and the bare body is directionally unstable: the
    open-loop cruise is turned away and keeps turning, the heading mission holds its heading
    (the yaw-rate integral and the Munk cancellation with the measured sway through the water).
    Both drift with the water: a heading is not a track."""
    vp = current(0.0, 0.003)
    _, open_loop = run("cruise", 300.0, vehicle=vp, mission_amplitude=FISH_CAP)
    core, closed = run("heading:0", 300.0, vehicle=vp)
    e_open = heading_error_deg(open_loop, 0.0)
    e_closed = heading_error_deg(closed, 0.0)
    late = closed.t > 150.0
    assert np.max(np.abs(e_open[late])) > 10.0
    assert np.max(np.abs(e_closed[late])) < 0.5
    for tr in (open_loop, closed):
        assert tr.y[-1] > 0.5 * 0.003 * 300.0


def test_integral_line_of_sight_removes_the_cross_track_offset_of_a_current() -> None:
    """Following an eastward leg at the cruise speed U (5.1 mm/s) in a northward current of a
    fifth of it, plain line of sight settles where the crab it needs, asin(c / U), equals atan(e
    / Delta): e = Delta tan(asin(c / U)) to the left (1 cm with the 5 cm lookahead). The ILOS
    integral learns the crab and brings e to zero: linearised, e'' + (U / Delta) e' + k U^2 /
    Delta^2 e = 0 (sigma = k U), whose envelope decays with the time constant 2 Delta / U
    whatever k; three of them after the leg starts (and the 16 s the drives identify, and the
    speed's rise, three surge-loop time constants) the offset is e^-3 = 5 % of plain LOS's, so
    under a tenth."""
    U = 0.6 * FISH_TOP
    c = 0.2 * U
    leg = "waypoints:" + str(_leg_file())
    res = {}
    for k in (0.0, 0.5):
        core, tr = run(leg, 700.0, vehicle=current(0.0, c), **{"los.integral_gain": k})
        assert core.cruise_speed == pytest.approx(U)
        t0 = 16.0 + 3.0 / core.gains.speed_bandwidth + 3.0 * 2.0 * core.lookahead / U
        late = (tr.t > t0) & (tr.t < 650.0)
        assert np.count_nonzero(late) > 1000
        res[k] = (float(np.mean(tr.y[late])), core, tr, late)
    e_los, core, tr, late = res[0.0]
    u = float(np.mean(np.hypot(tr.u[late], tr.v[late])))     # the speed over ground
    u_w = math.sqrt(u * u + c * c)                            # ... through the water
    e_pred = core.lookahead * math.tan(math.asin(c / u_w))
    assert e_los == pytest.approx(e_pred, rel=0.2)
    assert abs(res[0.5][0]) < 0.1 * e_los


def _leg_file():  # one long eastward leg at the cruise speed (700 s would cover 3.5 m)
    import tempfile
    from pathlib import Path

    p = Path(tempfile.mkdtemp(prefix="guidance_leg_")) / "leg.yaml"
    p.write_text("acceptance_radius: 0.3\nend: stop\nwaypoints:\n  - [5.0, 0.0]\n")
    return p


@pytest.mark.parametrize("bearing_deg", [0.0, 9.5])
def test_station_keeping_faces_into_the_current_and_holds_the_point(bearing_deg: float) -> None:
    """With forward thrust only, holding a point in a current means pointing into it and
    swimming at the water's speed: the heading settles against the current and the position
    within the radius. The current is 0.45 x the top speed (3.8 mm/s: what the fins can swim
    against with a margin for steering; above about 0.7 x the top speed the Munk moment of the
    approach's sideslip outgrows the fins' yaw authority, docs/guidance.md), from ahead and from
    9.5 deg off the bow of the vehicle released at rest over ground. Late: after the 1 m
    approach at the water's speed (some 260 s) and eight surge time constants (8 x 39 s)."""
    speed = 0.45 * FISH_TOP
    east = -speed * math.cos(math.radians(bearing_deg))
    north = speed * math.sin(math.radians(bearing_deg))
    core, tr = run("station", 1000.0, vehicle=current(east, north))
    radius = core.spec.resolved_waypoints(core.acceptance_radius, core.cruise_speed)[0].radius
    t_late = 1.0 / speed + 8.0 * core.surge_time_constant
    assert t_late < 700.0
    late = tr.t > t_late
    d = np.hypot(tr.x - 1.0, tr.y)
    assert np.all(d[late] < radius)
    upstream = math.atan2(-north, -east)
    err = np.degrees(np.angle(np.exp(1j * (tr.yaw[late] - upstream))))
    assert np.max(np.abs(err)) < 10.0
    # swimming at the water's speed: the thrust is that of the drag at |current|
    m = core.model
    thrust = np.mean(tr.thrust["left"][late] + tr.thrust["right"][late])
    assert thrust == pytest.approx(m.surge_drag(math.hypot(east, north)), rel=0.1)


def test_station_keeping_backs_onto_a_point_behind_it_in_a_current_at_an_angle() -> None:
    """Past the point (it is behind the vehicle along its hold line) the law backs towards it
    over ground, u_d = e_a / tau_u < 0, on the hold line's line of sight. In a current 9.5 deg
    off the bow the swim's direction sets the sideways drift over ground (c sin of the angle
    between the heading and the water, 0.3 mm/s for 4.7 deg in 3.8 mm/s), so a frozen heading
    with u_d = 0 holds the body level with the point and lets it drift sideways for ever (0.2 m
    in 700 s). A short lookahead (5 cm, one turning radius) makes the approach overshoot the
    point and enter that branch."""
    speed = 0.45 * FISH_TOP
    vp = current(-speed * math.cos(math.radians(9.5)), speed * math.sin(math.radians(9.5)))
    core, tr = run("station", 1000.0, vehicle=vp, **{"los.lookahead": 0.05})
    assert "coast" in tr.mode                                # it did get past the point
    d = np.hypot(tr.x - 1.0, tr.y)
    assert np.max(d[tr.t > 600.0]) < 0.25 * core.acceptance_radius
