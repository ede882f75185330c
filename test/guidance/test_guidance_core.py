"""GuidanceCore: ports, presets bit for bit, inputs (goal, setpoint), determinism, diagnostics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from guidance_helpers import FISH, make_core, model_for, run

from ipmc_fin_ros.core import OK, WARN, StepCore, join_ns
from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.guidance import GUIDANCE, GoalPoseValue, GuidanceCore, HeadingSpeedValue
from ipmc_fin_ros.params import ParamSpec, validate_all
from ipmc_fin_ros.sim.mission import Mission
from ipmc_fin_ros.sim.values import FinCommandValue, OdomValue

STEP_NS = 100_000_000


def test_ports_are_those_the_lead_wires() -> None:
    assert issubclass(GuidanceCore, StepCore)
    ins = {p.name: p for p in GuidanceCore.inputs}
    outs = {p.name: p for p in GuidanceCore.outputs}
    assert set(ins) == {"odom", "water_velocity", "goal_pose", "setpoint"}
    assert set(outs) == {"command_left", "command_right", "target"}
    assert (ins["odom"].kind, ins["odom"].required) == ("Odometry", True)
    assert (ins["water_velocity"].kind, ins["water_velocity"].required) == ("TwistStamped", True)
    assert (ins["goal_pose"].kind, ins["goal_pose"].required) == ("PoseStamped", False)
    assert (ins["setpoint"].kind, ins["setpoint"].required) == ("HeadingSpeed", False)
    assert all(p.scope == "vehicle" for p in (*ins.values(), *outs.values()))
    topics = {n: p.resolve("", join_ns("", "guidance")) for n, p in {**ins, **outs}.items()}
    assert topics == {"odom": "/vehicle/odom", "water_velocity": "/vehicle/water_velocity",
                      "goal_pose": "/goal_pose", "setpoint": "/guidance/setpoint",
                      "command_left": "/fin/left/mission_command",
                      "command_right": "/fin/right/mission_command",
                      "target": "/guidance/target"}
    assert outs["command_left"].resolve("/auv1", "/auv1") == "/auv1/fin/left/mission_command"


def test_parameter_schema_is_declarable() -> None:
    assert all(isinstance(s, ParamSpec) for s in GUIDANCE)
    names = [s.name for s in GUIDANCE]
    assert len(names) == len(set(names))
    assert {"step_period", "lockstep", "design", "voltage_limit", "mission",
            "mission_amplitude", "heading.integral", "anti_windup"} <= set(names)
    vals = validate_all(GUIDANCE, {})
    # a node started by hand: the open-loop cruise, at the drives' default voltage limit
    assert vals["mission"] == "cruise" and vals["voltage_limit"] == 3.0
    with pytest.raises(ConfigError) as ei:
        validate_all(GUIDANCE, {"amplitude_margin": 1.5})
    assert ei.value.field == "amplitude_margin"
    with pytest.raises(ConfigError) as ei:
        GuidanceCore({"heading.gains": 1.0}, model=model_for(FISH))
    assert ei.value.field == "heading.gains"
    with pytest.raises(ConfigError) as ei:
        GuidanceCore({"mission": "heading:north"}, model=model_for(FISH))
    assert ei.value.field == "mission"


@pytest.mark.parametrize("kind", ["cruise", "turn_left", "turn_right"])
@pytest.mark.parametrize("freq, objective", [(0.0, ""), (3.1, "max_thrust")])
def test_open_loop_presets_send_what_the_interim_mission_sent(kind: str, freq: float,
                                                             objective: str) -> None:
    """The presets are the commands of ``sim.mission.Mission`` (what the graph sent before the
    guidance existed) with the mission's objective, at every tick, whatever the inputs; no
    model is built for them."""
    amp, ratio = 0.0261, 0.37
    core = GuidanceCore({"mission": kind, "mission_amplitude": amp, "mission_frequency": freq,
                         "mission_turn_ratio": ratio, "mission_objective": objective})
    assert core.model is None
    ref = Mission(kind, amp, freq, ratio)
    rng = np.random.default_rng(5)
    for k in range(60):
        t_ns = k * STEP_NS
        odom = OdomValue(*rng.normal(size=6)) if k else None   # the preset ignores odometry
        out = core.step(t_ns, 0.1 if k else 0.0, {"odom": odom} if odom else {})
        assert set(out) == {"command_left", "command_right"}
        for side in ("left", "right"):
            want = ref.command(side, t_ns * 1e-9)
            assert want is not None
            assert out[f"command_{side}"] == FinCommandValue(want.enable, want.amplitude,
                                                             want.frequency, objective)
            assert type(out[f"command_{side}"]) is FinCommandValue


@pytest.mark.parametrize("mission", ["goal", "none"])
def test_goal_mode_keeps_the_fins_off_until_a_goal_or_setpoint(mission: str) -> None:
    core = make_core(mission)
    for k in range(5):
        out = core.step(k * STEP_NS, 0.1 if k else 0.0, {"odom": OdomValue()})
        # the drives' mission input gets a command every tick (lockstep): enable = false
        assert set(out) == {"command_left", "command_right"}
        assert not out["command_left"].enable and not out["command_right"].enable
    assert core.diagnostics(5 * STEP_NS)[0].values["mode"] == "idle"
    out = core.step(5 * STEP_NS, 0.1, {"odom": OdomValue(),
                                       "setpoint": HeadingSpeedValue(0.5, 0.01, 1)})
    assert out["command_left"].enable and core.mode == "heading"
    assert out["target"].yaw == pytest.approx(0.5)


def test_closed_loop_refuses_an_objective_that_ignores_the_amplitude() -> None:
    with pytest.raises(ConfigError) as ei:
        make_core("heading:0", mission_objective="max_thrust")
    assert ei.value.field == "mission_objective"
    core = make_core("heading:0")
    core.set_params({"mission_frequency": 11.0})
    out = core.step(0, 0.0, {"odom": OdomValue()})
    assert out["command_left"].frequency == 11.0
    with pytest.raises(ConfigError):
        core.set_params({"design": "baseline"})                 # read-only


def test_without_odometry_closed_loop_holds_the_floor_and_warns() -> None:
    core = make_core("heading:45")
    m = core.model
    for k in range(20):
        out = core.step(k * STEP_NS, 0.1 if k else 0.0, {})
        for s in ("left", "right"):
            c = out[f"command_{s}"]
            assert c.enable and c.amplitude == pytest.approx(m.amplitude_floor)
    d = core.diagnostics(20 * STEP_NS)[0]
    assert d.level == WARN and "no odometry" in d.message
    # non-finite odometry is ignored (the last good one is kept) and counted
    good = OdomValue(0.0, 0.0, 0.2, 0.001, 0.0, 0.0)
    core.step(21 * STEP_NS, 0.1, {"odom": good})
    out = core.step(22 * STEP_NS, 0.1, {"odom": OdomValue(math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)})
    assert all(math.isfinite(out[f"command_{s}"].amplitude) for s in ("left", "right"))
    d = core.diagnostics(22 * STEP_NS)[0]
    assert d.values["non_finite_odometry"] == 1 and d.values["heading_rad"] == 0.2


def test_closed_loop_runs_are_deterministic() -> None:
    _, a = run("two_points", 120.0)
    _, b = run("two_points", 120.0)
    for key in ("x", "y", "yaw", "u", "r"):
        assert np.array_equal(getattr(a, key), getattr(b, key))
    for s in ("left", "right"):
        assert np.array_equal(a.amplitude_command[s], b.amplitude_command[s])


def test_goal_pose_replaces_the_mission_and_a_repeat_is_not_a_new_goal() -> None:
    """A goal 1.1 m away at t = 30 s: at the cruise speed (5.1 mm/s) and slowing as d / tau_u
    near the point, some 300 s. In still water the vehicle gets there and coasts on (u tau_u
    from its arrival speed) before it comes back."""
    goal = GoalPoseValue(1.0, 0.5, yaw=2.0, stamp_ns=7)
    core, tr = run("heading:0", 400.0, events=((30.0, "goal_pose", goal),))
    assert core.mode == "hold"
    assert core.spec.source == "goal_pose"
    assert 30.0 + math.hypot(1.0, 0.5) / core.cruise_speed < 400.0
    d = np.hypot(tr.x - 1.0, tr.y - 0.5)
    radius = core.acceptance_radius
    # it goes there
    assert np.min(d) < 0.5 * radius
    # the harness hands the same goal at every tick after 30 s: the approach started once
    assert core._t_start == pytest.approx(30.1)


def test_setpoint_nan_heading_keeps_the_heading_and_nan_speed_is_the_cruise_speed() -> None:
    core = make_core("heading:30")
    o = OdomValue(0.0, 0.0, 0.1, 0.001, 0.0, 0.0)
    core.step(0, 0.0, {"odom": o})
    core.step(STEP_NS, 0.1, {"odom": o})
    core.step(2 * STEP_NS, 0.1, {"odom": o, "setpoint": HeadingSpeedValue(math.nan, 0.012, 1)})
    assert core.law_output is not None
    assert core.law_output.heading == pytest.approx(math.radians(30.0))
    assert core.law_output.speed == 0.012
    core.step(3 * STEP_NS, 0.1, {"odom": o, "setpoint": HeadingSpeedValue(-1.0, math.nan, 2)})
    assert core.law_output.heading == -1.0
    assert core.law_output.speed == pytest.approx(core.cruise_speed)
    # a refused setpoint keeps the mission and says why
    core.step(4 * STEP_NS, 0.1, {"odom": o, "setpoint": HeadingSpeedValue(0.0, -0.5, 3)})
    assert core.law_output.heading == -1.0
    d = core.diagnostics(4 * STEP_NS)[0]
    assert d.level == WARN and "speed setpoint" in d.message and d.values["refused_inputs"] == 1
    core.step(5 * STEP_NS, 0.1, {"odom": o, "goal_pose": GoalPoseValue(math.nan, 0.0)})
    assert core.diagnostics(5 * STEP_NS)[0].values["refused_inputs"] == 2


def test_diagnostics_carry_the_state_and_errors() -> None:
    core, tr = run("triangle", 200.0)
    d = core.diagnostics(int(200e9))[0]
    assert d.name == "guidance" and d.level == OK
    v = d.values
    for key in ("mode", "heading_setpoint_rad", "heading_error_rad", "yaw_rate_setpoint_rad_s",
                "speed_setpoint_m_s", "speed_error_m_s", "yaw_saturated", "surge_saturated",
                "yaw_integral_rad_s2", "speed_integral_m_s2", "amplitude_left_rad",
                "waypoint_index", "waypoints_total", "distance_to_target_m", "cross_track_m",
                "max_speed_m_s", "min_speed_m_s", "stable_speed_m_s", "turn_radius_at_cruise_m",
                "yaw_rate_limit_rad_s", "waypoints"):
        assert key in v, key
    assert v["mode"] == "waypoints" and v["waypoints_total"] == 3 and v["waypoint_index"] == 0
    assert v["heading_rad"] == pytest.approx(tr.yaw[-2], abs=1e-3)
    assert v["distance_to_target_m"] == pytest.approx(math.hypot(1.5 - tr.x[-2], tr.y[-2]),
                                                      abs=1e-3)
    r = f"{core.acceptance_radius:.9g}"                       # the default radius
    assert v["waypoints"] == f"1.5,0,{r};1.5,1.5,{r};0,0,{r}"    # for the run's summary
    assert d.message.startswith("waypoint 1/3")
    # a speed the fins cannot give is a warning
    core = make_core("heading:0,0.05")
    core.step(0, 0.0, {})
    core.step(STEP_NS, 0.1, {"odom": OdomValue()})
    d = core.diagnostics(STEP_NS)[0]
    assert d.level == WARN and "above the top speed" in d.message


def test_end_stop_turns_the_fins_off_after_the_last_waypoint(tmp_path: Path) -> None:
    f = tmp_path / "one.yaml"
    f.write_text("acceptance_radius: 0.1\nend: stop\nwaypoints:\n  - [1.0, 0.0]\n")
    core, tr = run(f"waypoints:{f}", 250.0)
    arr = core.arrivals()
    assert len(arr) == 1 and arr[0]["reached"]
    out = core.step(int(250.1e9), 0.1, {"odom": OdomValue(tr.x[-1], tr.y[-1], tr.yaw[-1])})
    assert not out["command_left"].enable and not out["command_right"].enable
