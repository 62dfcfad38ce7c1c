"""rosbag2 bags of the project's topics, written with ``rosbags`` (no ROS install needed).

Bags are rosbag2 directories as ROS 2 Jazzy writes them: ``metadata.yaml`` version 9 and one MCAP
file whose schema records embed the full ``ros2msg`` definitions (dependencies included, as
rosbag2 does) and whose chunks are zstd-compressed (rosbag2's MCAP "storage compression"), on the
durable writer of ``mcap_storage``. Each topic's offered QoS is recorded in ``metadata.yaml``.
``write_trial_bag`` writes a ``Trial`` as the graph's input topics; ``bagio`` reads bags.
"""
from __future__ import annotations

import heapq
import shutil
from pathlib import Path

import numpy as np
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import CompressionFormat, CompressionMode

from emg_ankle_control.recordings.bag_messages import (emg_message, joint_state_message,
                                                       typestore, wrench_message)
from emg_ankle_control.recordings.bagio import KEY_SYNTHETIC, KEY_TASK
from emg_ankle_control.recordings.errors import BagError, error_text
from emg_ankle_control.recordings.mcap_storage import DurableWriter
from emg_ankle_control.names import (EMG_CHANNELS, EMG_TYPE, JOINT_STATE_TYPE, TOPIC_INTACT_GRF,
                                     TOPIC_QOS, TOPIC_RAW_EMG, WRENCH_TYPE)
from vsem_driver.ros.interface import STREAM_QOS, TOPIC_INTACT_JOINT_STATES
from vsem_driver.ros.stamps import NS_PER_S
from emg_ankle_control.recordings.trial import Trial
from vsem_driver.ros.interface import StreamQos

ROSBAG2_VERSION = 9  # metadata.yaml version of ROS 2 Jazzy's rosbag2
# Default start of the bags made by make_bags (2023-11-14T22:13:20Z): a fixed epoch keeps them
# byte-for-byte reproducible.
DEFAULT_START_NS = 1_700_000_000 * NS_PER_S

# rmw's infinite QoS duration (sec, nanosec): no deadline, lifespan or liveliness lease.
_INFINITE_SEC, _INFINITE_NANOSEC = 0x7FFFFFFF, 0xFFFFFFFF


# -- QoS in metadata.yaml ------------------------------------------------------------------------
def topic_stream_qos(topic: str) -> StreamQos:
    """The QoS the graph uses on ``topic`` (``topics.TOPIC_QOS``); ``STREAM_QOS`` for a topic
    outside the graph."""
    return TOPIC_QOS.get(topic, STREAM_QOS)


def qos_time(nanoseconds: int | None) -> QosTime:
    """A QoS duration as ``metadata.yaml`` holds it; None (or beyond rmw's range): infinite."""
    if nanoseconds is None:
        return QosTime(_INFINITE_SEC, _INFINITE_NANOSEC)
    sec, nanosec = divmod(nanoseconds, NS_PER_S)
    return QosTime(min(sec, _INFINITE_SEC), nanosec if sec < _INFINITE_SEC else _INFINITE_NANOSEC)


def rosbags_qos(depth: int, *, history: QosHistory = QosHistory.KEEP_LAST,
                reliability: QosReliability = QosReliability.RELIABLE,
                durability: QosDurability = QosDurability.VOLATILE,
                deadline_ns: int | None = None, lifespan_ns: int | None = None,
                liveliness: QosLiveliness = QosLiveliness.AUTOMATIC,
                liveliness_lease_ns: int | None = None,
                avoid_ros_namespace_conventions: bool = False) -> Qos:
    """The rosbags ``Qos`` of an offered QoS profile, as written to ``metadata.yaml``; the
    defaults are those of a ``StreamQos`` (reliable, keep-last, volatile, no time limits)."""
    return Qos(history, depth, reliability, durability, qos_time(deadline_ns),
               qos_time(lifespan_ns), liveliness, qos_time(liveliness_lease_ns),
               avoid_ros_namespace_conventions)


