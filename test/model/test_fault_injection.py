"""The injected EMG faults (fault_injection.py) are what the quality watch names, at any EMG level.

The fault suite injects them into the running graph at whatever phase of the task it has
reached; these cases pin that each one is detected however strong or weak the EMG is then.
"""
import numpy as np
import pytest

from emg_ankle_control.model.emg_quality import EmgQualityMonitor, QualitySettings
from emg_ankle_control.fault_injection import EmgFaultInjector, FaultCommandError, Packet

FS = 2000.0
PACKET = 10
SECOND = 1_000_000_000


def _run(fault: str, amplitude: float) -> dict[str, np.ndarray]:
    """1 s of EMG of ``amplitude`` V (RMS, on a 1 mV offset), ``fault`` injected at 0.5 s for
    its duration; returns the quality flags after the last faulty packet."""
    rng = np.random.default_rng(7)
    injector = EmgFaultInjector(sample_rate=FS)
    monitor = EmgQualityMonitor(QualitySettings(), FS)
    flags = {}
    for sequence in range(int(FS) // PACKET):
        stamp = round(sequence * PACKET / FS * SECOND)
        if stamp == SECOND // 2:
            injector.command(fault, stamp)
        block = 1e-3 + rng.normal(0.0, amplitude, (2, PACKET))
        for packet in injector.apply(Packet(sequence, stamp, block)):
            flags = monitor.process(packet.block)
    return flags


@pytest.mark.parametrize('amplitude', [1e-6, 1e-5, 1e-3, 2e-3])
@pytest.mark.parametrize('fault, kind', [('flat:1', 'flat'), ('saturate:1', 'saturated'),
                                         ('mains:1', 'mains')])
def test_injected_fault_is_flagged_on_both_channels_whatever_the_emg(fault, kind, amplitude):
    flags = _run(fault, amplitude)
    assert flags[kind].all(), flags
    assert not any(values.any() for other, values in flags.items() if other != kind), flags


@pytest.mark.parametrize('text, words', [
    ('wobble:1', "kind must be one of"),
    ('flat:soon', "'soon' is not a number"),
    ('flat:0', 'seconds must be in'),
    ('drop:-3', 'N must be in'),
])
def test_bad_command_is_refused_with_its_reason(text, words):
    with pytest.raises(FaultCommandError, match=words):
        EmgFaultInjector(sample_rate=FS).command(text, 0)
