"""Bad parameters of the nodes: one-line errors, no traceback, no torque."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.timeout(60)


def test_simulator_refuses_a_bad_parameter_and_exits_2(ros_graph):
    result = ros_graph.run('vsem_driver', 'vsem_sim_node', '--ros-args', '-p',
                           'model.joint_inertia:=-1.0', timeout=30)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith(
        'error: joint_inertia = -1.0 kg*m^2 is outside [0.0001, 1] kg*m^2')
    assert 'Traceback' not in result.stderr


def test_driver_with_bad_limits_stays_unconfigured(ros_graph):
    ros_graph.start('vsem_driver', 'vsem_driver_node', '--ros-args', '-p', 'autostart:=true',
                    '-p', 'can_interface:=virtual', '-p', 'safety.max_torque:=-1.0')
    assert ros_graph.spin_until(
        lambda: 'autostart: configure failed' in ros_graph.log('vsem_driver_node'), 20)
    log = ros_graph.log('vsem_driver_node')
    assert 'configure failed: safety.max_torque = -1.0 N*m is outside (0, 500] N*m' in log
    assert 'Traceback' not in log
