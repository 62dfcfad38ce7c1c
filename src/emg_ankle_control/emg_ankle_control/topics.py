"""Names of the graph's topics, EMG channels and joint, one place for nodes, bags and tools.

ROS-free (plain strings), so the offline tools import it without rclpy. docs/architecture.md
lists what each topic carries.
"""
TOPIC_RAW_EMG = '/emg/raw'
TOPIC_ACTIVATION = '/emg/activation'
TOPIC_TORQUE_COMMAND = '/ankle/torque_command'
TOPIC_MSK_STATE = '/msk/state'
TOPIC_PROSTHESIS_STATE = '/prosthesis/state'
TOPIC_PROSTHESIS_JOINT_STATES = '/prosthesis/joint_states'
TOPIC_INTACT_JOINT_STATES = '/intact/joint_states'
TOPIC_INTACT_GRF = '/intact/grf'
TOPIC_DIAGNOSTICS = '/diagnostics'

DORSIFLEXOR_CHANNEL = 'tibialis_anterior'
PLANTARFLEXOR_CHANNEL = 'gastrocnemius_medialis'
ANKLE_JOINT = 'ankle'
