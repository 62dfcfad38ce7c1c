"""rosbag2 bags of the project's topics, read with ``rosbags`` (no ROS install needed).

A bag is a rosbag2 directory (``metadata.yaml`` and MCAP or SQLite 3 storage) or a bare ``.mcap``
file, written by ``bag_writer`` (``make_bags``, ``bag_record`` from the live graph) or by a real
``ros2 bag record``; its messages are deserialised with the typestore of ``bag_messages``.
``read_trial`` turns a bag into a ``Trial`` on the EMG time base; see its docstring. Bag-level
facts of our own (task, synthetic flag, provenance) live in ``custom_data`` of ``metadata.yaml``
under ``emg_ankle.*`` keys.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
import yaml
from rosbags.rosbag2 import Reader

from emg_ankle_control.recordings.bag_messages import typestore
from emg_ankle_control.recordings.errors import BagError, error_text
from emg_ankle_control.codec import (AnkleSeriesError, EmgPacketError, MissingChannelError,
                                     ankle_series, channel_rows, emg_samples)
from emg_ankle_control.names import TOPIC_INTACT_GRF, TOPIC_RAW_EMG, TOPIC_TYPES
from vsem_driver.ros.interface import TOPIC_INTACT_JOINT_STATES
from vsem_driver.ros.stamps import NS_PER_S, stamp_to_ns
from emg_ankle_control.recordings.trial import Trial
from vsem_driver.ros.stamps import ns_age_s

# custom_data keys of metadata.yaml (all values are strings), all under METADATA_PREFIX
METADATA_PREFIX = 'emg_ankle.'
KEY_TASK = f'{METADATA_PREFIX}task'
KEY_SYNTHETIC = f'{METADATA_PREFIX}synthetic'
KEY_PROVENANCE = f'{METADATA_PREFIX}provenance'


# -- reading ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BagInfo:
    """What ``metadata.yaml`` says of a bag."""

    path: Path
    storage: str
    topics: dict[str, tuple[str, int]]  # topic -> (type, message count)
    custom_data: dict[str, str]
    start_ns: int
    duration_ns: int

    @property
    def message_count(self) -> int:
        return sum(count for _, count in self.topics.values())


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: topic, type, log time (ns) and CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes

    def deserialize(self):
        """The rosbags message object."""
        return typestore().deserialize_cdr(self.data, self.msgtype)


# _DAMAGE_NOTE: reading a damaged bag raises rosbags' ReaderError, and also the plain errors of
# its parsers and of the decompressor on garbage (struct.error, OverflowError, TypeError,
# AttributeError, zstd's ZstdError, MemoryError for a corrupt record length, ...), so the readers
# turn every Exception raised while rosbags reads into a BagError naming the bag.


def bag_info(path: str | Path) -> BagInfo:
    """What a bag holds: ``metadata.yaml`` of a bag directory, or the summary of a bare MCAP file.

    A bare ``.mcap`` file (without its directory) has no ``custom_data``. ``BagError`` if the bag
    is unusable.
    """
    path = Path(path)
    if path.is_file() and path.suffix == '.mcap':
        return _mcap_file_info(path)
    if not path.is_dir():
        raise BagError(f'{path}: not a bag directory or .mcap file')
    metadata_path = path / 'metadata.yaml'
    if not metadata_path.is_file():
        raise BagError(f'{path}: metadata.yaml is missing (not a rosbag2 bag, or an '
                       'unfinished recording)')
    try:
        info = yaml.safe_load(metadata_path.read_text())['rosbag2_bagfile_information']
        storage = info['storage_identifier']
        topics = {entry['topic_metadata']['name']: (entry['topic_metadata']['type'],
                                                    int(entry['message_count']))
                  for entry in info['topics_with_message_count'] or []}
        custom = {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}
        for name, (msgtype, _) in topics.items():
            if not (isinstance(name, str) and isinstance(msgtype, str)):
                raise TypeError(f'topic name {name!r} of type {msgtype!r}: both must be text')
        return BagInfo(path, storage, topics, custom, int(info['starting_time'][
            'nanoseconds_since_epoch']), int(info['duration']['nanoseconds']))
    except (yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as error:
        raise BagError(f'{path}: metadata.yaml is not rosbag2 metadata ({error_text(error)})'
                       ) from None


def _mcap_file_info(path: Path) -> BagInfo:
    try:
        with Reader(path) as reader:
            topics = {name: (topic.msgtype, topic.msgcount)
                      for name, topic in reader.topics.items()}
            return BagInfo(path, 'mcap', topics, {}, reader.start_time, reader.duration)
    except Exception as error:  # noqa: BLE001 (see _DAMAGE_NOTE)
        raise BagError(f'{path}: cannot read the MCAP file ({error_text(error)}); it may be '
                       'truncated or damaged') from None


def iter_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Messages of the bag (of ``topics`` only, if given) in log-time order.

    Damage found while reading (truncated or corrupt MCAP, unknown storage) raises ``BagError``.
    """
    path = Path(path)
    info = bag_info(path)
    if info.storage not in ('mcap', 'sqlite3'):
        raise BagError(f'{path}: storage {info.storage!r} is not supported (mcap, sqlite3)')
    wanted = None if topics is None else set(topics)
    try:
        with Reader(path) as reader:
            connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not connections:
                return
            for connection, timestamp, data in reader.messages(connections=connections):
                yield BagMessage(connection.topic, connection.msgtype, timestamp, bytes(data))
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001 (see _DAMAGE_NOTE)
        raise BagError(f'{path}: cannot read the bag ({error_text(error)}); it may be truncated '
                       'or damaged') from None