# -- writing ---------------------------------------------------------------------------------------
class BagWriteError(BagError):
    """Writing the bag failed (a full disk, an I/O error); ``BagWriter.saved_counts`` says what is
    safe."""


class BagWriter:
    """A rosbag2 (MCAP, zstd chunks with CRCs, metadata version 9) bag being written; a context
    manager.

    ``custom_data`` goes to ``metadata.yaml``; each topic's offered QoS is recorded (see
    :meth:`add_topic`).
    Refuses an existing ``path``. If the ``with`` block fails, the half-written bag is removed
    (``discard_on_error``, for generated bags) or finished as far as it got (for recordings).
    Messages should come in time order (as a recorder receives them); ``write`` serialises a
    rosbags message, ``write_raw`` takes CDR bytes. ``checkpoint`` puts everything written so far
    on disk; when a write fails (``BagWriteError``, e.g. the disk is full), closing the writer
    finishes the bag with the messages of the last checkpoint, which ``saved_counts`` gives
    (``emg_ankle_control.recordings.mcap_storage``).
    """

    def __init__(self, path: str | Path, custom_data: dict[str, str] | None = None,
                 discard_on_error: bool = True):
        self.path = Path(path)
        self.discard_on_error = discard_on_error
        if self.path.exists():
            raise BagError(f'{self.path}: exists already, not overwriting')
        self._writer = DurableWriter(self.path, version=ROSBAG2_VERSION)
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, str(value))
        self._connections = {}
        self.counts: dict[str, int] = {}

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None or not self.discard_on_error:
            self.close()
        else:
            self._writer.abort()
            self._writer = None
            shutil.rmtree(self.path, ignore_errors=True)

    def close(self) -> None:
        """Write the MCAP summary and ``metadata.yaml`` (idempotent); after a failed write, of the
        messages saved at the last checkpoint. ``BagWriteError`` if that fails too."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
            except OSError as error:
                raise BagWriteError(f'{self.path}: cannot finish the bag ({error_text(error)}); '
                                    'its messages may be unreadable') from None
            self.counts = self._by_topic(writer.durable_counts)

    def checkpoint(self) -> None:
        """Put every message written so far on disk (``BagWriteError`` if that fails)."""
        try:
            self._writer.checkpoint()
        except OSError as error:
            raise self._write_error(error) from None

    @property
    def saved_counts(self) -> dict[str, int]:
        """Messages per topic on disk: at the last checkpoint, or all of them once closed."""
        if self._writer is None:
            return dict(self.counts)
        return self._by_topic(self._writer.durable_counts)

    def _by_topic(self, by_connection: dict[int, int]) -> dict[str, int]:
        return {topic: by_connection.get(connection.id, 0)
                for topic, connection in self._connections.items()}

    def _write_error(self, error: OSError) -> BagWriteError:
        return BagWriteError(f'{self.path}: writing failed ({error_text(error)})')

    def add_topic(self, topic: str, msgtype: str, offered_qos: Qos | None = None) -> None:
        """Declare ``topic`` of ``msgtype`` (a type of ``typestore()``), offered with
        ``offered_qos`` (default: the graph's QoS of the topic, :func:`topic_stream_qos`)."""
        if topic in self._connections:
            return
        if msgtype not in typestore().fielddefs:
            raise BagError(f'{self.path}: type {msgtype} of {topic} is unknown to the typestore')
        if offered_qos is None:
            offered_qos = rosbags_qos(topic_stream_qos(topic).depth)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore(), offered_qos_profiles=[offered_qos])
        self.counts[topic] = 0

    def write_raw(self, topic: str, timestamp: int, data: bytes | memoryview) -> None:
        """Write CDR bytes on a declared ``topic`` with log time ``timestamp`` (ns)."""
        try:
            self._writer.write(self._connections[topic], int(timestamp), data)
        except OSError as error:
            raise self._write_error(error) from None
        self.counts[topic] += 1

    def write(self, topic: str, timestamp: int, message) -> None:
        """Serialise ``message`` (a rosbags message of the topic's type) and write it."""
        msgtype = self._connections[topic].msgtype
        self.write_raw(topic, timestamp, typestore().serialize_cdr(message, msgtype))


