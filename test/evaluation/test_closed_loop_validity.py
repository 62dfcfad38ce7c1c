"""A closed-loop trial whose device sat in the safe state is flagged, never reported as a result."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from emg_ankle_control.cli import closed_loop as cli
from emg_ankle_control.evaluation import closed_loop as analysis


def _safety(fraction: float) -> analysis.SafetySummary:
    return analysis.SafetySummary(
        commands=5829, max_abs_command=63.5, commands_above_max_torque=0, max_abs_commanded=36.1,
        faults_before={'stale_state': -2.14}, faults_during={'watchdog': 1.0}, faults_after={},
        safe_state_fraction=fraction, fault_texts=['no device state frame for 335 ms'])


@pytest.mark.parametrize('fraction, ran', [
    (0.0, True), (analysis.MAX_SAFE_STATE_FRACTION, True), (0.051, False), (0.966, False),
    (math.nan, True),   # no state message within the commands: nothing says it stopped
])
def test_loop_ran_is_judged_from_the_safe_state_share(fraction, ran):
    assert _safety(fraction).loop_ran is ran


def test_report_and_warning_say_the_rows_are_not_a_measurement():
    evaluation = SimpleNamespace(name='standing_on_toes', safety=_safety(0.966), counts={})
    lines = cli._safety_lines(evaluation, None, 120.0)
    flagged = [line for line in lines if 'not a measurement of the loop' in line]
    assert len(flagged) == 1
    assert '96.6 %' in flagged[0] and 'more than 5 %' in flagged[0]
    running = SimpleNamespace(name='standing_on_toes', safety=_safety(0.0), counts={})
    assert not [line for line in cli._safety_lines(running, None, 120.0)
                if 'not a measurement' in line]
