"""Real-process harness of the driver tests: loopback bus server, simulator, driver, recorder.

:class:`Vsem` starts ``can_loopback_server`` (127.0.0.1, a free port), ``vsem_sim_node`` and
``vsem_driver_node`` (autostart) as separate processes through the ``ros_graph`` fixture, and
connects this test process to the same bus as a third client that records every frame with the
time it went on the bus: the stamp the server's python-can virtual channel gives it (wall clock),
converted to ``time.monotonic()``, the clock of the test's own events too. A busy test process
receives frames in bursts; the server's stamp does not depend on that.
"""
from __future__ import annotations

import bisect
import math
import re
import threading
import time
from pathlib import Path

import can

from emg_ankle_msgs.msg import AnkleTorque, ProsthesisState
from emg_ankle_msgs.srv import SetEnabled
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from vsem_driver import protocol as proto
from vsem_driver.command_auth import sign_command
from vsem_driver.transport import BusReader, open_bus

CONFIG = Path(__file__).resolve().parents[1] / 'config'
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
PROTOCOL = proto.Protocol()
PROBE_NODE = 'vsem_test_probe'
# s the graph is left to finish discovery after it is connected (Vsem.wait_ready)
DISCOVERY_SETTLE_S = 1.0
# ``vsem_sim_node`` arguments of the closed-loop tests: the user's leg holds the prosthesis near
# the intact angle (weight-bearing task), firmly: the intact sit-to-stand angle reaches 0.27 rad,
# the driver's range of motion ends at 0.35 rad
COUPLING = ('-p', 'human_coupling_stiffness:=2000.0', '-p', 'human_coupling_damping:=20.0')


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

    A frame is decoded once, on the first query after it arrived, and kept with the others of
    its type: a query costs the frames since its ``since``, not every frame of the run (tests
    poll these several hundred times a second while the bus carries ~2.5 kHz of frames; decoding
    all of them on every poll took a core and starved the graph's start-up).
    """

    def __init__(self, url: str):
        self.bus = open_bus('remote', url)
        self._wall_to_monotonic = time.monotonic() - time.time()
        self.frames = []
        self.error_frame_times: list[float] = []   # bus times of the CAN error frames, all kept
        self.errors = []
        self._lock = threading.Lock()
        self._decoded = _TimeSeries()                  # (t, frame or ProtocolError), all types
        self._by_type: dict[type, _TimeSeries] = {}
        self._reader = BusReader(self.bus, self._on_frame, self.errors.append, name='recorder')

    def _on_frame(self, message) -> None:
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


class Vsem:
    """The running graph and the test's handles on it."""

    def __init__(self, graph, driver_args=(), sim_args=(), server_lifetime: float = 120.0):
        self.graph = graph
        graph.start('vsem_driver', 'can_loopback_server', '--port', '0', '--lifetime',
                    f'{server_lifetime:g}', name='server')
        deadline = time.monotonic() + 10
        match = None
        while match is None and time.monotonic() < deadline:
            match = re.search(r'listening on (ws://127\.0\.0\.1:\d+/)', graph.log('server'))
            time.sleep(0.02)
        assert match, graph.log('server')
        self.url = match.group(1)
        graph.start('vsem_driver', 'vsem_sim_node', '--ros-args', '--params-file',
                    str(CONFIG / 'vsem_sim.yaml'), '-p', f'can_channel:={self.url}', *sim_args)
        # the test probe publishes commands too: it is an allowed command publisher
        graph.start('vsem_driver', 'vsem_driver_node', '--ros-args', '--params-file',
                    str(CONFIG / 'vsem_driver.yaml'), '-p', f'can_channel:={self.url}',
                    '-p', f'allowed_command_publishers:=[msk_node,{PROBE_NODE}]',
                    *driver_args)
        self.recorder = FrameRecorder(self.url)
        node = self.node = graph.node(PROBE_NODE)
        self.states: list[tuple[float, ProsthesisState]] = []
        node.create_subscription(ProsthesisState, '/prosthesis/state',
                                 lambda msg: self.states.append((time.monotonic(), msg)), QOS)
        self.command_pub = node.create_publisher(AnkleTorque, '/ankle/torque_command', QOS)
        self.external_pub = node.create_publisher(Float64, '/prosthesis/external_torque', QOS)
        self.intact_pub = node.create_publisher(JointState, '/intact/joint_states', QOS)
        self.fault_pub = node.create_publisher(String, '/vsem_sim/inject_fault', 10)
        self.set_enabled_client = node.create_client(SetEnabled, '/vsem_driver_node/set_enabled')
        self.published: list[tuple[float, float]] = []
        self.check: tuple[str, ...] | None = None   # processes that must stay alive (None: all)
        self._stream = None
        self._next_command = 0.0
        self._sequence = 0
        self.command_key: bytes | None = None   # set: commands are signed (command_auth)
        self._injector = None   # the bus client of send_error_frame, opened on first use

    # -- readiness -------------------------------------------------------------------------
    def wait_ready(self, timeout: float = 20.0) -> None:
        """Until both nodes see our topics and the driver is armed without a fault.

        Then the graph is left ``DISCOVERY_SETTLE_S`` to finish its discovery: the driver's
        ``publish()`` stalls of ~335 ms come near a start-up (docs/benchmarks.md); run alone,
        test_driver_graph.py began a test with such a stall in 5 of 8 runs without the pause, in 2
        of 14 with it. A fault latched while the processes were starting is cleared through the
        enable service, as an operator would: every test starts from the same clean, armed state.
        """
        def connected():
            return (self.states and self.recorder.of(proto.DeviceStatus)
                    and self.command_pub.get_subscription_count() > 0
                    and self.external_pub.get_subscription_count() > 0
                    and self.intact_pub.get_subscription_count() > 0
                    and self.fault_pub.get_subscription_count() > 0
                    and self.set_enabled_client.service_is_ready())
        assert self.spin_until(connected, timeout), 'graph not ready:\n' + self.logs()
        self.spin(DISCOVERY_SETTLE_S)
        self.clear_startup_faults(timeout)

    def clear_startup_faults(self, timeout: float = 20.0) -> None:
        """Re-enable (as an operator would) until no fault a start-up stall latched remains."""
        deadline = time.monotonic() + timeout
        while self.last_state().driver_fault_bits and time.monotonic() < deadline:
            self.set_enabled(True)
            self.spin(0.2)
        assert not self.last_state().driver_fault_bits, self.logs()

    def evidence(self, since: float) -> str:
        """What happened since ``since``: frame counts, commands published, last state, logs."""
        counts = {}
        for _, frame in self.recorder.decoded(since):
            counts[type(frame).__name__] = counts.get(type(frame).__name__, 0) + 1
        published = sum(1 for t, _ in self.published if t >= since)
        state = self.last_state() if self.states else None
        return (f'frames {counts}, commands published {published}, last state {state}\n'
                + self.logs())

    def logs(self) -> str:
        return '\n'.join(f'--- {name}\n{self.graph.log(name)[-2000:]}'
                         for name in self.graph.processes)

    # -- inputs ----------------------------------------------------------------------------
    def publish_command(self, torque: float) -> None:
        msg = AnkleTorque()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.sequence = self._sequence
        self._sequence += 1
        msg.torque = torque
        if self.command_key is not None:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            msg.header.frame_id = sign_command(self.command_key, msg.sequence, stamp, torque)
        self.published.append((time.monotonic(), torque))
        self.command_pub.publish(msg)

    def stream(self, torque_of_time, rate: float = 200.0) -> float:
        """Publish ``torque_of_time(t - start)`` at ``rate`` Hz (while spinning) until
        :meth:`stop_stream`."""
        start = time.monotonic()
        self._stream = (torque_of_time, start, 1.0 / rate)
        self._next_command = start
        return start

    def stop_stream(self) -> float:
        self._stream = None
        return time.monotonic()

    def _pump(self) -> None:
        """Publish the command that is due (the stream is driven by the spin loop)."""
        if self._stream is None:
            return
        torque_of_time, start, period = self._stream
        now = time.monotonic()
        self._next_command = max(self._next_command, now - 5 * period)   # catch up 5 at most
        while now >= self._next_command:
            self.publish_command(torque_of_time(now - start))
            self._next_command += period

    def spin(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def spin_until(self, condition, timeout: float) -> bool:
        def pumped():
            self._pump()
            return condition()
        return self.graph.spin_until(pumped, timeout, check=self.check)

    def kill_server(self) -> float:
        """Kill the bus server (SIGKILL); the other processes must live on."""
        t = time.monotonic()
        self.graph.kill('server')
        self.check = ('vsem_driver_node', 'vsem_sim_node')
        return t

    def publish_external(self, torque: float) -> None:
        self.external_pub.publish(Float64(data=torque))

    def publish_intact(self, angle: float, velocity: float, torque: float) -> None:
        msg = JointState(name=['ankle'], position=[angle], velocity=[velocity], effort=[torque])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.intact_pub.publish(msg)

    def inject(self, text: str) -> float:
        t = time.monotonic()
        self.fault_pub.publish(String(data=text))
        return t

    def send_error_frame(self, error_class: int, timeout: float = 10.0) -> float:
        """Put a CAN error frame of ``error_class`` (SocketCAN, e.g. 0x40 bus-off) on the bus from
        a client of its own; returns its bus time (the fault's onset), once the recorder has it.

        The onset is the server's stamp, not a clock reading of this test process before the
        send: a busy test process can take hundreds of ms to get the frame out (a CI run once
        measured 479 ms from such a reading), which is no reaction time of the driver.
        """
        if self._injector is None:
            self._injector = open_bus('remote', self.url)
        before = len(self.recorder.error_frame_times)
        t_send = time.monotonic()
        self._injector.send(can.Message(arbitration_id=error_class, is_error_frame=True,
                                        is_extended_id=False, data=bytes(8)))
        assert self.spin_until(lambda: len(self.recorder.error_frame_times) > before,
                               timeout), self.evidence(t_send)
        return self.recorder.error_frame_times[before]

    def silence(self, timeout: float = 10.0) -> float:
        """Inject ``silence``; returns the bus time of the last device frame (the fault's onset).

        Judged only once the simulator has logged the injection and the recorder holds a frame
        (the driver's frames go on) 0.3 s after that: every device frame is then in, even when
        the recorder's reader lags the bus on a loaded machine.
        """
        marker = "fault injection: 'silence'"
        before = self.graph.log('vsem_sim_node').count(marker)
        t_inject = self.inject('silence')
        assert self.spin_until(
            lambda: self.graph.log('vsem_sim_node').count(marker) > before, timeout), \
            self.evidence(t_inject)
        t_seen = time.monotonic()
        assert self.spin_until(lambda: self.recorder.latest() >= t_seen + 0.3, timeout), \
            self.evidence(t_inject)
        device = [t for t, f in self.recorder.decoded(t_inject - timeout)
                  if isinstance(f, proto.DEVICE_FRAMES)]
        assert device, self.evidence(t_inject - timeout)
        return device[-1]

    def set_enabled(self, enable: bool, timeout: float = 5.0):
        future = self.set_enabled_client.call_async(SetEnabled.Request(enable=enable))
        assert self.spin_until(future.done, timeout), 'set_enabled did not answer'
        return future.result()

    # -- evidence --------------------------------------------------------------------------
    def torque_frames(self, since: float = 0.0) -> list[tuple[float, proto.TorqueCommand]]:
        return self.recorder.of(proto.TorqueCommand, since)

    def first_safe_state_after(self, t_fault: float) -> float | None:
        """Time of the first disable frame after ``t_fault`` preceded by a zero torque frame."""
        zero_seen = False
        for t, frame in self.recorder.decoded(t_fault):
            if isinstance(frame, proto.TorqueCommand):
                zero_seen = frame.torque == 0.0
            elif isinstance(frame, proto.EnableCommand) and not frame.enable and zero_seen:
                return t
        return None

    def last_state(self) -> ProsthesisState:
        return self.states[-1][1]

    def close(self) -> None:
        self.stop_stream()
        if self._injector is not None:
            self._injector.shutdown()
        self.recorder.close()
