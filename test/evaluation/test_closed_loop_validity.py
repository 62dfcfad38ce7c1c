"""A closed-loop trial whose device sat in the safe state is flagged, never reported as a result."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from emg_ankle_msgs.msg import AnkleTorque, ProsthesisState
from vsem_driver.ros.stamps import NS_PER_S, ns_to_stamp

from emg_ankle_control.cli import closed_loop_report as report
from emg_ankle_control.evaluation import closed_loop_recording as recording


def _safety(fraction: float) -> recording.SafetySummary:
    return recording.SafetySummary(
        commands=5829, max_abs_command=63.5, commands_above_max_torque=0, max_abs_commanded=36.1,
        faults_before={'stale_state': -2.14}, faults_during={'watchdog': 1.0}, faults_after={},
        safe_state_fraction=fraction, fault_texts=['no device state frame for 335 ms'])


@pytest.mark.parametrize('fraction, ran', [
    (0.0, True), (recording.MAX_SAFE_STATE_FRACTION, True), (0.051, False), (0.966, False),
    (math.nan, True),   # no state message within the commands: nothing says it stopped
])
def test_loop_ran_is_judged_from_the_safe_state_share(fraction, ran):
    assert _safety(fraction).loop_ran is ran


def test_report_and_warning_say_the_rows_are_not_a_measurement():
    evaluation = SimpleNamespace(name='standing_on_toes', safety=_safety(0.966), counts={})
    lines = report._safety_lines(evaluation, None, 120.0)
    flagged = [line for line in lines if 'not a measurement of the loop' in line]
    assert len(flagged) == 1
    assert '96.6 %' in flagged[0] and 'more than 5 %' in flagged[0]
    running = SimpleNamespace(name='standing_on_toes', safety=_safety(0.0), counts={})
    assert not [line for line in report._safety_lines(running, None, 120.0)
                if 'not a measurement' in line]


def _message(kind, t: float, **fields):
    message = kind(**fields)
    message.header.stamp = ns_to_stamp(round(t * NS_PER_S))
    return message


def test_fault_texts_list_each_latch_once_with_the_faults_that_followed_its_cause():
    can, stale = ProsthesisState.FAULT_CAN, ProsthesisState.FAULT_STALE_STATE
    states = [_message(ProsthesisState, 1.0),
              _message(ProsthesisState, 1.1, driver_fault_bits=can, safe_state=True,
                       fault_text='malformed frame'),
              _message(ProsthesisState, 1.2, driver_fault_bits=can | stale, safe_state=True,
                       fault_text='malformed frame; then no device state frame for 101 ms'),
              _message(ProsthesisState, 1.3),                     # cleared: enabled again
              _message(ProsthesisState, 1.4, driver_fault_bits=stale, safe_state=True,
                       fault_text='no device state frame for 120 ms')]
    commands = [_message(AnkleTorque, t, torque=1.0) for t in (1.0, 1.5)]
    summary = recording.safety_summary({recording.TOPIC_TORQUE_COMMAND: commands,
                                        recording.TOPIC_PROSTHESIS_STATE: states}, 0, 120.0)
    assert summary.fault_texts == ['malformed frame; then no device state frame for 101 ms',
                                   'no device state frame for 120 ms']
