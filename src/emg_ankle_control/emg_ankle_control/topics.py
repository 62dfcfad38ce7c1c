"""The graph's names and message <-> array conversions, one place for nodes, bags and tools.

The device side (the torque command, the prosthesis state, the ankle joint, QoS, stamps, fault
bits, command signing) is the driver's interface, :mod:`vsem_driver.interface`, re-exported
here; this module adds the EMG side: its topics, channels, the message type of every topic, and
the conversions between the EMG messages and arrays.

ROS-free: the conversions work on duck-typed messages (rclpy's or ``rosbags``'), so the offline
tools import this module without rclpy. docs/architecture.md lists what each topic carries.
"""
from __future__ import annotations

import array
from typing import Callable, Iterable, Sequence

import numpy as np

from vsem_driver.interface import (  # noqa: F401 (the graph's names, imported from here)
    ANKLE_JOINT, DRIVER_NODE, EVENT_QOS, NS_PER_S, SERVICE_SET_ENABLED, SIM_NODE, STREAM_QOS,
    TOPIC_COMMAND_LATENCY, TOPIC_DIAGNOSTICS, TOPIC_INTACT_JOINT_STATES,
    TOPIC_PROSTHESIS_JOINT_STATES, TOPIC_PROSTHESIS_STATE, TOPIC_TORQUE_COMMAND,
    ankle_joint_state, ankle_sample, driver_name, full_name, ns_to_stamp, stamp_age_s,
    stamp_to_ns)

TOPIC_RAW_EMG = '/emg/raw'
TOPIC_ACTIVATION = '/emg/activation'
TOPIC_MSK_STATE = '/msk/state'
TOPIC_INTACT_GRF = '/intact/grf'
EMG_ACQUISITION_NODE = 'emg_acquisition_node'
ACTIVATION_NODE = 'activation_node'
MSK_NODE = 'msk_node'
#: The control nodes of the graph, in the order of the data path.
GRAPH_NODES = (EMG_ACQUISITION_NODE, ACTIVATION_NODE, MSK_NODE, DRIVER_NODE)
# private name of the activation node (``~/``: under the node's name)
SERVICE_CALIBRATE_MVC = '~/calibrate_mvc'

DORSIFLEXOR_CHANNEL = 'tibialis_anterior'
PLANTARFLEXOR_CHANNEL = 'gastrocnemius_medialis'
EMG_CHANNELS = (DORSIFLEXOR_CHANNEL, PLANTARFLEXOR_CHANNEL)

EMG_TYPE = 'emg_ankle_msgs/msg/EmgSamples'
JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
WRENCH_TYPE = 'geometry_msgs/msg/WrenchStamped'
#: The message type of every topic of the graph (``pkg/msg/Name``).
TOPIC_TYPES = {
    TOPIC_RAW_EMG: EMG_TYPE,
    TOPIC_ACTIVATION: 'emg_ankle_msgs/msg/MuscleActivation',
    TOPIC_TORQUE_COMMAND: 'emg_ankle_msgs/msg/AnkleTorque',
    TOPIC_MSK_STATE: 'emg_ankle_msgs/msg/MskState',
    TOPIC_PROSTHESIS_STATE: 'emg_ankle_msgs/msg/ProsthesisState',
    TOPIC_PROSTHESIS_JOINT_STATES: JOINT_STATE_TYPE,
    TOPIC_INTACT_JOINT_STATES: JOINT_STATE_TYPE,
    TOPIC_INTACT_GRF: WRENCH_TYPE,
    TOPIC_DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}


# -- EmgSamples <-> arrays -----------------------------------------------------------------------
class EmgPacketError(ValueError):
    """An ``EmgSamples`` message whose ``data`` does not hold ``samples_per_channel`` samples of
    each channel (at least one)."""


class MissingChannelError(ValueError):
    """An ``EmgSamples`` message without a channel that is asked for."""


def emg_samples(msg) -> np.ndarray:
    """The samples of an ``EmgSamples`` message, (channels, samples_per_channel), V (or
    envelope); ``data`` is channel-major."""
    channels = len(msg.channel_names)
    n = msg.samples_per_channel
    data = np.asarray(msg.data, dtype=float)
    if n < 1 or data.size != n * channels:
        raise EmgPacketError(f'{data.size} samples, expected samples_per_channel * channels = '
                             f'{n} * {channels}')
    return data.reshape(channels, n)


def channel_rows(channel_names: Sequence[str], wanted: Iterable[str] = EMG_CHANNELS) -> list[int]:
    """Rows of the ``wanted`` channels (default: dorsiflexor, plantarflexor) in a message's
    ``channel_names``."""
    names = list(channel_names)
    missing = [channel for channel in wanted if channel not in names]
    if missing:
        raise MissingChannelError(f'channel {missing[0]!r} is missing; channels: '
                                  f'{", ".join(names)}')
    return [names.index(channel) for channel in wanted]


def float64_sequence(values: np.ndarray) -> array.array:
    """A ``float64[]`` field of an rclpy message from an array: rosidl takes an ``array('d')``
    as it is, where a list is checked element by element (for the 6 x 10 values of a
    MuscleActivation, 18 us against 48 us)."""
    return array.array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())


def emg_message(message_type, header, sequence: int, sample_rate: float,
                channel_names: Iterable[str], block: np.ndarray, is_envelope: bool,
                sequence_of: Callable[[np.ndarray], object] = float64_sequence):
    """An ``EmgSamples`` message of one packet: ``block`` (channels, k), ``header.stamp`` the
    acquisition time of its first sample.

    ``sequence_of`` makes the float64[] ``data`` field of the message type from the flat
    channel-major samples (an ``array('d')`` for rclpy, the numpy array itself for
    ``rosbags``)."""
    block = np.ascontiguousarray(block, dtype=np.float64)
    return message_type(header=header, sequence=sequence, sample_rate=float(sample_rate),
                        channel_names=list(channel_names), samples_per_channel=block.shape[1],
                        is_envelope=bool(is_envelope), data=sequence_of(block.reshape(-1)))


def sample_time_ns(msg, k: int) -> int:
    """Acquisition time (ns) of sample ``k`` of a packet (``EmgSamples`` or
    ``MuscleActivation``): its stamp + k / sample_rate."""
    return stamp_to_ns(msg.header.stamp) + round(k * NS_PER_S / msg.sample_rate)


def packet_duration_ns(msg) -> int:
    """Time (ns) from a packet's first sample to the first sample of the next packet."""
    return round(msg.samples_per_channel * NS_PER_S / msg.sample_rate)


# -- the ankle of a series of JointState messages ------------------------------------------------
class AnkleSeriesError(ValueError):
    """JointState messages of which one does not carry the ankle's position."""


def ankle_series(joint_states: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray | None]:
    """Stamps (ns), angle (rad), velocity (rad/s) and effort (N*m; None unless every message
    carries one) of the joint ``ankle`` in a series of ``sensor_msgs/JointState`` messages."""
    samples = []
    for i, message in enumerate(joint_states):
        sample = ankle_sample(message)
        if sample is None:
            raise AnkleSeriesError(f'message {i} has no position for joint {ANKLE_JOINT!r} '
                                   f'(names {list(message.name)})')
        samples.append(sample)
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in joint_states], dtype=np.int64)
    efforts = [s.effort for s in samples]
    return (stamps, np.array([s.angle for s in samples], dtype=float),
            np.array([s.velocity for s in samples], dtype=float),
            None if any(e is None for e in efforts) else np.array(efforts, dtype=float))