def _check_topic(path: Path, info: BagInfo, topic: str, required: bool) -> bool:
    if topic not in info.topics:
        if required:
            raise BagError(f'{path}: required topic {topic} ({TOPIC_TYPES[topic]}) is '
                           f'missing; topics: {", ".join(sorted(info.topics)) or "none"}')
        return False
    msgtype, count = info.topics[topic]
    if msgtype != TOPIC_TYPES[topic]:
        raise BagError(f'{path}: topic {topic} has type {msgtype}, expected '
                       f'{TOPIC_TYPES[topic]}')
    if count == 0 and required:
        raise BagError(f'{path}: topic {topic} has no messages')
    return count > 0


def _increasing(path: Path, topic: str, stamps: np.ndarray) -> None:
    bad = np.flatnonzero(np.diff(stamps) <= 0)
    if bad.size:
        i = int(bad[0])
        raise BagError(f'{path}: {topic} header stamps are not increasing: message {i + 1} at '
                       f'{stamps[i + 1] / NS_PER_S:.9f} s follows {stamps[i] / NS_PER_S:.9f} s')


def _read_emg(path: Path, messages: list) -> tuple[np.ndarray, np.ndarray, float, bool, int]:
    """Stack EMG packets: (samples (2, n), stamps (packets,), rate, is_envelope, first stamp)."""
    first = messages[0]
    rate, is_envelope = first.sample_rate, first.is_envelope
    names = list(first.channel_names)
    try:
        rows = channel_rows(names)
    except MissingChannelError as error:
        raise BagError(f'{path}: {TOPIC_RAW_EMG} {error}') from None
    blocks, stamps = [], []
    for i, message in enumerate(messages):
        if (message.sample_rate != rate or message.is_envelope != is_envelope
                or list(message.channel_names) != names):
            raise BagError(f'{path}: {TOPIC_RAW_EMG} message {i} changes sample_rate, '
                           f'is_envelope or channel_names ({message.sample_rate:g} Hz, '
                           f'{message.is_envelope})')
        try:
            blocks.append(emg_samples(message)[rows])
        except EmgPacketError as error:
            raise BagError(f'{path}: {TOPIC_RAW_EMG} message {i} has {error}') from None
        if i and message.sequence != messages[i - 1].sequence + 1:
            raise BagError(f'{path}: {TOPIC_RAW_EMG} sequence jumps from '
                           f'{messages[i - 1].sequence} to {message.sequence} at message {i}: '
                           'packets were lost')
        stamps.append(stamp_to_ns(message.header.stamp))
    if not 0 < rate < 1e6:
        raise BagError(f'{path}: {TOPIC_RAW_EMG} sample_rate = {rate:g} Hz is outside (0, 1e6) Hz')
    stamps = np.asarray(stamps, dtype=np.int64)
    _increasing(path, TOPIC_RAW_EMG, stamps)
    return np.hstack(blocks), stamps, float(rate), bool(is_envelope), int(stamps[0])


