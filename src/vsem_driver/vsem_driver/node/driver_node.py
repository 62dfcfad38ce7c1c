"""vsem_driver_node: ROS 2 lifecycle CAN driver of the VSeM ankle prosthesis.

Lifecycle (docs/safety.md, docs/vsem_protocol.md):

- ``on_configure`` reads the parameters (safety limits, protocol file, bus), opens the bus,
  starts the frame reader thread and the tick timer, and puts the device in the safe state
  (zero torque, disable). The host heartbeat runs from here until the bus is closed.
- ``on_activate`` makes the node take torque commands and ``~/set_enabled``; the motor stays
  disabled (``DISARMED``) until an enable request arms it (refused while a cause persists: no
  device heartbeat, a device fault, ...). The enable frame goes out with the first fresh torque
  command after the arm.
- ``on_deactivate`` / ``on_cleanup`` / ``on_shutdown`` / ``on_error`` (and destroying the node)
  bring the device to the safe state; all but deactivate also close the bus.
- ``autostart`` (parameter; the simulator profile) configures and activates at start-up and
  arms as soon as the device is heard (within ``autostart_timeout``). Without it (the device
  profile) ``scripts/start_graph.sh`` configures and activates the node through the lifecycle
  services once the graph is up, and only the operator arms it. The lifecycle services work as
  usual.

Data path: each fresh ``/ankle/torque_command`` -> who may command torque
(:class:`~vsem_driver.node.command_gate.CommandGate`: the allowed publisher nodes, judged from the
ROS graph when the subscription's matched publishers change, while one is unidentified, and every
50 ms; with ``command_key_file``, the command's HMAC, sequence and stamp; docs/security.md) -> the
:class:`~vsem_driver.device.session.DeviceSession` (pure, no ROS): its
:class:`~vsem_driver.device.safety.supervisor.SafetySupervisor`, then one torque frame. The
session owns the frames each way, their counters, the device's last frames and the supervisor,
and returns what the node logs and publishes; this node is its ROS side (transitions,
parameters, publishing). A frame reader thread passes the device frames to it and, on every state
frame, hands the session's snapshot to the relay for ``/prosthesis/state`` and
``/prosthesis/joint_states`` (lowest latency, no polling); a tick timer runs the watchdog and the
device timeouts and sends the host heartbeat. What the node publishes goes out through a child
process (:class:`~vsem_driver.ros.state_relay.StateRelay`, messages built by
:mod:`~vsem_driver.node.messages`): no DDS write, which can block every thread of a Python
process for ~335 ms, happens in the process that owns the CAN bus. ``~/set_enabled`` enables
(clearing latched faults whose cause is gone) or disables.
"""
from __future__ import annotations

import threading
import time
import traceback

import can
from emg_ankle_msgs.msg import AnkleTorque
from emg_ankle_msgs.srv import SetEnabled
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from ..device.reader_timing import GcPauses, timing_text, timing_values
from ..device.session import DeviceSession, Report
from ..device.transport import BusReader, TransportError, open_bus
from ..ros.interface import (DRIVER_NODE, KEY_MESSAGES_DROPPED_UNPUBLISHED, SERVICE_SET_ENABLED,
                             STREAM_QOS, TOPIC_COMMAND_LATENCY, TOPIC_TORQUE_COMMAND)
from ..ros.node_parameters import declare_parameters, values
from ..ros.runtime import LogThrottle, log_lines, run_node
from ..ros.stamps import ns_age_s, stamp_to_ns
from ..ros.state_relay import StateRelay
from .autostart import Autostart
from .command_gate import CommandGate, Verdict
from .messages import diagnostic_array, relay_messages, relay_topics
from .parameters import (COMMAND_PARAMETERS, PARAMETERS, SAFETY_PARAMETERS, SettingsError,
                         change_refusal, settings)

DIAGNOSTICS_PERIOD_S = 1.0


