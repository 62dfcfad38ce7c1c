"""vsem_driver.ros.runtime.prepare_logging: a node's first warning, in a callback, maps no module
files any more (rclpy's caller lookup did that on its first use: ``inspect.getmodule``).

A child interpreter with the imports of a node counts the ``lstat`` calls of its first rclpy
warning, with and without ``prepare_logging()`` before it (what ``run_node`` does before the node
spins)."""
from __future__ import annotations

import sys

import pytest

from emg_ankle_control import processes

#: every test here starts a child (tiers.py): integration
pytestmark = pytest.mark.usefixtures('child_processes')

FIRST_WARNING = '''
import os, sys
import numpy, scipy.signal, rclpy
from rclpy.logging import get_logger
from vsem_driver.ros import runtime
if sys.argv[1] == 'prepared':
    runtime.prepare_logging()
calls = []
lstat = os.lstat
os.lstat = lambda path, *args, **kwargs: (calls.append(path), lstat(path, *args, **kwargs))[1]

def callback():
    get_logger('first_log').warning('no fresh ankle angle')

callback()
os.lstat = lstat
print(len(calls), len(sys.modules))
'''


def _lstat_calls_of_the_first_warning(mode: str) -> tuple[int, int]:
    done = processes.run([sys.executable, '-c', FIRST_WARNING, mode], capture_output=True,
                         text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    calls, modules = map(int, done.stdout.split())
    return calls, modules


def test_the_first_warning_maps_no_module_files_once_logging_is_prepared():
    calls, modules = _lstat_calls_of_the_first_warning('prepared')
    # the caller's own file and rclpy's (their real paths): a few calls per path component
    assert calls < 100, calls
    # unprepared, the same warning maps every imported module's file (why run_node prepares)
    unprepared, _ = _lstat_calls_of_the_first_warning('unprepared')
    assert unprepared > modules > 500, (unprepared, modules)
