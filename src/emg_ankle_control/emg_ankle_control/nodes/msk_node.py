"""``msk_node``: muscle activation + ankle angle -> ankle torque command (paper eqs. 3-12).

Subscribes ``/emg/activation`` and the ankle angle, evaluates the Hill-type muscle model of
``emg_ankle_control.model`` and publishes ``/ankle/torque_command`` (``AnkleTorque``, one per
activation packet, computed at the packet's last sample) and ``/msk/state`` (``MskState``; built
and published, after the command, only while it has a subscriber: it is volatile, so a message
nobody is matched to would reach nobody).

Angle source (parameter ``angle_source``):
- ``prosthesis`` (default, the closed loop): the encoder angle and velocity of
  ``/prosthesis/state``, the newest one received;
- ``intact``: ``/intact/joint_states`` (joint ``ankle``), the intact-side angle, for the open-loop
  seated task and for replaying a trial.

Angle pairing (parameter ``angle_sync``): ``latest`` uses the newest angle received; ``stamp``
pairs every EMG sample with the newest angle stamped at or before it, waiting until the angle
stream has reached the sample's time (replay of a recorded trial reproduces ``predict`` exactly,
with ``velocity_cutoff`` 0).

The velocity that enters the model is low-passed at ``velocity_cutoff`` (``VelocityLowPass``,
on the angle samples' stamps), and the commands and ``/msk/state`` carry the filtered velocity.

A stale angle (older than ``max_angle_age`` s, or no angle yet) means no command is published,
so the driver's watchdog takes the device to its safe state. Runtime parameter changes are
validated by the model's schema; refused changes leave the running model untouched.
"""
from __future__ import annotations

import collections
import dataclasses
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState

from emg_ankle_control.model import msk as model_msk
from emg_ankle_control.nodes.common import (Health, ModelParameterGuard, declare_model_parameters,
                                            declare_node_parameters, refuse_unknown_overrides)
from emg_ankle_control.codec import ActivationPacketError, activation_arrays, sample_time_ns
from emg_ankle_control.names import (MSK_NODE, PARAMETER_MAX_ANGLE_AGE, PARAMETER_TORQUE_SCALE,
                                     PARAMETER_VELOCITY_CUTOFF, TOPIC_ACTIVATION,
                                     TOPIC_MSK_STATE)
from emg_ankle_msgs.msg import AnkleTorque, MskState, MuscleActivation, MuscleState, ProsthesisState
from vsem_driver.ros.interface import (STREAM_QOS, TOPIC_INTACT_JOINT_STATES,
                                       TOPIC_PROSTHESIS_STATE, TOPIC_TORQUE_COMMAND, ankle_sample)
from vsem_driver.ros.command_auth import CommandKeyError, load_key, sign_command
from vsem_driver.ros.stamps import ns_to_stamp, stamp_to_ns
from vsem_driver.ros.node_parameters import dataclass_table, range_refusal
from vsem_driver.ros.parameter_fields import bounded, setting
from vsem_driver.ros.runtime import LogThrottle, NodeConfigurationError, run_node

ANGLE_SOURCES = ('prosthesis', 'intact')
ANGLE_SYNCS = ('latest', 'stamp')


@dataclasses.dataclass(frozen=True)
class MskNodeSettings:
    """The node's own parameters (the model's: ``model.parameters.SCHEMA``)."""

    angle_source: str = setting('prosthesis', f'where the ankle angle comes from, one of '
                                              f'{", ".join(ANGLE_SOURCES)}; read at start-up')
    angle_sync: str = setting('latest', f'how EMG samples meet angles, one of '
                                        f'{", ".join(ANGLE_SYNCS)} (stamp: replay as predict)')
    max_angle_age: float = bounded(0.05, 's', 0.0, 1.0, 'an older ankle angle (or none yet) '
                                   'means no torque command, s', low_inclusive=False)
    velocity_cutoff: float = bounded(1.0, 'Hz', 0.0, model_msk.MAX_VELOCITY_CUTOFF,
                                     'first-order low-pass of the ankle velocity the model sees '
                                     '(0: unfiltered); the muscles\' damping is not renderable '
                                     'through the loop at higher frequencies, '
                                     'docs/closed_loop.md; read at start-up')
    torque_scale: float = bounded(1.0, '', 0.0, 1.0, "gain on the model's torque before it is "
                                  'commanded (1: the model as fitted; the open-loop seated task '
                                  'uses less, docs/closed_loop.md); run-time settable')
    command_key_file: str = setting('', 'the key shared with vsem_driver_node, mode 0600: '
                                        'commands are signed (HMAC-SHA256 in header.frame_id, '
                                        "docs/security.md); '' = unsigned; read at start-up")


