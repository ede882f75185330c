"""ROS conventions, checked the way a ROS user meets them (issue 10, parts 1-3).

* Parameter files ROS applies: nodes started with the command line launch_ros builds for
  ``launch/fin_sim.launch.py`` (``--ros-args -r __node:=NAME -r __ns:=NS --params-file ...``),
  and as ``ros2 run ... --params-file config/fin_sim.yaml``, read back through their parameter
  services.
* Vehicle namespaces: a two-vehicle lockstep run with two fin designs, every topic and frame of
  a vehicle under its namespace (from the recording), each drive locked to its own fin.

Nodes are started on a ROS domain of their own and waited for (services, first messages) with
timeouts, never fixed sleeps.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import yaml

from ipmc_fin_ros.core import join_ns
from ipmc_fin_ros.params import flatten
from ipmc_fin_ros.physics import FinModel, load_design
from ipmc_fin_ros.sim.graph import MODULES, VehicleSpec, build_graph, launch_entries

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.srv import GetParameters, ListParameters  # noqa: E402
from rclpy.parameter import parameter_value_to_python  # noqa: E402
from ros_helpers import SpinningNode, call_answered  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SHARE_CONFIG = REPO / "config" / "fin_sim.yaml"        # what setup.py installs to share/config
#: Parameters rclpy declares by itself on every node.
ROS_OWN = ("use_sim_time", "start_type_description_service")


# --------------------------------------------------------------------------------------------
# starting nodes as launch_ros and ros2 run do, reading their parameters back
# --------------------------------------------------------------------------------------------

def launch_ros_cmd(entry: dict[str, Any], tmp: Path, own: str) -> list[str]:
    """The command line launch_ros gives ``Node(**entry)`` (launch_ros/actions/node.py).

    ``[exe] --ros-args -r __node:=NAME -r __ns:=NS`` and one ``--params-file`` per file of
    ``parameters``, in order. The run's own values (the last entry, a dict): with ``own="-p"``
    as ``launch/fin_sim.launch.py`` passes them (one launch_ros ``Parameter`` each, which
    launch_ros turns into ``-p NAME:=<yaml.dump(value)>``); with ``own="file"`` as a dict is
    passed (a file keyed by the node's full name, launch_ros's ``_create_params_file_from_dict``;
    ``fin_sim`` does the same).
    """
    fqn = join_ns(entry["namespace"], entry["name"])
    module = MODULES[entry["executable"]]
    cmd = [sys.executable, "-c", f"import sys; from {module} import main; sys.exit(main())",
           "--ros-args", "-r", f"__node:={entry['name']}", "-r", f"__ns:={entry['namespace']}"]
    for prm in entry["parameters"]:
        if isinstance(prm, dict) and own == "-p":
            for k, v in prm.items():
                cmd += ["-p", f"{k}:={yaml.dump(v)}"]
            continue
        if isinstance(prm, dict):
            path = tmp / f"launch_params_{fqn.strip('/').replace('/', '_')}.yaml"
            path.write_text(yaml.dump({fqn: {"ros__parameters": prm}},
                                      default_flow_style=False))
            prm = str(path)
        cmd += ["--params-file", str(prm)]
    return cmd


class ParamReader(SpinningNode):
    """Reads nodes' parameters through their ``list_parameters`` / ``get_parameters`` services."""

    def __init__(self, domain: int) -> None:
        super().__init__("param_reader", domain)
        self.start()

    def _call(self, srv_type: Any, name: str, request: Any, timeout: float) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            # a fresh client: its first answer can be lost while the server discovers it
            return call_answered(client, request, lambda: time.sleep(0.01), timeout)
        finally:
            self.node.destroy_client(client)

    def read(self, fqn: str, timeout: float = 90.0) -> dict[str, Any]:
        """Every parameter of node ``fqn``: name -> Python value."""
        names = self._call(ListParameters, f"{fqn}/list_parameters",
                           ListParameters.Request(depth=0), timeout).result.names
        res = self._call(GetParameters, f"{fqn}/get_parameters",
                         GetParameters.Request(names=list(names)), timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}


def start(cmds: dict[str, list[str]], env: dict[str, str], logs: Path
          ) -> dict[str, subprocess.Popen]:
    procs = {}
    for fqn, cmd in cmds.items():
        log = open(logs / f"{fqn.strip('/').replace('/', '_')}.log", "wb")
        procs[fqn] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                      cwd=str(REPO))
        log.close()
    return procs


def stop(procs: dict[str, subprocess.Popen]) -> None:
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs.values():
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def read_all(procs: dict[str, subprocess.Popen], domain: int, logs: Path
             ) -> dict[str, dict[str, Any]]:
    reader = ParamReader(domain)
    try:
        out = {}
        for fqn, p in procs.items():
            try:
                out[fqn] = reader.read(fqn)
            except AssertionError:
                log = (logs / f"{fqn.strip('/').replace('/', '_')}.log").read_text()[-2000:]
                raise AssertionError(f"{fqn} (exit {p.poll()}): no parameters\n{log}") from None
        return out
    finally:
        reader.close()


