"""Wiring shared by the nodes: parameters from schemas, QoS, lockstep stepping, process lifetime.

The nodes stay thin: they declare their parameters from :mod:`ipmc_fin_ros.params`, hand the values
to the pure core, and exchange its inputs and outputs over topics. This module holds the rclpy side
of that pattern once, for all of them.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from ipmc_fin_msgs.msg import StepDone
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header

from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.params import ParamSpec, validate
from ipmc_fin_ros.sim.lockstep import InputChannel, StepSynchronizer

# Graph data (states, wrenches, waveforms, odometry, step reports): reliable, deep enough (10 s of
# ticks at 100 Hz) that a Python subscriber stalled by CPU starvation (seen: 1.1 s) drops no
# samples, and transient-local: a reader that a writer matches a little after the reader saw the
# writer (discovery is not symmetric in time) still gets the first samples — without that, a
# lockstep run could wait forever for a tick-0 message (seen once in a few hundred runs). A
# transient-local writer also serves volatile readers (ros2 topic echo, user nodes).
BATCH_HISTORY = 4096   # messages a batch input keeps between two steps

DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The graph's writers and readers in real-time mode (see graph_qos): volatile, so that any
# publisher matches a stepped node's inputs (a user's node with the ROS default QoS, hardware
# sensing) and late subscribers get live data; in lockstep the graph is ours and uses DATA_QOS.
REALTIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# Commands from users or the mission: the ROS default (reliable, volatile) so any publisher matches.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# /clock: reliable and transient-local (as DATA_QOS) so lockstep never loses a tick; best-effort
# volatile readers such as rclpy's time source still match. In real time: graph_qos(False).
CLOCK_QOS = DATA_QOS
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

STEADY = ClockType.STEADY_TIME


def graph_qos(lockstep: bool) -> QoSProfile:
    """QoS of the graph's data writers and of the observers' readers.

    Lockstep: ``DATA_QOS`` (transient-local, see above). Real time: the same depth and
    reliability but volatile, as sensors and ROS drivers publish — a late subscriber
    (``ros2 topic echo``, Foxglove, PlotJuggler), which matches a transient-local writer's
    durability, would otherwise first get up to ``depth`` old messages; in real time nothing
    waits for a particular message (commands repeat every tick), so there is no race to cover.
    """
    return DATA_QOS if lockstep else REALTIME_QOS


def stamp_to_ns(stamp: TimeMsg) -> int:
    """Convert a ``builtin_interfaces/Time`` to integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    """Convert integer nanoseconds to ``builtin_interfaces/Time``."""
    return TimeMsg(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    type_map = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
                float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
                list: ParameterType.PARAMETER_STRING_ARRAY}
    d = ParameterDescriptor(name=spec.name, type=type_map[spec.kind],
                            description=spec.description, read_only=spec.read_only)
    constraints = f"allowed: {spec.range_text()}"
    d.additional_constraints = constraints
    if not spec.allow_zero and (spec.minimum is not None or spec.maximum is not None):
        lo = -sys.float_info.max if spec.minimum is None else spec.minimum
        hi = sys.float_info.max if spec.maximum is None else spec.maximum
        if spec.kind is float:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                         step=0.0)]
        elif spec.kind is int:
            d.integer_range = [IntegerRange(from_value=int(max(lo, -2**62)),
                                            to_value=int(min(hi, 2**62)), step=1)]
    return d


class SpecParameters:
    """Declare a node's parameters from a schema and validate every change with it.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    specs : sequence of ParamSpec
        Its schema (:mod:`ipmc_fin_ros.params`).
    on_change : callable, optional
        ``on_change(name, value)`` called after an accepted run-time change; it may raise
        :class:`ConfigError` to reject it.
    """

    def __init__(self, node: Node, specs: Sequence[ParamSpec],
                 on_change: Callable[[str, Any], None] | None = None) -> None:
        self.node = node
        self.specs = {s.name: s for s in specs}
        self.on_change = on_change
        self.values: dict[str, Any] = {}
        self.rejected = 0
        for spec in specs:
            default = spec.default
            p = node.declare_parameter(spec.name, default, _descriptor(spec))
            try:
                self.values[spec.name] = validate(spec, p.value)
            except ConfigError as exc:
                fqn = node.get_fully_qualified_name()
                raise ConfigError(exc.field, f"{exc.reason} (node {fqn})") from None
        self._started = True
        node.add_on_set_parameters_callback(self._on_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        staged: dict[str, Any] = {}
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                continue  # use_sim_time and other rclpy-owned parameters
            try:
                staged[p.name] = validate(spec, p.value)
            except ConfigError as exc:
                self.rejected += 1
                self.node.get_logger().warning(f"parameter rejected: {exc}")
                return SetParametersResult(successful=False, reason=str(exc))
        for name, value in staged.items():
            if self.on_change is not None:
                try:
                    self.on_change(name, value)
                except ConfigError as exc:
                    self.rejected += 1
                    self.node.get_logger().warning(f"parameter rejected: {exc}")
                    return SetParametersResult(successful=False, reason=str(exc))
            self.values[name] = value
        return SetParametersResult(successful=True)


def parameter_value(v: Any) -> Any:
    """``rcl_interfaces/ParameterValue`` for a bool, int, float or string."""
    from rcl_interfaces.msg import ParameterValue

    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(v))


