"""``activation_node`` as a real process: MVC calibration service, faulty packets, parameters.

The test process publishes ``EmgSamples`` packets on ``/emg/raw`` and checks what the node
publishes on ``/emg/activation`` and ``/diagnostics`` and answers on its services, against the
model library run on the same samples.
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from emg_ankle_control import synthetic
from emg_ankle_control.model import ActivationDynamics, parameters
from emg_ankle_control.model.emg import mvc_from_recording
from emg_ankle_control.names import DORSIFLEXOR_CHANNEL, PLANTARFLEXOR_CHANNEL
from vsem_driver.ros.interface import STREAM_QOS
from emg_ankle_msgs.msg import EmgSamples, MuscleActivation
from emg_ankle_msgs.srv import CalibrateMvc
from rosgraph import CONFIG, PROBE_QOS

PARAMS = CONFIG / 'msk_params.yaml'
CHANNELS = [DORSIFLEXOR_CHANNEL, PLANTARFLEXOR_CHANNEL]


def _packet(block: np.ndarray, sequence: int, rate: float, is_envelope: bool,
            stamp) -> EmgSamples:
    return EmgSamples(header=Header(stamp=stamp), sequence=sequence, sample_rate=rate,
                      channel_names=CHANNELS, samples_per_channel=block.shape[1],
                      is_envelope=is_envelope, data=block.ravel().tolist())


class Probe:
    """The test's side of the graph: publisher of /emg/raw, recorders, service clients."""

    def __init__(self, graph):
        self.graph = graph
        self.node = graph.node()
        self.publisher = self.node.create_publisher(EmgSamples, '/emg/raw', STREAM_QOS.profile())
        self.activations: list[MuscleActivation] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(MuscleActivation, '/emg/activation',
                                      self.activations.append, PROBE_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      PROBE_QOS)
        self.clients: dict[str, object] = {}

    def now(self):
        return self.node.get_clock().now().to_msg()

    def connect(self, subscribers: int = 1) -> None:
        assert self.graph.spin_until(
            lambda: self.publisher.get_subscription_count() >= subscribers
            and self.node.count_publishers('/emg/activation') >= 1, timeout=30.0), \
            f'activation_node did not connect:\n{self.graph.log("activation_node")[-2000:]}'
        self.graph.spin_for(0.5)  # the node's side of the discovery may lag ours

    def call(self, service_type, name: str, request):
        """Call a service of the node; returns the future of the response.

        One client per service, kept: a client is ready once it has discovered the server, but
        the server may not have discovered the client's response reader yet. rmw_fastrtps then
        waits at most 100 ms before it drops the answer, and under load a fresh client lost an
        immediate refusal that way in a fresh-clone CI run."""
        client = self.clients.get(name)
        if client is None:
            client = self.clients[name] = self.node.create_client(service_type, name)
        assert self.graph.spin_until(client.service_is_ready, timeout=20.0), f'no {name}'
        return client.call_async(request)

    def result(self, future, timeout: float):
        assert self.graph.spin_until(future.done, timeout=timeout), 'no service response'
        return future.result()

    def counters(self) -> dict[str, int]:
        """The activation node's counters of its latest /diagnostics status."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == 'activation_node':
                    return {kv.key: int(kv.value) for kv in status.values}
        return {}


def _start(ros_graph, *overrides: str):
    args = ['--ros-args', '--params-file', str(PARAMS)]
    for override in overrides:
        args += ['-p', override]
    ros_graph.start('emg_ankle_control', 'activation_node', *args)


def _calibrate(probe: Probe, raw: np.ndarray, rate: float, duration: float,
               measure_only: bool = False) -> CalibrateMvc.Response:
    """Call calibrate_mvc and, once its collection subscribes, publish ``raw`` (2, n) in packets.

    The collection does not depend on packet timing, so the packets go out faster than real
    time (500 samples each, every 10 ms): a 39 s recording takes about 1 s of the ``duration``.
    """
    future = probe.call(CalibrateMvc, '/activation_node/calibrate_mvc',
                        CalibrateMvc.Request(duration=duration, write_yaml=not measure_only,
                                             measure_only=measure_only))
    assert probe.graph.spin_until(lambda: probe.publisher.get_subscription_count() >= 2,
                                  timeout=duration / 2), 'the calibration did not subscribe'
    probe.graph.spin_for(0.5)
    for sequence, first in enumerate(range(0, raw.shape[1], 500)):
        probe.publisher.publish(_packet(raw[:, first:first + 500], sequence, rate, False,
                                        probe.now()))
        probe.graph.spin_for(0.01)
    return probe.result(future, timeout=duration + 15.0)


def test_mvc_calibration_service(ros_graph, tmp_path):
    """Refuses two contractions with the reason, then calibrates three and writes the YAML."""
    parameter_file = tmp_path / 'msk_params.yaml'
    shutil.copy(PARAMS, parameter_file)
    original = parameter_file.read_text()
    _start(ros_graph, f'parameter_file:={parameter_file}')
    probe = Probe(ros_graph)
    probe.connect()
    rate = 1000.0
    recording = synthetic.generate_mvc_recording(seed=11, sample_rate=rate)
    raw = recording.emg

    # 3 s rest and two 6 s TA contractions: two clear peaks only
    refused = _calibrate(probe, raw[:, :15000], rate, duration=6.0)
    assert not refused.success
    assert 'tibialis_anterior: 2 clear peaks' in refused.message and 'need 3' in refused.message
    assert parameter_file.read_text() == original

    # measure only: the values come back, the node keeps its own and nothing is written
    params = parameters.load_yaml(PARAMS)
    expected = mvc_from_recording(params, rate, raw)
    measured = _calibrate(probe, raw, rate, duration=10.0, measure_only=True)
    assert measured.success, measured.message
    assert 'not applied (measure_only)' in measured.message
    assert (measured.mvc_dorsiflexor, measured.mvc_plantarflexor) == \
        pytest.approx(tuple(expected), rel=1e-9)
    assert _mvc_parameters(probe) == [params.emg.mvc_dorsiflexor, params.emg.mvc_plantarflexor]
    assert parameter_file.read_text() == original
    both = probe.result(probe.call(CalibrateMvc, '/activation_node/calibrate_mvc',
                                   CalibrateMvc.Request(duration=1.0, write_yaml=True,
                                                        measure_only=True)), timeout=10.0)
    assert not both.success and 'write_yaml = true with measure_only = true' in both.message

    response = _calibrate(probe, raw, rate, duration=10.0)
    assert response.success, response.message
    assert f'from {raw.shape[1] / rate:.1f} s' in response.message  # every sample arrived
    assert response.mvc_dorsiflexor == pytest.approx(expected[0], rel=1e-9)
    assert response.mvc_plantarflexor == pytest.approx(expected[1], rel=1e-9)
    written = parameters.load_yaml(parameter_file)
    assert written.emg.mvc_dorsiflexor == response.mvc_dorsiflexor
    assert written.emg.mvc_plantarflexor == response.mvc_plantarflexor
    # what they were measured from, for the device path's check (docs/safety.md, Profiles)
    assert written.emg.mvc_source.startswith(
        f'activation_node calibrate_mvc, {raw.shape[1] / rate:.1f} s on ')
    assert parameters.replace(written, **{'emg.mvc_dorsiflexor': 1.0,
                                          'emg.mvc_plantarflexor': 1.0,
                                          'emg.mvc_source': ''}) == params
    assert str(parameter_file) in response.message
    # and the node runs with them
    assert _mvc_parameters(probe) == [response.mvc_dorsiflexor, response.mvc_plantarflexor]


def _mvc_parameters(probe: Probe) -> list[float]:
    future = probe.call(GetParameters, '/activation_node/get_parameters', GetParameters.Request(
        names=['emg.mvc_dorsiflexor', 'emg.mvc_plantarflexor']))
    return [v.double_value for v in probe.result(future, 10.0).values]


def test_nonfinite_lost_and_reordered_packets(ros_graph):
    """NaN / inf packets and reordered packets are dropped, gaps counted, all on /diagnostics."""
    _start(ros_graph)
    probe = Probe(ros_graph)
    probe.connect()
    rate, n = 100.0, 5
    rng = np.random.default_rng(2)
    blocks = {seq: rng.uniform(0.0, 0.8, (2, n)) for seq in range(12)}
    blocks[3][0, 2] = np.nan
    blocks[5][1, 4] = np.inf
    sent = [0, 1, 2, 3, 4, 5, 6, 10, 8, 11]  # 7-9 lost, 8 arrives late
    for seq in sent:
        probe.publisher.publish(_packet(blocks[seq], seq, rate, True, probe.now()))
        probe.graph.spin_for(0.02)
    accepted = [0, 1, 2, 4, 6, 10, 11]
    assert ros_graph.spin_until(lambda: probe.counters().get('packets') == len(accepted),
                                timeout=10.0), probe.counters()
    assert [m.sequence for m in probe.activations] == accepted
    counters = probe.counters()
    assert counters['nonfinite_packets_dropped'] == 2
    assert counters['lost_packets'] == 3
    assert counters['reordered_packets_dropped'] == 1
    # the dropped packets never entered the filters: the output is the model's on the rest
    envelope = np.hstack([blocks[seq] for seq in accepted])
    _, activation = ActivationDynamics(parameters.load_yaml(PARAMS), rate).process(envelope)
    received = np.array([np.hstack([m.activation_dorsiflexor for m in probe.activations]),
                         np.hstack([m.activation_plantarflexor for m in probe.activations])])
    assert np.all(np.isfinite(received))
    np.testing.assert_allclose(received, activation, rtol=0, atol=1e-12)


def _set(probe: Probe, name: str, value):
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    future = probe.call(SetParameters, '/activation_node/set_parameters', request)
    return probe.result(future, 10.0).results[0]


def test_run_time_parameter_change(ros_graph):
    """An invalid value is refused naming parameter and range; a valid one is applied."""
    _start(ros_graph)
    probe = Probe(ros_graph)
    probe.connect()
    refused = _set(probe, 'plantarflexor.shape_factor', 0.5)
    assert not refused.successful
    assert 'plantarflexor.shape_factor = 0.5 is outside (-3, 0)' in refused.reason
    refused = _set(probe, 'dorsiflexor.delay', 0.5)
    assert not refused.successful
    assert 'dorsiflexor.delay = 0.5 s is outside [0, 0.2] s' in refused.reason

    applied = _set(probe, 'dorsiflexor.delay', 0.0)
    assert applied.successful, applied.reason
    block = np.random.default_rng(3).uniform(0.0, 0.8, (2, 20))
    probe.publisher.publish(_packet(block, 0, 100.0, True, probe.now()))
    assert ros_graph.spin_until(lambda: len(probe.activations) == 1, timeout=10.0)
    changed = parameters.replace(parameters.load_yaml(PARAMS), **{'dorsiflexor.delay': 0.0})
    _, expected = ActivationDynamics(changed, 100.0).process(block)
    np.testing.assert_allclose(probe.activations[0].activation_dorsiflexor, expected[0],
                               rtol=0, atol=1e-12)
    assert probe.activations[0].activation_dorsiflexor[0] > 0  # no delay: output at once
