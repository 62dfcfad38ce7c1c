"""``closed_loop`` through the real processes: graph, simulated VSeM, recorder, player, analysis.

One short run (10 s of ``bags/standing_on_toes``, closed loop with the human coupling) with the
driver's torque saturation lowered to 30 N·m, below the model's commands (~60 N·m), so the limit
is exercised. A third client on the loopback CAN bus decodes every torque frame the driver sends:
none may exceed the limit. The run's tables, figure, message counts and a re-analysis of the
recording as a plain ``ros2 bag record`` bag (no ``custom_data``) are checked.
"""
from __future__ import annotations

import json
import math
import re
import shutil
import socket
import time

import pytest
import yaml

from emg_ankle_control import processes
from emg_ankle_control.processes import Child
from rosgraph import ROOT, executable, stop_launcher
from vsem_driver.device import protocol as proto
from vsem_driver.device.transport import BusReader, open_bus

BAG = ROOT / 'bags' / 'standing_on_toes'
MAX_TORQUE = 30.0  # N*m, lowered for the run: the model asks for more
RUN_TIMEOUT_S = 120.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class TorqueFrames:
    """Every torque frame on the loopback bus, from a client connected once the server listens."""

    def __init__(self):
        self.torques: list[float] = []
        self.errors: list[Exception] = []
        self._bus = self._reader = None

    @property
    def connected(self) -> bool:
        return self._bus is not None

    def connect(self, url: str) -> None:
        self._bus = open_bus('remote', url)
        self._reader = BusReader(self._bus, self._on_frame, self.errors.append, name='monitor')

    def _on_frame(self, message, lag, received) -> None:
        try:
            frame = proto.decode(proto.Protocol(), message)
        except proto.ProtocolError:
            return
        if isinstance(frame, proto.TorqueCommand):
            self.torques.append(frame.torque)

    def close(self) -> None:
        if self._reader is not None:
            self._reader.stop()
            self._bus.shutdown()


@pytest.fixture(scope='module')
def run(module_graph, tmp_path_factory):
    """closed_loop on 10 s of standing_on_toes; yields (output dir, process, CAN torques)."""
    output = tmp_path_factory.mktemp('closed_loop')
    port = _free_port()
    env = dict(module_graph.env, EMG_ANKLE_CAN_PORT=str(port))
    monitor = TorqueFrames()
    console = output / 'closed_loop.txt'
    # a test of closed_loop itself: it runs its trial to the end
    process = Child.start('closed_loop', [
        str(executable('emg_ankle_control', 'closed_loop')), str(BAG), '--duration', '10',
        '--output', str(output), '--set', f'vsem_driver_node:safety.max_torque:={MAX_TORQUE}'],
        console, env)
    try:
        can_log = output / BAG.name / 'logs' / 'can_bus.log'
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while process.running() and time.monotonic() < deadline:
            if not monitor.connected and can_log.exists() and re.search(
                    rf'listening on ws://127\.0\.0\.1:{port}/', can_log.read_text()):
                monitor.connect(f'ws://127.0.0.1:{port}/')
            time.sleep(0.1)
        if process.running():  # too slow: fail (the finally stops it, and it its children)
            pytest.fail(f'closed_loop did not finish within {RUN_TIMEOUT_S:g} s')
        out = console.read_text()
        yield output, process.returncode, out, monitor
    finally:
        stop_launcher(process)
        monitor.close()


def test_table_json_and_figure_are_written(run):
    output, status, out, _ = run
    assert status == 0, out[-4000:]
    report = json.loads((output / 'table3.json').read_text())
    trial, = report['trials']
    assert trial['task'] == 'standing_on_toes' and trial['repetitions'] >= 1
    assert set(trial['metrics']) == {'angle', 'model_vs_intact', 'model_vs_prosthesis'}
    for metric in trial['metrics'].values():
        for key in ('nrmse', 'r2', 'nrmse_samplewise', 'r2_samplewise'):
            assert math.isfinite(metric[key]), (key, metric)
        assert metric['paper'] is not None  # Table III has the task
    markdown = (output / 'table3.md').read_text()
    assert 'Model predicted torque vs Prosthesis torque' in markdown and '0.9689' in markdown
    assert (output / 'standing_on_toes.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'closed_loop: figure:' in out


def test_nothing_lost_between_played_and_recorded(run):
    output, status, out, _ = run
    assert status == 0, out[-4000:]
    trial, = json.loads((output / 'table3.json').read_text())['trials']
    assert set(trial['played_messages']) == {'/emg/raw', '/intact/joint_states', '/intact/grf'}
    assert all(count > 0 for count in trial['played_messages'].values())
    assert trial['lost_messages'] == {topic: 0 for topic in trial['played_messages']}
    # the graph answered: one activation per EMG packet, commands and device state recorded
    recorded = trial['recorded_messages']
    assert recorded['/emg/activation'] == recorded['/emg/raw']
    assert recorded['/ankle/torque_command'] > 0 and recorded['/prosthesis/state'] > 0


def test_every_torque_frame_stays_within_the_drivers_limit(run):
    output, status, out, monitor = run
    assert status == 0, out[-4000:]
    safety = json.loads((output / 'table3.json').read_text())['trials'][0]['safety']
    assert safety['commands_above_max_torque'] > 0, 'the model must ask for more than the limit'
    # the only bus error allowed is the server's end with the graph
    assert all('closed' in str(error) for error in monitor.errors), monitor.errors
    assert len(monitor.torques) >= safety['torque_commands'] // 2, \
        f'{len(monitor.torques)} torque frames for {safety["torque_commands"]} commands'
    assert max(abs(t) for t in monitor.torques) <= MAX_TORQUE + 0.01  # 0.01 N*m = 1 LSB
    assert safety['max_abs_commanded_torque_nm'] <= MAX_TORQUE + 1e-9


def test_analyse_only_reads_a_plain_ros2_bag_record_bag(run, tmp_path):
    output, status, out, _ = run
    assert status == 0, out[-4000:]
    plain = tmp_path / 'rosbag2_recording'
    shutil.copytree(output / BAG.name / 'recording', plain)
    metadata = plain / 'metadata.yaml'
    document = yaml.safe_load(metadata.read_text())
    del document['rosbag2_bagfile_information']['custom_data']
    metadata.write_text(yaml.safe_dump(document))
    tool = str(executable('emg_ankle_control', 'closed_loop'))
    # runs to completion: nothing to stop
    refused = processes.run([tool, '--analyse-only', str(plain), '--output', str(tmp_path)],
                            capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2
    assert refused.stderr.strip() == f'error: {plain}: the recording has no emg_ankle.task: ' \
                                     'give --task'
    # runs to completion: nothing to stop
    done = processes.run([tool, '--analyse-only', str(plain), '--task', 'standing_on_toes',
                          '--output', str(tmp_path),
                          '--set', f'vsem_driver_node:safety.max_torque:={MAX_TORQUE}'],
                         capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    again = json.loads((tmp_path / 'table3.json').read_text())['trials'][0]
    first = json.loads((output / 'table3.json').read_text())['trials'][0]
    assert again['metrics'] == first['metrics']
    assert again['safety'] == first['safety']


def test_missing_bag_is_one_clear_line(child_processes, tmp_path):
    # runs to completion: nothing to stop
    result = processes.run([str(executable('emg_ankle_control', 'closed_loop')),
                            str(tmp_path / 'no_such_bag'), '--output', str(tmp_path)],
                           capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr == f'error: {tmp_path / "no_such_bag"}: not a bag directory or .mcap ' \
                            'file\n'
