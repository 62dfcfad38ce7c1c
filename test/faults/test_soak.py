"""The soak (scripts/soak.sh) for one minute: seeded random faults into the 1 kHz closed loop;
no torque frame over the limit, every fault reaches the safe state within its bound, no fault
that was not injected, no stop outside an injected fault, no process dies, no EMG packet
lost."""
from __future__ import annotations

import json

import pytest
import yaml
from emg_ankle_control import processes
from emg_ankle_control import profiles
from rosgraph import CONFIG, ROOT

pytestmark = pytest.mark.timeout(480)
ACQUISITION = yaml.safe_load((CONFIG / profiles.SIMULATOR.graph).read_text())[
    'emg_acquisition_node']['ros__parameters']
COMMAND_RATE = ACQUISITION['sample_rate'] / ACQUISITION['samples_per_packet']   # Hz


def test_soak_one_minute(child_processes, tmp_path):
    report_path = tmp_path / 'soak.json'
    # runs to completion: nothing to stop
    done = processes.run(['bash', str(ROOT / 'scripts' / 'soak.sh'), '--minutes', '1',
                          '--seed', '3', '--report', str(report_path), '--log-dir',
                          str(tmp_path / 'logs')],
                         capture_output=True, text=True, timeout=420)
    print(done.stdout)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    report = json.loads(report_path.read_text())
    assert 'error' not in report
    assert sum(report['faults_injected'].values()) >= 5
    assert report['over_limit'] == 0 and report['nonzero_while_safe'] == 0
    assert report['missed'] == [] and report['over_bound'] == []
    assert report['spontaneous_faults'] == 0, report['spontaneous_examples']
    assert not any(report['unexplained_stops'].values()), report['unexplained_stops']
    # the loop ran: one torque frame per command for more than half of the minute (between the
    # faults, the device is held in its safe state until re-enabled)
    assert report['torque_frames'] > 0.5 * COMMAND_RATE * 60
    assert report['lost']['activation_node.lost_packets'] == 0
    assert set(report['memory_mb']) >= {'vsem_driver_node', 'msk_node', 'activation_node'}
