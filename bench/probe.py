"""The probe of the driver path, shared by the driver benchmark and the driver tests.

- :class:`FrameRecorder`: a third client on the loopback CAN bus that keeps every frame with the
  time it went on the bus;
- :class:`CommandStream`: ``AnkleTorque`` commands from a probe node, one at a time or a stream
  at a rate, driven by the caller's spin loop.
"""
from __future__ import annotations

import bisect
import math
import threading
import time

from vsem_driver.device import protocol as proto
from vsem_driver.ros.command_auth import sign_command
from vsem_driver.ros.stamps import stamp_to_ns

PROTOCOL = proto.Protocol()
#: Commands a stream publishes at most at once to catch up after its spin loop was late.
CATCH_UP_COMMANDS = 5


class _TimeSeries:
    """(t, item) in arrival order, with the running maximum of t: the items since a time are
    found by bisection even where the arrival order and the bus times differ a little (frames
    that two clients sent at once)."""

    def __init__(self, items=()):
        self.items: list[tuple[float, object]] = []
        self._running_max: list[float] = []
        for t, item in items:
            self.append(t, item)

    def __len__(self) -> int:
        return len(self.items)

    def append(self, t: float, item) -> None:
        self.items.append((t, item))
        self._running_max.append(max(t, self._running_max[-1]) if self._running_max else t)

    def since(self, since: float) -> list[tuple[float, object]]:
        """The items with t >= ``since``: none before the first running maximum >= since."""
        first = bisect.bisect_left(self._running_max, since)
        return [item for item in self.items[first:] if item[0] >= since]

    def kept(self, before: float) -> '_TimeSeries':
        """A copy without the items older than ``before``."""
        return _TimeSeries(self.since(before))


class FrameRecorder:
    """A third client on the bus that keeps every frame: ``frames`` = [(t, can.Message)].

    ``t`` is the bus time: the stamp the server's python-can virtual channel gives the frame
    (wall clock), converted to ``time.monotonic()``. A busy client receives frames in bursts;
    the server's stamp does not depend on that.

    A frame is decoded once, on the first query after it arrived, and kept with the others of
    its type: a query costs the frames since its ``since``, not every frame of the run (tests
    poll these several hundred times a second while the bus carries ~2.5 kHz of frames; decoding
    all of them on every poll took a core and starved the graph's start-up).
    """

    def __init__(self, url: str):
        from vsem_driver.device.transport import BusReader, open_bus
        self.bus = open_bus('remote', url)
        self._wall_to_monotonic = time.monotonic() - time.time()
        self.frames = []
        self.error_frame_times: list[float] = []   # bus times of the CAN error frames, all kept
        self.errors = []
        self._lock = threading.Lock()
        self._decoded = _TimeSeries()                  # (t, frame or ProtocolError), all types
        self._by_type: dict[type, _TimeSeries] = {}
        self._reader = BusReader(self.bus, self._on_frame, self.errors.append, name='recorder')

    def _on_frame(self, message, lag, received) -> None:
        # the server's stamp as it is, whatever the lag: the measurement's own clock
        t = message.timestamp + self._wall_to_monotonic if message.timestamp else time.monotonic()
        with self._lock:
            self.frames.append((t, message))
            if message.is_error_frame:
                self.error_frame_times.append(t)

    def _decode_new(self) -> None:
        """Decode the frames that arrived since the last query (under the lock)."""
        for t, message in self.frames[len(self._decoded):]:
            try:
                frame = proto.decode(PROTOCOL, message)
            except proto.ProtocolError as error:
                frame = error
            self._decoded.append(t, frame)
            self._by_type.setdefault(type(frame), _TimeSeries()).append(t, frame)

    def decoded(self, since: float = 0.0) -> list[tuple[float, object]]:
        """(t, frame) of the frames since ``since``; malformed ones as the ProtocolError."""
        with self._lock:
            self._decode_new()
            return self._decoded.since(since)

    def latest(self) -> float:
        """Bus time of the newest frame received (-inf: none yet). The reader thread can lag
        the bus on a loaded machine: wait for this to pass a time before judging frames up to
        it."""
        with self._lock:
            return self.frames[-1][0] if self.frames else -math.inf

    def discard(self, before: float) -> None:
        """Forget the frames older than ``before`` (a long run keeps its memory bounded)."""
        with self._lock:
            self._decode_new()
            self.frames = [item for item in self.frames if item[0] >= before]
            self._decoded = self._decoded.kept(before)
            self._by_type = {kind: series.kept(before) for kind, series in self._by_type.items()}

    def of(self, frame_type, since: float = 0.0) -> list[tuple[float, object]]:
        """(t, frame) of the frames of ``frame_type`` (a type or a tuple, as ``isinstance``)
        since ``since``, in arrival order."""
        with self._lock:
            self._decode_new()
            kinds = [kind for kind in self._by_type if issubclass(kind, frame_type)]
            if len(kinds) == 1:
                return self._by_type[kinds[0]].since(since)
            return [(t, f) for t, f in self._decoded.since(since) if isinstance(f, frame_type)]

    def close(self) -> None:
        self._reader.stop()
        self.bus.shutdown()


class CommandStream:
    """``AnkleTorque`` commands on a publisher of the probe node: numbered from 0, stamped with
    the node's clock, signed when ``key`` is set (docs/security.md); ``published`` keeps
    (monotonic time, torque) of each.

    A stream (:meth:`start`) publishes ``torque_of_time(t - start)`` at a rate, from
    :meth:`pump`, which the caller's spin loop calls: the commands that are due, at most
    ``CATCH_UP_COMMANDS`` at once after a late spin.
    """

    def __init__(self, node, publisher, message_type):
        self._node, self._publisher, self._message_type = node, publisher, message_type
        self.key: bytes | None = None
        self.published: list[tuple[float, float]] = []
        self._sequence = 0
        self._stream = None
        self._next_command = 0.0

    def publish(self, torque: float) -> None:
        msg = self._message_type(sequence=self._sequence, torque=torque)
        msg.header.stamp = self._node.get_clock().now().to_msg()
        if self.key is not None:
            msg.header.frame_id = sign_command(self.key, msg.sequence,
                                               stamp_to_ns(msg.header.stamp), torque)
        self._sequence += 1
        self.published.append((time.monotonic(), torque))
        self._publisher.publish(msg)

    def start(self, torque_of_time, rate: float) -> float:
        """Publish ``torque_of_time(t - start)`` at ``rate`` Hz until :meth:`stop`; returns the
        start (``time.monotonic()``)."""
        start = time.monotonic()
        self._stream = (torque_of_time, start, 1.0 / rate)
        self._next_command = start
        return start

    def stop(self) -> float:
        self._stream = None
        return time.monotonic()

    def pump(self) -> None:
        """Publish the commands of the stream that are due."""
        if self._stream is None:
            return
        torque_of_time, start, period = self._stream
        now = time.monotonic()
        self._next_command = max(self._next_command, now - CATCH_UP_COMMANDS * period)
        while now >= self._next_command:
            self.publish(torque_of_time(now - start))
            self._next_command += period