class VsemDriverNode(LifecycleNode):
    """The lifecycle driver: torque commands in, CAN frames out, device state published."""

    def __init__(self, **kwargs):
        super().__init__(DRIVER_NODE, **kwargs)
        declare_parameters(self, PARAMETERS)
        # Guards the session between the executor and the reader thread.
        self._lock = threading.RLock()
        self._session: DeviceSession | None = None   # from the first configure on
        self._reader: BusReader | None = None
        self._gate = CommandGate()
        self._stale_log = LogThrottle()
        self._tick_timer = None
        self._active = False
        self._next_diagnostics = 0.0
        self._gc_pauses = GcPauses().install()

        self._publish_latency = self.get_parameter('publish_command_latency').value
        self._relay = StateRelay(f'{self.get_name()}_relay', self.get_namespace(), relay_topics(
            self.resolve_topic_name(TOPIC_COMMAND_LATENCY) if self._publish_latency else None),
            self._on_relay_lost, expand=relay_messages)
        self._command_subscription = self.create_subscription(
            AnkleTorque, TOPIC_TORQUE_COMMAND, self._on_torque_command, STREAM_QOS.profile())
        self.create_service(SetEnabled, SERVICE_SET_ENABLED, self._on_set_enabled)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.get_parameter('autostart').value:
            self._autostart = Autostart(self, self.get_parameter('autostart_timeout').value,
                                        self._persisting_causes, lambda: self._active,
                                        self._request_enable)

    @property
    def _bus_open(self) -> bool:
        return self._session is not None and self._session.bus is not None

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        reason = change_refusal(values(self, SAFETY_PARAMETERS + COMMAND_PARAMETERS,
                                       {p.name: p.value for p in parameters}), self._bus_open)
        return SetParametersResult(successful=not reason, reason=reason)

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            return self._configure(state)
        except Exception:   # a defect, not a setting: rclpy would turn it into ERROR silently
            self.get_logger().error('configure failed on an unexpected error (a defect of '
                                    f'vsem_driver, please report it):\n{traceback.format_exc()}')
            return TransitionCallbackReturn.ERROR

    def _configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        params = values(self, PARAMETERS)
        try:
            given = settings(params)
            bus = open_bus(params['can_interface'], params['can_channel'])
        except (SettingsError, TransportError) as error:
            self.get_logger().error(f'configure failed: {error}')
            return TransitionCallbackReturn.FAILURE
        now = time.monotonic()
        with self._lock:
            self._session = DeviceSession(given.protocol, given.limits, now, bus)
            self._gate.configure(given.publisher_check, given.verifier,
                                 given.limits.command_timeout)
            self._next_diagnostics = 0.0
            self._report(self._session.disable(now))   # the safe state
        self._reader = BusReader(bus, self._on_frame, self._on_bus_error, name='vsem-can-reader')
        self._tick_timer = self.create_timer(given.tick_period, self._on_tick)
        self.get_logger().info(
            f'configured: {params["can_interface"]} {params["can_channel"]}, {given.limits}, '
            f'command publishers allowed: {", ".join(given.publisher_check.allowed)}, commands '
            f'{"authenticated (HMAC-SHA256)" if given.verifier else "not authenticated"}')
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Active: the node takes torque commands and ``~/set_enabled``. The motor stays
        disabled (``DISARMED``) until an enable request arms it: the operator's, or autostart's
        once the device is heard."""
        if self._relay.lost:
            self.get_logger().error(f'activate failed: {self._relay.lost} (restart the driver)')
            return TransitionCallbackReturn.FAILURE
        self._active = True
        self.get_logger().info('active, DISARMED: the motor is enabled only by an enable request '
                               '(~/set_enabled)')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        with self._lock:
            self._report(self._session.disable(time.monotonic()))
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return super().on_error(state)

    def destroy_node(self):
        self._release()
        self._relay.stop()   # the safe state's last messages go out before the node goes
        self._gc_pauses.remove()
        super().destroy_node()

    def _on_relay_lost(self, reason: str) -> None:
        """The child that publishes for the node died: nobody sees the device any more."""
        self.get_logger().error(f'{reason}: safe state')
        with self._lock:
            if self._session is not None:
                self._report(self._session.disable(time.monotonic()))

    def _release(self) -> None:
        """Safe state (zero torque, disable), then stop the reader and close the bus."""
        self._active = False
        if not self._bus_open:
            return
        with self._lock:
            self._report(self._session.disable(time.monotonic()))
        if self._tick_timer is not None:
            self._tick_timer.cancel()
            self.destroy_timer(self._tick_timer)
            self._tick_timer = None
        self._reader.stop()
        print(timing_text(self._reader.lag, self._gc_pauses), flush=True)
        with self._lock:
            self._report(self._session.close())
        self.get_logger().info('bus closed, device left in the safe state')

    def _persisting_causes(self, now: float) -> list[str]:
        with self._lock:
            return self._session.persisting_causes(now) if self._session else ['cleaned up']

    # -- commands, service, tick (executor thread) -------------------------------------------
    def _on_torque_command(self, msg: AnkleTorque) -> None:
        if not self._active:
            return
        now, now_ns = time.monotonic(), self.get_clock().now().nanoseconds
        stamp_ns = stamp_to_ns(msg.header.stamp)   # 0: not stamped
        age = ns_age_s(stamp_ns, now_ns) if stamp_ns else None
        with self._lock:
            # a publisher matched since the last tick is judged before its command is used
            if self._gate.publishers_changed(self._command_subscription.get_publisher_count()):
                self._judge_publishers(now)
            admission = self._gate.admit(now, msg.sequence, stamp_ns, age, msg.torque,
                                         msg.header.frame_id, now_ns)
            log_lines(self.get_logger(), admission.logs)
            if admission.verdict is Verdict.DROP and self._stale_log.due():
                self.get_logger().warning(f'dropped: {admission.reason}')
            if admission.verdict is Verdict.REFUSE:
                self._report(self._session.refuse_command(now, admission.reason))
            if admission.verdict is not Verdict.USE:
                return
            report = self._session.command(now, msg.torque, age)
            self._report(report)
        if report.torque_frame_sent and self._publish_latency:
            self._relay.put('latency', (stamp_ns, msg.sequence,
                                        ns_age_s(stamp_ns, self.get_clock().now().nanoseconds)))

    def _request_enable(self, now: float) -> tuple[bool, str]:
        """Enable through the session; re-armed: the sequence starts anew (an enable while the
        driver is active changes nothing, the sequence check included).

        Refused for good once the relay that publishes the node's state has died."""
        if self._relay.lost:
            return False, f'refused: {self._relay.lost} (restart the driver)'
        with self._lock:
            granted, text, report = self._session.enable(now)
            if granted and self._session.armed:
                self._gate.rearm()
            self._report(report)
        return granted, text

    def _on_set_enabled(self, request, response):
        if not self._active:
            response.success, response.message = False, ('refused: the node is not active '
                                                         '(configure and activate it)')
            return response
        now = time.monotonic()
        with self._lock:
            if request.enable:
                response.success, response.message = self._request_enable(now)
            else:
                self._report(self._session.disable(now))
                response.success, response.message = True, ('disabled: safe state (zero torque, '
                                                            'motor disabled)')
        self.get_logger().info(f'set_enabled({request.enable}): {response.message}')
        self._publish_state()
        return response

    def _judge_publishers(self, now: float) -> None:
        """Judge the publishers of the command topic (ROS graph, ~50 us) and report intruders."""
        matched = self._command_subscription.get_publisher_count()
        infos = self.get_publishers_info_by_topic(TOPIC_TORQUE_COMMAND)
        intruders = self._gate.judge_publishers(now, matched, [
            (i.node_namespace, i.node_name, bytes(i.endpoint_gid).hex()) for i in infos])
        self._report(self._session.command_publishers(now, intruders))

    def _on_tick(self) -> None:
        now = time.monotonic()
        with self._lock:
            if not self._bus_open:
                return
            if self._gate.publishers_due(now, self._command_subscription.get_publisher_count()):
                self._judge_publishers(now)
            self._report(self._session.tick(now))
        if now >= self._next_diagnostics:
            self._next_diagnostics = now + DIAGNOSTICS_PERIOD_S
            self._publish_diagnostics()

    # -- frames (reader thread) --------------------------------------------------------------
    def _on_frame(self, message: can.Message, lag: float | None, received: float) -> None:
        now = time.monotonic()   # the frame is dated by its bus timestamp: its age at now
        age = None if lag is None else lag + max(0.0, now - received)
        with self._lock:
            report = self._session.on_frame(now, message, age)
            self._report(report)
        if report.state_frame:
            self._publish_state()

    def _on_bus_error(self, error: Exception) -> None:
        self.get_logger().error(f'CAN bus failed: {error}')
        with self._lock:
            self._report(self._session.bus_failed(time.monotonic(), f'CAN bus failed: {error}'))
        self._publish_state()

    # -- logs and topics out -----------------------------------------------------------------
    def _report(self, report: Report) -> None:
        log_lines(self.get_logger(), report.logs)
        if report.publish:
            self._publish_diagnostics()
            self._publish_state()   # also when the device frames have stopped

    def _publish_state(self) -> None:
        if not self.context.ok():   # SIGINT / SIGTERM: the context is gone, _release() follows
            return
        with self._lock:
            snapshot = self._session.snapshot(self.get_clock().now().nanoseconds)
        self._relay.put('device', snapshot)

    def _publish_diagnostics(self) -> None:
        session = self._session
        pairs = session.diagnostic_values() + self._gate.diagnostic_values() + [
            (KEY_MESSAGES_DROPPED_UNPUBLISHED, str(self._relay.dropped))] + timing_values(
            self._reader.lag if self._reader is not None else None, self._gc_pauses)
        self._relay.put('diagnostics', diagnostic_array(
            self.get_clock().now().to_msg(), *session.diagnostic_status(), pairs))


def main(args=None) -> int:
    return run_node(VsemDriverNode, args=args)
