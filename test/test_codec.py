"""The message codec, emg_ankle_control.codec, on duck-typed messages (no ROS)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from emg_ankle_control.codec import (ACTIVATION_MUSCLES, ACTIVATION_SERIES, ActivationPacketError,
                                     activation_arrays, activation_message, packets_due,
                                     quality_message, quality_problems, sample_offset_ns,
                                     sample_time_ns)
from emg_ankle_control.nodes.emg_sources import ArraySource
from vsem_driver.ros.stamps import ns_to_stamp


def _stamp(ns: int):
    return ns_to_stamp(ns, SimpleNamespace)


def test_activation_message_round_trip():
    envelope, neural, activation = (np.arange(8.0).reshape(2, 4) + offset
                                    for offset in (0.0, 10.0, 20.0))
    msg = activation_message(SimpleNamespace, 'header', 7, 1000, envelope, neural, activation)
    assert (msg.header, msg.sequence, msg.sample_rate, msg.samples_per_channel) == \
        ('header', 7, 1000.0, 4)
    assert list(msg.activation_plantarflexor) == [24.0, 25.0, 26.0, 27.0]
    for original, read in zip((envelope, neural, activation), activation_arrays(msg)):
        np.testing.assert_array_equal(read, original)


def test_activation_message_refuses_arrays_of_other_shapes():
    with pytest.raises(ActivationPacketError, match='neural'):
        activation_message(SimpleNamespace, None, 0, 1000.0, np.zeros((2, 3)), np.zeros((2, 2)),
                           np.zeros((2, 3)))


def test_activation_arrays_refuses_a_short_array():
    fields = {f'{series}_{muscle}': [0.0, 0.0] for series in ACTIVATION_SERIES
              for muscle in ACTIVATION_MUSCLES}
    fields['activation_dorsiflexor'] = [0.0]
    with pytest.raises(ActivationPacketError, match='activation'):
        activation_arrays(SimpleNamespace(samples_per_channel=2, **fields))


def test_sample_times_and_packets_due():
    msg = SimpleNamespace(header=SimpleNamespace(stamp=_stamp(5_000_000_000)), sample_rate=3.0)
    assert sample_offset_ns(1, 3.0) == 333_333_333
    assert sample_time_ns(msg, 2) == 5_666_666_667
    # packets of 10 samples at 1 kHz from t0 = 0: packet 0 is complete at 9 ms
    assert packets_due(0, 8_999_999, 1000.0, 10) == 0
    assert packets_due(0, 9_000_000, 1000.0, 10) == 1
    assert packets_due(0, 19_000_000, 1000.0, 10) == 2


def test_array_source_starts_with_its_first_packet_due():
    source = ArraySource(np.zeros((2, 100)), 1000.0, False, np.zeros(100), None, loop=False)
    assert not source.started
    assert list(source.packets(10, 10**9)) == []
    source.start(1_009_000_000, 10)
    assert source.started and source.t0 == 10**9
    packets = list(source.packets(10, 1_019_000_000))
    assert [p.stamp for p in packets] == [1_000_000_000, 1_010_000_000]
    assert source.samples == 20


def test_quality_message_round_trip():
    problems = [('mains interference', 'b'), ('electrode off (flat line)', 'a')]
    message = quality_message(problems)
    assert message == 'electrode off (flat line): a; mains interference: b'
    assert sorted(quality_problems(message)) == sorted(problems)
    assert quality_problems('EMG quality ok') == []
