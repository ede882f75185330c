"""``sim_clock``'s parameter events when the node's answer does not come.

A server drops an answer while it has not matched the client's response reader
(ros2/rmw_fastrtps#390); in lockstep ``sim_clock`` holds the event's tick until the answer, so a
dropped answer would hold the clock for ever. Here the test process is the graph: one lockstep
participant (``/probe``, acknowledging every tick) and a ``/target/set_parameters`` server that
never answers some requests. ``sim_clock`` runs as a subprocess.

* The first request is never answered, the next ones are: ``sim_clock`` resends, the event is
  applied and the run ends at its duration.
* No request is ever answered: the event is given up as refused ("no answer") and the run still
  ends at its duration.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("ipmc_fin_msgs.msg")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from ipmc_fin_msgs.msg import StepDone  # noqa: E402
from rcl_interfaces.msg import SetParametersResult  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.task import Future  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from ipmc_fin_ros.nodes.convert import stamp_to_ns  # noqa: E402
from ipmc_fin_ros.nodes.qos import DATA_QOS  # noqa: E402
from ipmc_fin_ros.nodes.sim_clock import EVENT_ANSWER_TIMEOUT  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
STEP = 0.01
DURATION = 0.5
EVENT = "0.1:/target:gain=2.0"


class Graph:
    """The participant ``/probe`` and the ``/target/set_parameters`` server, on threads."""

    def __init__(self, domain: int, answer_from: int | None) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("probe", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.answer_from = answer_from      # index of the first request answered; None: none
        self.requests = 0
        self.never = Future()               # what an unanswered request waits for
        self._stop = False
        self.last_tick_ns = -1
        self.clock_during_hold: list[int] = []
        self.diag: dict[str, str] = {}
        self.done_pub = self.node.create_publisher(StepDone, "/sim/step_done", DATA_QOS)
        self.node.create_subscription(Clock, "/clock", self._on_clock, DATA_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        # reentrant: a suspended (unanswered) request must not hold the node's other callbacks
        self.node.create_service(SetParameters, "/target/set_parameters", self._on_set,
                                 callback_group=ReentrantCallbackGroup())
        self.node.create_timer(0.1, self._ready)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def _ready(self) -> None:
        if self.last_tick_ns < 0:
            self.done_pub.publish(StepDone(node="/probe", kind=StepDone.READY))

    def _on_clock(self, msg: Clock) -> None:
        ns = stamp_to_ns(msg.clock)
        self.last_tick_ns = ns
        done = StepDone(node="/probe", kind=StepDone.DONE, step=round(ns / (STEP * 1e9)))
        done.header.stamp = msg.clock
        self.done_pub.publish(done)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if "sim_clock" in st.name:
                self.diag = {kv.key: kv.value for kv in st.values}

    async def _on_set(self, req: Any, res: Any) -> Any:
        k = self.requests
        self.requests += 1
        if self.answer_from is None or k < self.answer_from:
            self.clock_during_hold.append(self.last_tick_ns)
            await self.never                # suspended, never answered; the executor goes on
        res.results = [SetParametersResult(successful=True)]
        return res

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def run_clock(env: dict[str, str], tmp: Path, answer_from: int | None, timeout: float
              ) -> tuple[int, float, Graph, str]:
    graph = Graph(int(env["ROS_DOMAIN_ID"]), answer_from)
    log_path = tmp / "sim_clock.log"
    code = "import sys; from ipmc_fin_ros.nodes.sim_clock import main; sys.exit(main())"
    try:
        with open(log_path, "wb") as log:
            t0 = time.monotonic()
            proc = subprocess.Popen(
                [sys.executable, "-c", code, "--ros-args", "-p", "participants:=['/probe']",
                 "-p", "real_time_factor:=0.0", "-p", f"step_period:={STEP}",
                 "-p", f"duration:={DURATION}", "-p", f"events:=['{EVENT}']"],
                env=env, cwd=str(REPO), stdout=log, stderr=subprocess.STDOUT)
            try:
                rc = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                rc = -999
            wall = time.monotonic() - t0
    finally:
        graph.close()
    return rc, wall, graph, log_path.read_text()


def event_said(graph: Graph) -> str:
    return next(v for k, v in graph.diag.items() if k.startswith("event:"))


def test_an_unanswered_event_request_is_resent_and_the_clock_goes_on(new_domain_env, tmp_path):
    rc, _, graph, log = run_clock(new_domain_env(), tmp_path, answer_from=1, timeout=90.0)
    assert rc == 0, log[-3000:]
    assert graph.requests >= 2, log[-3000:]
    # the event's tick was held while the first request went unanswered, then released
    assert graph.clock_during_hold and graph.clock_during_hold[0] < 0.1e9
    assert graph.last_tick_ns == round(DURATION * 1e9)
    assert "applied before the tick at 0.1 s" in event_said(graph), graph.diag
    assert graph.diag["events_applied"] == "1" and graph.diag["events_refused"] == "0"
    assert "resending" in log


def test_an_event_never_answered_is_given_up_and_the_run_ends(new_domain_env, tmp_path):
    rc, wall, graph, log = run_clock(new_domain_env(), tmp_path, answer_from=None,
                                     timeout=EVENT_ANSWER_TIMEOUT + 90.0)
    assert rc == 0, log[-3000:]
    assert wall >= EVENT_ANSWER_TIMEOUT
    assert graph.last_tick_ns == round(DURATION * 1e9)
    said = event_said(graph)
    assert said.startswith("refused: no answer from /target/set_parameters"), graph.diag
    assert graph.diag["events_refused"] == "1"
