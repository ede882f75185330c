"""The guidance node in the graph: topic-level runs of ``fin_sim`` with closed-loop missions.

In lockstep through ``fin_sim --in-process`` (the same cores, tick protocol and messages as the
DDS graph: ``test_inprocess.py`` checks the digests equal with a guidance mission and a current),
and one run over DDS in real time with a user's ``ipmc_fin_msgs/HeadingSpeed`` setpoint.

The default 0.2 kg body with the Gomphosus fin: its speeds are millimetres per second (top
speed 8.4 mm/s at 6 V with the pitch proportional to the flap, cruise 5.1 mm/s) and its time
constants tens of seconds (the surge time constant is 39 s at the cruise speed), so the runs are
minutes of simulated time — a few tens of seconds each in-process. A lighter body would not be
faster here: the steady turn rates and radii do not depend on the mass, and the bare body's
directional divergence grows as one over the square root of the mass (docs/guidance.md), so the
20x lighter test body turns away 4.5x faster than the fins' drives can answer.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ipmc_fin_ros.recording import load_recording

FISH = "gomphosus_varius"
BAND_DEG = 0.5


def in_process(*args: str, record: Path | None = None) -> dict:
    cmd = [sys.executable, "-m", "ipmc_fin_ros.cli.fin_sim", "--in-process", "--json",
           "--quiet", "--design", FISH, *args]
    if record is not None:
        cmd += ["--record", str(record)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def track(path: Path) -> dict[str, np.ndarray]:
    o = load_recording(path, topics=["/vehicle/odom"]).topics["/vehicle/odom"]
    qz, qw = (np.asarray(o[f"pose.pose.orientation.{c}"], float) for c in "zw")
    return {"t": np.asarray(o.t, float), "x": np.asarray(o["pose.pose.position.x"], float),
            "y": np.asarray(o["pose.pose.position.y"], float), "yaw": 2 * np.arctan2(qz, qw),
            "u": np.asarray(o["twist.twist.linear.x"], float),
            "r": np.asarray(o["twist.twist.angular.z"], float)}


@pytest.fixture(scope="module")
def core():
    """The guidance core the graph builds (for its gains and model), built once here."""
    from ipmc_fin_ros.cli.fin_sim import _default_params_file
    from ipmc_fin_ros.sim.cores import guidance_core
    from ipmc_fin_ros.sim.graph import build_graph

    procs = build_graph(design=FISH, mission="heading:0", real_time_factor=0.0,
                        default_params=_default_params_file())
    g = next(p for p in procs if p.executable == "guidance")
    assert (g.params["design"], g.params["voltage_limit"]) == (FISH, 6.0)   # the graph's
    return guidance_core(g.params)


def test_a_heading_step_settles_within_the_band_without_sustained_oscillation(core, tmp_path):
    """30 deg at t = 60 s (``config/missions/heading_step``): within +-0.5 deg by the time the
    model predicts — the slew at the yaw-rate limit at the cruise speed (at 5.1 mm/s the demand
    k_psi x 30 deg stays below it: the step is in the heading loop's linear range), plus five
    heading time constants 1 / k_psi — no overshoot beyond the band, and after that the heading
    stays in the band and the yaw rate of the last 10 s is below 5 % of the rate limit."""
    s = in_process("--mission", "heading_step", "--duration", "260",
                   record=tmp_path / "step.mcap")
    tr = track(tmp_path / "step.mcap")
    e = np.degrees(np.angle(np.exp(1j * (math.radians(30.0) - tr["yaw"]))))
    g, m = core.gains, core.model
    r_lim = g.rate_limit_fraction * m.max_yaw_rate(core.cruise_speed)
    t_pred = 60.0 + math.radians(30.0 - BAND_DEG) / r_lim + 5.0 / g.heading_gain
    after = tr["t"] >= 60.0
    out = np.nonzero(np.abs(e[after]) > BAND_DEG)[0]
    t_settle = float(tr["t"][after][out[-1]]) if out.size else 60.0
    assert 60.0 < t_settle <= t_pred, (t_settle, t_pred)
    assert -np.min(e[after]) < BAND_DEG                           # no overshoot
    assert np.max(np.abs(e[tr["t"] > t_settle])) <= BAND_DEG
    assert abs(s["vehicle"]["final_yaw_rate_rad_s"]) < 0.05 * r_lim
    assert math.degrees(s["vehicle"]["final_yaw_rad"]) == pytest.approx(30.0, abs=BAND_DEG)
    # it held 0 deg before the step, once the drives had identified their resonance
    before = (tr["t"] > 20.0) & (tr["t"] < 60.0)
    assert np.max(np.abs(np.degrees(tr["yaw"][before]))) < 0.2 * BAND_DEG


def test_a_speed_setpoint_is_held_within_the_band(core, tmp_path):
    """0.75 x the model's top speed (6.3 mm/s: between the cruise and the top speed, reached
    within the first 100 s, three speed-loop time constants 3 / w_u = 39 s after the drives
    identify). The mean over the last 100 s within one fin's blade-element step response and
    every sample within both fins' plus the thrust ripple's swing: the plant's thrust is the
    blade model's, which steps by up to dT (one element's flow starting to reverse) as the
    amplitude moves; a thrust step moves the speed loop's error by at most dT / (M_u w_u e)
    (a double pole at w_u); the tick-mean thrust ripple (R |sin(pi n) / (pi n)| at the alias
    f_a = |2 f - 20 Hz|) swings it by 2 R |sinc| / (M_u 2 pi f_a)."""
    u_d = 0.75 * core.max_speed
    in_process("--mission", f"heading:0,{u_d}", "--duration", "200",
               record=tmp_path / "speed.mcap")
    tr = track(tmp_path / "speed.mcap")
    m, g = core.model, core.gains
    from ipmc_fin_ros.physics import FinModel, load_design

    fm = FinModel(load_design(FISH))
    f = m.drive.resonance_hz
    a = np.linspace(m.amplitude_floor, m.amplitude_cap, 400)
    thrust = np.asarray(fm.blade_model().cycle_mean(a, f, u_d, n_samples=48,
                                                    shape=fm.span_shape(f)).thrust)
    d_t = float(np.max(np.abs(np.diff(thrust))))
    step = d_t / (m.surge_mass * g.speed_bandwidth * math.e) / u_d
    n = 2.0 * f * 0.1
    f_a = abs(2.0 * f - round(2.0 * f / 10.0) * 10.0)
    r = max(m.thrust_map.ripple_at(x, u_d) for x in a) * abs(math.sin(math.pi * n)
                                                             / (math.pi * n))
    swing = 2.0 * r / (m.surge_mass * 2.0 * math.pi * f_a) / u_d
    late = tr["t"] > 100.0
    err = (tr["u"][late] - u_d) / u_d
    assert abs(np.mean(err)) < step
    assert np.max(np.abs(err)) < 2.0 * step + swing
    assert 2.0 * step + swing < 0.06                              # the band is a band


def test_a_two_point_mission_reaches_every_point_within_its_radius(core):
    """``config/missions/two_points`` (1 m east, then 45 deg to the left, at the cruise speed,
    the default acceptance radius): fin_sim's summary gives each point's arrival time and miss
    distance."""
    s = in_process("--mission", "two_points", "--duration", "480")
    wps = s["waypoints"]
    u, r = core.cruise_speed, core.acceptance_radius      # the defaults, as the graph's guidance
    assert [w["x_m"] for w in wps] == [1.0, 1.75] and [w["y_m"] for w in wps] == [0.0, 0.75]
    assert [w["radius_m"] for w in wps] == [pytest.approx(r, rel=1e-6)] * 2
    assert all(w["reached"] for w in wps)
    assert all(w["miss_distance_m"] < w["radius_m"] for w in wps)
    assert wps[0]["arrival_time_s"] < wps[1]["arrival_time_s"] < 480.0
    # the first leg at about the cruise speed after 16 s of identification (the arrival is one
    # radius before the point)
    assert wps[0]["arrival_time_s"] == pytest.approx(16.0 + (1.0 - r) / u, rel=0.15)
    d = s["diagnostics"]["/guidance: guidance"]
    assert d["worst_level"] == 0 and d["values"]["waypoints_reached"] == "2"


def test_a_cross_current_turns_the_open_loop_mission_but_not_the_heading_mission():
    """3 mm/s across the start (the body released at rest over ground): while the water
    accelerates it sideways the Munk moment of the sideslip turns the bare, directionally
    unstable body; the open-loop cruise is turned away, the heading mission holds 0 deg (the
    yaw loop with the Munk cancellation from the measured velocity through the water, and its
    integral). Both are carried north by the water."""
    args = ("--current", "0,0.003", "--duration", "200")
    open_loop = in_process("--mission", "cruise", *args)["vehicle"]
    closed = in_process("--mission", "heading:0", *args)["vehicle"]
    assert abs(math.degrees(open_loop["final_yaw_rad"])) > 10.0
    assert abs(math.degrees(closed["final_yaw_rad"])) < BAND_DEG
    assert abs(closed["final_yaw_rate_rad_s"]) < 1e-3
    for v in (open_loop, closed):
        assert v["final_y_m"] > 0.3 * 0.003 * 200.0


def test_real_time_guidance_follows_a_users_heading_speed_setpoint(new_domain_env):
    """Over DDS in real time: a user publishes an ``ipmc_fin_msgs/HeadingSpeed`` (ROS default
    QoS) on ``/guidance/setpoint``; the guidance replaces its mission with it (a heading of
    0.3 rad, counter-clockwise: the right fin pushes harder) and the vehicle turns towards it.
    The baseline strip: its drives' identification (the first ~20 s) has the least thrust, and
    its slow body the weakest divergence (0.016 1/s), so that the run needs no luck with the
    drives' unsynchronised chirps; the fish fins' real-time graph is also the heaviest for this
    2-core machine (the drives' command timeout of 0.5 s wall is what a starved guidance node
    trips first)."""
    from ipmc_fin_msgs.msg import HeadingSpeed

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from ros_helpers import SpinningNode

    env = new_domain_env()
    heading = 0.3
    cmd = [sys.executable, "-c",
           "import sys; from ipmc_fin_ros.cli.fin_sim import main; sys.exit(main())",
           "--json", "--quiet", "--design", "baseline", "--mission", "heading:0",
           "--duration", "60", "--real-time-factor", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    user = SpinningNode("heading_speed_user", int(env["ROS_DOMAIN_ID"]))
    pub = user.node.create_publisher(HeadingSpeed, "/guidance/setpoint", 10)
    user.start()
    try:
        deadline = time.monotonic() + 240.0
        while proc.poll() is None and time.monotonic() < deadline:
            pub.publish(HeadingSpeed(heading=heading, speed=0.0012))  # stamp 0: the same one
            time.sleep(0.5)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        user.close()
    assert proc.returncode == 0, err[-3000:]
    s = json.loads(out.strip().splitlines()[-1])
    v = s["diagnostics"]["/guidance: guidance"]["values"]
    assert v["mode"] == "heading" and v["mission"] == "setpoint"
    assert float(v["heading_setpoint_rad"]) == pytest.approx(heading)
    assert float(v["speed_setpoint_m_s"]) == pytest.approx(0.0012)
    assert s["vehicle"]["initial_yaw_rad"] == pytest.approx(0.0, abs=1e-9)
    assert 0.05 < s["vehicle"]["final_yaw_rad"] < heading + math.radians(BAND_DEG)
