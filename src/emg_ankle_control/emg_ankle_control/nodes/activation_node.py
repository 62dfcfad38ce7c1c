"""``activation_node``: raw EMG (or envelopes) -> muscle activation of the two virtual muscles.

Subscribes ``/emg/raw`` (``EmgSamples``), runs the EMG processing of paper II.B (high-pass,
rectification, moving average, MVC normalisation) and the activation dynamics of eqs. 1-2 from
``emg_ankle_control.model``, and publishes ``/emg/activation`` (``MuscleActivation``), one
message per EMG packet.

Packets with NaN / inf samples are dropped (never propagated) and counted; a jump of the
sequence counter is counted as lost packets, an older sequence number (reordered packet) is
dropped; a packet stamp more than ``clock_jump_tolerance`` away from where the previous packet
says it should be is counted as a clock jump. Raw EMG is watched for an electrode off (flat
line), saturation and mains interference (``emg_ankle_control.model.emg_quality``,
``quality.*`` parameters). All of it shows on ``/diagnostics``, naming the channel.

Service ``~/calibrate_mvc`` (``CalibrateMvc``): collects the raw EMG for the given time while the
user flexes each muscle maximally three times, takes per channel the mean of the three highest
clear envelope peaks, refuses a result with fewer than three clear peaks, applies the values and
optionally writes them back into the parameter YAML (``parameter_file``); ``measure_only`` returns
them without applying or writing them. While it collects, no activation is
published, so the MSK node sends no torque and the driver's watchdog holds the device in its safe
state: a maximal contraction must not drive the prosthesis.
"""
from __future__ import annotations

import dataclasses
import datetime
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from emg_ankle_control.model.emg_quality import (QUALITY_TEXT, EmgQualityMonitor, QualityError,
                                                 QualitySettings)
from emg_ankle_control.model import activation as model_activation
from emg_ankle_control.model import emg as model_emg
from emg_ankle_control.model import parameters as model_parameters
from emg_ankle_control.nodes.common import (Health, ModelParameterGuard, declare_model_parameters,
                                            declare_node_parameters, refuse_unknown_overrides)
from emg_ankle_control.codec import (EmgPacketError, MissingChannelError, activation_message,
                                     channel_rows, emg_samples, packet_duration_ns, quality_message)
from emg_ankle_control.names import (ACTIVATION_NODE, DORSIFLEXOR_CHANNEL, PLANTARFLEXOR_CHANNEL,
                                     SERVICE_CALIBRATE_MVC, TOPIC_ACTIVATION, TOPIC_RAW_EMG)
from emg_ankle_msgs.msg import EmgSamples, MuscleActivation
from emg_ankle_msgs.srv import CalibrateMvc
from vsem_driver.ros.interface import STREAM_QOS
from vsem_driver.ros.stamps import stamp_to_ns
from vsem_driver.ros.node_parameters import dataclass_table, range_refusal
from vsem_driver.ros.parameter_fields import bounded, setting
from vsem_driver.ros.runtime import NodeConfigurationError, run_node

INPUT_MODES = ('auto', 'raw', 'envelope')


@dataclasses.dataclass(frozen=True)
class ActivationNodeSettings:
    """The node's own parameters but ``quality.*`` (the model's: ``model.parameters.SCHEMA``)."""

    dorsiflexor_channel: str = setting(DORSIFLEXOR_CHANNEL, 'the EMG channel of the tibialis '
                                                            'anterior in /emg/raw')
    plantarflexor_channel: str = setting(PLANTARFLEXOR_CHANNEL, 'the EMG channel of the medial '
                                                                'gastrocnemius in /emg/raw')
    input: str = setting('auto', f'one of {", ".join(INPUT_MODES)}; auto: follow each '
                                 "packet's is_envelope flag; raw / envelope: refuse the other kind")
    parameter_file: str = setting('', 'the parameter YAML that calibrate_mvc writes back to '
                                      "('' = writing is refused)")
    clock_jump_tolerance: float = bounded(0.25, 's', 0.001, 10.0, 'a packet stamp further than '
                                          'this from the one the previous packet implies is a '
                                          'clock jump, s; read at start-up')