def write_trial_bag(path: str | Path, trial: Trial, *, ankle_velocity: np.ndarray | None = None,
                    samples_per_packet: int = 10, kinematics_rate: float | None = None,
                    custom_data: dict[str, str] | None = None,
                    start_ns: int = DEFAULT_START_NS, frame_id: str = 'bag') -> dict[str, int]:
    """Write ``trial`` as ``/emg/raw``, ``/intact/joint_states`` and (if any) ``/intact/grf``.

    EMG goes in packets of ``samples_per_packet`` samples (stamp = first sample). The joint states
    and GRF are published every ``trial.sample_rate / kinematics_rate`` samples (an integer;
    default: every sample). ``ankle_velocity`` defaults to ``numpy.gradient`` of the angle. Log
    time = header stamp = ``start_ns`` + sample time. ``custom_data`` gets ``emg_ankle.task`` and
    ``emg_ankle.synthetic`` from the trial unless given. Returns the message count per topic.
    """
    rate = trial.sample_rate
    step = 1
    if kinematics_rate is not None:
        step = max(int(round(rate / kinematics_rate)), 1)
        if abs(rate / step - kinematics_rate) > 1e-6 * kinematics_rate:
            raise BagError(f'kinematics_rate = {kinematics_rate:g} Hz does not divide the EMG '
                           f'rate {rate:g} Hz')
    if samples_per_packet < 1:
        raise BagError(f'samples_per_packet = {samples_per_packet} is outside [1, inf)')
    velocity = (np.gradient(trial.ankle_angle, trial.time) if ankle_velocity is None
                else np.asarray(ankle_velocity))
    stamps = start_ns + np.round((trial.time - trial.time[0]) * NS_PER_S).astype(np.int64)
    emg = trial.emg
    channels = EMG_CHANNELS

    def emg_stream():
        for sequence, first in enumerate(range(0, len(stamps), samples_per_packet)):
            block = emg[:, first:first + samples_per_packet]
            yield stamps[first], 0, TOPIC_RAW_EMG, emg_message(
                stamps[first], sequence, rate, channels, block, trial.is_envelope, frame_id)

    def joint_stream():
        for i in range(0, len(stamps), step):
            torque = None if trial.ankle_torque is None else trial.ankle_torque[i]
            yield stamps[i], 1, TOPIC_INTACT_JOINT_STATES, joint_state_message(
                stamps[i], trial.ankle_angle[i], velocity[i], torque)

    def grf_stream():
        if trial.grf_vertical is not None:
            for i in range(0, len(stamps), step):
                yield stamps[i], 2, TOPIC_INTACT_GRF, wrench_message(stamps[i],
                                                                     trial.grf_vertical[i])

    metadata = {KEY_SYNTHETIC: 'true' if trial.synthetic else 'false'}
    if trial.task:
        metadata[KEY_TASK] = trial.task
    metadata.update(custom_data or {})
    with BagWriter(path, metadata) as writer:
        writer.add_topic(TOPIC_RAW_EMG, EMG_TYPE)
        writer.add_topic(TOPIC_INTACT_JOINT_STATES, JOINT_STATE_TYPE)
        if trial.grf_vertical is not None:
            writer.add_topic(TOPIC_INTACT_GRF, WRENCH_TYPE)
        for stamp, _, topic, message in heapq.merge(emg_stream(), joint_stream(), grf_stream(),
                                                    key=lambda item: item[:2]):
            writer.write(topic, stamp, message)
        return dict(writer.counts)