def _user_file(tmp: Path, vns: str) -> Path:
    """A user parameter file as a ROS user writes one: wildcards and a fully qualified key."""
    user = tmp / "user.yaml"
    user.write_text(yaml.safe_dump({
        "/**/fin_drive": {"ros__parameters": {"limits": {"command_timeout": 0.8}}},
        f"{vns}/fin/right/fin_plant": {"ros__parameters": {"youngs_modulus": 2.5e8}},
        "/**": {"ros__parameters": {"max_clock_jump": 7}},
        "fin_plant": {"ros__parameters": {"substeps": 3}},      # bare: /fin_plant only
    }))
    return user


@pytest.fixture(scope="module", params=[("", "file"), ("auv1", "-p")],
                ids=["default_vehicle_own_values_in_a_file", "namespace_auv1_own_values_as_-p"])
def launched(request, new_domain_env, tmp_path_factory):
    """The launch file's graph (mission none, its default; cruise under /auv1), started as
    launch_ros starts it; every node's parameters read back."""
    ns, own = request.param
    tmp = tmp_path_factory.mktemp(f"launch_{ns or 'default'}")
    vns = join_ns(ns) if ns else ""
    user = _user_file(tmp, vns)
    mission = "cruise" if ns else "none"
    # what launch/fin_sim.launch.py does with its arguments
    procs = build_graph(design="baseline", duration=0.0, real_time_factor=1.0, step_period=0.1,
                        mission=mission, mission_amplitude=0.0698, params_files=[user],
                        default_params=SHARE_CONFIG, vehicles=[VehicleSpec(ns, "baseline")],
                        auto_band=True)
    entries = launch_entries(procs, [SHARE_CONFIG, user])
    cmds = {join_ns(e["namespace"], e["name"]): launch_ros_cmd(e, tmp, own) for e in entries}
    env = new_domain_env()
    running = start(cmds, env, tmp)
    try:
        got = read_all(running, int(env["ROS_DOMAIN_ID"]), tmp)
    finally:
        stop(running)
    return vns, {p.fqn: p for p in procs}, got


def test_launch_starts_the_graph_build_graph_defines(launched):
    vns, procs, got = launched
    assert set(got) == set(procs)
    assert f"{vns}/fin/left/fin_drive" in got and f"{vns}/vehicle/vehicle_dynamics" in got


def test_a_namespaced_drive_gets_the_shipped_files_voltage_limit(launched):
    """The bug of the issue: under launch the drive kept its 3 V hardware default."""
    vns, _, got = launched
    for side in ("left", "right"):
        drive = got[f"{vns}/fin/{side}/fin_drive"]
        assert drive["limits.voltage_limit"] == 6.0
        assert drive["limits.command_timeout"] == 0.8                  # the user's /**/fin_drive
    assert got[f"{vns}/fin/right/fin_plant"]["youngs_modulus"] == 2.5e8  # fully qualified key
    assert got[f"{vns}/fin/left/fin_plant"]["youngs_modulus"] == 0.0
    assert got[f"{vns}/vehicle/vehicle_dynamics"]["max_clock_jump"] == 7  # the user's /**
    assert got[f"{vns}/fin/left/fin_plant"]["substeps"] == 10          # the file's, not bare


def test_every_declared_parameter_has_the_value_build_graph_merged(launched):
    _, procs, got = launched
    for fqn, proc in procs.items():
        values = got[fqn]
        declared = {n for n in values if n not in ROS_OWN and not n.startswith("qos_overrides")}
        assert declared == set(proc.params) - {"use_sim_time"}, fqn
        wrong = {n: (values[n], proc.params[n]) for n in proc.params if values[n] != proc.params[n]}
        assert not wrong, f"{fqn}: node value vs build_graph value: {wrong}"


def _intended(data: dict[str, Any], name: str) -> dict[str, Any]:
    """What the shipped file means for every node called ``name``: the sections whose key ends
    in that name (read without ROS's matching rules, so a key ROS would not apply shows)."""
    out: dict[str, Any] = {}
    for key, section in data.items():
        if key.rstrip("/").rsplit("/", 1)[-1] == name:
            out.update(flatten(section["ros__parameters"]))
    return out


