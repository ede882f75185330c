"""A hand-started lockstep graph: a paused clock with a live conductor is no fault, a dead one is.

``sim_clock`` (lockstep, ``stall_timeout`` 3 s), ``fin_plant`` and ``fin_drive`` (lockstep, the
SCPI driver against an in-process emulator: the "instrument" whose output is measured) run as a
user starts them; this process is a fourth lockstep participant (it acknowledges every tick,
and can hold one, as a slow participant would) and publishes the user's commands at 10 Hz.

* a held tick shorter than ``stall_timeout`` (the heartbeat alive, reporting no stall): the
  clock pauses and nothing else happens — the instrument keeps its output, no fault;
* a held tick longer than it: the heartbeat reports the stall, the drive faults
  ("graph stalled"), 0 V; it recovers when the tick completes;
* ``sim_clock`` SIGKILLed (the heartbeat stops with the clock) while commands keep arriving:
  0 V within 1 s, "time source lost".
"""

from __future__ import annotations

import signal
import time

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("ipmc_fin_msgs.msg")

from hw_helpers import (  # noqa: E402
    Peer,
    Proc,
    emulator_zero_since,
    record,
    wait_for,
    zero_level,
)
from ipmc_fin_msgs.msg import StepDone  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402

from ipmc_fin_ros.nodes.convert import header, stamp_to_ns  # noqa: E402
from ipmc_fin_ros.nodes.qos import CLOCK_QOS, DATA_QOS  # noqa: E402
from ipmc_fin_ros.testing import ScpiEmulator  # noqa: E402

ME = "/hw_test_peer"
STALL = 3.0               # sim_clock stall_timeout [s]
CMD = (True, 0.02, 2.8)