def diagnostic_status(name: str, hardware_id: str, level: int | bytes, message: str,
                      values: dict[str, Any]) -> DiagnosticStatus:
    """Build a ``DiagnosticStatus`` with values formatted as strings."""
    kv = []
    for k, v in values.items():
        if isinstance(v, float):
            text = "nan" if math.isnan(v) else f"{v:.6g}"
        else:
            text = str(v)
        kv.append(KeyValue(key=str(k), value=text))
    lvl = level if isinstance(level, bytes) else bytes([int(level)])
    return DiagnosticStatus(level=lvl, name=name, message=message, hardware_id=hardware_id,
                            values=kv)


class SchemaChecked:
    """Mixin for nodes with a :class:`SpecParameters` ``self.p``: schema reasons for refusals.

    rclpy's own refusal of a wrong type names neither the parameter nor its range, and it refuses
    an integer for a floating-point parameter (what ``ros2 param set ... 6`` sends). This checks
    every request against the schema first — type, range, read-only — converts integers for
    floating-point parameters, lets the node check the request as a whole
    (:meth:`precheck_group`), and only then hands it to rclpy. The values the request would give
    are in ``self._staged`` while the node's ``on_change`` callbacks run.
    """

    _staged: dict[str, Any] | None = None

    def precheck_group(self, staged: dict[str, Any], names: list[str]) -> str:
        """Return a reason to refuse the request as a whole, or "" (override per node)."""
        return ""

    def _precheck(self, params: list[Parameter]) -> list[Parameter] | SetParametersResult:
        p = getattr(self, "p", None)
        if p is None:                       # still declaring: rclpy's own checks
            return params
        out = []
        staged = dict(p.values)
        for prm in params:
            spec = p.specs.get(prm.name)
            if spec is None or prm.type_ is Parameter.Type.NOT_SET:
                out.append(prm)
                continue
            reason = ""
            if spec.read_only:
                reason = (f"{prm.name}: read-only, set at start-up only "
                          f"(allowed: {spec.range_text()})")
            else:
                try:
                    validate(spec, prm.value)
                except ConfigError as exc:
                    reason = str(exc)
            if reason:
                return self._refuse(reason)
            if spec.kind is float and prm.type_ is Parameter.Type.INTEGER:
                prm = Parameter(prm.name, Parameter.Type.DOUBLE, float(prm.value))
            staged[prm.name] = validate(spec, prm.value)
            out.append(prm)
        reason = self.precheck_group(staged, [prm.name for prm in out])
        if reason:
            return self._refuse(reason)
        self._staged = staged
        return out

    def _refuse(self, reason: str) -> SetParametersResult:
        p = getattr(self, "p", None)
        if p is not None:
            p.rejected += 1
        self.get_logger().warning(f"parameter rejected: {reason}")  # type: ignore[attr-defined]
        return SetParametersResult(successful=False, reason=reason)

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """Set parameters (all or none), refusing with the schema's reason."""
        checked = self._precheck(list(parameter_list))
        if isinstance(checked, SetParametersResult):
            return checked
        try:
            return super().set_parameters_atomically(checked)  # type: ignore[misc]
        finally:
            self._staged = None

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Set parameters one by one, each as :meth:`set_parameters_atomically`."""
        return [self.set_parameters_atomically([prm]) for prm in parameter_list]


class SteppedNode(SchemaChecked, Node):
    """A node advanced by ``/clock`` ticks under the lockstep protocol.

    Subclasses register their inputs with :meth:`add_input` (which creates the subscription) and
    implement :meth:`on_step`. This class announces readiness to ``sim_clock`` once every required
    input has a matched publisher, runs :meth:`on_step` for each tick whose inputs are complete
    (lockstep) or with the latest inputs (real time), then acknowledges the tick on
    ``/sim/step_done``.
    """

    def __init__(self, name: str, *, lockstep: bool, step_period: float, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.lockstep = lockstep
        self.step_period = step_period
        self._channels: list[InputChannel] = []
        self._subs: dict[str, Any] = {}
        self._sync: StepSynchronizer | None = None
        self.started = False
        self.step_index = 0
        self.overruns = 0
        self.step_wall_time_max = 0.0
        self._done_pub = self.create_publisher(StepDone, "/sim/step_done", DATA_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._steady = Clock(clock_type=STEADY)
        self._ready_timer = self.create_timer(0.2, self._announce_ready, clock=self._steady)

    # -- wiring -------------------------------------------------------------------------------
    def add_input(self, msg_type: Any, topic: str, *, required: bool = True,
                  batch: bool = False, qos: QoSProfile | None = None) -> None:
        """Subscribe to ``topic`` as a stamped input of the step (``msg.header.stamp``).

        With ``batch`` the step gets the list of every message since the previous step (a
        stream published several times per tick, see :mod:`ipmc_fin_ros.sim.lockstep`). The
        default QoS is :func:`graph_qos` of the mode.
        """
        if qos is None:
            qos = graph_qos(self.lockstep)
        # A batch input holds every message between two steps: 4096 covers a 40 kHz sensor at
        # the default 100 ms tick; beyond that the oldest are dropped and counted.
        channel = InputChannel(topic, required=required, batch=batch,
                               history=BATCH_HISTORY if batch else 256)
        self._channels.append(channel)

        def cb(msg: Any, _topic: str = topic) -> None:
            self._on_input(_topic, msg)

        self._subs[topic] = self.create_subscription(msg_type, topic, cb, qos)

    @property
    def inputs_dropped(self) -> int:
        """Messages of batch inputs lost to the input history before a step had them."""
        return sum(c.dropped for c in self._channels)

    def start_stepping(self) -> None:
        """Finish wiring: subscribe to ``/clock`` (call at the end of the subclass constructor)."""
        self._sync = StepSynchronizer(self._channels, lockstep=self.lockstep)
        self._clock_sub = self.create_subscription(ClockMsg, "/clock", self._on_clock,
                                                   graph_qos(self.lockstep))

    # -- protocol -----------------------------------------------------------------------------
    def inputs_matched(self) -> bool:
        """Whether ``/clock`` and every required input have at least one matched publisher."""
        clock = getattr(self, "_clock_sub", None)
        if clock is None or clock.get_publisher_count() == 0:
            return False
        return all(self._subs[c.name].get_publisher_count() > 0
                   for c in self._channels if c.required)

    def _announce_ready(self) -> None:
        if self.started:
            self._ready_timer.cancel()
            return
        if self.inputs_matched():
            msg = StepDone(node=self.get_fully_qualified_name(), kind=StepDone.READY)
            self._done_pub.publish(msg)

    def _on_clock(self, msg: ClockMsg) -> None:
        assert self._sync is not None
        self._run(self._sync.on_tick(stamp_to_ns(msg.clock)))

    def _on_input(self, topic: str, msg: Any) -> None:
        if self._sync is None:
            return
        self._run(self._sync.on_input(topic, stamp_to_ns(msg.header.stamp), msg))

    def _run(self, steps: list[tuple[int, int | None, dict[str, Any]]]) -> None:
        for stamp, prev, inputs in steps:
            self.started = True
            t0 = time.perf_counter()
            dt = 0.0 if prev is None else (stamp - prev) * 1e-9
            self.on_step(stamp, dt, inputs)
            wall = time.perf_counter() - t0
            self.step_wall_time_max = max(self.step_wall_time_max, wall)
            if not self.lockstep and wall > dt > 0.0:
                self.overruns += 1
            self.step_index += 1
            self._done_pub.publish(StepDone(header=header(stamp),
                                            node=self.get_fully_qualified_name(),
                                            kind=StepDone.DONE, step=self.step_index))

    def on_step(self, stamp_ns: int, dt: float, inputs: dict[str, Any]) -> None:
        """Advance the model to ``stamp_ns`` over ``dt`` seconds and publish outputs stamped so."""
        raise NotImplementedError

    def publish_diagnostics(self, statuses: list[DiagnosticStatus], stamp_ns: int) -> None:
        """Publish ``statuses`` on ``/diagnostics``."""
        arr = DiagnosticArray(header=header(stamp_ns), status=statuses)
        self._diag_pub.publish(arr)


def header(stamp_ns: int, frame_id: str = "") -> Any:
    """``std_msgs/Header`` stamped ``stamp_ns`` in ``frame_id``."""
    return Header(stamp=ns_to_stamp(stamp_ns), frame_id=frame_id)


def make_executor() -> Any:
    """Return the executor every node spins.

    rclpy's EventsExecutor has several times less overhead per callback than the
    SingleThreadedExecutor, which matters at the lockstep tick rate;
    ``IPMC_FIN_EXECUTOR=single`` selects the SingleThreadedExecutor instead.
    """
    import os

    if os.environ.get("IPMC_FIN_EXECUTOR", "events") == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def node_help(argv: Sequence[str], doc: str | None, specs: Sequence[ParamSpec]) -> bool:
    """Print the node's description and parameter table for ``-h``/``--help``.

    Only options before ``--ros-args`` count. Returns whether it printed (the caller then exits
    0 without starting ROS).
    """
    user = list(argv[1:])
    if "--ros-args" in user:
        user = user[:user.index("--ros-args")]
    if not ({"-h", "--help"} & set(user)):
        return False
    print((doc or "").strip())
    print("\nParameters (--ros-args -p NAME:=VALUE, or --params-file FILE):")
    for s in specs:
        ro = ", read-only" if s.read_only else ""
        print(f"  {s.name} = {s.default!r}  [{s.range_text()}{ro}]\n      {s.description}")
    return True


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             on_signal: Callable[[Node], None] | None = None, *, doc: str | None = None,
             specs: Sequence[ParamSpec] = ()) -> int:
    """Run a node until Ctrl-C, SIGTERM or an external shutdown; return a process exit code.

    rclpy's own signal handlers are disabled so that ``on_signal`` (e.g. the drive's zero-volt
    output) runs with the ROS context still alive, *before* anything is torn down. Configuration
    errors exit with code 2 and a one-line message, not a traceback.

    Parameters
    ----------
    factory : callable
        Builds the node (after ``rclpy.init``).
    args : list of str, optional
        Command-line arguments (``--ros-args ...``); default ``sys.argv``.
    on_signal : callable, optional
        Called with the node first thing after SIGINT/SIGTERM and before shutdown.
    doc, specs : optional
        Description and parameter schema printed by ``--help``.
    """
    argv = args if args is not None else sys.argv
    if node_help(argv, doc, specs):
        return 0
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = {"sig": None}

    def handler(signum: int, _frame: Any) -> None:
        stop["sig"] = signum

    old_int = signal.signal(signal.SIGINT, handler)
    old_term = signal.signal(signal.SIGTERM, handler)
    node = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        import os

        prof_dir = os.environ.get("IPMC_FIN_PROFILE_DIR")   # developer aid: cProfile per node
        prof = None
        if prof_dir:
            import cProfile

            prof = cProfile.Profile(time.process_time)   # CPU time: the graph shares 2 cores
            prof.enable()
        while rclpy.ok() and stop["sig"] is None:
            executor.spin_once(timeout_sec=0.05)
        if prof is not None and prof_dir:
            prof.disable()
            name = node.get_fully_qualified_name().strip("/").replace("/", "_")
            prof.dump_stats(os.path.join(prof_dir, f"{name}.prof"))
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except rclpy.executors.ExternalShutdownException:
        pass
    finally:
        if node is not None and on_signal is not None:
            try:
                on_signal(node)
            except Exception as exc:  # noqa: BLE001 - shutting down: report, never mask exit
                print(f"error while stopping: {exc}", file=sys.stderr)
        if node is not None:
            import resource

            ru = resource.getrusage(resource.RUSAGE_SELF)
            steps = getattr(node, "step_index", 0)
            per = f", {1e3 * (ru.ru_utime + ru.ru_stime) / steps:.3f} ms per step" if steps else ""
            node.get_logger().info(f"exiting: CPU user {ru.ru_utime:.2f} s, system "
                                   f"{ru.ru_stime:.2f} s, {steps} steps{per}")
            node.destroy_node()
        rclpy.try_shutdown()
        if stop["sig"] is None:
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)
        else:
            # Stopped by a signal: a second SIGINT (ros2 launch forwards one after the terminal's)
            # must not raise KeyboardInterrupt inside rclpy's destructors during interpreter exit.
            # SIGTERM keeps its default, so a hung exit can still be ended (launch escalates).
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    return code