def test_ros2_run_with_the_shipped_params_file_gives_namespaced_nodes_its_values(
        new_domain_env, tmp_path):
    """``ros2 run ipmc_fin_ros NODE --ros-args -r __ns:=NS --params-file config/fin_sim.yaml``."""
    data = yaml.safe_load(SHARE_CONFIG.read_text())
    where = {"fin_drive": "/auv2/fin/left", "fin_plant": "/auv2/fin/left",
             "vehicle_dynamics": "/auv2/vehicle", "guidance": "/auv2", "sim_clock": "/"}
    cmds = {}
    for name, ns in where.items():
        code = f"import sys; from {MODULES[name]} import main; sys.exit(main())"
        cmds[join_ns(ns, name)] = [sys.executable, "-c", code, "--ros-args", "-r",
                                   f"__ns:={ns}", "--params-file", str(SHARE_CONFIG)]
    env = new_domain_env()
    running = start(cmds, env, tmp_path)
    try:
        got = read_all(running, int(env["ROS_DOMAIN_ID"]), tmp_path)
    finally:
        stop(running)
    assert got["/auv2/fin/left/fin_drive"]["limits.voltage_limit"] == 6.0
    for name, ns in where.items():
        intended = _intended(data, name)
        assert intended, f"config/fin_sim.yaml has no section for {name}"
        values = got[join_ns(ns, name)]
        wrong = {k: (values.get(k), v) for k, v in intended.items() if values.get(k) != v}
        assert not wrong, f"{join_ns(ns, name)}: node value vs file value: {wrong}"


# --------------------------------------------------------------------------------------------
# two vehicles in one lockstep graph
# --------------------------------------------------------------------------------------------

VEHICLES = {"auv1": "baseline", "auv2": "gomphosus_varius"}
#: Topics every vehicle shares (the one clock and the graph's own plumbing).
SHARED = {"/clock", "/diagnostics", "/rosout", "/parameter_events", "/estop"}


def _shared(topic: str) -> bool:
    return topic in SHARED or topic.startswith("/sim/")


@pytest.fixture(scope="module")
def fleet_run(fin_sim, tmp_path_factory):
    rec = tmp_path_factory.mktemp("fleet") / "fleet.mcap"
    s = fin_sim("--vehicles", ",".join(f"{n}:{d}" for n, d in VEHICLES.items()),
                "--real-time-factor", "0", "--duration", "40", "--record", str(rec))
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics: dict[str, str] = {}
    frames: Counter = Counter()
    with open(rec, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            topics[ch.topic] = summary.schemas[ch.schema_id].name
        for _sch, ch, _msg, dec in reader.iter_decoded_messages():
            h = getattr(dec, "header", None)
            if h is not None:
                frames[(ch.topic, h.frame_id, getattr(dec, "child_frame_id", ""))] += 1
            for t in getattr(dec, "transforms", ()):
                frames[(ch.topic, t.header.frame_id, t.child_frame_id)] += 1
    return s, topics, frames


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_each_drive_locks_to_its_own_fins_resonance(fleet_run, name):
    s, _, _ = fleet_run
    f_res = FinModel(load_design(VEHICLES[name])).resonance_frequency()
    for side, fin in s["vehicles"][f"/{name}"]["fins"].items():
        assert fin["locked"], (name, side, fin)
        assert fin["drive_frequency_hz"] == pytest.approx(f_res, rel=0.03), (name, side)
        assert fin["resonance_hz"] == pytest.approx(f_res, rel=0.03), (name, side)


def test_the_two_designs_resonate_apart(fleet_run):
    """Guard: locking 'to its own' resonance means something only if they differ."""
    f1, f2 = (FinModel(load_design(d)).resonance_frequency() for d in VEHICLES.values())
    assert abs(f1 - f2) > 0.2 * min(f1, f2)


def test_every_topic_of_a_vehicle_is_under_its_namespace(fleet_run):
    _, topics, _ = fleet_run
    for topic in topics:
        assert _shared(topic) or topic.split("/")[1] in VEHICLES, topic
    for name in VEHICLES:
        ns = f"/{name}"
        expected = {f"{ns}/vehicle/odom", f"{ns}/tf", f"{ns}/tf_static"}
        for side in ("left", "right"):
            expected |= {f"{ns}/fin/{side}/{t}" for t in
                         ("state", "drive", "drive_status", "wrench", "mission_command")}
        assert expected <= set(topics), sorted(expected - set(topics))
    assert topics["/clock"] == "rosgraph_msgs/msg/Clock"
    assert not any(t.endswith("/clock") and t != "/clock" for t in topics)
    assert "/tf" not in topics and "/vehicle/odom" not in topics


def test_every_frame_of_a_vehicle_is_prefixed(fleet_run):
    _, _, frames = fleet_run
    seen: dict[str, set] = {}
    for (topic, frame, child), _n in frames.items():
        if _shared(topic):
            continue
        name = topic.split("/")[1]
        for f in (frame, child):
            if f:
                assert f.startswith(f"{name}/"), (topic, f)
                seen.setdefault(name, set()).add(f)
    for name in VEHICLES:
        assert (f"/{name}/fin/left/state", f"{name}/fin_left_link", "") in frames
        assert (f"/{name}/vehicle/odom", f"{name}/odom", f"{name}/base_link") in frames
        assert (f"/{name}/tf", f"{name}/odom", f"{name}/base_link") in frames
        for side in ("left", "right"):
            assert (f"/{name}/tf_static", f"{name}/base_link", f"{name}/fin_{side}_link") in frames
        assert seen[name] == {f"{name}/odom", f"{name}/base_link", f"{name}/fin_left_link",
                              f"{name}/fin_right_link"}

