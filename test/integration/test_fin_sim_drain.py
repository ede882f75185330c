"""fin_sim's end of a lockstep run: the summary waits for the nodes' diagnostics still in flight.

When ``sim_clock`` exits, every node has stepped the last tick and published its diagnostics, but
they may not have reached fin_sim's monitor yet (CI once reported the guidance's state of a second
before the end). The supervisor's drain stage is stepped here on a real :class:`RunObserver`
fed by hand, with the plan of the default graph: it ends only once each node's diagnostics
stamped at the last periodic stamp (and sim_clock's at the end) are in, or after
``DRAIN_TIMEOUT``, naming what did not come.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")

from ipmc_fin_ros.cli import fin_sim  # noqa: E402
from ipmc_fin_ros.core import OK, Diagnostic  # noqa: E402
from ipmc_fin_ros.sim.graph import build_graph  # noqa: E402
from ipmc_fin_ros.sim.observer import RunObserver  # noqa: E402

SEC = 1_000_000_000


def supervisor(duration: float, step: float) -> tuple[type, SimpleNamespace]:
    procs = build_graph(duration=duration, real_time_factor=0.0, step_period=step)
    obs = RunObserver([""], fin_sim.SIDES)
    sup = SimpleNamespace(plan=SimpleNamespace(procs=procs), args=SimpleNamespace(step=step),
                          observer=obs, sim_time=duration, done=False, _drain_until=10.0,
                          diagnostics_incomplete=[])
    cls = fin_sim._supervisor_class()
    sup.missing_final_diagnostics = lambda: cls.missing_final_diagnostics(sup)
    return cls, sup


def feed(sup: SimpleNamespace, fqns: list[str], stamp_ns: int) -> None:
    value = [(("sim_clock" if f == "/sim_clock" else f), Diagnostic("x", OK, "ok", {}))
             for f in fqns]
    sup.observer.feed_value("/diagnostics", "Diagnostics", stamp_ns, value)


def test_the_drain_waits_for_every_nodes_last_diagnostics():
    cls, sup = supervisor(30.0, 0.1)
    nodes = [p.fqn for p in sup.plan.procs if p.executable != "sim_clock"]
    assert len(nodes) >= 6
    # everything up to a second before the end has come, the end's not yet
    feed(sup, [*nodes, "/sim_clock"], 29 * SEC)
    assert cls.missing_final_diagnostics(sup) == sorted(
        [*nodes, "/sim_clock"], key=[p.fqn for p in sup.plan.procs].index)
    cls._drain(sup, 1.0)
    assert not sup.done
    # the nodes' of 30 s arrive, one still missing: still waiting
    feed(sup, nodes[1:], 30 * SEC)
    feed(sup, ["/sim_clock"], 30 * SEC)
    assert cls.missing_final_diagnostics(sup) == [nodes[0]]
    cls._drain(sup, 2.0)
    assert not sup.done
    feed(sup, nodes[:1], 30 * SEC)
    cls._drain(sup, 3.0)
    assert sup.done and sup.diagnostics_incomplete == []


def test_the_last_periodic_stamp_is_waited_for_not_the_end():
    # a 0.3 s tick to 2.7 s: the nodes' last periodic diagnostics are at 2.4 s (0, 1.2, 2.4),
    # sim_clock's at its last tick, 2.7 s
    cls, sup = supervisor(2.7, 0.3)
    nodes = [p.fqn for p in sup.plan.procs if p.executable != "sim_clock"]
    feed(sup, nodes, 2_400_000_000)
    assert cls.missing_final_diagnostics(sup) == ["/sim_clock"]
    feed(sup, ["/sim_clock"], 2_700_000_000)
    assert cls.missing_final_diagnostics(sup) == []


def test_what_did_not_come_in_time_is_named(capsys):
    cls, sup = supervisor(10.0, 0.1)
    nodes = [p.fqn for p in sup.plan.procs if p.executable != "sim_clock"]
    feed(sup, [*nodes[1:], "/sim_clock"], 10 * SEC)
    cls._drain(sup, 9.9)
    assert not sup.done
    cls._drain(sup, 10.1)                        # past _drain_until
    assert sup.done and sup.diagnostics_incomplete == [nodes[0]]
    assert nodes[0] in capsys.readouterr().err