class Participant:
    """The peer as a lockstep participant: READY, then DONE for every tick unless held."""

    def __init__(self, peer: Peer) -> None:
        self.peer = peer
        self.hold = False
        self.ticks = 0
        self.held: list[int] = []
        self.last_tick_wall = 0.0
        n = peer.node
        self.done_pub = n.create_publisher(StepDone, "/sim/step_done", DATA_QOS)
        n.create_subscription(ClockMsg, "/clock", self._on_clock, CLOCK_QOS)
        n.create_timer(0.05, self._timer, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_clock(self, msg: ClockMsg) -> None:
        self.ticks += 1
        self.last_tick_wall = time.monotonic()
        stamp = stamp_to_ns(msg.clock)
        if self.hold:
            self.held.append(stamp)
        else:
            self._done(stamp)

    def _done(self, stamp: int) -> None:
        self.done_pub.publish(StepDone(header=header(stamp), node=ME, kind=StepDone.DONE,
                                       step=self.ticks))

    def _timer(self) -> None:
        if self.ticks == 0:
            self.done_pub.publish(StepDone(node=ME, kind=StepDone.READY))
        elif not self.hold and self.held:
            for s in self.held:
                self._done(s)
            self.held.clear()


def test_lockstep_pause_is_no_fault_and_a_dead_conductor_is(new_domain_env, tmp_path) -> None:
    env = new_domain_env()
    emu = ScpiEmulator.for_model("keysight_33500").start()
    peer = Peer(env)
    part = Participant(peer)
    lock = ["-p", "use_sim_time:=true", "-p", "lockstep:=true"]
    procs = [
        Proc("fin_plant", "ipmc_fin_ros.nodes.fin_plant", [
            "--ros-args", "-r", "__ns:=/fin/left", "-p", "side:=left", *lock,
            "-p", "use_vehicle_speed:=false"], env, tmp_path),
        Proc("fin_drive", "ipmc_fin_ros.nodes.fin_drive", [
            "--ros-args", "-r", "__ns:=/fin/left", "-p", "side:=left", *lock,
            "-p", "driver:=scpi", "-p", f"driver.resource:={emu.resource}",
            "-p", "driver.instrument:=keysight_33500", "-p", "driver.amplifier_gain:=2.0",
            # lockstep runs faster than the wall clock: the user's 10 Hz commands would be
            # stale on simulated time at the default 0.5 s
            "-p", "limits.command_timeout:=5.0"], env, tmp_path),
        Proc("sim_clock", "ipmc_fin_ros.nodes.sim_clock", [
            "--ros-args", "-p", "real_time_factor:=0.0", "-p", f"stall_timeout:={STALL}",
            "-p", f"participants:=['/fin/left/fin_plant', '/fin/left/fin_drive', '{ME}']"],
            env, tmp_path)]
    plant, drive, clock = procs
    try:
        peer.command = CMD
        clock.wait_line("all participants ready", 60.0)
        wait_for(lambda: emu.channel(1).output_peak * 2 > 1.0, 60.0, "the drive driving",
                 tuple(procs))

        # 1. a held tick, shorter than stall_timeout: the clock pauses, nothing else happens
        ticks = part.ticks
        mark = len(emu.log)
        t0 = time.monotonic()
        part.hold = True
        # the tick this participant holds is the last one: the drive still steps it (and the
        # amplitude may still be ramping then); from 0.5 s after it the output must not change
        wait_for(lambda: part.held, 5.0, "the held tick", tuple(procs))
        wait_for(lambda: time.monotonic() > part.last_tick_wall + 0.5, 5.0, "the held step")
        peak = emu.channel(1).output_peak
        # (the drive's diagnostics come from its wall-clock fallback while the clock pauses:
        # once its last ones are 0.9 s old, checked every second, so within 1.9 s)
        level, msg, values = wait_for(lambda: peer.diag("fin_drive: resonance controller",
                                                        t0 + 0.3), 0.8 * STALL,
                                      "the drive's diagnostics during the pause")
        wait_for(lambda: time.monotonic() > t0 + 0.85 * STALL, 10.0, "the pause")
        assert part.ticks <= ticks + 2                       # the clock did pause
        assert emu.channel(1).output and emu.channel(1).output_peak == peak
        assert "OUTP1 OFF" not in [e.line for e in emu.log[mark:]]
        assert level < 2 and values["input_lost"] == "", msg
        print(f"\npaused {0.85 * STALL:g} s with the conductor alive: {msg}")
        part.hold = False
        wait_for(lambda: part.ticks > ticks + 20, 10.0, "the clock running again", tuple(procs))
        assert emu.channel(1).output and emu.channel(1).output_peak * 2 > 1.0

        # 2. held longer than stall_timeout: the conductor reports the stall, a fault
        ticks = part.ticks
        t0 = time.monotonic()
        part.hold = True
        since = wait_for(lambda: emulator_zero_since(emu, t0), STALL + 5.0, "0 V", tuple(procs))
        record(f"lockstep tick held > stall_timeout ({STALL:g} s), heartbeat reports the stall",
               since - t0, STALL + 0.5)
        assert STALL <= since - t0 <= STALL + 0.5
        _, msg, _ = wait_for(lambda: (d := peer.diag("fin_drive: driver", since + 0.2))
                             and "graph stalled" in d[1] and d, 5.0, "'graph stalled'")
        part.hold = False
        wait_for(lambda: emu.channel(1).output_peak * 2 > 1.0, 20.0, "driving again",
                 tuple(procs))

        # 3. the conductor dies (SIGKILL: no last heartbeat), commands keep arriving
        t0 = time.monotonic()
        clock.proc.send_signal(signal.SIGKILL)
        since = wait_for(lambda: emulator_zero_since(emu, t0), 5.0, "0 V", (plant, drive))
        record("sim_clock SIGKILLed (lockstep graph, commands continue)", since - t0, 1.0)
        assert since - t0 <= 1.0
        wait_for(lambda: time.monotonic() > t0 + 2.0, 5.0, "2 s")
        assert emulator_zero_since(emu, t0) == since and not emu.channel(1).output
        _, msg, _ = wait_for(lambda: (d := peer.diag("fin_drive: driver", t0 + 1.0))
                             and "time source lost" in d[1] and d, 5.0, "'time source lost'",
                             (drive,))
        assert emu.channel(1).output_peak * 2 <= zero_level()
    finally:
        peer.command = None
        for p in procs:
            p.stop()
        peer.close()
        emu.stop()
