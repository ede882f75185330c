"""fin_sim's summary and digest lose nothing when its monitor is starved of CPU (lockstep).

The monitor is an observer of the graph, not a participant: the clock does not wait for it at
each tick. Before sim_clock's ``observer_lag``, four CPU-bound processes beside a 200 s lockstep
run made the monitor fall more than its readers' history (1000 messages) behind: it lost up to
40 % of the FinState samples, so the digest differed from the in-process run's while the
trajectory (recorded) was the same. Now the clock runs at most ``observer_lag`` ticks ahead of
the monitor's acknowledgements. At the clock's end the summary also waits for every node's
diagnostics of the last second, still in flight then (a starved monitor had reported the
guidance's state of a second earlier).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

REPO = Path(__file__).resolve().parents[2]
RUN = ("--duration", "200", "--mission", "cruise")


def fin_sim(env: dict[str, str] | None, *args: str) -> dict:
    cmd = [sys.executable, "-m", "ipmc_fin_ros.cli.fin_sim", "--json", "--quiet", *args]
    out = subprocess.run(cmd, env=env, cwd=str(REPO), capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_starved_monitor_loses_no_sample_and_the_digest_is_the_in_process_one(
        new_domain_env):
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(4)]
    try:
        dds = fin_sim(new_domain_env(), "--real-time-factor", "0", *RUN)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    alone = fin_sim(None, "--in-process", *RUN)
    for topic in ("/fin/left/state", "/fin/right/state", "/vehicle/odom"):
        assert dds["topics"][topic]["messages"] == alone["topics"][topic]["messages"], topic
    assert dds["topic_digests"] == alone["topic_digests"]
    assert dds["digest"] == alone["digest"]
    # and the state at the end: every node's last diagnostics arrived before the summary (the
    # core's values are the in-process ones; the DDS node adds its host's)
    assert "diagnostics_incomplete" not in dds
    for name, st in alone["diagnostics"].items():
        got = dds["diagnostics"][name]["values"]
        assert {k: got.get(k) for k in st["values"]} == st["values"], name
