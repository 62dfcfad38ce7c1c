"""The names of the controller's side of the graph, one home each: its nodes, topics, services,
run-time parameters and EMG channels, and the message type and QoS of every topic of the graph.

The device side's names (the driver's and the simulator's nodes, the torque command, the
prosthesis state, the joint states, ``/diagnostics``, the QoS of a stream) are the driver's
interface, :mod:`vsem_driver.ros.interface`: import them from there, never through this module
(test/test_layering.py checks). The conversions between the messages and arrays are
:mod:`emg_ankle_control.codec`.

ROS-free: plain values; rclpy is imported only inside :func:`monitor_qos_profile`.
docs/architecture.md lists what each topic carries.
"""
from __future__ import annotations

from vsem_driver.ros.interface import (
    CONTROLLER_NODE, DRIVER_NODE, EVENT_QOS, STREAM_QOS, StreamQos, TOPIC_DIAGNOSTICS,
    TOPIC_INTACT_JOINT_STATES, TOPIC_PROSTHESIS_JOINT_STATES, TOPIC_PROSTHESIS_STATE,
    TOPIC_TORQUE_COMMAND)

TOPIC_RAW_EMG = '/emg/raw'
TOPIC_ACTIVATION = '/emg/activation'
TOPIC_MSK_STATE = '/msk/state'
TOPIC_INTACT_GRF = '/intact/grf'
EMG_ACQUISITION_NODE = 'emg_acquisition_node'
ACTIVATION_NODE = 'activation_node'
# the driver's controller node: the one node it allows to command torque by default
MSK_NODE = CONTROLLER_NODE
#: The control nodes of the graph, in the order of the data path.
GRAPH_NODES = (EMG_ACQUISITION_NODE, ACTIVATION_NODE, MSK_NODE, DRIVER_NODE)
# the recorder (``bag_record``): the console shows whether it is on the graph
BAG_RECORD_NODE = 'bag_record'
# private name of the activation node (``~/``: under the node's name)
SERVICE_CALIBRATE_MVC = '~/calibrate_mvc'
# private name of the EMG acquisition node: EMG faults to inject (std_msgs/String; tests only)
TOPIC_INJECT_EMG_FAULT = '~/inject_fault'
# run-time parameters of the MSK node (the console sets them)
PARAMETER_TORQUE_SCALE = 'torque_scale'
PARAMETER_MAX_ANGLE_AGE = 'max_angle_age'
# start-up parameter of the MSK node: the low-pass of the velocity its model sees (Hz)
PARAMETER_VELOCITY_CUTOFF = 'velocity_cutoff'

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
#: The QoS of every topic of :data:`TOPIC_TYPES`: the streams keep-last 1000, the status events
#: the ROS default depth (:mod:`vsem_driver.ros.interface`).
TOPIC_QOS: dict[str, StreamQos] = {
    topic: EVENT_QOS if topic == TOPIC_DIAGNOSTICS else STREAM_QOS for topic in TOPIC_TYPES}


def monitor_qos_profile():
    """The rclpy ``QoSProfile`` of a monitor's subscription (the operator console): best
    effort, keep-last 50, so a slow or stopped monitor never holds back a publisher of the loop
    (rclpy is imported here, not by the module)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT,
                      history=HistoryPolicy.KEEP_LAST)
