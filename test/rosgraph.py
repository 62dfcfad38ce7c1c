"""Helpers to run real ROS 2 node processes from their installed executables in tests.

``RosGraph`` starts ``install/<pkg>/lib/<pkg>/<exe>`` (what ``ros2 run`` runs) with a domain of
its own and loopback-only discovery, keeps each process's output in a log file, fails the test
when a process dies unexpectedly, and stops every process (SIGINT, then SIGTERM and SIGKILL:
``emg_ankle_control.processes``) at the end.
``RosGraph.node()`` gives an in-test rclpy node on the same domain to publish, subscribe and call
services; ``spin_until`` spins it until a condition holds or a deadline passes.
"""
from __future__ import annotations

import fcntl
import itertools
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable

import pytest
import yaml

from emg_ankle_control import profiles
from emg_ankle_control import processes, resources
from emg_ankle_control.processes import GRAPH_STOP_WAITS_S, Child

ROOT = Path(__file__).resolve().parents[1]
# QoS of in-test subscriptions: the graph's own stream QoS (reliable, keep last 1000). A deeper
# reader holds up the graph's writers once it is not read for a while: a reliable reader of
# depth 100000 left unspun beside `start_graph.sh --sim` latched the driver's safe state 65 s
# later (its commands delayed by up to 1.2 s), one of depth 1000 changed nothing in 95 s.
from vsem_driver.ros.interface import STREAM_QOS  # noqa: E402
PROBE_QOS = STREAM_QOS.profile()
INSTALL = Path(os.environ.get('EMG_ANKLE_INSTALL', ROOT / 'install'))
CONFIG = ROOT / 'config'
# The real walking trial, in the repository (data/ceinms-rt-subject06-walk36/SOURCE.md).
REAL_WALKING = ROOT / 'data' / 'ceinms-rt-subject06-walk36'
# Allowance, s, of every time-to-safe-state bound of the process tests (docs/faults.md): a bound
# is the rule's timeout (event faults: the watchdog period) + this. It covers the scheduling of
# the driver's tick and of the recorder on two shared cores, which stays under 11 ms for a
# normal process beside the process tests (docs/benchmarks.md, "Reader lag"); the driver dates
# device frames by the bus, so its reader's lag does not add to a bound. The cause of each safe
# state is asserted apart from its time.
SCHEDULING = 0.05
# The driver's configured parameters (config/vsem_driver.yaml), from which the bounds derive: the
# command watchdog and the period of its timeout checks, s.
DRIVER_PARAMETERS = yaml.safe_load((CONFIG / profiles.SIMULATOR.driver).read_text())[
    'vsem_driver_node']['ros__parameters']
WATCHDOG = DRIVER_PARAMETERS['safety']['command_timeout']
TICK = 1.0 / DRIVER_PARAMETERS['tick_rate']

START_GRAPH = ROOT / resources.START_GRAPH
GRAPH_UP = resources.GRAPH_UP
GRAPH_UP_TIMEOUT_S = 90.0   # s: six Python processes start on two loaded cores
READY_SPIN_S = 0.05   # s the in-test nodes spin between two looks at a log

# Domain ids 1..100 (Fast DDS ports stay valid there). Each id in use is reserved with an
# exclusive lock on a file of a machine-wide folder, so test runs that share the machine (a
# second checkout, a soak) never share a domain: with the loopback profile every participant of
# a domain on this host discovers every other one, and a second graph's messages would be taken
# for the test's own. The run-wide base from scripts/test.sh only spreads the first choices.
_BASE = int(os.environ.get('EMG_ANKLE_TEST_DOMAIN_BASE', os.getpid() % 50))
_COUNTER = itertools.count()
_DOMAIN_LOCKS = Path(tempfile.gettempdir()) / 'emg-ankle-ros-domains'
_RESERVED: dict[int, object] = {}