def read_trial(path: str | Path, task: str | None = None) -> Trial:
    """Read a bag of the project's topics as a ``Trial`` on the EMG time base.

    Parameters
    ----------
    path : str or Path
        rosbag2 bag directory (MCAP or SQLite 3 storage). Other topics in it are ignored.
    task : str, optional
        Task of the trial; overrides ``emg_ankle.task`` of the bag's ``custom_data`` (a bag
        recorded by ``ros2 bag record`` has none).

    Returns
    -------
    Trial
        ``time`` from 0 at the first EMG sample kept, uniform at the EMG ``sample_rate``
        (sample k of a packet is at its stamp + k / sample_rate); ankle angle, torque (joint
        ``ankle`` effort; None if the joint states carry no effort) and vertical GRF
        (``/intact/grf`` ``force.z``, optional) linearly interpolated from their header stamps
        to the EMG sample times; the trial is cut to the time span that every stream covers.
        ``synthetic`` is ``emg_ankle.synthetic == 'true'`` of ``custom_data``.

    Raises
    ------
    BagError
        Missing metadata or required topic, wrong type, damaged MCAP, lost EMG packets,
        non-increasing stamps, no ``ankle`` joint, or no time span common to the streams.
    """
    path = Path(path)
    info = bag_info(path)
    _check_topic(path, info, TOPIC_RAW_EMG, required=True)
    _check_topic(path, info, TOPIC_INTACT_JOINT_STATES, required=True)
    with_grf = _check_topic(path, info, TOPIC_INTACT_GRF, required=False)
    by_topic: dict[str, list] = {TOPIC_RAW_EMG: [], TOPIC_INTACT_JOINT_STATES: [],
                                 TOPIC_INTACT_GRF: []}
    for message in iter_messages(path, by_topic):
        try:
            by_topic[message.topic].append(message.deserialize())
        except Exception as error:  # rosbags raises several kinds for bad CDR
            raise BagError(f'{path}: a {message.topic} message cannot be deserialised '
                           f'({error_text(error)})') from None
    for topic in (TOPIC_RAW_EMG, TOPIC_INTACT_JOINT_STATES):
        if not by_topic[topic]:
            raise BagError(f'{path}: topic {topic} has no messages')

    emg, _, rate, is_envelope, start = _read_emg(path, by_topic[TOPIC_RAW_EMG])
    emg_time = np.arange(emg.shape[1]) / rate  # s after `start`

    try:
        joint_stamps, angle, _, torque = ankle_series(by_topic[TOPIC_INTACT_JOINT_STATES])
    except AnkleSeriesError as error:
        raise BagError(f'{path}: {TOPIC_INTACT_JOINT_STATES} {error}') from None
    _increasing(path, TOPIC_INTACT_JOINT_STATES, joint_stamps)
    joint_time = ns_age_s(start, joint_stamps)

    spans = [(emg_time[0], emg_time[-1]), (joint_time[0], joint_time[-1])]
    grf = by_topic[TOPIC_INTACT_GRF] if with_grf else []
    if grf:
        grf_stamps = np.array([stamp_to_ns(m.header.stamp) for m in grf], dtype=np.int64)
        _increasing(path, TOPIC_INTACT_GRF, grf_stamps)
        grf_time = ns_age_s(start, grf_stamps)
        grf_force = np.array([m.wrench.force.z for m in grf], dtype=float)
        spans.append((grf_time[0], grf_time[-1]))
    begin, end = max(s[0] for s in spans), min(s[1] for s in spans)
    keep = (emg_time >= begin - 1e-9) & (emg_time <= end + 1e-9)
    if keep.sum() < 2:
        raise BagError(f'{path}: the streams {", ".join(t for t in by_topic if by_topic[t])} '
                       'have no common time span')
    time = emg_time[keep]
    for name, values in ((f'{TOPIC_RAW_EMG} data', emg[:, keep]),
                         (f'{TOPIC_INTACT_JOINT_STATES} position', angle),
                         (f'{TOPIC_INTACT_JOINT_STATES} effort', torque),
                         (f'{TOPIC_INTACT_GRF} force.z', grf_force if grf else None)):
        if values is not None and not np.all(np.isfinite(values)):
            raise BagError(f'{path}: {name} holds NaN or inf values')
    custom = info.custom_data
    return Trial(
        name=path.name,
        time=time - time[0],
        emg_ta=emg[0, keep], emg_gas=emg[1, keep],
        ankle_angle=np.interp(time, joint_time, angle),
        is_envelope=is_envelope,
        ankle_torque=None if torque is None else np.interp(time, joint_time, torque),
        grf_vertical=np.interp(time, grf_time, grf_force) if grf else None,
        task=task or custom.get(KEY_TASK) or None,
        synthetic=custom.get(KEY_SYNTHETIC, 'false').lower() == 'true')
