"""A lab's own EMG drives the live graph, end to end, with real processes (README, "Your own lab
data"):

1. a recording shaped as an EMG amplifier exports it: raw EMG at 1920 Hz in mV, headers in a
   lab's words with the unit stated, a ``Time`` column printed to 6 decimals, no ankle angle;
2. ``calibrate --mvc-from-trial`` of it with the lab's column names;
3. ``scripts/start_graph.sh --sim`` playing it through the file source (``--set`` of
   ``source``, ``file_path``, ``file_columns``), recorded by ``bag_record`` for 60 s;
4. ``closed_loop --analyse-only`` of the recording.

The loop runs with no safe state, no fault and no stop, nothing is published on the intact
side, and the model's torque follows the EMG bursts: dorsiflexion in the tibialis anterior's,
plantarflexion in the gastrocnemius's.
"""
from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy import signal as sps

from emg_ankle_control.recordings import bagio
from emg_ankle_control.names import TOPIC_ACTIVATION, TOPIC_RAW_EMG, TOPIC_TYPES
from vsem_driver.ros.interface import (TOPIC_INTACT_JOINT_STATES, TOPIC_PROSTHESIS_STATE,
                                       TOPIC_TORQUE_COMMAND)
from vsem_driver.ros.stamps import stamp_to_ns
from emg_ankle_msgs.msg import AnkleTorque, ProsthesisState
from rosgraph import PROBE_QOS, start_launcher, stop_launcher

pytestmark = pytest.mark.timeout(300)
RATE = 1920.0                  # Hz, the amplifier's
DURATION = 30.0                # s of recording (the file source loops it)
CYCLE = 6.0                    # s: a TA burst, rest, a GAS burst, rest
TA_BURST = (1.0, 2.5)          # s within the cycle
GAS_BURST = (4.0, 5.5)
RECORD_S = 60.0
PACKET = 20                    # samples per channel per packet: 96 packets/s, one per 10.4 ms
DISCOVERY_S = 10.0             # s: the recorder's subscriptions match within this of its start
TA_HEADER = 'sEMG: upper tibialis anterior'
GAS_HEADER = 'sEMG: gastrocnemius medialis'
COLUMNS = f'emg_ta={TA_HEADER},emg_gas={GAS_HEADER}'
#: The envelope (100 ms moving average) and the activation dynamics (eq. 1) settle within this
#: after a burst's onset or end: the torque is judged from then on.
SETTLE_S = 0.4


