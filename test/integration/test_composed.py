"""``fin_sim --composed``: each vehicle's nodes in one process, inputs delivered locally.

The trajectory must be bit-identical to the in-process run's (and so to separate processes',
``test_inprocess.py``); every message must still reach subscribers in other processes over DDS,
once; and a node fed locally must get each message once (its DDS subscription gone).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import TwistStamped, WrenchStamped  # noqa: E402
from ipmc_fin_msgs.msg import DriveWaveform, FinState  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from ros_helpers import SpinningNode  # noqa: E402

from ipmc_fin_ros.nodes.convert import stamp_to_ns  # noqa: E402
from ipmc_fin_ros.nodes.qos import DATA_QOS  # noqa: E402

HERE = Path(__file__).resolve().parent

CASES = {
    "default mission": ("--duration", "4"),
    "fish design": ("--design", "gomphosus_varius", "--duration", "3"),
    "fish design, 0.01 s tick": ("--design", "gomphosus_varius", "--duration", "2",
                                 "--step", "0.01"),
    "run-time event": ("--duration", "4", "--event",
                       "1.5:/fin/left/fin_plant:youngs_modulus=2.677e8"),
    "two vehicles": ("--vehicles", "auv1,auv2:stethojulis_trilineata", "--duration", "2"),
}


def in_process(*args: str) -> dict:
    proc = subprocess.run([sys.executable, "-m", "ipmc_fin_ros.cli.fin_sim", "--in-process",
                           "--json", "--quiet", *args], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", list(CASES))
def test_composed_digest_equals_in_process(fin_sim, case):
    args = CASES[case]
    co = fin_sim("--real-time-factor", "0", "--composed", *args)
    ip = in_process(*args)
    assert co["mode"] == "lockstep, composed"
    assert co["sim_time_s"] == pytest.approx(ip["sim_time_s"])
    assert set(co["topic_digests"]) == set(ip["topic_digests"])
    assert len(co["topic_digests"]) >= 3
    for topic, digest in ip["topic_digests"].items():
        assert co["topic_digests"][topic] == digest, topic
    assert co["digest"] == ip["digest"]
    if case == "run-time event":
        assert [e["successful"] for e in co["events"]] == [True]


def test_local_subscribers_get_each_message_once(new_domain_env):
    """Counted at the subscribers inside the process: received = published, per input."""
    duration, step = 1.0, 0.1
    proc = subprocess.run([sys.executable, str(HERE / "composed_probe.py"), str(duration),
                           str(step)], capture_output=True, text=True, timeout=300,
                          env=new_domain_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["finished"]
    ticks = int(round(duration / step)) + 1
    assert out["ticks"] == ticks
    # every required input of the vehicle is fed inside the process
    assert set(out["local_inputs"]) == {
        "/fin/left/drive", "/fin/right/drive", "/fin/left/state", "/fin/right/state",
        "/fin/left/wrench", "/fin/right/wrench", "/fin/left/mission_command",
        "/fin/right/mission_command", "/vehicle/odom", "/vehicle/water_velocity"}
    samples = out["nodes"]["/fin/left/fin_plant"]["samples"]
    assert samples == 10
    for fqn, node in out["nodes"].items():
        assert node["steps"] == ticks, fqn
        for name, ch in node["inputs"].items():
            if ch["published"] is None:           # a user's input (goal, setpoint): on DDS
                assert ch["topic"] not in out["local_inputs"] and ch["received"] == 0
                continue
            assert ch["received"] == ch["published"], (fqn, name, ch)
            # one message per tick; FinState: one at t = 0, then one per sample
            per_tick = 1 + samples * (ticks - 1) if ch["topic"].endswith("/state") else ticks
            assert ch["published"] == per_tick, (fqn, name, ch)


class _Listener(SpinningNode):
    TOPICS = {"/fin/left/state": FinState, "/fin/left/wrench": WrenchStamped,
              "/fin/right/wrench": WrenchStamped, "/vehicle/odom": Odometry,
              "/vehicle/water_velocity": TwistStamped, "/fin/left/drive": DriveWaveform}

    def __init__(self, domain: int) -> None:
        super().__init__("composed_listener", domain)
        self.stamps: dict[str, Counter[int]] = {t: Counter() for t in self.TOPICS}
        self.last: dict[str, object] = {}
        for topic, cls in self.TOPICS.items():
            self.node.create_subscription(cls, topic, lambda m, t=topic: self._on(t, m), DATA_QOS)

    def _on(self, topic: str, msg: object) -> None:
        self.stamps[topic].update([stamp_to_ns(msg.header.stamp)])  # type: ignore[attr-defined]
        self.last[topic] = msg


def test_external_subscriber_receives_every_message_once(new_domain_env):
    """A plain node in another process hears the plants' and the body's topics over DDS.

    Including a topic only the composed nodes subscribe to (``drive``): each tick's message
    exactly once.
    """
    env = new_domain_env()
    listener = _Listener(int(env["ROS_DOMAIN_ID"]))
    listener.start()
    try:
        duration, step = 2.0, 0.1
        proc = subprocess.run([sys.executable, "-m", "ipmc_fin_ros.cli.fin_sim", "--json",
                               "--quiet", "--real-time-factor", "0", "--composed",
                               "--duration", str(duration)], capture_output=True, text=True,
                              timeout=300, env=env)
        assert proc.returncode == 0, proc.stderr[-3000:]
        s = json.loads(proc.stdout.strip().splitlines()[-1])
        ticks = int(round(duration / step)) + 1
        step_ns = int(round(step * 1e9))
        want = {t: ticks for t in _Listener.TOPICS}
        want["/fin/left/state"] = 1 + 10 * (ticks - 1)
        want["/fin/left/drive"] += 1              # the drive's 0 V as the run stops
        end = time.monotonic() + 30.0             # the last messages may still be on the way
        while time.monotonic() < end and any(
                sum(listener.stamps[t].values()) < n for t, n in want.items()):
            time.sleep(0.05)
    finally:
        listener.close()
    assert s["sim_time_s"] == pytest.approx(duration)
    stop = listener.stamps["/fin/left/drive"]
    assert stop[(ticks - 1) * step_ns] == 2          # the last tick's waveform, then the stop's
    assert listener.last["/fin/left/drive"].amplitude == 0.0  # type: ignore[attr-defined]
    stop[(ticks - 1) * step_ns] -= 1
    for topic, got in listener.stamps.items():
        assert sum(got.values()) == want[topic] - (topic == "/fin/left/drive"), topic
        assert set(got.values()) == {1}, f"{topic}: a stamp received twice"
        if topic != "/fin/left/state":
            assert sorted(got) == [k * step_ns for k in range(ticks)], topic