PARAMETERS = {
    **dataclass_table(ActivationNodeSettings),
    **{f'quality.{item.name}': (item.default, 'threshold of the EMG quality watch '
                                              '(model.emg_quality.QualitySettings); read at '
                                              'start-up', None)
       for item in dataclasses.fields(QualitySettings)},
}
MAX_CALIBRATION_S = 120.0


class ActivationNode(Node):
    def __init__(self):
        super().__init__(ACTIVATION_NODE)
        self.settings = declare_node_parameters(self, PARAMETERS)
        refuse_unknown_overrides(self, PARAMETERS)
        if self.settings['input'] not in INPUT_MODES:
            raise NodeConfigurationError(
                f'input = {self.settings["input"]!r} is not allowed: use one of {INPUT_MODES}')
        reason = range_refusal(PARAMETERS, self.settings)
        if reason:
            raise NodeConfigurationError(reason)
        try:
            self.quality_settings = QualitySettings(**{
                name.split('.', 1)[1]: value for name, value in self.settings.items()
                if name.startswith('quality.')})
        except QualityError as error:
            raise NodeConfigurationError(str(error)) from None
        self._quality_flags: set[tuple[str, str]] = set()
        self._next_stamp = None  # ns, where the next packet should start
        self.guard = ModelParameterGuard(self, declare_model_parameters(self), self._rebuild,
                                         self._check_node_parameters)
        self.health = Health(self, ACTIVATION_NODE)
        self._sample_rate = None
        self._last_sequence = None
        self._resume_after = -math.inf  # ns: drop packets acquired before this time (calibration)
        self.publisher = self.create_publisher(MuscleActivation, TOPIC_ACTIVATION,
                                               STREAM_QOS.profile())
        self.create_subscription(EmgSamples, TOPIC_RAW_EMG, self.on_emg, STREAM_QOS.profile())
        self.create_service(CalibrateMvc, SERVICE_CALIBRATE_MVC, self.on_calibrate)

    # -- parameters ------------------------------------------------------------------------
    def _check_node_parameters(self, changes) -> str:
        for change in changes:
            if change.name == 'input' and change.value not in INPUT_MODES:
                return f'input = {change.value!r} is not allowed: use one of {INPUT_MODES}'
            if change.name.startswith('quality.') or change.name == 'clock_jump_tolerance':
                return f'{change.name} is read at start-up: restart the node to change it'
        return ''

    def _rebuild(self, params: model_parameters.MskParameters) -> None:
        """New parameters: restart the filters at the next packet (their state is per rate)."""
        del params
        self._sample_rate = None

    def _ensure_filters(self, sample_rate: float) -> None:
        if sample_rate != self._sample_rate:
            params = self.guard.params
            self.emg_processor = model_emg.EmgProcessor(params, sample_rate)
            self.activation_dynamics = model_activation.ActivationDynamics(params, sample_rate)
            try:
                self.quality = EmgQualityMonitor(self.quality_settings, sample_rate)
            except QualityError as error:
                self.quality = None
                self.health.set(DiagnosticStatus.WARN, f'EMG quality not watched: {error}')
            self._sample_rate = sample_rate

    # -- the stream ------------------------------------------------------------------------
    def _channels(self, msg: EmgSamples) -> np.ndarray | None:
        """The (2, n) block of the dorsiflexor and plantarflexor channels, or None if absent."""
        try:
            samples = emg_samples(msg)
        except EmgPacketError:
            self.health.count('malformed_packets')
            return None
        try:
            rows = channel_rows(msg.channel_names, (self.settings['dorsiflexor_channel'],
                                                    self.settings['plantarflexor_channel']))
        except MissingChannelError:
            self.health.count('missing_channel_packets')
            self.health.set(DiagnosticStatus.ERROR,
                            f'EMG packet has channels {list(msg.channel_names)}, needs '
                            f'{self.settings["dorsiflexor_channel"]} and '
                            f'{self.settings["plantarflexor_channel"]}')
            return None
        return samples[rows]

    def on_emg(self, msg: EmgSamples) -> None:
        if stamp_to_ns(msg.header.stamp) < self._resume_after:
            return
        if self._last_sequence is not None:
            if msg.sequence <= self._last_sequence:
                self.health.count('reordered_packets_dropped')
                return
            if msg.sequence > self._last_sequence + 1:
                self.health.count('lost_packets', msg.sequence - self._last_sequence - 1)
                self.health.set(DiagnosticStatus.WARN, 'EMG packets lost (sequence gap)')
        self._last_sequence = msg.sequence
        self._check_clock(msg)
        block = self._channels(msg)
        if block is None:
            return
        if not np.all(np.isfinite(block)):
            self.health.count('nonfinite_packets_dropped')
            self.health.set(DiagnosticStatus.WARN, 'EMG packet with NaN/inf samples dropped')
            return
        mode = self.settings['input']
        if mode != 'auto' and msg.is_envelope != (mode == 'envelope'):
            self.health.count('wrong_kind_packets_dropped')
            self.health.set(DiagnosticStatus.ERROR,
                            f'input = {mode} but the packet has is_envelope = {msg.is_envelope}')
            return
        if not msg.sample_rate > 0:
            self.health.count('malformed_packets')
            return
        self._ensure_filters(msg.sample_rate)
        envelope = block if msg.is_envelope else self.emg_processor.process(block)
        neural, activation = self.activation_dynamics.process(envelope)
        self.publisher.publish(activation_message(MuscleActivation, msg.header, msg.sequence,
                                                  msg.sample_rate, envelope, neural, activation))
        self.health.count('packets')
        # the quality watch only reports (on /diagnostics): it runs after the publish, off the
        # path of the torque command (about 140 us per 10-sample packet)
        if not msg.is_envelope and self.quality is not None:
            self._report_quality(self.quality.process(block))

    def _check_clock(self, msg: EmgSamples) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        if (self._next_stamp is not None and abs(stamp - self._next_stamp)
                > self.settings['clock_jump_tolerance'] * 1e9):
            self.health.count('clock_jumps')
            self.health.set(DiagnosticStatus.WARN,
                            f'clock jump: EMG stamps jumped by '
                            f'{(stamp - self._next_stamp) * 1e-9:+.3f} s')
        if msg.sample_rate > 0:
            self._next_stamp = stamp + packet_duration_ns(msg)

    def _report_quality(self, flags: dict[str, np.ndarray]) -> None:
        channels = (self.settings['dorsiflexor_channel'], self.settings['plantarflexor_channel'])
        now = {(kind, channel) for kind, values in flags.items()
               for channel, flagged in zip(channels, values) if flagged}
        for kind, channel in now - self._quality_flags:
            self.health.count(f'{kind}_events_{channel}')
        if now != self._quality_flags:
            self._quality_flags = now
            if now:
                self.health.set(DiagnosticStatus.WARN, quality_message(
                    (QUALITY_TEXT[kind], channel) for kind, channel in now))
            else:
                self.health.set(DiagnosticStatus.OK, 'EMG quality ok')

    # -- MVC calibration -------------------------------------------------------------------
    def _collect_raw(self, duration: float) -> tuple[np.ndarray, float]:
        """Take every raw EMG packet for ``duration`` s from a subscription of its own.

        The executor is single-threaded and a service callback cannot be deferred, so the
        collection waits on its own wait set (as ``rclpy.wait_for_message`` does).
        """
        subscription = self.create_subscription(EmgSamples, TOPIC_RAW_EMG, lambda _: None,
                                                STREAM_QOS.profile())
        blocks, sample_rate = [], None
        wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.context.handle)
        deadline = time.monotonic() + duration
        try:
            while time.monotonic() < deadline and self.context.ok():
                wait_set.clear_entities()
                wait_set.add_subscription(subscription.handle)
                wait_set.wait(int(0.05 * 1e9))
                while True:
                    taken = subscription.handle.take_message(EmgSamples, False)
                    if taken is None:
                        break
                    msg = taken[0]
                    block = self._channels(msg)
                    if block is None or msg.is_envelope or not np.all(np.isfinite(block)):
                        continue
                    sample_rate = msg.sample_rate
                    blocks.append(block)
        finally:
            self.destroy_subscription(subscription)
        if not blocks:
            return np.empty((2, 0)), 0.0
        return np.concatenate(blocks, axis=1), sample_rate

    def on_calibrate(self, request: CalibrateMvc.Request, response: CalibrateMvc.Response):
        if not 0 < request.duration <= MAX_CALIBRATION_S:
            response.success = False
            response.message = (f'duration = {request.duration} s is outside (0, '
                                f'{MAX_CALIBRATION_S}] s')
            return response
        if request.measure_only and request.write_yaml:
            response.success = False
            response.message = ('write_yaml = true with measure_only = true: values that are '
                                'not applied are not written')
            return response
        self.health.set(DiagnosticStatus.WARN, 'MVC calibration running: no activation output')
        raw, sample_rate = self._collect_raw(request.duration)
        self._resume_after = self.get_clock().now().nanoseconds
        self._sample_rate = None  # restart the filters on the live stream
        self._last_sequence = None
        if raw.shape[1] == 0:
            response.success = False
            response.message = f'no raw EMG on {TOPIC_RAW_EMG} during {request.duration} s'
            self.health.set(DiagnosticStatus.ERROR, response.message)
            return response
        try:
            mvc = model_emg.mvc_from_recording(self.guard.params, sample_rate, raw)
        except ValueError as error:
            response.success = False
            response.message = str(error)
            self.health.set(DiagnosticStatus.ERROR, f'MVC calibration refused: {error}')
            return response
        response.mvc_dorsiflexor, response.mvc_plantarflexor = float(mvc[0]), float(mvc[1])
        found = (f'MVC tibialis anterior {response.mvc_dorsiflexor:.6g} V, '
                 f'gastrocnemius {response.mvc_plantarflexor:.6g} V '
                 f'from {raw.shape[1] / sample_rate:.1f} s')
        if request.measure_only:
            response.success = True
            response.message = f'{found}; not applied (measure_only)'
            self.health.set(DiagnosticStatus.OK, response.message)
            return response
        from rclpy.parameter import Parameter
        measured = (f'{self.get_name()} calibrate_mvc, {raw.shape[1] / sample_rate:.1f} s on '
                    f'{datetime.date.today().isoformat()}')
        result = self.set_parameters([Parameter(name, value=value) for name, value in zip(
            (*model_parameters.MVC_PARAMETERS, model_parameters.MVC_SOURCE_PARAMETER),
            (response.mvc_dorsiflexor, response.mvc_plantarflexor, measured))])
        if not all(r.successful for r in result):
            response.success = False
            response.message = '; '.join(r.reason for r in result if not r.successful)
            return response
        response.success = True
        response.message = found
        if request.write_yaml:
            path = self.settings['parameter_file']
            if not path:
                response.success = False
                response.message += '; not written: parameter_file is not set'
                return response
            model_parameters.write_yaml(self.guard.params, path,
                                        header_comment='MVC values written by calibrate_mvc')
            response.message += f'; written to {path}'
        self.health.set(DiagnosticStatus.OK, response.message)
        return response


def main(args=None) -> int:
    return run_node(ActivationNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
