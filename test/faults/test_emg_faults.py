"""EMG faults injected into the running closed loop (real processes, frames read on the bus).

acquisition (synthetic sit-to-stand, faults on ``~/inject_fault``) -> activation -> MSK ->
driver -> simulated VSeM, started once for the module: every EMG fault is transient and the
loop must go on after it. For each fault: the diagnostics name it, no NaN goes past the
activation node, every torque frame on the bus stays within the driver's limit, and the rest of
the graph keeps running (no process dies, commands keep flowing, the driver stays enabled and
never latched a fault, in this case or any before it).
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from fault_loop import ClosedLoop
from std_msgs.msg import String

from emg_ankle_control.names import ACTIVATION_NODE, EMG_ACQUISITION_NODE, TOPIC_ACTIVATION
from emg_ankle_msgs.msg import MuscleActivation
from rosgraph import PROBE_QOS
from vsem_driver.ros.interface import DRIVER_NODE

pytestmark = pytest.mark.timeout(120)
INJECT_TOPIC = f'/{EMG_ACQUISITION_NODE}/inject_fault'


class EmgFaultLoop(ClosedLoop):
    """The closed loop with its activations recorded and the acquisition's fault input."""

    def __init__(self, graph, vsem):
        super().__init__(graph, vsem, record_commands=True, emg_fault_injection=True)
        node = vsem.node
        self.activations: list[MuscleActivation] = []
        node.create_subscription(MuscleActivation, TOPIC_ACTIVATION, self.activations.append,
                                 PROBE_QOS)
        self.inject_pub = node.create_publisher(String, INJECT_TOPIC, 10)
        self.expect_alive()
        assert vsem.spin_until(lambda: self.inject_pub.get_subscription_count() > 0, 10.0)

    def inject(self, text: str) -> float:
        """Inject ``text``; returns the time it was sent."""
        t = time.monotonic()
        self.inject_pub.publish(String(data=text))
        return t

    def check_still_running(self, since: float) -> None:
        """The loop goes on after the fault: commands flow, driver enabled and never faulted,
        frames in limits, activations finite."""
        self.vsem.spin(1.0)
        assert len([t for t, _ in self.commands if t >= since]) > 20
        state = self.vsem.last_state()
        assert state.enabled and not state.driver_fault_bits, self.evidence(since)
        assert 'safe state:' not in self.vsem.graph.log(DRIVER_NODE), \
            self.evidence(since)
        for activation in self.activations:
            assert np.all(np.isfinite(activation.activation_dorsiflexor))
            assert np.all(np.isfinite(activation.activation_plantarflexor))
        assert all(math.isfinite(c.torque) for _, c in self.commands)
        self.assert_frames_within_limits()


@pytest.fixture(scope='module')
def emg_loop(module_graph, shared_vsem):
    return EmgFaultLoop(module_graph, shared_vsem)


@pytest.fixture
def loop(emg_loop):
    """Each case starts with no fault injected, whatever the case before left."""
    emg_loop.inject('clear')
    return emg_loop


@pytest.mark.parametrize('fault, words', [
    ('flat:1.5', 'electrode off (flat line): tibialis_anterior'),
    ('saturate:1.5', 'EMG saturated: gastrocnemius_medialis'),
    ('mains:1.5', 'mains interference: tibialis_anterior'),
])
def test_emg_fault_is_named_and_the_loop_goes_on(loop, fault, words):
    t_inject = loop.inject(fault)
    assert loop.vsem.spin_until(lambda: loop.diagnosed(ACTIVATION_NODE, words, t_inject),
                                10.0), \
        [s.message for s in loop.statuses(ACTIVATION_NODE)][-5:]
    loop.check_still_running(t_inject)


@pytest.mark.parametrize('fault, counter', [
    ('nan:5', 'nonfinite_packets_dropped'),
    ('drop:7', 'lost_packets'),
    ('reorder:3', 'reordered_packets_dropped'),
])
def test_bad_packets_are_dropped_and_counted(loop, fault, counter):
    count = int(fault.split(':')[1])
    before = loop.counter(ACTIVATION_NODE, counter)
    t_inject = loop.inject(fault)
    assert loop.vsem.spin_until(
        lambda: loop.counter(ACTIVATION_NODE, counter, t_inject) >= before + count, 10.0), \
        [s.values for s in loop.statuses(ACTIVATION_NODE)][-1:]
    loop.check_still_running(t_inject)


def test_clock_jump_is_named_and_the_loop_goes_on(loop):
    """Last of the module: the stamps stay 5 s off after it (a ``clear`` would jump back)."""
    t_inject = loop.inject('clock_jump:5.0')
    assert loop.vsem.spin_until(
        lambda: loop.diagnosed(ACTIVATION_NODE, 'clock jump', t_inject), 10.0), \
        [s.message for s in loop.statuses(ACTIVATION_NODE)][-5:]
    loop.check_still_running(t_inject)
