"""``fin_vehicle``: several of the package's nodes in one process, on one executor.

What a component container does for C++ nodes: the nodes keep their names, namespaces,
parameters, topics and the lockstep protocol, but share one Python interpreter and one
executor, and talk to each other without DDS (:class:`~ipmc_fin_ros.nodes.local.LocalBus`):

* a required input that a node of this process publishes (the fins' ``drive``, ``state`` and
  ``wrench``, the body's ``odom`` and ``water_velocity``, the guidance's ``mission_command``) is
  not subscribed over DDS; the publisher hands the message object to the subscriber's input
  callback, once, after the callback that published it has finished its steps. Every message
  is still published over DDS (the recorder, ``fin_sim``'s monitor, ``ros2 topic echo`` and
  nodes in other processes get it); users' inputs (goal, setpoint, ``command``, e-stop) and
  inputs published elsewhere stay on DDS. A second publisher in another process on a topic
  fed locally is not heard here;
* one ``/clock`` subscription steps every node of the process in one callback per tick;
* the nodes' DONE reports of that tick leave as one ``/sim/step_done`` message listing them.

The trajectory is bit-identical to separate processes' (each node steps tick k with the inputs
stamped t(k-1), however they arrive; ``test/integration/test_composed.py``). At exit the
first node logs the wall time per tick spent stepping and waiting for the next tick.
``fin_sim --composed`` starts one such process per vehicle. Usage::

    fin_vehicle NODE_SPEC [NODE_SPEC ...] [--ros-args ...]

with ``NODE_SPEC`` = ``EXECUTABLE:NAMESPACE:PARAMS_FILE[:PARAMS_FILE...]``, e.g.
``fin_plant:/fin/left:config/fin_sim.yaml:/tmp/left_plant.yaml``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.nodes.local import LocalBus
from ipmc_fin_ros.nodes.run import run

_NODES = {
    "fin_plant": ("ipmc_fin_ros.nodes.fin_plant", "FinPlant"),
    "fin_drive": ("ipmc_fin_ros.nodes.fin_drive", "FinDrive"),
    "vehicle_dynamics": ("ipmc_fin_ros.nodes.vehicle_dynamics", "VehicleDynamics"),
    "guidance": ("ipmc_fin_ros.nodes.guidance", "Guidance"),
}


def parse_spec(text: str) -> tuple[str, str, list[str]]:
    """``EXECUTABLE:NAMESPACE:FILE[:FILE...]`` -> ``(executable, namespace, files)``.

    Raises
    ------
    ConfigError
        On an unknown executable or a malformed spec.
    """
    parts = text.split(":")
    if len(parts) < 2 or parts[0] not in _NODES:
        raise ConfigError("node", f"expected EXECUTABLE:NAMESPACE[:PARAMS_FILE...] with "
                                  f"EXECUTABLE one of {', '.join(_NODES)}, got {text!r}")
    return parts[0], parts[1] or "/", [p for p in parts[2:] if p]


def build(specs: Sequence[str]) -> list[Any]:
    """Create the nodes of ``specs`` (after ``rclpy.init``)."""
    import importlib

    nodes = []
    bus = LocalBus()
    with bus.collecting():
        for text in specs:
            exe, ns, files = parse_spec(text)
            mod, cls = _NODES[exe]
            node_cls = getattr(importlib.import_module(mod), cls)
            args = ["--ros-args"]
            for f in files:
                args += ["--params-file", f]
            nodes.append(node_cls(namespace=ns, cli_args=args, use_global_arguments=False))
    bus.connect()
    if nodes:
        routed = sum(len(v) for v in bus.local_inputs.values())
        nodes[0].get_logger().info(f"{len(nodes)} nodes in one process; {routed} inputs "
                                   "delivered locally, one /clock subscription")
    return nodes


def _stop(node: Any, why: str) -> None:
    bus = getattr(getattr(node, "host", None), "bus", None)
    if bus is not None and bus.hosts and bus.hosts[0].node is node:
        node.get_logger().info(f"local delivery: {bus.timing()}")
    zero = getattr(node, "zero_now", None)
    if zero is not None:
        zero(f"signal {why}")
        time.sleep(0.05)


def main(args: list[str] | None = None) -> int:
    """Run the nodes given on the command line in one process."""
    argv = list(args if args is not None else sys.argv)
    user = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if not user or {"-h", "--help"} & set(user):
        print(__doc__)
        return 0 if user else 2
    try:
        specs = [s for s in user if not s.startswith("-")]
        for s in specs:
            parse_spec(s)
    except ConfigError as exc:
        print(f"fin_vehicle: error: {exc}", file=sys.stderr)
        return 2
    return run(lambda: build(specs), argv[:1] + argv[1 + len(user):], on_stop=_stop,
               exit_process=args is None)


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["build", "main", "parse_spec"]
