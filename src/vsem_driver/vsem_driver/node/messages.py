"""The messages ``vsem_driver_node`` publishes, built from plain values (in its relay's child).

:func:`relay_messages` is the relay's ``expand`` (:class:`~vsem_driver.ros.state_relay.StateRelay`):
it runs in the child process, which imports it by name, and builds only the messages of topics
that have a subscriber. :func:`diagnostic_array` builds the driver's ``/diagnostics`` status.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from emg_ankle_msgs.msg import CommandLatency, ProsthesisState
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from ..ros.interface import (ANKLE_JOINT, DRIVER_STATUS_NAME, EVENT_QOS, STREAM_QOS,
                             TOPIC_DIAGNOSTICS, TOPIC_PROSTHESIS_JOINT_STATES,
                             TOPIC_PROSTHESIS_STATE, ankle_joint_state)
from ..ros.stamps import ns_to_stamp
from ..ros.state_relay import publish_as_given

#: ``DeviceSession.diagnostic_status`` levels -> ``DiagnosticStatus`` levels
LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
          'error': DiagnosticStatus.ERROR}


def relay_topics(latency_topic: str | None) -> dict:
    """The relay's topics (``StateRelay``'s ``topics``): state, joint states, diagnostics, and
    ``CommandLatency`` on ``latency_topic`` (absolute; None: not published)."""
    topics = {'state': (ProsthesisState, TOPIC_PROSTHESIS_STATE, STREAM_QOS),
              'joint': (JointState, TOPIC_PROSTHESIS_JOINT_STATES, STREAM_QOS),
              'diagnostics': (DiagnosticArray, TOPIC_DIAGNOSTICS, EVENT_QOS)}
    if latency_topic is not None:
        topics['latency'] = (CommandLatency, latency_topic, STREAM_QOS)
    return topics


def relay_messages(key, payload, wanted):
    """The relay's ``expand`` (runs in its child): a
    :class:`~vsem_driver.device.session.DeviceSnapshot` under ``'device'`` becomes the state and
    joint-state messages that have a subscriber, ``(stamp ns, sequence, latency s)`` under
    ``'latency'`` a ``CommandLatency``; any other payload is the message of the topic ``key``."""
    if key == 'latency':
        if wanted('latency'):
            stamp_ns, sequence, latency = payload
            yield 'latency', CommandLatency(header=Header(stamp=ns_to_stamp(stamp_ns)),
                                            sequence=sequence, latency=latency)
        return
    if key != 'device':
        yield from publish_as_given(key, payload, wanted)
        return
    stamp = ns_to_stamp(payload.stamp_ns)
    if wanted('state'):
        msg = ProsthesisState(
            ankle_angle=payload.angle, ankle_velocity=payload.velocity,
            loadcell_torque=payload.loadcell_torque, motor_current=payload.motor_current,
            commanded_torque=payload.commanded_torque, enabled=payload.enabled,
            safe_state=payload.safe_state, device_fault_bits=payload.device_fault_bits,
            driver_fault_bits=payload.driver_fault_bits, fault_text=payload.fault_text)
        msg.header.stamp = stamp
        msg.header.frame_id = ANKLE_JOINT
        yield 'state', msg
    if wanted('joint'):
        yield 'joint', ankle_joint_state(JointState, Header(stamp=stamp), payload.angle,
                                         payload.velocity, payload.loadcell_torque)


def diagnostic_array(stamp, level: str, message: str,
                     values: list[tuple[str, str]]) -> DiagnosticArray:
    """The driver's ``/diagnostics``: one status of ``level`` (``'ok'``, ``'warn'``,
    ``'error'``), ``message`` and ``(key, value)`` pairs, stamped ``stamp`` (a ROS time)."""
    status = DiagnosticStatus(level=LEVELS[level], name=DRIVER_STATUS_NAME, message=message,
                              hardware_id='vsem',
                              values=[KeyValue(key=key, value=value) for key, value in values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
