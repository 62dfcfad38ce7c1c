"""Nodes refuse bad parameters at start-up with the parameter's name, and stop cleanly."""
from __future__ import annotations

import signal

import pytest

from rosgraph import CONFIG

pytestmark = pytest.mark.integration
PARAMS = str(CONFIG / 'msk_params.yaml')


@pytest.mark.parametrize('node, override, words', [
    ('msk_node', 'dorsiflexor.max_isometric_force:=-3.0',
     ['dorsiflexor.max_isometric_force', '-3', '500', '4000']),
    ('msk_node', 'angle_source:=ankle', ['angle_source', 'ankle', 'prosthesis']),
    ('activation_node', 'plantarflexor.shape_factor:=0.5', ['plantarflexor.shape_factor', '0.5']),
    ('activation_node', 'input:=video', ['input', 'video']),
    ('emg_acquisition_node', 'samples_per_packet:=0', ['samples_per_packet', '0']),
    ('emg_acquisition_node', 'start_after_intact_subscribers:=-1',
     ['start_after_intact_subscribers', '-1', '[0, 100]']),
    ('emg_acquisition_node', 'source:=tape', ['source', 'tape', 'synthetic']),
    ('msk_node', 'dorsiflexor.max_isometric_forse:=1000.0', ['unknown', 'max_isometric_forse']),
])
def test_bad_parameter_at_startup_names_it(ros_graph, node, override, words):
    result = ros_graph.run('emg_ankle_control', node, '--ros-args', '--params-file', PARAMS,
                           '-p', override, timeout=60)
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert 'Traceback' not in output
    for word in words:
        assert word in output, output


def test_node_stops_on_sigterm_and_sigint(ros_graph):
    for sig in (signal.SIGINT, signal.SIGTERM):
        ros_graph.start('emg_ankle_control', 'msk_node', '--ros-args', '--params-file', PARAMS,
                        name=f'msk_{sig.name}')
        ros_graph.spin_for(2.0, check=(f'msk_{sig.name}',))
        status = ros_graph.stop(f'msk_{sig.name}', sig, timeout=10)
        assert status in (0, -sig.value), ros_graph.log(f'msk_{sig.name}')
        assert 'Traceback' not in ros_graph.log(f'msk_{sig.name}')
