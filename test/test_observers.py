"""The tools that watch a running loop (``bag_record``, ``console``) lower their own CPU priority
before they import ROS (``emg_ankle_control.cli.observers``): real child interpreters, and the
installed entry points. The running recorder's priority: ``test/bags/test_record_replay.py``."""
from __future__ import annotations

import sys
from importlib.metadata import entry_points

import pytest

from emg_ankle_control import processes
from emg_ankle_control.cli.observers import OBSERVER_NICENESS

#: every test here starts children (tiers.py): integration
pytestmark = pytest.mark.usefixtures('child_processes')

# the priority after lower_priority(), and whether rclpy was imported before it
REPORT = ('import os, sys; from emg_ankle_control.cli.observers import lower_priority; '
          'ros = "rclpy" in sys.modules; lower_priority(); '
          'print(os.getpriority(os.PRIO_PROCESS, 0), ros)')


def _priority_after_lowering(*prefix: str) -> str:
    # a child interpreter: the test's own process keeps its priority
    done = processes.run([*prefix, sys.executable, '-c', REPORT], capture_output=True,
                         text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_tool_lowers_its_priority_before_it_imports_ros():
    assert _priority_after_lowering() == f'{OBSERVER_NICENESS} False'


def test_a_tool_started_at_a_lower_priority_keeps_it():
    assert _priority_after_lowering('nice', '-n', '15') == '15 False'


def test_the_installed_watchers_start_through_the_observers():
    scripts = {point.name: point.value for point in entry_points(group='console_scripts')
               if point.module.startswith('emg_ankle_control.')}
    assert scripts['bag_record'] == 'emg_ankle_control.cli.observers:bag_record'
    assert scripts['console'] == 'emg_ankle_control.cli.observers:console'
