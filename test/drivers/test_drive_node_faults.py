"""Topic-level fault tests of ``fin_drive`` driving the SCPI emulator.

``fin_drive`` runs as a subprocess in real-time mode (``lockstep:=false``) with the SCPI driver
pointed at an in-process :class:`ScpiEmulator`. This test process is the rest of the graph: it
publishes ``/clock``, ``FinCommand`` and a fake linear plant's ``FinState``
(flapping = K * drive voltage, computed from the ``drive`` topic), and it reads ``/diagnostics``.
Every assertion is about the voltage the emulated instrument produced.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("ipmc_fin_msgs.msg")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from ipmc_fin_msgs.msg import DriveWaveform, FinCommand, FinState  # noqa: E402
from lifecycle_msgs.msg import Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from ros_helpers import call_answered  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from ipmc_fin_ros.nodes.convert import ns_to_stamp  # noqa: E402
from ipmc_fin_ros.nodes.qos import CLOCK_QOS, COMMAND_QOS, DATA_QOS  # noqa: E402
from ipmc_fin_ros.testing import ScpiEmulator  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
NODE = REPO / "ipmc_fin_ros" / "nodes" / "fin_drive.py"
pytestmark = pytest.mark.skipif(not NODE.exists(), reason="fin_drive node not present")

GAIN = 2.0
K_PLANT = 0.02          # fake plant gain [rad/V]: 0.5 rad needs 25 V, so the 3 V limit binds
LIMIT = 3.0
STEP = 0.01             # sim tick [s]
MIN_VPP = 0.002         # keysight_33500.yaml limits.min_amplitude
IDN = "Keysight Technologies,33522B,MY00000001,4.00"
PROBE = "no such transition"  # a transition label the node refuses without effect


def ipmc_peak(emu: ScpiEmulator) -> float:
    """Voltage at the IPMC now [V]: generator output peak times the amplifier gain."""
    return emu.channel(1).output_peak * GAIN


class Harness:
    """The test side of the graph: clock, commands, fake plant, diagnostics."""

    def __init__(self, emu: ScpiEmulator, env: dict[str, str],
                 extra_args: tuple[str, ...] = ()) -> None:
        self.emu = emu
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("drive_fault_harness", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        n = self.node
        self.clock_pub = n.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.cmd_pub = n.create_publisher(FinCommand, "/fin/left/command", COMMAND_QOS)
        self.state_pub = n.create_publisher(FinState, "/fin/left/state", DATA_QOS)
        self.estop_pub = n.create_publisher(Bool, "/fin/left/estop", COMMAND_QOS)
        self.wave: DriveWaveform | None = None
        self.driver_diag: tuple[int, str, dict[str, str]] | None = None
        # as a user would subscribe (ROS default QoS): the real-time graph writes volatile
        n.create_subscription(DriveWaveform, "/fin/left/drive", self._on_wave, 10)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.reset_cli = n.create_client(Trigger, "/fin/left/fin_drive/reset_estop")
        self.lifecycle_cli = n.create_client(ChangeState, "/fin/left/fin_drive/change_state")
        self.t = 1.0
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "ipmc_fin_ros.nodes.fin_drive", "--ros-args",
             "-r", "__ns:=/fin/left", "-p", "side:=left", "-p", "lockstep:=false",
             "-p", "use_sim_time:=true",
             "-p", f"step_period:={STEP}", "-p", "driver:=scpi",
             "-p", f"driver.resource:={emu.resource}",
             "-p", "driver.instrument:=keysight_33500",
             "-p", f"driver.amplifier_gain:={GAIN}", "-p", "driver.timeout:=0.2",
             "-p", f"limits.voltage_limit:={LIMIT}", "-p", "limits.command_timeout:=0.5",
             *extra_args],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    # -- callbacks
    def _on_wave(self, msg: DriveWaveform) -> None:
        self.wave = msg

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith("fin_drive: driver"):
                level = st.level if isinstance(st.level, int) else st.level[0]
                self.driver_diag = (level, st.message, {kv.key: kv.value for kv in st.values})

    # -- helpers
    def spin(self, seconds: float = 0.0) -> None:
        end = time.monotonic() + seconds
        while True:
            self.ex.spin_once(timeout_sec=0.001)
            if time.monotonic() >= end:
                return

    def wait_graph(self, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.spin(0.05)
            if self.proc.poll() is not None:
                out = self.proc.stdout.read() if self.proc.stdout else ""
                raise AssertionError(f"fin_drive exited early ({self.proc.returncode}): {out}")
            if (self.clock_pub.get_subscription_count() > 0
                    and self.cmd_pub.get_subscription_count() > 0
                    and self.state_pub.get_subscription_count() > 0
                    and self.estop_pub.get_subscription_count() > 0
                    and self.node.count_publishers("/fin/left/drive") > 0):
                break
        else:
            raise AssertionError("fin_drive did not appear on the graph")
        # The lifecycle client's requests are not resent: have the node answer it once (an
        # unknown transition label, refused without effect) so its response path is matched.
        probe = ChangeState.Request()
        probe.transition.label = PROBE
        left = max(end - time.monotonic(), 5.0)
        assert not self.call(self.lifecycle_cli, probe, timeout=left).success

    def command(self, enable: bool, amplitude: float, frequency: float) -> None:
        msg = FinCommand(enable=enable, amplitude=amplitude, frequency=frequency)
        msg.header.stamp = ns_to_stamp(int(round(self.t * 1e9)))
        self.cmd_pub.publish(msg)

    def tick(self) -> None:
        self.t += STEP
        stamp = ns_to_stamp(int(round(self.t * 1e9)))
        w = self.wave
        v = 0.0
        if w is not None and w.output_enabled:
            v = w.offset + w.amplitude * math.sin(2 * math.pi * w.frequency * self.t)
        st = FinState(drive_voltage=v, drive_amplitude=w.amplitude if w else 0.0,
                      drive_frequency=w.frequency if w else 0.0,
                      drive_offset=w.offset if w else 0.0, drive_current=math.nan,
                      flapping_angle=K_PLANT * v)
        st.header.stamp = stamp
        self.state_pub.publish(st)
        self.clock_pub.publish(Clock(clock=stamp))
        self.spin(0.004)

    def run(self, sim_seconds: float, command: tuple[bool, float, float] | None = None,
            until: Callable[[], bool] | None = None, every: int = 10) -> bool:
        """Tick for up to ``sim_seconds``; stop early (True) once ``until()`` holds."""
        for k in range(int(round(sim_seconds / STEP))):
            if command is not None and k % every == 0:
                self.command(*command)
            self.tick()
            assert self.proc.poll() is None, "fin_drive died"
            if until is not None and until():
                return True
        return until is None

    def call(self, client, request, timeout: float = 20.0,  # type: ignore[no-untyped-def]
             resend_after: float | None = 2.0):
        """The first answer to ``request``, ticking the graph meanwhile (the node keeps
        stepping while it serves). The request is resent while unanswered (see
        :func:`ros_helpers.call_answered`); lifecycle transitions are not repeatable and are
        sent once, on a client :meth:`wait_graph` has had answered."""
        if isinstance(request, ChangeState.Request) and request.transition.label != PROBE:
            resend_after = None
        return call_answered(client, request, self.tick, timeout, resend_after)

    def diag_until(self, pred: Callable[[tuple[int, str, dict[str, str]]], bool],
                   command: tuple[bool, float, float] | None = None,
                   sim_seconds: float = 3.0) -> tuple[int, str, dict[str, str]]:
        self.driver_diag = None
        ok = self.run(sim_seconds, command,
                      until=lambda: self.driver_diag is not None and pred(self.driver_diag))
        assert ok and self.driver_diag is not None, f"diagnostics: {self.driver_diag}"
        return self.driver_diag

    def close(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        out = self.proc.stdout.read() if self.proc.stdout else ""
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        return out


@pytest.fixture
def harness(ros_env: dict[str, str]) -> Iterator[Harness]:
    emu = ScpiEmulator(idn=IDN).start()
    h = Harness(emu, ros_env)
    try:
        h.wait_graph()
        yield h
    finally:
        h.close()
        emu.stop()


DRIVE = (True, 0.5, 5.0)   # 0.5 rad at a fixed 5 Hz: needs 25 V, saturates at the limit


def at_limit(h: Harness) -> Callable[[], bool]:
    return lambda: ipmc_peak(h.emu) >= 0.99 * LIMIT


def at_zero(h: Harness) -> Callable[[], bool]:
    return lambda: ipmc_peak(h.emu) <= MIN_VPP / 2 * GAIN + 1e-12


def test_node_faults_end_to_end(harness: Harness) -> None:
    h, emu = harness, harness.emu
    # 1. driving: the instrument reaches the voltage limit and never exceeds it
    assert h.run(10.0, DRIVE, until=at_limit(h)), f"peak {ipmc_peak(emu)}"
    assert emu.max_output_peak(1) * GAIN <= LIMIT * (1 + 1e-9)
    ch = emu.channel(1)
    assert ch.frequency == pytest.approx(5.0) and ch.output and ch.load == "INF"

    # 2. commands stop: the watchdog drives the instrument to 0 V
    assert h.run(3.0, None, until=at_zero(h)), f"peak {ipmc_peak(emu)}"
    lvl, msg, _ = h.diag_until(lambda d: "stale" in d[1])
    assert lvl == 1

    # 3. commands resume: back to the limit
    assert h.run(10.0, DRIVE, until=at_limit(h))

    # 4. a non-finite command: refused, counted, output held at zero
    h.command(True, math.nan, 5.0)
    assert h.run(2.0, None, until=at_zero(h))
    _, _, values = h.diag_until(lambda d: int(d[2].get("refused_nonfinite", "0")) >= 1)
    assert int(values["refused_nonfinite"]) >= 1

    # 5. e-stop topic: zero and output off, latched through valid commands until reset
    assert h.run(10.0, DRIVE, until=at_limit(h))
    h.estop_pub.publish(Bool(data=True))
    assert h.run(2.0, DRIVE, until=lambda: not emu.channel(1).output)
    emu.clear_log()
    h.run(1.5, DRIVE)
    assert emu.max_output_peak(1) == 0.0 and not emu.channel(1).output
    lvl, msg, values = h.diag_until(lambda d: "e-stop" in d[1], DRIVE)
    assert lvl == 2 and values["estop_latched"] == "1"
    res = h.call(h.reset_cli, Trigger.Request())
    assert res.success, res.message
    assert h.run(10.0, DRIVE, until=at_limit(h))

    # 6. the instrument hangs mid-run: node survives, output zero once it answers again
    emu.set_fault("timeout")
    lvl, msg, _ = h.diag_until(lambda d: d[0] == 2 and "driver error" in d[1], DRIVE, 10.0)
    assert h.proc.poll() is None
    emu.set_fault(None)
    assert h.run(5.0, DRIVE, until=lambda: not emu.channel(1).output and at_zero(h)())
    assert emu.channel(1).offset == 0.0
    # explicit re-activation recovers (re-configure) and drives again
    req = ChangeState.Request()
    req.transition.id = Transition.TRANSITION_ACTIVATE
    res = h.call(h.lifecycle_cli, req)
    assert res.success
    assert h.run(10.0, DRIVE, until=at_limit(h))
    assert emu.max_output_peak(1) * GAIN <= LIMIT * (1 + 1e-9)


def test_sigterm_zeroes_the_instrument_first(harness: Harness) -> None:
    h, emu = harness, harness.emu
    assert h.run(10.0, DRIVE, until=at_limit(h))
    mark = len(emu.log)
    h.proc.send_signal(signal.SIGTERM)
    end = time.monotonic() + 20
    while h.proc.poll() is None and time.monotonic() < end:
        h.tick()
    assert h.proc.poll() == 0
    after = [e.line for e in emu.log[mark:]]
    zero_amp, off = "SOUR1:VOLT 0.002", "OUTP1 OFF"
    assert zero_amp in after and off in after, after
    i0 = after.index(zero_amp)
    assert i0 < after.index(off)
    # after the zeroing starts, nothing but zeroing commands and queries reach the instrument
    setters = [c for c in after[i0:] if not c.endswith("?")]
    assert set(setters) <= {zero_amp, "SOUR1:VOLT:OFFS 0", off}, setters
    ch = emu.channel(1)
    assert not ch.output and ch.offset == 0.0 and ch.amplitude_vpp == pytest.approx(MIN_VPP)
