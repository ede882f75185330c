"""One vehicle's nodes composed as ``fin_vehicle`` builds them, and ``sim_clock``, in this process.

Run by ``test_composed.py`` in a subprocess on a domain of its own: a lockstep mission of
``DURATION`` s at a ``STEP`` s tick, then prints one JSON object with, for every node, its steps
and, per input, the messages its synchronizer received and the messages the local publishers of
that input's topic published (the DDS subscription of a locally fed input must be gone: a
message arriving twice counts twice).

Usage: python composed_probe.py DURATION STEP
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import rclpy

from ipmc_fin_ros.config_paths import config_dir
from ipmc_fin_ros.nodes.composed import build
from ipmc_fin_ros.nodes.local import LocalPublisher
from ipmc_fin_ros.nodes.run import make_executor
from ipmc_fin_ros.nodes.sim_clock import SimClock
from ipmc_fin_ros.sim.graph import build_graph, node_params_file


def main(duration: float, step: float) -> int:
    default = config_dir() / "fin_sim.yaml"
    procs = build_graph(duration=duration, real_time_factor=0.0, step_period=step,
                        default_params=default, auto_band=True)
    tmp = Path(tempfile.mkdtemp(prefix="composed_probe_"))
    own = {p.fqn: node_params_file(p, tmp / (p.fqn.strip("/").replace("/", "_") + ".yaml"))
           for p in procs}
    specs = [f"{p.executable}:{p.namespace}:{default}:{own[p.fqn]}" for p in procs
             if p.executable != "sim_clock"]
    clock_proc = next(p for p in procs if p.executable == "sim_clock")
    rclpy.init()
    nodes = build(specs)
    clock = SimClock(cli_args=["--ros-args", "--params-file", str(default), "--params-file",
                               str(own[clock_proc.fqn])], use_global_arguments=False)
    ex = make_executor()
    for n in [*nodes, clock]:
        ex.add_node(n)
    end = time.monotonic() + 120.0
    while not clock.finished and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    bus = nodes[0].host.bus
    published: dict[str, int] = {}
    for h in bus.hosts:
        for pub in h.pubs.values():
            if isinstance(pub, LocalPublisher):
                published[pub.topic_name] = published.get(pub.topic_name, 0) + pub.published
    out = {"finished": clock.finished, "ticks": clock.conductor.tick + 1,
           "local_inputs": bus.local_inputs, "nodes": {}}
    for h in bus.hosts:
        out["nodes"][h.fqn] = {
            "steps": h.step_index,
            "samples": getattr(h.core, "samples", None),
            "inputs": {c.name: {"topic": h.topics[c.name], "received": c.received,
                                "published": published.get(h.topics[c.name])}
                       for c in h.channels}}
    print(json.dumps(out))
    for n in [*nodes, clock]:
        n.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(float(sys.argv[1]), float(sys.argv[2])))
