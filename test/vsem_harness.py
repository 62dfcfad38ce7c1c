"""Real-process harness of the driver tests: loopback bus server, simulator, driver, recorder.

:class:`Vsem` starts ``can_loopback_server`` (127.0.0.1, a free port), ``vsem_sim_node`` and
``vsem_driver_node`` (autostart) as separate processes through the ``ros_graph`` fixture, and
connects this test process to the same bus as a third client that records every frame with the
time it went on the bus (``bench.probe.FrameRecorder``, shared with the driver
benchmark), on ``time.monotonic()``, the clock of the test's own events too.
"""
from __future__ import annotations

import re
import time
from pathlib import Path

import can

from emg_ankle_msgs.msg import AnkleTorque, ProsthesisState
from emg_ankle_msgs.srv import SetEnabled
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from bench.probe import CommandStream, FrameRecorder
from emg_ankle_control import profiles
from vsem_driver.device import protocol as proto
from vsem_driver.ros.interface import (CONTROLLER_NODE, DRIVER_NODE, SERVICE_SET_ENABLED, SIM_NODE,
                                   STREAM_QOS, TOPIC_EXTERNAL_TORQUE, TOPIC_INTACT_JOINT_STATES,
                                   TOPIC_PROSTHESIS_STATE, TOPIC_SIM_INJECT_FAULT,
                                   TOPIC_TORQUE_COMMAND, driver_name)
from vsem_driver.device.transport import open_bus

CONFIG = Path(__file__).resolve().parents[1] / 'config'
QOS = STREAM_QOS.profile()
PROBE_NODE = 'vsem_test_probe'
# s the graph is left to finish discovery after it is connected (Vsem.wait_ready)
DISCOVERY_SETTLE_S = 1.0
# ``vsem_sim_node`` arguments of the closed-loop tests: the simulated person of the demo and the
# benchmark stands on the prosthesis (config/sim/person.yaml)
COUPLING = ('--params-file', str(CONFIG / profiles.SIMULATED_PERSON))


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
        graph.start('vsem_driver', SIM_NODE, '--ros-args', '--params-file',
                    str(CONFIG / profiles.SIMULATED_DEVICE), '-p', f'can_channel:={self.url}',
                    *sim_args)
        # the test probe publishes commands too: it is an allowed command publisher
        graph.start('vsem_driver', DRIVER_NODE, '--ros-args', '--params-file',
                    str(CONFIG / profiles.SIMULATOR.driver), '-p', f'can_channel:={self.url}',
                    '-p', f'allowed_command_publishers:=[{CONTROLLER_NODE},{PROBE_NODE}]',
                    *driver_args)
        self.recorder = FrameRecorder(self.url)
        node = self.node = graph.node(PROBE_NODE)
        self.states: list[tuple[float, ProsthesisState]] = []
        node.create_subscription(ProsthesisState, TOPIC_PROSTHESIS_STATE,
                                 lambda msg: self.states.append((time.monotonic(), msg)), QOS)
        self.command_pub = node.create_publisher(AnkleTorque, TOPIC_TORQUE_COMMAND, QOS)
        self.external_pub = node.create_publisher(Float64, TOPIC_EXTERNAL_TORQUE, QOS)
        self.intact_pub = node.create_publisher(JointState, TOPIC_INTACT_JOINT_STATES, QOS)
        self.fault_pub = node.create_publisher(String, TOPIC_SIM_INJECT_FAULT, 10)
        self.set_enabled_client = node.create_client(SetEnabled, driver_name(SERVICE_SET_ENABLED))
        self.commands = CommandStream(node, self.command_pub, AnkleTorque)
        self.check: tuple[str, ...] | None = None   # processes that must stay alive (None: all)
        self._injector = None   # the bus client of send_error_frame, opened on first use

    # -- readiness -------------------------------------------------------------------------
    def wait_ready(self, timeout: float = 20.0) -> None:
        """Until both nodes see our topics and the driver is armed without a fault.

        Then the graph is left ``DISCOVERY_SETTLE_S`` to finish its discovery. The start must be
        clean: a fault or a stall ridden through before the test begins fails it (nobody
        injected it).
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
        self.assert_no_stop()

    def assert_no_stop(self) -> None:
        """No fault latched and no stall ridden through so far (the driver's state and log)."""
        assert not self.last_state().driver_fault_bits, self.logs()
        log = self.graph.log(DRIVER_NODE)
        assert 'riding through' not in log and 'safe state:' not in log, self.logs()

    def evidence(self, since: float) -> str:
        """What happened since ``since``: frame counts, commands published (and the longest gap
        between two: a stall of this process's own stream), last state, logs."""
        counts = {}
        for _, frame in self.recorder.decoded(since):
            counts[type(frame).__name__] = counts.get(type(frame).__name__, 0) + 1
        times = [t for t, _ in self.published if t >= since]
        gaps = [(b - a, a) for a, b in zip(times, times[1:])]
        longest = (f' (longest gap between two: {1e3 * max(gaps)[0]:.0f} ms, '
                   f'{max(gaps)[1] - since:.2f} s in)' if gaps else '')
        state = self.last_state() if self.states else None
        return (f'frames {counts}, commands published {len(times)}{longest}, last state {state}\n'
                + self.logs())

    def logs(self) -> str:
        return '\n'.join(f'--- {name}\n{self.graph.log(name)[-2000:]}'
                         for name in self.graph.processes)

    # -- inputs ----------------------------------------------------------------------------
    def publish_command(self, torque: float) -> None:
        self.commands.publish(torque)

    @property
    def published(self) -> list[tuple[float, float]]:
        """(monotonic time, torque) of every command published."""
        return self.commands.published

    def stream(self, torque_of_time, rate: float = 200.0) -> float:
        """Publish ``torque_of_time(t - start)`` at ``rate`` Hz (while spinning) until
        :meth:`stop_stream`."""
        return self.commands.start(torque_of_time, rate)

    def stop_stream(self) -> float:
        return self.commands.stop()

    def spin(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def spin_until(self, condition, timeout: float) -> bool:
        def pumped():
            self.commands.pump()
            return condition()
        return self.graph.spin_until(pumped, timeout, check=self.check)

    def kill_server(self) -> float:
        """Kill the bus server (SIGKILL); the other processes must live on."""
        t = time.monotonic()
        self.graph.kill('server')
        self.check = (DRIVER_NODE, SIM_NODE)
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
        before = self.graph.log(SIM_NODE).count(marker)
        t_inject = self.inject('silence')
        assert self.spin_until(
            lambda: self.graph.log(SIM_NODE).count(marker) > before, timeout), \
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
