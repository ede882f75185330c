"""Round trip on the real graph: ``fin_sim --record`` in lockstep, read back by mcap_ros2, rosbags
and this package's reader; counts must agree and match the lockstep tick count."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rec_helpers import fresh_domain, ros_env
from rosbags.highlevel import AnyReader

from ipmc_fin_ros.recording import load_recording, summarize

if importlib.util.find_spec("ipmc_fin_ros.cli.fin_sim") is None:  # pragma: no cover
    pytest.skip("fin_sim not available", allow_module_level=True)

# s: config/fin_sim.yaml's sim_clock step_period (the tick) and fin_plant state_period (FinState)
DURATION, STEP, SAMPLE = 3.0, 0.1, 0.01


@pytest.fixture(scope="module")
def sim_rec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "sim.mcap"
    r = subprocess.run(
        [sys.executable, "-m", "ipmc_fin_ros.cli.fin_sim", "--duration", str(DURATION),
         "--real-time-factor", "0", "--record", str(out), "--quiet"],
        env=ros_env(fresh_domain()), capture_output=True, text=True, timeout=240,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out


def test_counts_agree_across_readers_and_lockstep(sim_rec: Path) -> None:
    ours = {k: len(v) for k, v in load_recording(sim_rec).topics.items()}
    m2 = Counter(m.channel.topic for m in read_ros2_messages(str(sim_rec)))
    with AnyReader([sim_rec]) as r:
        rb = Counter(c.topic for c, _, raw in r.messages()
                     if r.deserialize(raw, c.msgtype) is not None)
    assert {k: v for k, v in ours.items() if v} == dict(m2) == dict(rb)
    ticks = int(round(DURATION / STEP)) + 1  # stamps 0, 0.1, ..., 3.0
    for topic in ("/clock", "/fin/left/wrench", "/vehicle/odom"):
        assert ours[topic] == ticks, topic
    samples = int(round(DURATION / SAMPLE)) + 1  # FinState: 0, 0.01, ..., 3.00
    for topic in ("/fin/left/state", "/fin/right/state"):
        assert ours[topic] == samples, topic
    with open(sim_rec, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    info = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    assert info["custom_data"]["lost_messages"] == "0"


def test_values_agree_with_mcap_ros2(sim_rec: Path) -> None:
    rec = load_recording(sim_rec)
    thrust = [m.ros_msg.thrust for m in read_ros2_messages(str(sim_rec),
                                                            topics=["/fin/left/state"])]
    assert np.array_equal(rec["/fin/left/state"]["thrust"], np.asarray(thrust))
    stamps = rec["/fin/left/state"].t
    assert np.allclose(np.diff(stamps), SAMPLE)
    s = summarize(rec)
    assert set(s["fins"]) == {"left", "right"}
    assert s["vehicle"]["samples"] == len(rec["/vehicle/odom"].t) == int(
        round(DURATION / STEP)) + 1
