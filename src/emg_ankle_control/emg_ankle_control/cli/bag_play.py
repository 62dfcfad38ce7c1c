"""``bag_play BAG``: publish a bag's messages with their original timing (rclpy).

The CDR bytes of the bag are published as they are (``Publisher.publish(bytes)``), on reliable
keep-last-100 publishers (docs/architecture.md). Before the first message the player waits, up to
``--wait-for-subscribers`` s, until every played topic has a subscriber, or as many as
``--subscribers TOPIC=N`` asks for (the graph and a recorder: ``/emg/raw=2``), then 0.5 s more for
the subscribers' side of the discovery, so every consumer sees the bag from its first message;
after the last one it waits (up to 5 s) until every subscriber acknowledged it.

Restamping (default on, ``--no-restamp`` to keep the bag's stamps): ``header.stamp`` of every
message that starts with a ``std_msgs/Header`` becomes the wall-clock time of its publication
plus the bag's own offset ``header.stamp - log time`` (zero for the bags of ``make_bags``), so the
graph's stamp-to-command latency measures the graph, as if the EMG were being acquired now. At
``--rate`` other than 1 the restamped stamps follow the wall clock, so they are compressed or
stretched relative to the EMG ``sample_rate``: record at rate 1 to re-read a replay as a trial.
``--clock`` also publishes ``/clock`` (bag time, at the messages' times, at most 100 Hz) for nodes
with ``use_sim_time``; combine it with ``--no-restamp``. ``--loop`` repeats the bag (the EMG
``sequence`` then restarts, which consumers see as a jump). Progress goes to stdout once a second;
SIGINT / SIGTERM stop playback cleanly (exit 0).
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions

from emg_ankle_control.recordings import bag_messages
from emg_ankle_control.recordings import bag_writer
from emg_ankle_control.recordings import bagio
from emg_ankle_control.cli.bag_runtime import message_class, stop_event
from vsem_driver.ros.interface import EVENT_QOS
from vsem_driver.ros.stamps import NS_PER_S, ns_age_s, ns_to_stamp

CLOCK_PERIOD_NS = 10_000_000   # /clock at most every 10 ms of bag time
PROGRESS_PERIOD_S = 1.0
SLEEP_SLICE_S = 0.05           # longest sleep between checks of the stop event
ACK_TIMEOUT_S = 5.0            # wait for reliable delivery of the last messages
# After the publishers see their subscribers, the subscribers' side of the DDS discovery may
# still be finishing; a volatile reader drops samples of a writer it has not matched yet.
DISCOVERY_SETTLE_S = 0.5


@dataclass(frozen=True)
class Playback:
    """Options of one playback."""

    rate: float = 1.0
    loop: bool = False
    start_offset: float = 0.0
    clock: bool = False
    restamp: bool = True
    wait_for_subscribers: float = 10.0
    subscribers: tuple[tuple[str, int], ...] = ()  # (topic, count) beyond the default of 1


def load_messages(path: Path, topics: list[str] | None, start_offset: float,
                  duration: float | None = None) -> list[bagio.BagMessage]:
    """The messages to play, in log-time order: from ``start_offset`` s after the bag's first
    message, for ``duration`` s (all if None); ``BagError`` for a bad bag or unknown topic."""
    info = bagio.bag_info(path)
    if topics:
        unknown = sorted(set(topics) - set(info.topics))
        if unknown:
            raise bagio.BagError(f'{path}: topic(s) {", ".join(unknown)} not in the bag; topics: '
                                 f'{", ".join(sorted(info.topics))}')
    messages = list(bagio.iter_messages(path, topics or None))
    if not messages:
        raise bagio.BagError(f'{path}: no messages to play')
    first = messages[0].timestamp + int(round(start_offset * NS_PER_S))
    last = None if duration is None else first + int(round(duration * NS_PER_S))
    messages = [m for m in messages
                if m.timestamp >= first and (last is None or m.timestamp < last)]
    if not messages:
        raise bagio.BagError(f'{path}: --start-offset {start_offset:g} s is past the end of the '
                             f'bag ({info.duration_ns / NS_PER_S:.3f} s)')
    return messages


def _sleep_until(deadline: float, stop) -> bool:
    """Sleep until ``time.monotonic() >= deadline``; False if stopped meanwhile."""
    while not stop.is_set():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return True
        stop.wait(min(remaining, SLEEP_SLICE_S))
    return False


def play(messages: list[bagio.BagMessage], options: Playback, stop) -> int:
    """Publish ``messages`` with their timing until the end (or ``stop``); returns the count."""
    node = rclpy.create_node('bag_play')
    try:
        types = {m.topic: m.msgtype for m in messages}
        publishers = {topic: node.create_publisher(message_class(msgtype), topic,
                                                   bag_writer.topic_stream_qos(topic).profile())
                      for topic, msgtype in sorted(types.items())}
        restampable = {topic for topic, msgtype in types.items()
                       if bag_messages.has_header(msgtype)}
        clock = None
        if options.clock:
            from rosgraph_msgs.msg import Clock
            clock = node.create_publisher(Clock, '/clock', EVENT_QOS.profile())
        wanted = {topic: 1 for topic in publishers} | dict(options.subscribers)
        _wait_for_subscribers(publishers, wanted, options.wait_for_subscribers, stop)
        published = 0
        while not stop.is_set():
            published += _play_once(messages, publishers, restampable, clock, options, stop,
                                    published)
            if not options.loop:
                break
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        return published
    finally:
        node.destroy_node()


def _wait_for_subscribers(publishers: dict, wanted: dict[str, int], timeout: float, stop) -> None:
    deadline = time.monotonic() + timeout
    while not stop.is_set():
        counts = {topic: publisher.get_subscription_count()
                  for topic, publisher in publishers.items()}
        waiting = [f'{topic} ({counts[topic]} of {wanted[topic]})' for topic in publishers
                   if counts[topic] < wanted[topic]]
        if not waiting:
            stop.wait(DISCOVERY_SETTLE_S if timeout > 0 else 0.0)
            return
        if time.monotonic() >= deadline:
            if timeout > 0:
                print(f'bag_play: too few subscribers on {", ".join(waiting)} after '
                      f'{timeout:g} s, playing anyway', flush=True)
            return
        stop.wait(0.02)


def _play_once(messages, publishers, restampable, clock, options: Playback, stop,
               already: int) -> int:
    bag_start = messages[0].timestamp
    duration = ns_age_s(bag_start, messages[-1].timestamp)
    wall_start = time.monotonic()
    next_progress = wall_start + PROGRESS_PERIOD_S
    last_clock = None
    count = 0
    for message in messages:
        bag_elapsed = ns_age_s(bag_start, message.timestamp)
        if not _sleep_until(wall_start + bag_elapsed / options.rate, stop):
            break
        data = message.data
        if options.restamp and message.topic in restampable:
            offset = bag_messages.cdr_stamp(data) - message.timestamp
            data = bag_messages.restamp_cdr(data, time.time_ns() + offset)
        if clock is not None and (last_clock is None
                                  or message.timestamp - last_clock >= CLOCK_PERIOD_NS):
            clock.publish(_clock_message(message.timestamp))
            last_clock = message.timestamp
        publishers[message.topic].publish(data)
        count += 1
        now = time.monotonic()
        if now >= next_progress:
            print(f'bag_play: {already + count} messages, {bag_elapsed:.1f} / {duration:.1f} s',
                  flush=True)
            next_progress = now + PROGRESS_PERIOD_S
    return count


def _clock_message(stamp: int):
    from rosgraph_msgs.msg import Clock
    return Clock(clock=ns_to_stamp(stamp))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='bag_play', description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path, help='rosbag2 bag directory')
    parser.add_argument('--rate', type=float, default=1.0, help='playback speed factor (> 0)')
    parser.add_argument('--loop', action='store_true', help='play the bag again and again')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the bag (>= 0)')
    parser.add_argument('--duration', type=float, metavar='S',
                        help='play only S seconds of the bag (from the start offset; > 0)')
    parser.add_argument('--clock', action='store_true', help='publish /clock with the bag time')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    parser.add_argument('--restamp', action=argparse.BooleanOptionalAction, default=True,
                        help='header.stamp = publication time + bag offset (default on)')
    parser.add_argument('--wait-for-subscribers', type=float, default=10.0, metavar='S',
                        help='wait up to S s for a subscriber on every played topic '
                             '(default %(default)g; 0: do not wait)')
    parser.add_argument('--subscribers', nargs='+', default=[], metavar='TOPIC=N',
                        help='wait for N subscribers on TOPIC instead of 1 (N >= 1)')
    parser.add_argument('--debug', action='store_true', help='show tracebacks')
    return parser


def _check_options(args) -> Playback:
    if not 0.01 <= args.rate <= 100.0:
        raise bagio.BagError(f'--rate = {args.rate:g} is outside [0.01, 100]')
    if args.start_offset < 0:
        raise bagio.BagError(f'--start-offset = {args.start_offset:g} s is outside [0, inf) s')
    if args.duration is not None and not args.duration > 0:
        raise bagio.BagError(f'--duration = {args.duration:g} s is outside (0, inf) s')
    if args.wait_for_subscribers < 0:
        raise bagio.BagError(f'--wait-for-subscribers = {args.wait_for_subscribers:g} s is '
                             'outside [0, inf) s')
    return Playback(args.rate, args.loop, args.start_offset, args.clock, args.restamp,
                    args.wait_for_subscribers, _subscriber_counts(args.subscribers))


def _subscriber_counts(items: list[str]) -> tuple[tuple[str, int], ...]:
    """``TOPIC=N`` items of ``--subscribers`` as (topic, N); ``BagError`` names a bad one."""
    counts = []
    for item in items:
        topic, _, count = item.rpartition('=')
        if not topic.startswith('/') or not count.isdigit() or int(count) < 1:
            raise bagio.BagError(f'--subscribers {item!r}: expected TOPIC=N with an absolute '
                                 'topic name and N >= 1 (e.g. /emg/raw=2)')
        counts.append((topic, int(count)))
    return tuple(counts)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        options = _check_options(args)
        messages = load_messages(args.bag, args.topics, options.start_offset, args.duration)
        for msgtype in {m.msgtype for m in messages}:
            message_class(msgtype)
        played = {m.topic for m in messages}
        unknown = {topic for topic, _ in options.subscribers} - played
        if unknown:
            raise bagio.BagError(f'--subscribers: {", ".join(sorted(unknown))} is not played '
                                 f'(played: {", ".join(sorted(played))})')
    except bagio.BagError as error:
        if args.debug:
            raise
        print(f'error: {error}', file=sys.stderr)
        return 2
    stop = stop_event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        started = time.monotonic()
        published = play(messages, options, stop)
        state = 'stopped by signal' if stop.is_set() else 'done'
        print(f'bag_play: {state}, {published} messages in {time.monotonic() - started:.1f} s',
              flush=True)
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
