"""Launch the whole fin-vehicle graph: two fin plants, two drives, the vehicle and the clock.

    ros2 launch ipmc_fin_ros fin_sim.launch.py [design:=baseline] [real_time_factor:=1.0]
        [duration:=0.0] [mission:=cruise] [mission_amplitude:=0.0698] [step_period:=0.1]
        [params_file:=FILE]

The same processes ``fin_sim`` starts (``fin_sim`` adds discovery waiting, progress, recording and
the summary). With ``duration:=N`` the launch ends when the clock has run N simulated seconds.
``mission:=none`` leaves the fins to your own ``/fin/<side>/command`` publisher; run that in real
time (``real_time_factor:=1.0``), since in lockstep the drives would wait for commands stamped at
every tick, and publish faster than the drive's ``limits.command_timeout`` (0.5 s), e.g.
``ros2 topic pub -r 10 /fin/left/command ipmc_fin_msgs/msg/FinCommand "{enable: true,
amplitude: 0.05, frequency: 0.0}"`` — at ``ros2 topic pub``'s default 1 Hz the watchdog zeroes
the output for half of every second, as it should.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

SIDES = ("left", "right")


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory("ipmc_fin_ros")
    defaults = os.path.join(share, "config", "fin_sim.yaml")
    user = LaunchConfiguration("params_file").perform(context)
    files = [defaults] + ([user] if user else [])
    rtf = float(LaunchConfiguration("real_time_factor").perform(context))
    mission = LaunchConfiguration("mission").perform(context)
    lockstep = rtf == 0.0
    design = LaunchConfiguration("design").perform(context)
    step = float(LaunchConfiguration("step_period").perform(context))
    stepped = []
    out = []
    for side in SIDES:
        out.append(Node(package="ipmc_fin_ros", executable="fin_plant", name="fin_plant",
                        namespace=f"/fin/{side}", output="screen",
                        parameters=files + [{"side": side, "design": design,
                                             "lockstep": lockstep, "step_period": step,
                                             "use_sim_time": True}]))
        stepped.append(f"/fin/{side}/fin_plant")
    for side in SIDES:
        out.append(Node(package="ipmc_fin_ros", executable="fin_drive", name="fin_drive",
                        namespace=f"/fin/{side}", output="screen",
                        parameters=files + [{"side": side, "lockstep": lockstep,
                                             "step_period": step, "use_sim_time": True,
                                             "command_lockstep": lockstep and mission != "none"}]))
        stepped.append(f"/fin/{side}/fin_drive")
    out.append(Node(package="ipmc_fin_ros", executable="vehicle_dynamics",
                    name="vehicle_dynamics", namespace="/vehicle", output="screen",
                    parameters=files + [{"fins": list(SIDES), "lockstep": lockstep,
                                         "step_period": step, "use_sim_time": True}]))
    stepped.append("/vehicle/vehicle_dynamics")
    # sim_clock exits after `duration`: end the whole launch then (SIGINT to the other nodes)
    out.append(Node(package="ipmc_fin_ros", executable="sim_clock", name="sim_clock",
                    output="screen", on_exit=[Shutdown(reason="sim_clock finished")],
                    parameters=files + [{
                        "real_time_factor": rtf, "step_period": step,
                        "participants": stepped, "mission": mission,
                        "mission_amplitude": float(
                            LaunchConfiguration("mission_amplitude").perform(context)),
                        "duration": float(LaunchConfiguration("duration").perform(context))}]))
    return out


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("design", default_value="baseline",
                              description="fin design name or YAML path"),
        DeclareLaunchArgument("real_time_factor", default_value="1.0",
                              description="simulated s per wall s; 0 = lockstep"),
        DeclareLaunchArgument("step_period", default_value="0.1",
                              description="clock tick, the nodes' exchange period [s] (a whole "
                                          "multiple of fin_plant's state_period, 0.01)"),
        DeclareLaunchArgument("duration", default_value="0.0",
                              description="simulated seconds, 0 = forever"),
        DeclareLaunchArgument("mission", default_value="cruise",
                              description="cruise | turn_left | turn_right | none"),
        DeclareLaunchArgument("mission_amplitude", default_value="0.0698",
                              description="target flapping amplitude [rad]"),
        DeclareLaunchArgument("params_file", default_value="",
                              description="extra ROS 2 parameter file"),
        OpaqueFunction(function=_nodes),
    ])
