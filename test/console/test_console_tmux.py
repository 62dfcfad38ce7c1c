"""The real console under tmux against ``scripts/start_graph.sh --sim``: keys in, screen out.

One graph serves the module's tests, in this order (each leaves the console and the graph as the
next one needs them): live values; disarm, arm and clear as seen on the CAN bus; parameters
refused and set; two consoles and no torque publisher but msk_node; the guided MVC calibration
writing the values it showed; a recording; the graph stopped and started again; the console
hung, then killed, while the loop runs on.

The graph's EMG is the bundled MVC recording (``bags/mvc_calibration``: rest, three contractions
of each muscle, 39 s), looped by the acquisition node, so that a calibration started at any
moment finds three clear peaks per muscle; the model torque is scaled down (``torque_scale``
0.1) and the simulated leg holds the prosthesis firmly, so that the loop runs for minutes
without reaching the range of motion.

The console runs in a tmux server of its own (``tmux -L``), with the environment of the test's
ROS processes (its domain, the loopback DDS profile). Nothing is timed: every check waits for
what it looks for with a generous deadline.
"""
from __future__ import annotations

import dataclasses
import os
import re
import shlex
import shutil
import socket
import time
from pathlib import Path

import psutil
import pytest
import yaml
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import String

from emg_ankle_control import processes
from bench.probe import FrameRecorder
from emg_ankle_control import profiles
from emg_ankle_control.processes import Child
from emg_ankle_control.recordings import bagio
from emg_ankle_control.model import parameters
from rosgraph import CONFIG, ROOT, start_launcher, stop_launcher
from vsem_driver.device import protocol as proto

pytestmark = pytest.mark.timeout(300)
TMUX = shutil.which('tmux') or '/usr/bin/tmux'
WAIT_S = 60.0            # generous: a loaded 2-core machine
SCREEN_POLL_S = 0.25
COLUMNS, LINES = 160, 50
# Not passed to the console: tmux sets its own terminal.
TERMINAL_VARIABLES = {'TERM', 'TMUX', 'TMUX_PANE', 'COLUMNS', 'LINES'}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


