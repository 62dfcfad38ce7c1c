"""A lab's trial converted by ``make_bags --trial`` replays through the live graph.

The virtual subject's sit-to-stand written as a gait lab exports it (raw EMG at 1 kHz with
``Time`` / ``TA_r`` / ``MG_r`` headers, angle and moment at 100 Hz in other files on other time
windows; ``synthetic.lab_files``), turned into a bag, then played by ``closed_loop`` through
activation, MSK, driver and the simulated VSeM: every played message is recorded, the model
commands torque, the loop runs, Table III is computed.
"""
from __future__ import annotations

import json

from emg_ankle_control import processes
from emg_ankle_control import synthetic
from emg_ankle_control.recordings import bagio
from emg_ankle_control.cli import make_bags as make_bags_cli
from emg_ankle_control.synthetic.lab_files import write_lab_trial
from rosgraph import RosGraph, executable, next_domain_id

RATE = 1000.0


def test_lab_trial_bag_replays_through_the_graph(child_processes, tmp_path):
    write_lab_trial(tmp_path / 'trial', synthetic.generate_trial('sit_to_stand', 7, RATE))
    assert make_bags_cli.main([str(tmp_path / 'bags'), '--trial', str(tmp_path / 'trial'),
                               '--name', 'lab_sit_to_stand', '--task', 'sit_to_stand',
                               '--columns', 'emg_gas=MG_r']) == 0
    bag = tmp_path / 'bags' / 'lab_sit_to_stand'
    assert bagio.bag_info(bag).topics   # a rosbag2 bag on disk
    graph = RosGraph(domain_id=next_domain_id(), log_dir=tmp_path / 'logs')
    output = tmp_path / 'closed_loop'
    # runs to completion: nothing to stop
    result = processes.run([str(executable('emg_ankle_control', 'closed_loop')), str(bag),
                            '--output', str(output)], env=graph.env,
                           capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    assert 'Traceback' not in result.stderr
    trial, = json.loads((output / 'table3.json').read_text())['trials']
    assert trial['task'] == 'sit_to_stand'
    played = trial['played_messages']
    assert played and all(trial['recorded_messages'][topic] == count
                          for topic, count in played.items()), trial
    assert trial['safety']['torque_commands'] > 100
    assert trial['safety']['loop_ran'], trial['safety']
