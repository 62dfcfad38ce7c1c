"""``emg_acquisition_node``: publishes the tibialis anterior and gastrocnemius EMG on ``/emg/raw``.

Packets of ``samples_per_packet`` samples per channel (default 10, a packet every 10 ms at 1 kHz;
1 works too, at a CPU cost docs/benchmarks.md gives), stamped with the
acquisition time of their first sample and a sequence counter. Sources (parameter ``source``;
``emg_ankle_control.nodes.emg_sources``, one interface for all):

- ``synthetic``: the project's virtual subject (``emg_ankle_control.synthetic``), seeded, looped;
- ``file``: a recording (CSV / OpenSim ``.sto``/``.mot`` / C3D / a folder of them / bag) read
  as ``predict`` reads it, replayed in real time, or faster / slower with ``rate_factor``. The
  CLI's reading options are parameters: ``file_columns`` (``--columns``, lumped channels
  included), ``file_side`` (``--side``), ``file_emg`` (``--envelope`` / ``--raw-emg``) and
  ``file_emg_unit`` (``--emg-unit``). Files on several clocks play on the EMG time base. A
  recording of EMG alone (what an amplifier exports, no ankle angle) plays too: the angle then
  comes from the prosthesis, and nothing is published on ``/intact/joint_states`` (logged once).
  A mapping the files cannot satisfy is refused at start, naming the columns they have;
- ``lsl``: a Lab Streaming Layer inlet (Delsys, Noraxon, OpenBCI, ... stream over LSL), its TA
  and GAS channels by the labels in the stream's description (``lsl_channel_labels``) or, when
  none are given, by index (``lsl_channel_indices``).

For ``synthetic`` and ``file`` the source is the acquisition clock: sample k is stamped
``t0 + k / (sample_rate * rate_factor)`` and published when that time has come (late timer ticks
are caught up, nothing is skipped). These sources also publish the trial's intact-side ankle angle
and torque on ``/intact/joint_states`` (one message per packet, the packet's last sample, sent
right after the packet: the EMG, on the path of the torque command, goes first; the angle, one
hop from ``msk_node`` against the EMG's two, still arrives there first), so the open-loop task
and replay tests have their reference angle. The clock
starts at the first timer tick, or once ``/emg/raw`` has ``start_after_subscribers`` subscribers
and ``/intact/joint_states`` has ``start_after_intact_subscribers`` (a reference-angle consumer
such as ``msk_node`` with ``angle_source: intact`` would otherwise miss the first angles while its
discovery of this node is still under way).
``msg.sample_rate`` is always the recording's rate; with ``rate_factor`` != 1 the stamps follow
the wall clock.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, String

from emg_ankle_control.fault_injection import EmgFaultInjector, FaultCommandError, Packet
from emg_ankle_control.nodes.common import (Health, declare_model_parameters,
                                            declare_node_parameters, refuse_unknown_overrides)
from emg_ankle_control.nodes.emg_sources import ArraySource, EmgSource, IntactSample, LslSource
from emg_ankle_control.codec import emg_message
from emg_ankle_control.names import (DORSIFLEXOR_CHANNEL, EMG_ACQUISITION_NODE,
                                     PLANTARFLEXOR_CHANNEL, TOPIC_INJECT_EMG_FAULT, TOPIC_RAW_EMG)
from emg_ankle_msgs.msg import EmgSamples
from vsem_driver.ros.interface import (EVENT_QOS, STREAM_QOS, TOPIC_INTACT_JOINT_STATES,
                                       ankle_joint_state)
from vsem_driver.ros.stamps import ns_to_stamp
from vsem_driver.ros.node_parameters import dataclass_table, range_refusal
from vsem_driver.ros.parameter_fields import bounded, setting
from vsem_driver.ros.runtime import LogThrottle, NodeConfigurationError, run_node

SOURCES = ('synthetic', 'file', 'lsl')
MAX_SAMPLE_RATE = 4000.0


@dataclasses.dataclass(frozen=True)
class AcquisitionSettings:
    """The node's parameters (the model's, read for a file source: ``model.parameters.SCHEMA``)."""

    source: str = setting('synthetic', f'where the EMG comes from, one of {", ".join(SOURCES)}')
    channel_names: list = setting([DORSIFLEXOR_CHANNEL, PLANTARFLEXOR_CHANNEL],
                                  'the names of the 2 channels published (TA, GAS)')
    samples_per_packet: int = bounded(10, '', 1, 1000, 'samples per channel in each packet')
    loop: bool = setting(True, 'synthetic / file: play the trial again at its end')
    rate_factor: float = bounded(1.0, '', 0.01, 100.0, 'synthetic / file: replay speed (1: real '
                                 'time; the stamps then follow the wall clock)')
    publish_intact: bool = setting(True, "synthetic / file: publish the trial's intact-side "
                                         'ankle angle and torque on /intact/joint_states')
    start_after_subscribers: int = bounded(0, '', 0, 100, 'synthetic / file: start the clock '
                                           'only once /emg/raw has this many subscribers (0: at '
                                           'once)')
    start_after_intact_subscribers: int = bounded(0, '', 0, 100, '... and /intact/joint_states '
                                                  'this many (0: do not wait for it)')
    synthetic_task: str = setting('standing_on_toes', 'synthetic: the task of the virtual subject')
    synthetic_seed: int = setting(1, 'synthetic: the seed of the virtual subject')
    sample_rate: float = bounded(1000.0, 'Hz', 100.0, MAX_SAMPLE_RATE, 'synthetic only, Hz '
                                 "(file: the file's rate; lsl: the stream's)")
    file_path: str = setting('', 'file: the recording (a trial file or folder)')
    file_emg: str = setting('auto', "file: what the EMG columns hold: auto (the format's "
                                    'default: raw for CSV, envelopes for OpenSim, as recorded '
                                    'for bags), raw, envelope')
    file_columns: str = setting('', "file: the columns, in the syntax of the CLI's --columns "
                                    "('' = the default names): "
                                    'emg_ta=TA_r,emg_gas=mean(GL_r,Sol_r)')
    file_side: str = setting('r', 'file: r | l, the side of the default column names (--side)')
    file_emg_unit: str = setting('', "file: the raw EMG's unit where the file does not state it "
                                     "(--emg-unit): '' (V) | V | mV | uV")
    lsl_stream_name: str = setting('', 'lsl: the name of the stream')
    lsl_stream_type: str = setting('EMG', 'lsl: the type of the stream')
    # [] (a string array: nodes.common.declare_node_parameters)
    lsl_channel_labels: list = setting([], "lsl: the labels of the TA and GAS channels in the "
                                           "stream's description; []: take them by "
                                           'lsl_channel_indices')
    lsl_channel_indices: list = setting([0, 1], 'lsl: the TA and GAS channels of the stream')
    lsl_resolve_timeout: float = setting(10.0, 'lsl: how long to look for the stream, s')
    allow_fault_injection: bool = setting(False, 'tests only: accept EMG faults on '
                                                 '~/inject_fault (fault_injection)')


PARAMETERS = dataclass_table(AcquisitionSettings)
FILE_EMG = {'auto': None, 'raw': False, 'envelope': True}
SETTLE_NS = 500_000_000  # start_after_subscribers: wait 0.5 s more once they are there
# a tick later than this after the last sample of its first packet is logged (late_ticks)
LATE_PACKET_NS = 50_000_000


def _synthetic_source(settings: dict) -> ArraySource:
    from emg_ankle_control import synthetic
    trial = synthetic.generate_trial(settings['synthetic_task'], seed=settings['synthetic_seed'],
                                     sample_rate=settings['sample_rate'])
    return ArraySource(trial.emg, trial.sample_rate, False, trial.ankle_angle,
                       trial.ankle_torque, settings['loop'], settings['rate_factor'])


def _file_source(settings: dict, model_params) -> ArraySource:
    """The recording of ``file_path`` read as the CLI reads it (``trial_io.load_trial``; the
    model parameters envelope a lumped raw channel), EMG alone allowed."""
    from emg_ankle_control.recordings.trial_io import (EMG_FIELDS, SIDES, TO_VOLTS, TrialError,
                                                       load_trial, parse_columns)
    for name, allowed in (('file_emg', tuple(FILE_EMG)), ('file_side', SIDES),
                          ('file_emg_unit', ('', *TO_VOLTS))):
        if settings[name] not in allowed:
            raise NodeConfigurationError(
                f'{name} = {settings[name]!r} is not allowed: use one of {allowed}')
    if not settings['file_path']:
        raise NodeConfigurationError('source = file needs file_path (a trial file or folder)')
    try:
        columns = parse_columns(settings['file_columns'])
    except TrialError as error:
        raise NodeConfigurationError(f'file_columns = {settings["file_columns"]!r}: '
                                     f'{error}') from None
    try:
        trial = load_trial(settings['file_path'], envelope=FILE_EMG[settings['file_emg']],
                           columns=columns or None, side=settings['file_side'],
                           emg_unit=settings['file_emg_unit'] or None, params=model_params,
                           require=EMG_FIELDS)
    except (TrialError, OSError, ValueError) as error:
        raise NodeConfigurationError(f'file_path = {settings["file_path"]}: {error}') from None
    return ArraySource(trial.emg, trial.sample_rate,
                       trial.is_envelope, trial.ankle_angle, trial.ankle_torque,
                       settings['loop'], settings['rate_factor'])


class EmgAcquisitionNode(Node):
    def __init__(self):
        super().__init__(EMG_ACQUISITION_NODE)
        self.settings = s = declare_node_parameters(self, PARAMETERS)
        refuse_unknown_overrides(self, PARAMETERS)
        if s['source'] not in SOURCES:
            raise NodeConfigurationError(
                f'source = {s["source"]!r} is not allowed: use one of {SOURCES}')
        if len(s['channel_names']) != 2:
            raise NodeConfigurationError(
                f'channel_names = {s["channel_names"]} must name 2 channels (TA, GAS)')
        # the sample rate is the synthetic source's only (file, lsl: their own)
        reason = range_refusal(PARAMETERS, {name: value for name, value in s.items()
                                            if name != 'sample_rate' or s['source'] == 'synthetic'})
        if reason:
            raise NodeConfigurationError(reason)
        self.health = Health(self, EMG_ACQUISITION_NODE)
        self._late_log = LogThrottle()
        self.publisher = self.create_publisher(EmgSamples, TOPIC_RAW_EMG, STREAM_QOS.profile())
        self.intact_publisher = self.create_publisher(JointState, TOPIC_INTACT_JOINT_STATES,
                                                      STREAM_QOS.profile())
        self.sequence = 0
        self.injector = None
        if s['allow_fault_injection']:
            self.get_logger().warn(f'fault injection is allowed ({TOPIC_INJECT_EMG_FAULT}): '
                                   f'tests only')
            self.create_subscription(String, TOPIC_INJECT_EMG_FAULT, self.on_inject_fault,
                                     EVENT_QOS.profile())
        self.source: EmgSource
        if s['source'] == 'lsl':
            self.source = LslSource(s['lsl_stream_name'], s['lsl_stream_type'],
                                    s['lsl_channel_labels'], s['lsl_channel_indices'],
                                    s['lsl_resolve_timeout'])
        elif s['source'] == 'synthetic':
            self.source = _synthetic_source(s)
        else:
            self.source = _file_source(s, declare_model_parameters(self))
            if not self.source.has_intact:
                self.get_logger().info(
                    f'{s["file_path"]} holds EMG without an ankle angle: nothing is published '
                    f'on {TOPIC_INTACT_JOINT_STATES} (the angle comes from the prosthesis)')
        if s['source'] != 'lsl' and self.source.sample_rate > MAX_SAMPLE_RATE:
            raise NodeConfigurationError(
                f'the source\'s sample rate {self.source.sample_rate} Hz is above '
                f'{MAX_SAMPLE_RATE} Hz')
        self.timer = self.create_timer(self.source.poll_period(s['samples_per_packet']),
                                       self.on_tick)

    def on_tick(self) -> None:
        n = self.settings['samples_per_packet']
        now = self.get_clock().now().nanoseconds
        if not self.source.started:
            self._start_clock(n, now)
        for index, packet in enumerate(self.source.packets(n, now)):
            if index == 0 and packet.last_sample_stamp is not None:
                self._check_late(now - packet.last_sample_stamp)
            self._publish(packet.stamp, packet.block)
            if packet.intact is not None and self.settings['publish_intact']:
                self._publish_intact(packet.intact)
        if self.source.finished:
            samples = self.source.samples
            self.get_logger().info(f'end of the recording after {samples} samples')
            self.timer.cancel()
            self.health.set(self.health.level, 'end of the recording')

    def _check_late(self, late_ns: int) -> None:
        """The source's clock (synthetic, file) fell behind: its packets go out late, in a
        burst. Counted, and logged at most once a second."""
        if late_ns > LATE_PACKET_NS:
            self.health.count('late_ticks')
            if self._late_log.due():
                self.get_logger().warning(
                    f'packets published {late_ns / 1e6:.0f} ms after their last sample (this '
                    'process was not scheduled in time)')

    def _start_clock(self, n: int, now: int) -> None:
        """The recording's clock starts at this tick, or once the subscribers are there."""
        wanted = self.settings['start_after_subscribers']
        wanted_intact = self.settings['start_after_intact_subscribers']
        if (self.publisher.get_subscription_count() < wanted
                or self.intact_publisher.get_subscription_count() < wanted_intact):
            return
        # the subscribers' side of the discovery may lag ours: give it SETTLE_NS
        settle = SETTLE_NS if wanted + wanted_intact > 0 else 0
        # the clock's phase is the timer's nominal tick time (not this tick's late start): the
        # first packet's last sample is acquired at that tick
        nominal = now + self.timer.time_until_next_call() - self.timer.timer_period_ns
        self.source.start(nominal + settle, n)

    def _publish_intact(self, intact: IntactSample) -> None:
        self.intact_publisher.publish(ankle_joint_state(
            JointState, Header(stamp=ns_to_stamp(intact.stamp)), intact.angle, intact.velocity,
            intact.torque))

    def on_inject_fault(self, msg: String) -> None:
        if self.injector is None:
            self.injector = EmgFaultInjector(self.source.sample_rate)
        try:
            started = self.injector.command(msg.data, self.get_clock().now().nanoseconds)
        except FaultCommandError as error:
            self.get_logger().error(str(error))
            return
        self.get_logger().warn(f'injected EMG fault {started}')
        self.health.count('faults_injected')

    def _publish(self, first_stamp: int, block: np.ndarray) -> None:
        packet = Packet(self.sequence, first_stamp, block)
        self.sequence += 1
        for out in (self.injector.apply(packet) if self.injector else [packet]):
            self.publisher.publish(emg_message(
                EmgSamples, Header(stamp=ns_to_stamp(out.stamp), frame_id=self.settings['source']),
                out.sequence, self.source.sample_rate, self.settings['channel_names'], out.block,
                self.source.is_envelope))
            self.health.count('packets')


def main(args=None) -> int:
    return run_node(EmgAcquisitionNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