def _burst_envelope(t: np.ndarray, burst: tuple[float, float], rng) -> np.ndarray:
    """Amplitude (mV) of one muscle: a burst per cycle, each of its own strength (50-100 % of
    the strongest, as voluntary contractions vary), 50 ms ramps, 5 µV of background."""
    phase = t % CYCLE
    strength = rng.uniform(0.5, 1.0, size=int(np.ceil(DURATION / CYCLE)))[(t // CYCLE).astype(int)]
    ramp = np.clip(np.minimum(phase - burst[0], burst[1] - phase) / 0.05, 0.0, 1.0)
    return 0.005 + 0.5 * strength * ramp


def write_lab_recording(path: Path) -> None:
    """Raw EMG as an amplifier exports it (module docstring), band-limited to 20-450 Hz."""
    rng = np.random.default_rng(31)
    t = np.arange(int(DURATION * RATE)) / RATE
    band = sps.butter(4, [20.0, 450.0], btype='bandpass', fs=RATE, output='sos')
    rows = [t]
    for burst in (TA_BURST, GAS_BURST):
        noise = sps.sosfilt(band, rng.standard_normal(t.size))
        rows.append(_burst_envelope(t, burst, rng) * noise / np.std(noise))
    table = np.column_stack(rows)
    np.savetxt(path, table, delimiter=',', fmt=['%.6f', '%.6f', '%.6f'], comments='',
               header=f'Time,{TA_HEADER} (mV),{GAS_HEADER} (mV)')


def _run(ros_graph, tool: str, *args: str) -> subprocess.CompletedProcess:
    result = ros_graph.run('emg_ankle_control', tool, *args)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    return result


def _file_phase(recording: Path) -> tuple[np.ndarray, np.ndarray]:
    """(torque, phase in the cycle of the file, s) of every recorded torque command: a command's
    stamp is the acquisition time of the EMG sample it was computed from, and packet ``q`` of
    /emg/raw starts at stream sample ``q * n``, file sample ``q * n mod length``."""
    raw = next(m.deserialize() for m in bagio.iter_messages(recording, [TOPIC_RAW_EMG]))
    n = raw.samples_per_channel
    stream_start = stamp_to_ns(raw.header.stamp) - round(raw.sequence * n * 1e9 / RATE)
    commands = [m.deserialize() for m in bagio.iter_messages(recording, [TOPIC_TORQUE_COMMAND])]
    stamps = np.array([stamp_to_ns(c.header.stamp) for c in commands], dtype=np.int64)
    torque = np.array([c.torque for c in commands])
    file_sample = np.round((stamps - stream_start) * RATE / 1e9).astype(np.int64) % int(
        DURATION * RATE)
    return torque, (file_sample / RATE) % CYCLE


def test_lab_emg_plays_through_the_live_graph(ros_graph, tmp_path):
    lab_file = tmp_path / 'S01_walk_emg.csv'
    write_lab_recording(lab_file)
    params = tmp_path / 'S01_params.yaml'
    calibration = _run(ros_graph, 'calibrate', '--mvc-from-trial', str(lab_file), '--columns',
                       COLUMNS, '--output', str(params))
    assert 'mV' in calibration.stdout, calibration.stdout   # reported in the file's unit

    log = tmp_path / 'start_graph.log'
    recording = tmp_path / 'recording'
    commands, states = [], []
    probe = ros_graph.node()
    subscriptions = [
        probe.create_subscription(AnkleTorque, TOPIC_TORQUE_COMMAND, commands.append, PROBE_QOS),
        probe.create_subscription(ProsthesisState, TOPIC_PROSTHESIS_STATE, states.append,
                                  PROBE_QOS)]
    graph = start_launcher(
        ros_graph, log, '--sim', '--params', str(params), '--log-dir', str(tmp_path / 'graph'),
        '--set', 'emg_acquisition_node:source:=file',
        '--set', f'emg_acquisition_node:file_path:={lab_file}',
        '--set', f'emg_acquisition_node:file_columns:={COLUMNS}',
        '--set', f'emg_acquisition_node:samples_per_packet:={PACKET}')
    try:
        # the loop runs by itself (autostart) once the model has the device's first angle
        assert ros_graph.spin_until(lambda: commands and states and states[-1].enabled, 30.0), \
            log.read_text()[-3000:]
        # from here on the recorder is the only observer, as in a lab's session: the probe's
        # readers go (each is one more copy of every command and state for the graph's writers
        # to send, and this process's CPU on two cores that the graph nearly fills)
        for subscription in subscriptions:
            probe.destroy_subscription(subscription)
        topics = [f'{topic}={TOPIC_TYPES[topic]}' for topic in (
            TOPIC_RAW_EMG, TOPIC_ACTIVATION, TOPIC_TORQUE_COMMAND, TOPIC_PROSTHESIS_STATE,
            TOPIC_INTACT_JOINT_STATES)]
        # ends after --duration (the ros_graph fixture stops it if it does not)
        recorder = ros_graph.start('emg_ankle_control', 'bag_record', str(recording),
                                   '--duration', str(RECORD_S), '--topics', *topics)
        recorder.process.wait(RECORD_S + 60)
        assert recorder.returncode == 0 and 'Traceback' not in recorder.text(), recorder.text()
        assert graph.running(), log.read_text()[-3000:]
    finally:
        ended = stop_launcher(graph)
    output = log.read_text(errors='replace')
    assert ended == signal.SIGINT and graph.returncode == 0, (ended, output[-3000:])
    for word in ('Traceback', 'killed', 'riding through', 'safe state:', 'ms old',
                 'late by more than'):
        assert word not in output, (word, output[-3000:])
    assert 'holds EMG without an ankle angle' in output, output[-3000:]

    counts = {topic: count for topic, (_, count) in bagio.bag_info(recording).topics.items()}
    assert counts[TOPIC_INTACT_JOINT_STATES] == 0, counts
    # every command from the first one recorded to the last: none withheld, none lost
    sequences = np.array([m.deserialize().sequence for m in
                          bagio.iter_messages(recording, [TOPIC_TORQUE_COMMAND])])
    assert np.all(np.diff(sequences) == 1), sequences[1:][np.diff(sequences) != 1]
    # 96 packets/s of 20 samples at 1920 Hz, for the 60 s but the first seconds: the recorder
    # counts its duration from its start, and its subscriptions match the graph's publishers
    # once discovery is done (seconds on two busy cores)
    assert len(sequences) >= (RECORD_S - DISCOVERY_S) * RATE / PACKET, counts
    states = [m.deserialize() for m in bagio.iter_messages(recording, [TOPIC_PROSTHESIS_STATE])]
    assert all(s.enabled and not s.safe_state and not s.driver_fault_bits
               and not s.device_fault_bits for s in states), next(
        s for s in states if not s.enabled or s.safe_state or s.driver_fault_bits
        or s.device_fault_bits)

    torque, phase = _file_phase(recording)
    ta = (phase > TA_BURST[0] + SETTLE_S) & (phase < TA_BURST[1])
    gas = (phase > GAS_BURST[0] + SETTLE_S) & (phase < GAS_BURST[1])
    rest = ((phase > TA_BURST[1] + SETTLE_S) & (phase < GAS_BURST[0])) | (
        phase > GAS_BURST[1] + SETTLE_S) | (phase < TA_BURST[0])
    assert ta.sum() > 500 and gas.sum() > 500 and rest.sum() > 500
    baseline = np.median(torque[rest])
    # the bursts move the torque each its own way, every command of them (+ dorsiflexion)
    assert np.all(torque[ta] > baseline), np.min(torque[ta]) - baseline
    assert np.all(torque[gas] < baseline), np.max(torque[gas]) - baseline
    assert np.all(torque[ta | gas] != 0.0)

    report = _run(ros_graph, 'closed_loop', '--analyse-only', str(recording), '--output',
                  str(tmp_path / 'report')).stdout
    assert 'no /intact/joint_states in the recording (EMG alone)' in report, report
    assert 'safe state 0.0 % of the time while commands came' in report, report
    summary = json.loads((tmp_path / 'report' / 'table3.json').read_text())['trials'][0]
    assert summary['safety']['loop_ran'] and summary['safety']['faults_during_commands'] == {}
    assert summary['safety']['torque_commands'] == counts[TOPIC_TORQUE_COMMAND]
    assert (tmp_path / 'report' / 'recording.png').stat().st_size > 10_000