def next_domain_id() -> int:
    """Reserve a domain id no other process of this machine holds (until
    :func:`release_domain_id`, or the end of this process)."""
    _DOMAIN_LOCKS.mkdir(exist_ok=True)
    for _ in range(100):
        domain_id = 1 + (_BASE + next(_COUNTER)) % 100
        if domain_id in _RESERVED:
            continue
        lock = open(_DOMAIN_LOCKS / f'{domain_id}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _RESERVED[domain_id] = lock
        return domain_id
    raise RuntimeError(f'all ROS domain ids 1-100 are reserved ({_DOMAIN_LOCKS})')


def release_domain_id(domain_id: int) -> None:
    lock = _RESERVED.pop(domain_id, None)
    if lock is not None:
        lock.close()   # closing the file releases its lock


def executable(package: str, name: str) -> Path:
    path = INSTALL / package / 'lib' / package / name
    if not path.exists():
        raise FileNotFoundError(f'{path} is not installed: run scripts/setup.sh first')
    return path


def start_launcher(graph: 'RosGraph', log: Path, *args: str, env: dict | None = None,
                   timeout: float = GRAPH_UP_TIMEOUT_S) -> Child:
    """``scripts/start_graph.sh ARGS`` in its own session, its output in ``log``, once it says
    the graph is up; ``graph``'s in-test nodes spin meanwhile. For a test of the script's own
    start and stop: the test sends the signals (:func:`stop_launcher`). Fails with the log's
    tail, the script stopped, when it ends or ``timeout`` passes first."""
    launcher = Child.start('start_graph', ['bash', str(START_GRAPH), *args], log,
                           graph.env if env is None else env)
    try:
        launcher.wait_ready(GRAPH_UP, timeout, tick=lambda: graph.spin_for(READY_SPIN_S))
    except processes.ProcessError as error:
        stop_launcher(launcher)
        raise AssertionError(f'{error}\n{launcher.text()[-3000:]}') from None
    return launcher


def stop_launcher(launcher: Child, first: signal.Signals = signal.SIGINT) -> int:
    """Stop a launcher that a test of its own start and stop started (``scripts/start_graph.sh``,
    ``closed_loop``): :meth:`Child.stop <emg_ankle_control.processes.Child.stop>` on its group,
    ``first``, then the signals after it, each with the graph's first wait
    (:data:`~emg_ankle_control.processes.GRAPH_STOP_WAITS_S`). Returns the signal it ended on
    (0: it had ended already)."""
    wait = GRAPH_STOP_WAITS_S[0]
    launcher.stop((wait, wait, GRAPH_STOP_WAITS_S[-1]), group=True, first=first)
    return launcher.ended_on


def without_sys_nice() -> list[str]:
    """A command prefix that runs its command without CAP_SYS_NICE (``setpriv``, for root; no
    prefix for another user, who has not got it), so that an rtprio limit of 0 refuses
    SCHED_FIFO."""
    if os.geteuid() != 0:
        return []
    if shutil.which('setpriv') is None:
        pytest.skip('setpriv (util-linux) is not installed: root cannot drop CAP_SYS_NICE')
    return ['setpriv', '--bounding-set', '-sys_nice', '--inh-caps', '-sys_nice']


class ProcessDied(AssertionError):
    pass


class RosGraph:
    def __init__(self, domain_id: int, log_dir: Path):
        self.domain_id = domain_id
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ)
        self.env['ROS_DOMAIN_ID'] = str(domain_id)
        self.env['PYTHONUNBUFFERED'] = '1'
        self.processes: dict[str, Child] = {}
        self._context = None
        self._nodes = []

    # -- processes -------------------------------------------------------------------------
    def start(self, package: str, exe: str, *args: str, name: str | None = None,
              extra_env: dict | None = None) -> Child:
        """Start an installed executable; ``args`` are passed as they are (e.g. --ros-args ...)."""
        name = name or exe
        child = Child.start(name, [str(executable(package, exe)), *args],
                            self.log_dir / f'{name}.log', dict(self.env, **(extra_env or {})))
        self.processes[name] = child
        return child

    def run(self, package: str, exe: str, *args: str, timeout: float = 120.0,
            extra_env: dict | None = None) -> subprocess.CompletedProcess:
        """Run an installed executable to completion (a CLI tool or a node expected to exit)."""
        env = dict(self.env, **(extra_env or {}))
        # runs to completion: nothing to stop
        return processes.run([str(executable(package, exe)), *args], env=env,
                             capture_output=True, text=True, timeout=timeout)

    def log(self, name: str) -> str:
        return self.processes[name].text()

    def check_alive(self, *names: str) -> None:
        for name in names or tuple(self.processes):
            child = self.processes[name]
            if not child.running():
                raise ProcessDied(f'{name} exited with {child.returncode}:\n'
                                  f'{self.log(name)[-3000:]}')

    def stop(self, name: str, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Stop a process's group, starting with ``sig`` (SIGINT, SIGTERM or SIGKILL): the next
        signal after ``timeout`` s, then 5 s (:mod:`emg_ankle_control.processes`). Returns its
        status."""
        return self.processes[name].stop((timeout, 5.0, 5.0), group=True,
                                         first=signal.Signals(sig))

    def kill(self, name: str) -> None:
        self.stop(name, signal.SIGKILL)

    # -- in-test rclpy participant ---------------------------------------------------------
    def node(self, name: str = 'test_probe'):
        """An rclpy node on this graph's domain, in this test process (own Context)."""
        import rclpy
        from rclpy.context import Context
        if self._context is None:
            self._context = Context()
            rclpy.init(context=self._context, domain_id=self.domain_id)
            from vsem_driver.ros.runtime import make_executor
            # the project's executor: the single-threaded one cannot keep up with 1 kHz topics
            self._executor = make_executor(context=self._context)
        node = rclpy.create_node(name, context=self._context)
        self._executor.add_node(node)
        self._nodes.append(node)
        return node

    def spin_until(self, condition: Callable[[], bool], timeout: float,
                   check: tuple[str, ...] | None = None) -> bool:
        """Spin the in-test nodes until ``condition()`` is true or ``timeout`` s pass.

        Processes named in ``check`` (all by default) must stay alive meanwhile.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            if self._context is not None:
                self._executor.spin_once(timeout_sec=0.01)
            else:
                time.sleep(0.01)
            self.check_alive(*(check if check is not None else ()))
        return condition()

    def spin_for(self, seconds: float, check: tuple[str, ...] | None = None) -> None:
        self.spin_until(lambda: False, seconds, check=check)

    def close(self) -> None:
        try:
            for name in reversed(list(self.processes)):   # the last started (the users) first
                self.stop(name)
            for node in self._nodes:
                node.destroy_node()
            if self._context is not None:
                self._executor.shutdown()
                self._context.try_shutdown()
        finally:
            release_domain_id(self.domain_id)
