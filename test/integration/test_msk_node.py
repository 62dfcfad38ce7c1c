"""``msk_node`` as a real process: the ankle velocity its model sees (``velocity_cutoff``).

The test process publishes ``/prosthesis/state`` at 500 Hz with a step of the velocity and one
``/emg/activation`` packet every fifth state frame, and checks every ``/ankle/torque_command``
against the model library run on the same inputs (``VelocityLowPass``, ``MuscleModel``).
"""
from __future__ import annotations

import numpy as np
from std_msgs.msg import Header

from emg_ankle_control.model import msk, parameters
from emg_ankle_msgs.msg import AnkleTorque, MuscleActivation, ProsthesisState
from rosgraph import CONFIG, PROBE_QOS
from vsem_driver.ros.interface import STREAM_QOS
from vsem_driver.ros.stamps import ns_to_stamp

PARAMS = CONFIG / 'msk_params.yaml'
CUTOFF = 2.0           # Hz
STATE_PERIOD_NS = 2_000_000
FRAMES_PER_PACKET = 5  # one activation packet per 10 ms
PACKETS = 60
STEP_AT = 20           # the velocity steps from 0 to VELOCITY at this packet
VELOCITY = 1.0         # rad/s
ANGLE = -0.1           # rad
ACTIVATION = (0.1, 0.4)  # dorsiflexor, plantarflexor


def _packet(sequence: int, stamp_ns: int) -> MuscleActivation:
    one = {f'{series}_{muscle}': [value]
           for series in ('envelope', 'neural', 'activation')
           for muscle, value in zip(('dorsiflexor', 'plantarflexor'), ACTIVATION)}
    return MuscleActivation(header=Header(stamp=ns_to_stamp(stamp_ns)), sequence=sequence,
                            sample_rate=100.0, samples_per_channel=1, **one)


def test_the_model_sees_the_velocity_low_passed_at_velocity_cutoff(ros_graph):
    ros_graph.start('emg_ankle_control', 'msk_node', '--ros-args', '--params-file', str(PARAMS),
                    '-p', 'angle_sync:=stamp', '-p', 'max_angle_age:=1.0',
                    '-p', f'velocity_cutoff:={CUTOFF}')
    probe = ros_graph.node()
    states = probe.create_publisher(ProsthesisState, '/prosthesis/state', STREAM_QOS.profile())
    activations = probe.create_publisher(MuscleActivation, '/emg/activation',
                                         STREAM_QOS.profile())
    commands: list[AnkleTorque] = []
    recorder = probe.create_subscription(AnkleTorque, '/ankle/torque_command', commands.append,
                                         PROBE_QOS)
    assert ros_graph.spin_until(lambda: states.get_subscription_count() >= 1
                                and activations.get_subscription_count() >= 1
                                and recorder.get_publisher_count() >= 1, timeout=30.0,
                                check=('msk_node',)), \
        f'msk_node did not connect:\n{ros_graph.log("msk_node")[-2000:]}'
    ros_graph.spin_for(0.5)  # the node's side of the discovery may lag ours

    start = probe.get_clock().now().nanoseconds
    times, velocities = [], []
    for packet in range(PACKETS):
        for frame in range(FRAMES_PER_PACKET):
            stamp = start + (packet * FRAMES_PER_PACKET + frame) * STATE_PERIOD_NS
            velocity = VELOCITY if packet >= STEP_AT else 0.0
            states.publish(ProsthesisState(header=Header(stamp=ns_to_stamp(stamp)),
                                           ankle_angle=ANGLE, ankle_velocity=velocity))
            times.append(stamp * 1e-9)
            velocities.append(velocity)
        activations.publish(_packet(packet, stamp))   # paired with the packet's last frame
    assert ros_graph.spin_until(lambda: len(commands) >= PACKETS, timeout=20.0,
                                check=('msk_node',)), \
        f'{len(commands)} of {PACKETS} commands:\n{ros_graph.log("msk_node")[-2000:]}'

    filtered = msk.VelocityLowPass(CUTOFF).process(times, velocities)[FRAMES_PER_PACKET - 1::
                                                                       FRAMES_PER_PACKET]
    expected = msk.MuscleModel(parameters.load_yaml(PARAMS)).evaluate(
        *ACTIVATION, ANGLE, filtered).torque
    assert [c.sequence for c in commands] == list(range(PACKETS))
    np.testing.assert_allclose([c.ankle_velocity for c in commands], filtered, rtol=0, atol=1e-12)
    np.testing.assert_allclose([c.torque for c in commands], expected, rtol=0, atol=1e-9)
    # the step comes through low-passed: 0.11 s after it, 1 - exp(-2 pi 2 Hz 0.11 s) = 0.75
    assert 0.5 < filtered[STEP_AT + 10] / VELOCITY < 0.9
    assert np.ptp(expected) > 1.0, 'the velocity must move the torque'
