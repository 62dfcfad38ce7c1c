"""The message codec of the controller's side: the graph's messages <-> the project's arrays.

The conversions between the EMG messages (``EmgSamples``, ``MuscleActivation``) and arrays, the
sample times of a packet (ns, from its stamp), the ankle of a series of ``JointState`` messages,
and the activation node's EMG-quality status text. The graph's names (nodes, topics, channels,
message types, QoS) are :mod:`emg_ankle_control.names`; the device side's conversions (the ankle
of one ``JointState``, stamp <-> ns) are the driver's interface, :mod:`vsem_driver.ros.interface`.

ROS-free: the conversions work on duck-typed messages (rclpy's or ``rosbags``'), so the offline
tools import this module without rclpy.
"""
from __future__ import annotations

import array
import math
from typing import Callable, Iterable, Sequence

import numpy as np

from emg_ankle_control.names import EMG_CHANNELS
from vsem_driver.ros.interface import ANKLE_JOINT, ankle_sample
from vsem_driver.ros.stamps import NS_PER_S, stamp_to_ns

# -- the activation node's EMG-quality status ----------------------------------------------------
QUALITY_SEPARATOR = '; '
QUALITY_CHANNEL_SEPARATOR = ': '


def quality_message(problems: Iterable[tuple[str, str]]) -> str:
    """The activation node's ``/diagnostics`` message of the current EMG quality problems,
    ``(text, channel)`` pairs: ``'<text>: <channel>'``, sorted, joined by ``'; '``."""
    return QUALITY_SEPARATOR.join(sorted(f'{text}{QUALITY_CHANNEL_SEPARATOR}{channel}'
                                         for text, channel in problems))


def quality_problems(message: str) -> list[tuple[str, str]]:
    """The ``(text, channel)`` pairs of a :func:`quality_message` (none in another message)."""
    problems = []
    for part in message.split(QUALITY_SEPARATOR):
        text, separator, channel = part.rpartition(QUALITY_CHANNEL_SEPARATOR)
        if separator:
            problems.append((text, channel))
    return problems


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


def sample_offset_ns(k: int, sample_rate: float) -> int:
    """Time (ns) from sample 0 to sample ``k`` of a stream of ``sample_rate`` Hz: k / rate."""
    return round(k * NS_PER_S / sample_rate)


def sample_time_ns(msg, k: int) -> int:
    """Acquisition time (ns) of sample ``k`` of a packet (``EmgSamples`` or
    ``MuscleActivation``): its stamp + k / sample_rate."""
    return stamp_to_ns(msg.header.stamp) + sample_offset_ns(k, msg.sample_rate)


def packet_duration_ns(msg) -> int:
    """Time (ns) from a packet's first sample to the first sample of the next packet."""
    return sample_offset_ns(msg.samples_per_channel, msg.sample_rate)


def packets_due(t0: int, now: int, sample_rate: float, n: int) -> int:
    """How many packets of ``n`` samples of a stream whose sample 0 is acquired at ``t0`` (ns)
    are complete at ``now`` (ns): packet j ends at sample (j + 1) n - 1."""
    return math.floor(((now - t0) * 1e-9 * sample_rate + 1) / n + 1e-9)


# -- MuscleActivation <-> arrays -----------------------------------------------------------------
#: The series of a ``MuscleActivation`` (fields ``<series>_<muscle>``), in the order of
#: :func:`activation_arrays`: the envelope e, the neural activation u (eq. 1), the activation a
#: (eq. 2).
ACTIVATION_SERIES = ('envelope', 'neural', 'activation')
#: The muscles of a ``MuscleActivation``, in the order of the rows of its arrays.
ACTIVATION_MUSCLES = ('dorsiflexor', 'plantarflexor')


class ActivationPacketError(ValueError):
    """A ``MuscleActivation`` message of which an array does not hold ``samples_per_channel``
    samples (at least one)."""


def activation_message(message_type, header, sequence: int, sample_rate: float,
                       envelope: np.ndarray, neural: np.ndarray, activation: np.ndarray,
                       sequence_of: Callable[[np.ndarray], object] = float64_sequence):
    """A ``MuscleActivation`` message of one packet: ``envelope``, ``neural`` and ``activation``
    each (2, n), row 0 the dorsiflexor, row 1 the plantarflexor; ``header.stamp`` the
    acquisition time of the first sample.

    ``sequence_of`` makes a float64[] field of the message type (as in :func:`emg_message`)."""
    series = [np.asarray(values, dtype=np.float64) for values in (envelope, neural, activation)]
    n = series[0].shape[-1]
    for name, values in zip(ACTIVATION_SERIES, series):
        if values.shape != (len(ACTIVATION_MUSCLES), n):
            raise ActivationPacketError(f'{name} has shape {values.shape}, expected '
                                        f'({len(ACTIVATION_MUSCLES)}, {n})')
    fields = {f'{name}_{muscle}': sequence_of(row)
              for name, values in zip(ACTIVATION_SERIES, series)
              for muscle, row in zip(ACTIVATION_MUSCLES, values)}
    return message_type(header=header, sequence=sequence, sample_rate=float(sample_rate),
                        samples_per_channel=n, **fields)


def activation_arrays(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The envelope, neural activation and activation of a ``MuscleActivation`` message, each
    (2, samples_per_channel), row 0 the dorsiflexor, row 1 the plantarflexor."""
    n = msg.samples_per_channel
    arrays = []
    for name in ACTIVATION_SERIES:
        rows = [np.asarray(getattr(msg, f'{name}_{muscle}'), dtype=float)
                for muscle in ACTIVATION_MUSCLES]
        if n < 1 or any(row.shape != (n,) for row in rows):
            raise ActivationPacketError(
                f'{name}_* hold {[row.size for row in rows]} samples, expected '
                f'samples_per_channel = {n} (at least 1)')
        arrays.append(np.stack(rows))
    return arrays[0], arrays[1], arrays[2]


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
