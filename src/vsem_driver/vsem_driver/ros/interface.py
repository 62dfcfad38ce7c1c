"""The device interface of the VSeM on ROS: what the driver, the simulator and their clients share.

One place for the names of the device side's topics and services, the QoS of each stream, the
joint of its ``sensor_msgs/JointState`` messages and their conversion, and the fault bits of
the driver and of the device with their names. The driver owns the interface;
``emg_ankle_control`` is its client and imports it from here. Its two neighbours are the homes
of their names too: the stamp <-> ns conversion (:mod:`~vsem_driver.ros.stamps`) and the
signing of torque commands (:mod:`~vsem_driver.ros.command_auth`).

ROS-free: plain values and functions on duck-typed messages (rclpy's or ``rosbags``'), so the
offline tools import it without rclpy; :meth:`StreamQos.profile` builds the rclpy profile.
docs/architecture.md lists what each topic carries.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable


# -- names ---------------------------------------------------------------------------------------
DRIVER_NODE = 'vsem_driver_node'
SIM_NODE = 'vsem_sim_node'
# the node that publishes the torque commands (emg_ankle_control's msk_node): the one node the
# driver allows to command torque by default (parameter allowed_command_publishers)
CONTROLLER_NODE = 'msk_node'
TOPIC_TORQUE_COMMAND = '/ankle/torque_command'
TOPIC_PROSTHESIS_STATE = '/prosthesis/state'
TOPIC_PROSTHESIS_JOINT_STATES = '/prosthesis/joint_states'
# the intact side's ankle: the simulator's human coupling reads it
TOPIC_INTACT_JOINT_STATES = '/intact/joint_states'
TOPIC_EXTERNAL_TORQUE = '/prosthesis/external_torque'
TOPIC_SIM_INJECT_FAULT = '/vsem_sim/inject_fault'
TOPIC_DIAGNOSTICS = '/diagnostics'
# private names of the driver node (``~/``: under the node's name)
SERVICE_SET_ENABLED = '~/set_enabled'
TOPIC_COMMAND_LATENCY = '~/command_latency'
ANKLE_JOINT = 'ankle'


def full_name(node: str, private_name: str) -> str:
    """The full name of a private (``~/``) topic or service of ``node`` in the root namespace,
    e.g. ``/vsem_driver_node/set_enabled``."""
    return private_name.replace('~', f'/{node}', 1)


def driver_name(private_name: str) -> str:
    """The full name of a private (``~/``) topic or service of the driver."""
    return full_name(DRIVER_NODE, private_name)


# the driver's safety limits are the parameters ``safety.<SafetyLimits field>``
SAFETY_PARAMETER_GROUP = 'safety'


def safety_parameter(field: str) -> str:
    """The driver's parameter name of a :class:`~vsem_driver.device.safety.limits.SafetyLimits`
    field, e.g. ``safety.max_torque``."""
    return f'{SAFETY_PARAMETER_GROUP}.{field}'


# -- the driver's /diagnostics status -------------------------------------------------------------
DRIVER_STATUS_NAME = f'{DRIVER_NODE}: prosthesis'
# the keys of its values (docs/safety.md); the console reads them back
KEY_DRIVER_FAULTS = 'driver_faults'
KEY_DEVICE_FAULTS = 'device_faults'
KEY_DEVICE_ENABLED = 'device_enabled'
KEY_COMMANDED_TORQUE = 'commanded_torque'
KEY_COMMAND_PUBLISHERS = 'command_publishers'
KEY_COMMANDS_AUTHENTICATED = 'commands_authenticated'
KEY_STALE_COMMANDS_DROPPED = 'stale_commands_dropped'
#: commands held (not used) while a command publisher's node was not known yet, since configure
KEY_COMMANDS_HELD_UNIDENTIFIED = 'commands_held_unidentified'
#: gaps of the received command stream longer than command_timeout, since configure (each
#: explained in the log: vsem_driver.device.reader_timing.CommandGaps)
KEY_COMMAND_GAPS = 'command_gaps'
KEY_MESSAGES_DROPPED_UNPUBLISHED = 'messages_dropped_unpublished'
KEY_STALLS_IN_WINDOW = 'stalls_in_window'
KEY_STALE_COMMANDS_DROPPED_AFTER_STALL = 'stale_commands_dropped_after_stall'
#: since configure: every stall ridden through, and every fault latched (a bit counted once per
#: latch), whatever the window
KEY_STALLS_TOTAL = 'stalls_total'
KEY_FAULTS_LATCHED_TOTAL = 'faults_latched_total'
# the reader lag of the bus (ms, vsem_driver.device.reader_timing) and the longest garbage
# collection; the simulator prints the same keys in its stop line (it publishes no status)
KEY_READER_LAG_P50_MS = 'reader_lag_p50_ms'
KEY_READER_LAG_P99_MS = 'reader_lag_p99_ms'
KEY_READER_LAG_MAX_MS = 'reader_lag_max_ms'
KEY_FRAMES_READ = 'frames_read'
KEY_GC_PAUSE_MAX_MS = 'gc_pause_max_ms'
COMMAND_PUBLISHERS_SEPARATOR = ', '


# -- QoS -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StreamQos:
    """The QoS of a stream, the same on both ends: reliable, keep-last ``depth``, volatile."""
    depth: int

    def profile(self):
        """The rclpy ``QoSProfile`` (rclpy is imported here, not by the module)."""
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        return QoSProfile(depth=self.depth, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)


# Every sensor and command stream (EMG, activation, torque command, muscle state, prosthesis
# state, joint states, GRF, external torque): keep-last 1000 = 1 s at 1 kHz, so a node that
# stalls for less than a second on a loaded machine loses nothing.
STREAM_QOS = StreamQos(1000)
# Events and status (/diagnostics, fault injection): the ROS default depth.
EVENT_QOS = StreamQos(10)

# -- the ankle of a JointState -------------------------------------------------------------------
@dataclass(frozen=True)
class AnkleSample:
    """The joint ``ankle`` of one ``JointState``: rad, rad/s, N*m (clinical, + dorsiflexion)."""
    angle: float
    velocity: float        # 0 when the message carries no velocity
    effort: float | None   # None when the message carries no effort


def ankle_sample(joint_state) -> AnkleSample | None:
    """The joint ``ankle`` of a ``sensor_msgs/JointState``, or None when the message does not
    name it or has no position for it."""
    names = list(joint_state.name)
    if ANKLE_JOINT not in names:
        return None
    index = names.index(ANKLE_JOINT)
    if len(joint_state.position) <= index:
        return None
    velocity = joint_state.velocity[index] if len(joint_state.velocity) > index else 0.0
    effort = joint_state.effort[index] if len(joint_state.effort) > index else None
    return AnkleSample(float(joint_state.position[index]), float(velocity),
                       None if effort is None else float(effort))


def ankle_joint_state(joint_state_type, header, angle: float, velocity: float,
                      effort: float | None, sequence: Callable[[Iterable[float]], object] = list):
    """A ``sensor_msgs/JointState`` of the joint ``ankle`` (no effort when ``effort`` is None).

    ``sequence`` makes a float64[] field of the message type (``list`` for rclpy, a numpy array
    for ``rosbags``)."""
    return joint_state_type(header=header, name=[ANKLE_JOINT], position=sequence([angle]),
                            velocity=sequence([velocity]),
                            effort=sequence([] if effort is None else [effort]))


# -- fault bits ----------------------------------------------------------------------------------
# ProsthesisState.driver_fault_bits: the faults the driver latches (docs/safety.md), equal to the
# FAULT_* constants of emg_ankle_msgs/msg/ProsthesisState.msg (test/driver/test_safety.py checks)
FAULT_WATCHDOG = 1
FAULT_INVALID_COMMAND = 2
FAULT_RANGE_OF_MOTION = 4
FAULT_HEARTBEAT = 8
FAULT_DEVICE = 16
FAULT_CAN = 32
FAULT_STALE_STATE = 64
FAULT_UNAUTHORISED = 128
FAULT_MOTOR_OFF = 256

FAULT_NAMES = {FAULT_WATCHDOG: 'watchdog', FAULT_INVALID_COMMAND: 'invalid_command',
               FAULT_RANGE_OF_MOTION: 'range_of_motion', FAULT_HEARTBEAT: 'heartbeat',
               FAULT_DEVICE: 'device', FAULT_CAN: 'can', FAULT_STALE_STATE: 'stale_state',
               FAULT_UNAUTHORISED: 'unauthorised', FAULT_MOTOR_OFF: 'motor_off'}
#: In ``ProsthesisState.fault_text``: between a latched fault's text and the next one latched
#: after it (first out: the cause of the safe state comes first)
THEN_FAULT = '; then '


def describe_faults(faults: int) -> str:
    """Names of the set driver fault bits, e.g. ``'watchdog|can'`` ('' when none)."""
    return '|'.join(name for bit, name in FAULT_NAMES.items() if faults & bit)


# ProsthesisState.device_fault_bits: the status frame's fault bits (docs/vsem_protocol.md); the
# protocol file may rename them (``device_fault_bits``), these are the defaults.
DEVICE_FAULT_COMMAND_COUNTER = 16   # a torque frame with a wrong rolling counter
DEVICE_FAULT_COMMAND_RANGE = 32     # a torque reference beyond the device's own limit
DEVICE_FAULT_BITS: tuple[tuple[int, str], ...] = (
    (1, 'overcurrent'), (2, 'overtemperature'), (4, 'encoder'), (8, 'loadcell'),
    (DEVICE_FAULT_COMMAND_COUNTER, 'command_counter'),
    (DEVICE_FAULT_COMMAND_RANGE, 'command_range'))