PARAMETERS = dataclass_table(MskNodeSettings)
ANGLE_BUFFER = 4096  # angle samples kept for stamp pairing (4 s at 1 kHz)
STAMP_TOLERANCE = 1000  # ns: an angle stamped within 1 us of an EMG sample belongs to it
MUSCLE_STATE_FIELDS = tuple(MuscleState.get_fields_and_field_types())


class MskNode(Node):
    def __init__(self):
        super().__init__(MSK_NODE)
        self.settings = declare_node_parameters(self, PARAMETERS)
        refuse_unknown_overrides(self, PARAMETERS)
        reason = self._check_node_parameters_values(self.settings)
        if reason:
            raise NodeConfigurationError(reason)
        try:
            self._command_key = (load_key(self.settings['command_key_file'])
                                 if self.settings['command_key_file'] else None)
        except CommandKeyError as error:
            raise NodeConfigurationError(str(error)) from None
        self.guard = ModelParameterGuard(self, declare_model_parameters(self), self._rebuild,
                                         self._check_node_parameters)
        self.model = model_msk.MuscleModel(self.guard.params)
        self.health = Health(self, MSK_NODE)
        self._stale_log = LogThrottle()
        self._velocity_filter = model_msk.VelocityLowPass(self.settings[PARAMETER_VELOCITY_CUTOFF])
        # (stamp ns, angle rad, velocity rad/s, monotonic receipt time s)
        self._angles: collections.deque = collections.deque(maxlen=ANGLE_BUFFER)
        self._pending: collections.deque = collections.deque()
        qos = STREAM_QOS.profile()
        self.torque_publisher = self.create_publisher(AnkleTorque, TOPIC_TORQUE_COMMAND, qos)
        self.state_publisher = self.create_publisher(MskState, TOPIC_MSK_STATE, qos)
        self.create_subscription(MuscleActivation, TOPIC_ACTIVATION, self.on_activation, qos)
        if self.settings['angle_source'] == 'prosthesis':
            self.create_subscription(ProsthesisState, TOPIC_PROSTHESIS_STATE,
                                     self.on_prosthesis_state, qos)
        else:
            self.create_subscription(JointState, TOPIC_INTACT_JOINT_STATES, self.on_joint_state,
                                     qos)

    # -- parameters ------------------------------------------------------------------------
    @staticmethod
    def _check_node_parameters_values(values: dict) -> str:
        if values.get('angle_source', 'prosthesis') not in ANGLE_SOURCES:
            return f'angle_source = {values["angle_source"]!r} is not allowed: use one of {ANGLE_SOURCES}'
        if values.get('angle_sync', 'latest') not in ANGLE_SYNCS:
            return f'angle_sync = {values["angle_sync"]!r} is not allowed: use one of {ANGLE_SYNCS}'
        return range_refusal(PARAMETERS, values)

    def _check_node_parameters(self, changes) -> str:
        values = {c.name: c.value for c in changes}
        if 'angle_source' in values:
            return 'angle_source cannot change at run time: restart the node'
        for name in ('command_key_file', PARAMETER_VELOCITY_CUTOFF):
            if name in values:
                return f'{name} cannot change at run time: restart the node'
        reason = self._check_node_parameters_values(values)
        if not reason:
            self.settings.update({k: v for k, v in values.items() if k in PARAMETERS})
        return reason

    def _rebuild(self, params) -> None:
        self.model = model_msk.MuscleModel(params)

    # -- angle input -----------------------------------------------------------------------
    def on_prosthesis_state(self, msg: ProsthesisState) -> None:
        self._add_angle(stamp_to_ns(msg.header.stamp), msg.ankle_angle, msg.ankle_velocity)

    def on_joint_state(self, msg: JointState) -> None:
        ankle = ankle_sample(msg)
        if ankle is None:
            self.health.count('joint_states_without_ankle')
            return
        self._add_angle(stamp_to_ns(msg.header.stamp), ankle.angle, ankle.velocity)

    def _add_angle(self, stamp: int, angle: float, velocity: float) -> None:
        if not (np.isfinite(angle) and np.isfinite(velocity)):
            self.health.count('nonfinite_angles_dropped')
            return
        velocity = float(self._velocity_filter.process(stamp * 1e-9, velocity)[0])
        self._angles.append((stamp, angle, velocity, time.monotonic()))
        if self.settings['angle_sync'] == 'stamp':
            self._process_pending()

    # -- activation -> torque --------------------------------------------------------------
    def on_activation(self, msg: MuscleActivation) -> None:
        if self.settings['angle_sync'] == 'stamp':
            self._pending.append((msg, time.monotonic()))
            self._process_pending()
            return
        angle_age = time.monotonic() - self._angles[-1][3] if self._angles else math.inf
        if angle_age > self.settings[PARAMETER_MAX_ANGLE_AGE]:
            age = (f'the newest is {1e3 * angle_age:.0f} ms old' if self._angles
                   else 'none received yet')
            self._stale('no fresh ankle angle: no torque command', age)
            return
        _, angle, velocity, _ = self._angles[-1]
        self._publish(msg, angle, velocity)

    def _process_pending(self) -> None:
        """Stamp pairing: compute every activation packet whose angle has arrived."""
        while self._pending:
            msg, received = self._pending[0]
            last_sample = _last_sample_time(msg)
            if self._angles and self._angles[-1][0] >= last_sample - STAMP_TOLERANCE:
                self._pending.popleft()
                angle, velocity = self._angle_at(last_sample + STAMP_TOLERANCE)
                if angle is None:
                    self._stale('no ankle angle at or before the EMG sample time')
                    continue
                self._publish(msg, angle, velocity)
            elif time.monotonic() - received > self.settings[PARAMETER_MAX_ANGLE_AGE]:
                self._pending.popleft()
                self._stale('ankle angle late by more than max_angle_age: no torque command')
            else:
                return

    def _angle_at(self, stamp: int):
        for sample_stamp, angle, velocity, _ in reversed(self._angles):
            if sample_stamp <= stamp:
                return angle, velocity
        return None, None

    def _stale(self, text: str, detail: str = '') -> None:
        """A command withheld for its angle: counted, in the status, and logged (at most once a
        second, with ``detail``): the driver's watchdog stops the device if it lasts."""
        self.health.count('commands_withheld_stale_angle')
        self.health.set(DiagnosticStatus.WARN, text)
        if self._stale_log.due():
            self.get_logger().warning(f'{text} ({detail})' if detail else text)

    def _publish(self, msg: MuscleActivation, angle: float, velocity: float) -> None:
        try:
            activation = activation_arrays(msg)[2]
        except ActivationPacketError:
            self.health.count('malformed_activation')
            return
        sample = self.model.evaluate(activation[0, -1], activation[1, -1], angle, velocity)
        torque = float(sample.torque) * self.settings[PARAMETER_TORQUE_SCALE]
        if not np.isfinite(torque):
            self.health.count('nonfinite_torque_withheld')
            self.health.set(DiagnosticStatus.ERROR, 'model torque is not finite: withheld')
            return
        stamp_ns = _last_sample_time(msg)
        stamp = ns_to_stamp(stamp_ns)
        command = AnkleTorque(sequence=msg.sequence, torque=torque,
                              dorsiflexor_torque=float(sample.dorsiflexor_torque),
                              plantarflexor_torque=float(sample.plantarflexor_torque),
                              ankle_angle=float(angle), ankle_velocity=float(velocity))
        command.header.stamp = stamp
        command.header.frame_id = (msg.header.frame_id if self._command_key is None else
                                   sign_command(self._command_key, msg.sequence, stamp_ns, torque))
        self.torque_publisher.publish(command)
        if self.state_publisher.get_subscription_count():
            state = MskState(sequence=msg.sequence, ankle_angle=float(angle),
                             ankle_velocity=float(velocity))
            state.header = command.header
            state.dorsiflexor = _muscle_state(sample.dorsiflexor)
            state.plantarflexor = _muscle_state(sample.plantarflexor)
            self.state_publisher.publish(state)
        self.health.count('commands')
        if self.health.level != DiagnosticStatus.OK:
            self.health.set(DiagnosticStatus.OK, 'ok')


def _last_sample_time(msg: MuscleActivation) -> int:
    """Acquisition time (ns) of the last EMG sample of an activation packet."""
    return sample_time_ns(msg, msg.samples_per_channel - 1)


def _muscle_state(values) -> MuscleState:
    return MuscleState(**{name: float(getattr(values, name)) for name in MUSCLE_STATE_FIELDS})


def main(args=None) -> int:
    return run_node(MskNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
