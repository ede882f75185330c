"""fin_replay: republish a recording's messages on their topics with their original timing.

Usage::

    fin_replay FILE.mcap [--rate R] [--topics T1,T2] [--start-offset S] [--loop]
               [--clock-hz HZ] [--wait-for-subscribers S] [--delay S]

Messages are published in the order of their recorded receive times (``log_time``, whatever
their order in the file), as the serialized bytes that were recorded, spaced by those times
divided by ``--rate`` (``--rate 0``: as fast as possible). ``--start-offset`` skips that much
recorded time from the earliest message.
``/clock`` (``rosgraph_msgs/Clock``): when the recording holds a ``/clock`` topic it is
replayed like any other; otherwise the player publishes the recorded time (the receive
timestamp of the playback position) at ``--clock-hz`` (default 40 Hz, 0 disables).

A topic's type must be importable (its Python message package installed, e.g. the package's
``ipmc_fin_msgs``); topics of other types are skipped with a warning. The QoS of each publisher
follows the recorded ``offered_qos_profiles`` (reliability, durability).

Options are checked before anything is published: ``--rate`` must be 0 or in [0.001, 1000],
``--start-offset`` finite, >= 0 and within the recording, ``--delay`` and
``--wait-for-subscribers`` in [0, 3600] s, ``--clock-hz`` 0 or in [0.1, 10000].

Exit status: 0 after playing everything; 1 on a truncated or damaged file (played as far as it is
complete; the player says what it recovered); 2 on unusable input (no such file, not an MCAP
file, a topic not in the recording, an option out of range) -- one line, no traceback; 130 when
interrupted (SIGINT/SIGTERM).

A topic recorded with two types (two channels of one name) is played with the type of its first
channel; the other is skipped with a warning (one process cannot publish two types on one topic).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

from ipmc_fin_ros import yamlio
from ipmc_fin_ros.errors import ConfigError
from ipmc_fin_ros.recording.reader import ChannelInfo, McapBag


def _qos_from_channel(ch: ChannelInfo) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = True
    latched = ch.topic == "/tf_static"
    text = ch.metadata.get("offered_qos_profiles", "")
    try:
        profiles = yamlio.safe_load(text) if text else None
    except yamlio.YAMLError:
        profiles = None
    if isinstance(profiles, list) and profiles and isinstance(profiles[0], dict):
        rel = str(profiles[0].get("reliability", "reliable")).lower()
        dur = str(profiles[0].get("durability", "volatile")).lower()
        reliable = rel not in ("best_effort", "2")
        latched = dur in ("transient_local", "1")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="fin_replay", description=__doc__.split("\n")[0])
    p.add_argument("file", help="recording (.mcap file or rosbag2 bag directory)")
    p.add_argument("--rate", type=float, default=1.0,
                   help="playback speed factor (0: as fast as possible)")
    p.add_argument("--topics", default="", help="comma-separated topics to replay (default all)")
    p.add_argument("--start-offset", type=float, default=0.0,
                   help="skip this many seconds of recorded time from the start [s]")
    p.add_argument("--loop", action="store_true", help="replay until interrupted")
    p.add_argument("--clock-hz", type=float, default=40.0,
                   help="rate of the generated /clock [Hz] (0: none)")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0,
                   help="wait up to this long [s] for every topic to have a subscriber")
    p.add_argument("--delay", type=float, default=0.0, help="sleep before playing [s]")
    p.add_argument("--quiet", action="store_true")
    args, _ros = p.parse_known_args(argv)
    return args


def check_options(rate: float, start_offset: float, delay: float, wait: float,
                  clock_hz: float, duration_s: float | None = None) -> None:
    """Refuse non-finite or absurd playback options.

    Parameters
    ----------
    rate : float
        Speed factor: 0 (as fast as possible) or in [0.001, 1000].
    start_offset : float
        Recorded time to skip [s]: finite, >= 0 and at most ``duration_s``.
    delay, wait : float
        ``--delay`` and ``--wait-for-subscribers`` [s], in [0, 3600].
    clock_hz : float
        Rate of the generated ``/clock`` [Hz]: 0 or in [0.1, 10000].
    duration_s : float, optional
        Span of the recording's receive times [s].

    Raises
    ------
    ConfigError
        The option and why.

    Examples
    --------
    >>> check_options(2.0, 0.0, 0.0, 0.0, 40.0)
    >>> check_options(1e-300, 0.0, 0.0, 0.0, 40.0)
    Traceback (most recent call last):
    ...
    ipmc_fin_ros.errors.ConfigError: rate: must be 0 (as fast as possible) or in [0.001, ...
    >>> check_options(1.0, 1e308, 0.0, 0.0, 40.0, duration_s=12.5)
    Traceback (most recent call last):
    ...
    ipmc_fin_ros.errors.ConfigError: start-offset: 1e+308 s is past the end of the recording ...
    """
    if not (math.isfinite(rate) and (rate == 0 or 1e-3 <= rate <= 1e3)):
        raise ConfigError("rate", f"must be 0 (as fast as possible) or in [0.001, 1000], "
                                  f"got {rate:g}")
    if not (math.isfinite(start_offset) and start_offset >= 0):
        raise ConfigError("start-offset", f"must be a finite number >= 0 s, got {start_offset:g}")
    if duration_s is not None and start_offset > duration_s:
        raise ConfigError("start-offset", f"{start_offset:g} s is past the end of the recording "
                                          f"({duration_s:g} s of recorded time)")
    for name, v in (("delay", delay), ("wait-for-subscribers", wait)):
        if not (math.isfinite(v) and 0 <= v <= 3600):
            raise ConfigError(name, f"must be in [0, 3600] s, got {v:g}")
    if not (math.isfinite(clock_hz) and (clock_hz == 0 or 0.1 <= clock_hz <= 1e4)):
        raise ConfigError("clock-hz", f"must be 0 (no /clock) or in [0.1, 10000] Hz, "
                                      f"got {clock_hz:g}")


def main(argv: list[str] | None = None) -> int:  # noqa: C901
    """Console entry point; returns the exit code (0, 1, 2 or 130; see the module docstring)."""
    args = _parse(list(sys.argv[1:] if argv is None else argv))
    try:
        check_options(args.rate, args.start_offset, args.delay, args.wait_for_subscribers,
                      args.clock_hz)
        bag = McapBag(args.file)
        span = bag.log_time_range
        check_options(args.rate, args.start_offset, args.delay, args.wait_for_subscribers,
                      args.clock_hz, None if span is None else (span[1] - span[0]) * 1e-9)
    except ConfigError as exc:
        print(f"fin_replay: {exc}", file=sys.stderr)
        return 2
    wanted = [t.strip() for t in args.topics.split(",") if t.strip()] or None
    channels = {cid: ch for cid, ch in bag.channels.items()
                if wanted is None or ch.topic in wanted}
    if wanted:
        missing = sorted(set(wanted) - {c.topic for c in channels.values()})
        if missing:
            print(f"fin_replay: topics: not in the recording: {', '.join(missing)}",
                  file=sys.stderr)
            return 2
    if not bag.report.complete and not args.quiet:
        print(f"fin_replay: warning: {bag.report.summary()}", file=sys.stderr)

    import signal

    import rclpy
    import rclpy.executors
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions

    from ipmc_fin_ros.nodes.fin_recorder import message_class

    # Ctrl-C / SIGTERM set a flag that the playback loop checks: a KeyboardInterrupt raised
    # inside rclpy's C++ publish would abort the process with a traceback instead.
    stop: dict[str, int | None] = {"sig": None}

    def _on_signal(signum: int, _frame: Any) -> None:
        stop["sig"] = signum

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)

    def check_stop() -> None:
        if stop["sig"] is not None:
            raise KeyboardInterrupt

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fin_replay")
    pubs: dict[int, Any] = {}
    played: dict[str, str] = {}
    for cid, ch in sorted(channels.items()):
        if played.get(ch.topic, ch.schema_name) != ch.schema_name:
            print(f"fin_replay: skipping {ch.topic} [{ch.schema_name}]: the topic is played as "
                  f"{played[ch.topic]} (one process publishes one type per topic)",
                  file=sys.stderr)
            continue
        try:
            cls = message_class(ch.schema_name)
        except (ImportError, AttributeError, IndexError) as exc:
            print(f"fin_replay: skipping {ch.topic}: type {ch.schema_name} not installed ({exc})",
                  file=sys.stderr)
            continue
        if ch.topic in played:      # a second channel of the same topic and type
            pubs[cid] = next(p for c, p in pubs.items() if channels[c].topic == ch.topic)
            continue
        pubs[cid] = node.create_publisher(cls, ch.topic, _qos_from_channel(ch))
        played[ch.topic] = ch.schema_name
    has_clock = any(ch.topic == "/clock" for cid, ch in channels.items() if cid in pubs)
    n_topics = len(played)
    clock_pub = None
    if args.clock_hz > 0 and not has_clock:
        from rosgraph_msgs.msg import Clock

        clock_pub = node.create_publisher(Clock, "/clock", 10)
    published = 0
    interrupted = False
    try:
        if args.wait_for_subscribers > 0:
            t_end = time.monotonic() + args.wait_for_subscribers
            while time.monotonic() < t_end and not all(
                p.get_subscription_count() > 0 for p in pubs.values()
            ):
                check_stop()
                time.sleep(0.02)
        if args.delay > 0:
            time.sleep(args.delay)
        first = None
        topic_ids = set(pubs)
        while True:
            wall0: float | None = None
            rec0 = 0
            next_clock = 0.0
            for msg in bag.messages(sorted({channels[c].topic for c in topic_ids}),
                                    log_time_order=True):
                if msg.channel.id not in pubs:
                    continue
                check_stop()
                if first is None:
                    first = msg.log_time     # the earliest: messages come in log-time order
                if msg.log_time < first + int(args.start_offset * 1e9):
                    continue
                if wall0 is None:
                    wall0, rec0 = time.monotonic(), msg.log_time
                if args.rate > 0:
                    target = wall0 + (msg.log_time - rec0) * 1e-9 / args.rate
                    while True:
                        now = time.monotonic()
                        if clock_pub is not None and now >= next_clock:
                            # recorded time of the playback position, never past the
                            # message about to be published
                            _publish_clock(clock_pub, min(
                                rec0 + int((now - wall0) * args.rate * 1e9), msg.log_time))
                            next_clock = now + 1.0 / args.clock_hz
                        wait = target - now
                        if wait <= 0:
                            break
                        check_stop()
                        time.sleep(min(wait, 1.0 / args.clock_hz if clock_pub else wait))
                elif clock_pub is not None:
                    _publish_clock(clock_pub, msg.log_time)
                pubs[msg.channel.id].publish(msg.data)
                published += 1
            if not args.loop or published == 0:
                break
        for p in {id(p): p for p in pubs.values()}.values():
            p.wait_for_all_acked(Duration(seconds=5))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        if stop["sig"] is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second Ctrl-C during exit
    if not args.quiet:
        print(f"fin_replay: published {published} messages on {n_topics} topics",
              file=sys.stderr)
    if interrupted:
        return 130
    if not bag.report.complete:
        print(f"fin_replay: error: recording damaged, replayed what was complete: "
              f"{bag.report.summary()}", file=sys.stderr)
        return 1
    return 0


def _publish_clock(pub: Any, t_ns: int) -> None:
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    msg.clock.sec, msg.clock.nanosec = sec, nsec
    pub.publish(msg)


if __name__ == "__main__":
    sys.exit(main())