class Session:
    """The graph (start_graph.sh), a frame recorder on its bus, consoles in tmux, a probe."""

    def __init__(self, tmp: Path, graph):
        self.tmp = tmp
        self.graph = graph
        self.params = tmp / 'msk_params.yaml'
        # MVC values far from what the calibration finds, so that writing them shows
        parameters.write_yaml(parameters.replace(
            parameters.load_yaml(CONFIG / profiles.MODEL_SYNTHETIC_SUBJECT),
            **{'emg.mvc_dorsiflexor': 1e-3, 'emg.mvc_plantarflexor': 1e-3}), self.params)
        self.socket = f'emg-ankle-console-test-{os.getpid()}'
        self.socket_path: Path | None = None
        # the test stops and restarts the graph itself (graph lost and back)
        self.script: Child | None = None
        self.recorder: FrameRecorder | None = None
        self.starts = 0
        self.probe = self.graph.node('console_test_probe')
        self.inject = self.probe.create_publisher(String, '/vsem_sim/inject_fault', 10)
        self.record_dir = tmp / 'recordings'
        self._last_capture: dict[str, tuple[float, str]] = {}
        wrapper = tmp / 'run_console.sh'
        exports = ''.join(f'export {name}={shlex.quote(value)}\n'
                          for name, value in sorted(self.graph.env.items())
                          if name not in TERMINAL_VARIABLES and '\n' not in value)
        # the screen size as the environment says (shutil.get_terminal_size, which Textual asks):
        # the same from the first frame on, whenever tmux gives the pane its size
        exports += f'export COLUMNS={COLUMNS} LINES={LINES}\n'
        wrapper.write_text(f'{exports}cd {shlex.quote(str(tmp))}\n'
                           f'console --record-dir {shlex.quote(str(self.record_dir))}\n'
                           'echo "console exited with status $?"\n'
                           'sleep 3600\n')
        self.wrapper = wrapper

    # -- the graph ---------------------------------------------------------------------------
    def start_graph(self) -> None:
        self.starts += 1
        port = _free_port()
        self.log = self.tmp / f'start_graph_{self.starts}.log'
        env = dict(self.graph.env, EMG_ANKLE_CAN_PORT=str(port))
        # the test stops and restarts the graph itself (graph lost and back)
        self.script = start_launcher(
            self.graph, self.log, '--sim', '--params', str(self.params),
            '--log-dir', str(self.tmp / f'graph_{self.starts}'),
            '--set', 'emg_acquisition_node:source:=file',
            '--set', f'emg_acquisition_node:file_path:={ROOT / "bags" / "mvc_calibration"}',
            '--set', 'msk_node:torque_scale:=0.1', env=env)
        self.recorder = FrameRecorder(f'ws://127.0.0.1:{port}/')

    def stop_graph(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        if self.script is not None:
            stop_launcher(self.script)

    def spin_until(self, condition, timeout: float = WAIT_S) -> bool:
        return self.graph.spin_until(condition, timeout)

    def frames(self, kind, since: float):
        return [frame for t, frame in self.recorder.of(kind, since)]

    # -- consoles ----------------------------------------------------------------------------
    def tmux(self, *args: str) -> str:
        # runs to completion: nothing to stop
        return processes.run([TMUX, '-L', self.socket, *args], check=True, capture_output=True,
                             text=True, timeout=30).stdout

    def open_console(self, name: str) -> None:
        self.tmux('new-session', '-d', '-s', name, '-x', str(COLUMNS), '-y', str(LINES),
                  f'bash {shlex.quote(str(self.wrapper))} {name}')
        self.socket_path = Path(self.tmux('display-message', '-p', '#{socket_path}').strip())

    def console_process(self, name: str) -> psutil.Process:
        shell = psutil.Process(int(self.tmux('display-message', '-p', '-t', name,
                                             '#{pane_pid}').strip()))
        return next(child for child in shell.children() if 'console' in ' '.join(
            child.cmdline()))

    def screen(self, name: str) -> str:
        """The pane's text, captured at most every SCREEN_POLL_S (between: the last one)."""
        now = time.monotonic()
        last = self._last_capture.get(name)
        if last is None or now - last[0] >= SCREEN_POLL_S:
            last = (now, self.tmux('capture-pane', '-p', '-t', name))
            self._last_capture[name] = last
        return last[1]

    def keys(self, name: str, *keys: str) -> None:
        self.tmux('send-keys', '-t', name, *keys)
        self._last_capture.pop(name, None)

    def wait_screen(self, name: str, pattern: str, timeout: float = WAIT_S) -> re.Match:
        """Spin until the console's screen matches ``pattern`` (a regular expression)."""
        found = []

        def shown():
            match = re.search(pattern, self.screen(name))
            if match:
                found.append(match)
            return bool(match)
        assert self.spin_until(shown, timeout), \
            f'{pattern!r} not on the screen of {name}:\n{self.screen(name)}\n{self.evidence()}'
        return found[-1]

    def evidence(self) -> str:
        logs = [f'--- {path.name}\n{path.read_text(errors="replace")[-2000:]}'
                for path in sorted(self.tmp.glob('*.log'))]
        return '\n'.join(logs)

    def close(self) -> None:
        try:
            # runs to completion: nothing to stop
            processes.run([TMUX, '-L', self.socket, 'kill-server'], capture_output=True,
                          timeout=30)
            if self.socket_path is not None:   # the server leaves its socket file behind
                self.socket_path.unlink(missing_ok=True)
        finally:
            for process in psutil.process_iter(['cmdline']):   # a recording left running
                try:
                    if 'bag_record' in ' '.join(process.info['cmdline'] or []) and \
                            process.environ().get('ROS_DOMAIN_ID') == str(self.graph.domain_id):
                        process.kill()
                except (psutil.NoSuchProcess, psutil.AccessDenied):
                    continue
            self.stop_graph()


@pytest.fixture(scope='module')
def session(module_graph, tmp_path_factory):
    session = Session(tmp_path_factory.mktemp('console'), module_graph)
    try:
        session.start_graph()
        session.open_console('one')
        # the console checks entries against the ranges of the nodes' descriptors once it has
        # read them (its action log says so, before the tests add lines to it)
        session.wait_screen('one', r'msk_node: ranges read: torque_scale \[0, 1\], max_angle_age '
                                   r'\(0, 1\] s')
        yield session
    finally:
        session.close()


MODEL_TORQUE = r'\* model\s+([+-]\d+\.\d+)'


def test_screen_shows_live_values(session):
    screen = session.wait_screen('one', r'graph: live')
    for node in ('emg_acquisition_node', 'activation_node', 'msk_node', 'vsem_driver_node'):
        session.wait_screen('one', rf'{node}\s+up')
    rate = session.wait_screen('one', r'/ankle/torque_command\s+(\d+\.\d) /s')
    first = session.wait_screen('one', MODEL_TORQUE).group(1)
    session.wait_screen('one', rf'\* model\s+(?!{re.escape(first)})[+-]\d+\.\d+')
    limits = yaml.safe_load((CONFIG / profiles.SIMULATOR.driver).read_text())[
        'vsem_driver_node']['ros__parameters']['safety']
    session.wait_screen('one', re.escape(
        f'range of motion [{limits["min_ankle_angle"]:+.2f}, {limits["max_ankle_angle"]:+.2f}], '
        f'soft margin {limits["soft_limit_margin"]:.2f}'))
    session.wait_screen('one', r'tibialis_anterior\s+quality: ok')
    session.wait_screen('one', r'EMG stamp -> torque command here: \d+\.\d ms')
    assert float(rate.group(1)) > 0, screen


def test_disarm_arm_and_clear_act_on_the_can_bus(session):
    t_disarm = time.monotonic()
    session.keys('one', 'x')
    assert session.spin_until(lambda: proto.EnableCommand(False) in session.frames(
        proto.EnableCommand, t_disarm)), session.evidence()
    session.wait_screen('one', r'DISARMED \(safe state\)')
    session.wait_screen('one', r'disarm: disabled: safe state')
    # disarmed, only zero torque goes out, whatever the model says
    t_seen = time.monotonic()
    assert session.spin_until(lambda: session.recorder.latest() > t_seen + 0.5)
    assert {f.torque for f in session.frames(proto.TorqueCommand, t_seen)} == {0.0}

    _confirmed_enable(session, 'a', r'ARM the prosthesis\?', r'arm: done')

    # a device fault: clearing is refused while the device reports it, then clears
    assert session.spin_until(lambda: session.inject.get_subscription_count() > 0)
    session.inject.publish(String(data='fault_bits:1'))
    session.wait_screen('one', r'device faults: overcurrent')
    _confirmed(session, 'c', r'Clear the latched fault')
    session.wait_screen('one', r'clear fault: REFUSED: \S')
    session.inject.publish(String(data='clear'))
    session.wait_screen('one', r'device faults: none')
    _confirmed_enable(session, 'c', r'Clear the latched fault', r'clear fault: done')


def _confirmed(session, key: str, prompt: str) -> None:
    """Press ``key`` on console one, wait for its confirmation prompt, confirm with y."""
    session.keys('one', key)
    session.wait_screen('one', prompt)
    session.keys('one', 'y')


def _confirmed_enable(session, key: str, prompt: str, done: str) -> None:
    """A confirmed action that must enable the motor: an enable frame on the bus after the key,
    the console's ``done`` line, and the screen saying ARMED. Once: a refusal or a fault is a
    failure of the test (the budget of stops nobody injected is zero)."""
    t_key = time.monotonic()
    _confirmed(session, key, prompt)
    assert session.spin_until(
        lambda: proto.EnableCommand(True) in session.frames(proto.EnableCommand, t_key)), \
        session.evidence()
    session.wait_screen('one', done)
    session.wait_screen('one', r'ARMED\s+motor enabled: True')


def _parameter(session, node: str, name: str):
    client = AsyncParameterClient(session.probe, node)
    assert session.spin_until(client.services_are_ready)
    future = client.get_parameters([name])
    assert session.spin_until(future.done)
    return parameter_value_to_python(future.result().values[0])


def _enter_parameter(session, index: str, value: str) -> None:
    session.keys('one', 'p')
    session.wait_screen('one', r'Run-time parameter to change')
    session.keys('one', index)
    session.wait_screen('one', r'new value:')
    session.keys('one', value, 'Enter')


def test_parameters_refused_as_the_node_refuses_and_set(session):
    _enter_parameter(session, '1', '1.5')
    session.wait_screen('one', r'msk_node: REFUSED: torque_scale = 1\.5 is outside \[0, 1\]')
    _enter_parameter(session, '3', '100')   # in range, but the driver reads it on configure
    session.wait_screen('one', r'safety\.max_torque = 100: REFUSED by the node: parameters are '
                               r'read on configure')
    _enter_parameter(session, '1', '0.25')
    session.wait_screen('one', r'msk_node torque_scale = 0\.25: set')
    assert _parameter(session, 'msk_node', 'torque_scale') == 0.25


def test_two_consoles_and_only_msk_node_commands_torque(session):
    session.open_console('two')
    try:
        session.wait_screen('two', r'graph: live')
        session.wait_screen('two', r'vsem_driver_node\s+up')
        def consoles():
            return [n for n in session.probe.get_node_names() if n.startswith('operator_console')]
        assert session.spin_until(lambda: len(consoles()) == 2), session.probe.get_node_names()
        publishers = session.probe.get_publishers_info_by_topic('/ankle/torque_command')
        assert [p.node_name for p in publishers] == ['msk_node']
        for name in consoles():   # none of its own: only the one every rclpy node has
            topics = {topic for topic, _ in
                      session.probe.get_publisher_names_and_types_by_node(name, '/')}
            assert topics == {'/parameter_events'}, topics
        # what the driver itself sees (its diagnostics, on both screens)
        for console in ('one', 'two'):
            session.wait_screen(console, r'torque publishers: /msk_node(?!,)\s')
    finally:
        session.tmux('kill-session', '-t', 'two')


MVC_FOUND = r'found: {} (\S+) V \(now 0\.001 V\)'


def test_calibration_writes_the_values_it_showed(session):
    before = parameters.load_yaml(session.params)
    session.keys('one', 'm')
    session.wait_screen('one', r'Start an MVC calibration')
    session.keys('one', 'y')
    session.wait_screen('one', r'TIBIALIS ANTERIOR 1/3')
    session.wait_screen('one', r'DISARMED')   # the calibration disarmed first
    ta = session.wait_screen('one', MVC_FOUND.format('tibialis anterior'), timeout=180.0)[1]
    gas = session.wait_screen('one', MVC_FOUND.format('gastrocnemius'))[1]
    session.wait_screen('one', r'not applied \(measure_only\)')
    # shown, not yet written nor applied
    assert parameters.load_yaml(session.params) == before
    assert _parameter(session, 'activation_node', 'emg.mvc_dorsiflexor') == \
        before.emg.mvc_dorsiflexor
    session.keys('one', 'w')
    session.wait_screen('one', r'calibration: written to')
    written = parameters.load_yaml(session.params)
    assert (f'{written.emg.mvc_dorsiflexor:.6g}', f'{written.emg.mvc_plantarflexor:.6g}') == \
        (ta, gas)
    assert dataclasses.replace(written, emg=before.emg) == before   # nothing else changed
    assert _parameter(session, 'activation_node', 'emg.mvc_dorsiflexor') == \
        written.emg.mvc_dorsiflexor
    assert _parameter(session, 'activation_node', 'emg.mvc_plantarflexor') == \
        written.emg.mvc_plantarflexor


def test_recording_holds_the_session(session):
    session.keys('one', 'r')
    session.wait_screen('one', r'Trial name')
    session.keys('one', 'trial_one', 'Enter')
    session.wait_screen('one', r'REC trial_one \d+ s')   # bag_record is on the graph
    # bag_record subscribes to the topics as it discovers them (seconds on a loaded machine):
    # the window starts once it is subscribed to every stream the test reads back
    streams = ('/emg/raw', '/ankle/torque_command', '/prosthesis/state', '/diagnostics')
    assert session.spin_until(lambda: all(
        any(info.node_name == 'bag_record'
            for info in session.probe.get_subscriptions_info_by_topic(topic))
        for topic in streams)), 'bag_record did not subscribe to the streams'
    t_start = time.monotonic()
    # six seconds of the session; the bag holds at least two of each stream of the loop (its
    # own stamps say so below)
    session.spin_until(lambda: time.monotonic() > t_start + 6.0, timeout=10.0)
    (session.tmp / 'screen_recording.txt').write_text(session.screen('one'))  # README's picture
    session.keys('one', 'r')
    session.wait_screen('one', r'bag_record exited with 0: bag_record: wrote')
    # its own recording is over (no "REC trial_one"); "another bag_record" is shown while the ROS
    # graph still lists a bag_record node: a fresh-clone run saw one listed for over a minute
    # after the console's own bag_record had exited with 0
    session.wait_screen('one', r'recording: (off|on \(another bag_record on the graph\))')
    assert not re.search(r'REC trial_one', session.screen('one'))
    bag = session.record_dir / 'trial_one'
    info = bagio.bag_info(bag)
    stamps: dict[str, list[int]] = {}
    for message in bagio.iter_messages(bag, ['/emg/raw', '/ankle/torque_command',
                                             '/prosthesis/state', '/diagnostics']):
        stamps.setdefault(message.topic, []).append(message.timestamp)
    assert set(stamps) == {'/emg/raw', '/ankle/torque_command', '/prosthesis/state',
                           '/diagnostics'}, info
    for topic in ('/emg/raw', '/ankle/torque_command', '/prosthesis/state'):
        times = stamps[topic]
        assert (max(times) - min(times)) * 1e-9 > 2.0, (topic, len(times))
    assert info.message_count > 1000


def test_graph_lost_and_back(session):
    session.stop_graph()
    session.wait_screen('one', r'GRAPH LOST: no message for \d+\.\d s')
    session.wait_screen('one', r'vsem_driver_node\s+MISSING')
    session.start_graph()
    session.wait_screen('one', r'graph: live')
    for node in ('emg_acquisition_node', 'activation_node', 'msk_node', 'vsem_driver_node'):
        session.wait_screen('one', rf'{node}\s+up')
    session.wait_screen('one', r'range of motion \[-0\.52, \+0\.35\]')


def _disarms(session) -> int:
    return session.log.read_text().count('set_enabled(False)')


def _loop_runs_on(session, since: float, disarms: int) -> None:
    """Three seconds of torque frames after ``since``, not all zero, and nobody disarmed.

    (A stall of the loaded machine may put the driver in its safe state for a moment and ride
    through: that is the loop's own business, so the disable frames are not counted; what the
    console could do, a set_enabled(False), the driver logs: ``disarms`` before ``since``.)
    """
    assert session.spin_until(lambda: session.recorder.latest() > since + 3.0)
    torques = [f.torque for f in session.frames(proto.TorqueCommand, since)]
    assert len(torques) > 100 and any(torque != 0.0 for torque in torques), session.evidence()
    assert _disarms(session) == disarms
    assert session.script.running(), session.evidence()


def test_a_hung_or_killed_console_leaves_the_loop_running(session):
    session.keys('one', 'a')
    session.wait_screen('one', r'ARM the prosthesis\?')
    session.keys('one', 'y')
    session.wait_screen('one', r'ARMED\s+motor enabled: True')
    console = session.console_process('one')
    t_hung, disarms = time.monotonic(), _disarms(session)
    console.suspend()   # SIGSTOP: a console that hangs
    _loop_runs_on(session, t_hung, disarms)
    t_kill = time.monotonic()
    console.kill()
    session.wait_screen('one', r'console exited with status')
    _loop_runs_on(session, t_kill, disarms)
