"""The project's messages as ``rosbags`` sees them: the typestore, CDR header stamps, and the
messages of a trial built as rosbags objects (no ROS install needed).

The project's messages are registered from the ``emg_ankle_msgs`` ``.msg`` files on top of the
``ROS2_JAZZY`` typestore; the type hashes (RIHS01) are those ``rosidl`` computes. ``bag_writer``
and ``bagio`` write and read them.
"""
from __future__ import annotations

import struct
from functools import lru_cache
from typing import Iterable, NamedTuple

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Typestore

from emg_ankle_control.recordings.errors import BagError
from emg_ankle_control.resources import MESSAGES_PACKAGE, ROOT_ENV, messages_dir
from emg_ankle_control.names import EMG_TYPE, JOINT_STATE_TYPE, WRENCH_TYPE
from vsem_driver.ros.interface import ankle_joint_state
from vsem_driver.ros.stamps import ns_to_stamp, stamp_to_ns
from emg_ankle_control.codec import emg_message as _emg_message

HEADER_TYPE = 'std_msgs/msg/Header'


# -- types ---------------------------------------------------------------------------------------
@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore with every ``emg_ankle_msgs`` message registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    directory = messages_dir()
    files = sorted(directory.glob('*.msg'))
    if not files:
        raise BagError(f'no {MESSAGES_PACKAGE} .msg files in {directory}: build the workspace '
                       f'or set {ROOT_ENV}')
    types = {}
    for path in files:
        types.update(get_types_from_msg(path.read_text(), f'{MESSAGES_PACKAGE}/msg/{path.stem}'))
    store.register(types)
    return store


def has_header(msgtype: str) -> bool:
    """Whether ``msgtype``'s first field is ``std_msgs/Header header`` (restampable)."""
    fields = typestore().fielddefs[msgtype][1]
    return bool(fields) and fields[0][0] == 'header' and fields[0][1][1] == HEADER_TYPE


def restamp_cdr(data: bytes, stamp_ns: int) -> bytes:
    """CDR bytes of a message with a leading ``std_msgs/Header`` whose stamp is ``stamp_ns``.

    In CDR the first field follows the 4-byte encapsulation header, so ``header.stamp`` (int32
    sec, uint32 nanosec) is bytes 4-12, little- or big-endian as the encapsulation says.
    """
    stamp = ns_to_stamp(stamp_ns, _CdrStamp)
    return data[:4] + struct.pack(_cdr_stamp_format(data), *stamp) + data[12:]


def cdr_stamp(data: bytes) -> int:
    """``header.stamp`` (ns) of the CDR bytes of a message with a leading ``std_msgs/Header``."""
    return stamp_to_ns(_CdrStamp(*struct.unpack(_cdr_stamp_format(data), data[4:12])))


class _CdrStamp(NamedTuple):
    """``builtin_interfaces/Time`` as its CDR fields (int32 sec, uint32 nanosec)."""
    sec: int
    nanosec: int


def _cdr_stamp_format(data: bytes) -> str:
    """``struct`` format of a CDR ``header.stamp``, little- or big-endian as the encapsulation
    header (``data[1]``) says."""
    return '<iI' if data[1] == 1 else '>iI'


def header(stamp: int, frame_id: str = ''):
    """A (rosbags) ``std_msgs/Header`` at ``stamp`` ns."""
    types = typestore().types
    return types[HEADER_TYPE](
        stamp=ns_to_stamp(stamp, types['builtin_interfaces/msg/Time']), frame_id=frame_id)


# -- messages of a trial ---------------------------------------------------------------------------
def emg_message(stamp: int, sequence: int, sample_rate: float, channel_names: Iterable[str],
                samples: np.ndarray, is_envelope: bool, frame_id: str = 'bag'):
    """``EmgSamples`` of one packet: ``samples`` (channels, k), stamp of the first sample (ns)."""
    return _emg_message(typestore().types[EMG_TYPE], header(stamp, frame_id), sequence,
                        sample_rate, channel_names, samples, is_envelope,
                        sequence_of=lambda flat: flat)


def joint_state_message(stamp: int, position: float, velocity: float, effort: float | None):
    """``sensor_msgs/JointState`` of the joint ``ankle`` (rad, rad/s, N m; + dorsiflexion)."""
    return ankle_joint_state(typestore().types[JOINT_STATE_TYPE], header(stamp), position,
                             velocity, effort,
                             sequence=lambda values: np.array(values, dtype=np.float64))


def wrench_message(stamp: int, vertical_force: float):
    """``geometry_msgs/WrenchStamped`` with the vertical GRF (N, + up) in ``force.z``."""
    types = typestore().types
    vector = types['geometry_msgs/msg/Vector3']
    force = vector(x=0.0, y=0.0, z=float(vertical_force))
    return types[WRENCH_TYPE](
        header=header(stamp, 'ground'),
        wrench=types['geometry_msgs/msg/Wrench'](force=force, torque=vector(x=0.0, y=0.0, z=0.0)))
