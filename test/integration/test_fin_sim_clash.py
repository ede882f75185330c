"""A second graph on the same ROS domain is refused at once and leaves the first alone (issue 10.3).

* ``fin_sim`` while another ``fin_sim`` runs on the domain: exit 3 with one line naming the
  other run, and the first run's lockstep trajectory is the one it has alone (its digest equals
  the in-process run's, which the lockstep digest equals by construction).
* ``fin_sim`` beside a graph it did not start (a ``sim_clock`` as ``ros2 launch`` starts it):
  exit 3 naming the ``/clock`` publisher.
* Two ``fin_sim`` started at the same instant: both end; one runs, the other is refused.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from ros_helpers import SpinningNode  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
RUN = ("--duration", "200", "--mission", "cruise")


def fin_sim_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "ipmc_fin_ros.cli.fin_sim", "--json", "--quiet", *args]


class ClockWatch(SpinningNode):
    """The latest ``/clock`` [s] on a domain."""

    def __init__(self, domain: int) -> None:
        super().__init__("clash_watch", domain)
        self.t = -1.0
        self.node.create_subscription(
            Clock, "/clock", lambda m: setattr(self, "t", m.clock.sec + 1e-9 * m.clock.nanosec),
            10)
        self.start()


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def second_while_first_runs(new_domain_env):
    env = new_domain_env()
    first = subprocess.Popen(fin_sim_cmd("--real-time-factor", "0", *RUN), env=env,
                             cwd=str(REPO), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    watch = ClockWatch(int(env["ROS_DOMAIN_ID"]))
    try:
        end = time.monotonic() + 180
        while watch.t < 1.0 and time.monotonic() < end and first.poll() is None:
            time.sleep(0.05)
        assert watch.t >= 1.0, "the first run's clock did not start"
        t0 = time.monotonic()
        second = subprocess.run(fin_sim_cmd("--real-time-factor", "0", *RUN), env=env,
                                cwd=str(REPO), capture_output=True, text=True, timeout=120)
        refused_after = time.monotonic() - t0
        first_running = first.poll() is None
        clock_then = watch.t
        out, err = first.communicate(timeout=600)
    finally:
        watch.close()
        if first.poll() is None:
            first.kill()
            first.communicate()
    return first, out, err, second, refused_after, first_running, clock_then


def test_the_second_run_is_refused_with_one_line_naming_the_first(second_while_first_runs):
    first, _, _, second, _, first_running, _ = second_while_first_runs
    assert first_running, "the first run ended before the second was refused: inconclusive"
    assert second.returncode == 3, second.stderr
    line = _one_line(second.stderr)
    assert f"fin_sim (pid {first.pid})" in line and "ROS_DOMAIN_ID" in line
    assert second.stdout == ""


def test_the_first_run_is_undisturbed(second_while_first_runs):
    first, out, err, _, _, _, clock_then = second_while_first_runs
    assert first.returncode == 0, err[-3000:]
    s = json.loads(out.strip().splitlines()[-1])
    assert s["stopped_by"] == "duration" and s["sim_time_s"] == pytest.approx(200.0)
    assert clock_then < 200.0
    alone = subprocess.run(fin_sim_cmd("--in-process", *RUN), cwd=str(REPO),
                           capture_output=True, text=True, timeout=600)
    assert alone.returncode == 0, alone.stderr[-3000:]
    ref = json.loads(alone.stdout.strip().splitlines()[-1])
    assert s["digest"] == ref["digest"]


def test_a_graph_fin_sim_did_not_start_is_refused_naming_its_clock(new_domain_env, tmp_path):
    env = new_domain_env()
    code = "import sys; from ipmc_fin_ros.nodes.sim_clock import main; sys.exit(main())"
    log = open(tmp_path / "sim_clock.log", "wb")
    clock = subprocess.Popen([sys.executable, "-c", code, "--ros-args", "-p",
                              "participants:=['/someone']"], env=env, cwd=str(REPO),
                             stdout=log, stderr=subprocess.STDOUT)
    watch = SpinningNode("clash_probe", int(env["ROS_DOMAIN_ID"]))
    watch.start()
    try:
        end = time.monotonic() + 60
        while not watch.node.get_publishers_info_by_topic("/clock"):
            assert time.monotonic() < end and clock.poll() is None, "no /clock publisher"
            time.sleep(0.05)
        r = subprocess.run(fin_sim_cmd("--real-time-factor", "0", "--duration", "5"), env=env,
                           cwd=str(REPO), capture_output=True, text=True, timeout=120)
        assert clock.poll() is None, "the running graph was disturbed"
    finally:
        watch.close()
        clock.terminate()
        clock.wait(timeout=20)
        log.close()
    assert r.returncode == 3, r.stderr
    line = _one_line(r.stderr)
    assert "/clock is published by /sim_clock" in line


def test_two_runs_started_at_once_both_end_and_one_runs(new_domain_env):
    env = new_domain_env()
    cmd = fin_sim_cmd("--real-time-factor", "0", "--duration", "10")
    procs = [subprocess.Popen(cmd, env=env, cwd=str(REPO), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = []
    try:
        for p in procs:
            out, err = p.communicate(timeout=300)     # a hang fails here
            results.append((p.returncode, out, err))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    codes = sorted(r[0] for r in results)
    assert codes == [0, 3], results
    ran = next(r for r in results if r[0] == 0)
    refused = next(r for r in results if r[0] == 3)
    assert json.loads(ran[1].strip().splitlines()[-1])["sim_time_s"] == pytest.approx(10.0)
    assert "another graph is running" in _one_line(refused[2])


def test_two_clocks_on_one_domain_the_clash_is_refused_in_one_line(new_domain_env, tmp_path):
    """Two ``sim_clock`` waiting for their participants see each other's ``/clock``: each that
    notices refuses with exit 3 and its reason (naming the domain), no traceback."""
    env = new_domain_env()
    code = "import sys; from ipmc_fin_ros.nodes.sim_clock import main; sys.exit(main())"
    logs = [tmp_path / f"clock{i}.log" for i in range(2)]
    procs = []
    for path in logs:
        with open(path, "wb") as log:
            procs.append(subprocess.Popen([sys.executable, "-c", code, "--ros-args", "-p",
                                           "participants:=['/someone']"], env=env,
                                          cwd=str(REPO), stdout=log, stderr=subprocess.STDOUT))
    try:
        end = time.monotonic() + 90
        while all(p.poll() is None for p in procs) and time.monotonic() < end:
            time.sleep(0.1)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
            p.wait(timeout=20)
    ended = [(p.returncode, path.read_text()) for p, path in zip(procs, logs)
             if p.returncode != -15]
    assert ended, "neither clock noticed the other"
    for rc, text in ended:
        assert "Traceback" not in text, text[-3000:]
        assert rc == 3, text[-3000:]
        assert f"another /clock publisher on ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}" in text
