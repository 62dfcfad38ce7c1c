"""The closed loop of the fault suite, its evidence, and the record of measured times to safe state.

acquisition (synthetic sit-to-stand at 1 kHz, the default 10-sample packets) -> activation ->
MSK -> driver -> simulated VSeM, with the user's leg coupled to the prosthesis (human coupling)
so the ankle stays inside its range of motion. The harness of ``test/vsem_harness.py`` records every
CAN frame as a third client; this module adds the controller nodes, ``/diagnostics`` and the
commands, and the checks every fault case shares.

Measured times go to :func:`record_time`: printed, and appended as JSON lines to the file named
by ``EMG_ANKLE_FAULT_LOG`` (``scripts/fault_table.sh`` runs the suite several times and prints
the max per case).
"""
from __future__ import annotations

import json
import os
import time

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from emg_ankle_msgs.msg import AnkleTorque
from emg_ankle_control import profiles
from rosgraph import CONFIG, DRIVER_PARAMETERS, PROBE_QOS
from rosgraph import SCHEDULING, TICK, WATCHDOG  # noqa: F401 (the suite's bounds, re-exported)
from vsem_harness import PROBE_NODE

from vsem_driver.device import protocol as proto
from vsem_driver.ros.interface import (COMMAND_PUBLISHERS_SEPARATOR, CONTROLLER_NODE,
                                       DRIVER_STATUS_NAME, KEY_COMMAND_PUBLISHERS,
                                       TOPIC_TORQUE_COMMAND)
from vsem_driver.device.safety.limits import SafetyLimits

SIM = yaml.safe_load((CONFIG / profiles.SIMULATED_DEVICE).read_text())['vsem_sim_node'][
    'ros__parameters']
LIMITS = SafetyLimits(**DRIVER_PARAMETERS['safety'])
HOST_HEARTBEAT_TIMEOUT = SIM['host_heartbeat_timeout']
STATUS_PERIOD = 1.0 / proto.Protocol().device_status.rate_hz
TORQUE_QUANTUM = proto.Protocol().scales.torque / 2
CONTROLLERS = ('emg_acquisition_node', 'activation_node', 'msk_node')
DEVICE_SIDE = ('server', 'vsem_sim_node', 'vsem_driver_node')
DRIVER_STATUS = DRIVER_STATUS_NAME
ALLOWED_PUBLISHERS = {f'/{CONTROLLER_NODE}', f'/{PROBE_NODE}'}


def record_time(case: str, seconds: float, bound: float) -> None:
    """Report a measured time to safe state (s) of a fault case, with the bound it must meet."""
    print(f'\nfault time: {case}: {1e3 * seconds:.1f} ms (bound {1e3 * bound:.0f} ms)')
    path = os.environ.get('EMG_ANKLE_FAULT_LOG')
    if path:
        with open(path, 'a') as file:
            file.write(json.dumps({'case': case, 'seconds': seconds, 'bound': bound}) + '\n')


def controller_args(*extra: str) -> tuple[str, ...]:
    """The controller nodes' arguments: the synthetic subject's model parameters (Table I with
    the MVC of the synthetic EMG the acquisition plays) and config/graph.yaml."""
    return ('--ros-args', '--params-file', str(CONFIG / profiles.MODEL_SYNTHETIC_SUBJECT),
            '--params-file', str(CONFIG / profiles.SIMULATOR.graph), *extra)


class ClosedLoop:
    """The three controller nodes started on a running :class:`vsem_harness.Vsem`."""

    def __init__(self, graph, vsem, msk_args: tuple[str, ...] = (),
                 record_commands: bool = False, emg_fault_injection: bool = False):
        self.graph, self.vsem = graph, vsem
        node = vsem.node
        self.commands: list[tuple[float, AnkleTorque]] = []
        self.diagnostics: list[tuple[float, DiagnosticArray]] = []
        # 1 kHz more for the test process, which must keep up with the frames of the bus and
        # /prosthesis/state on a loaded machine: only on request
        if record_commands:
            node.create_subscription(AnkleTorque, '/ankle/torque_command',
                                     lambda m: self.commands.append((time.monotonic(), m)),
                                     PROBE_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: self.diagnostics.append((time.monotonic(), m)), 1000)
        graph.start('emg_ankle_control', 'msk_node', *controller_args(*msk_args))
        graph.start('emg_ankle_control', 'activation_node', *controller_args())
        # sit-to-stand: the angles of the task stay inside the driver's range of motion. A
        # node-specific file, passed last: a plain -p is a wildcard that graph.yaml's
        # emg_acquisition_node section (standing_on_toes) would beat.
        # emg_fault_injection: the acquisition takes EMG faults on ~/inject_fault
        task = graph.log_dir / 'acquisition_task.yaml'
        task.write_text(yaml.safe_dump({'emg_acquisition_node': {'ros__parameters': {
            'synthetic_task': 'sit_to_stand', 'allow_fault_injection': emg_fault_injection}}}))
        graph.start('emg_ankle_control', 'emg_acquisition_node',
                    *controller_args('--params-file', str(task)))
        vsem.check = None
        self.wait_running()

    # -- state of the loop ---------------------------------------------------------------------
    def running_since(self, t: float) -> bool:
        """Since ``t`` commands become torque frames (one per command), the device reports its
        motor enabled and the driver no fault (the torque itself may round to 0 at rest)."""
        return (len(self.vsem.torque_frames(t)) > 50
                and self.vsem.states and self.vsem.last_state().enabled
                and not self.vsem.last_state().driver_fault_bits)

    def wait_running(self, timeout: float = 60.0) -> None:
        """Until the loop runs: the controllers' commands enable the motor (three Python
        processes start on two shared cores: seconds each). Nothing may stop it meanwhile: a
        fault or a stall at the start fails the test."""
        vsem = self.vsem
        assert vsem.spin_until(lambda: self.running_since(0.0) or (
            vsem.states and vsem.last_state().driver_fault_bits), timeout), self.evidence(0.0)
        vsem.assert_no_stop()

    def expect_alive(self, *dead: str) -> None:
        """From now on every process but ``dead`` must stay alive (checked while spinning)."""
        self.vsem.check = tuple(name for name in self.graph.processes if name not in dead)

    def kill(self, name: str) -> float:
        self.expect_alive(name)
        t = time.monotonic()
        self.graph.kill(name)
        return t

    # -- evidence --------------------------------------------------------------------------------
    def statuses(self, name: str, since: float = 0.0):
        return [s for t, a in self.diagnostics if t >= since for s in a.status if s.name == name]

    def counter(self, name: str, key: str, since: float = 0.0) -> int:
        """Largest value of the ``/diagnostics`` counter ``key`` of ``name`` since ``since``."""
        return max((int(kv.value) for s in self.statuses(name, since) for kv in s.values
                    if kv.key == key), default=0)

    def diagnosed(self, name: str, words: str, since: float = 0.0) -> bool:
        """A ``/diagnostics`` status of ``name`` since ``since`` says ``words``."""
        return any(words in s.message for s in self.statuses(name, since))

    def stream_stall_since(self, since: float, settle: float = 0.5) -> bool:
        """The driver rode through a stream stall (its ``/diagnostics``: "riding through: no
        ..."), a stall the load caused, since ``since``; judged after ``settle`` s more for
        its status to arrive. A case whose fault needs the motor driven at the injection
        injects again after such a stall (the rule it tests applies only while driving)."""
        self.vsem.spin(settle)
        return self.diagnosed(DRIVER_STATUS, 'riding through: no ', since)

    def wait_diagnosed(self, name: str, words: str, since: float, timeout: float = 5.0) -> None:
        assert self.vsem.spin_until(lambda: self.diagnosed(name, words, since), timeout), \
            [s.message for s in self.statuses(name)][-5:]

    def safe_state_after(self, t_onset: float, timeout: float = 2.0) -> float:
        """Time of the safe state (zero torque frame, then disable frame) after ``t_onset``."""
        vsem = self.vsem
        assert vsem.spin_until(lambda: vsem.first_safe_state_after(t_onset) is not None,
                               timeout), self.evidence(t_onset)
        return vsem.first_safe_state_after(t_onset)

    def evidence(self, since: float) -> str:
        """The harness's evidence (frames, logs) and the last ``/diagnostics`` status of every
        node with its counters: a controller node that goes quiet says why there."""
        last = {}
        for _, array in self.diagnostics:
            for status in array.status:
                last[status.name] = status
        lines = [f'{name}: level {ord(s.level) if isinstance(s.level, bytes) else s.level} '
                 f'{s.message!r} {{{", ".join(f"{kv.key}: {kv.value}" for kv in s.values)}}}'
                 for name, s in sorted(last.items())]
        return self.vsem.evidence(since) + '\n--- last /diagnostics\n' + '\n'.join(lines)

    def host_gaps(self, start: float, end: float) -> list[float]:
        """The gaps between host frames in [start, end], longest first (s): a stalled driver
        process."""
        times = [t for t, f in self.vsem.recorder.decoded(start)
                 if t <= end and isinstance(f, proto.HOST_FRAMES)]
        return sorted((b - a for a, b in zip(times, times[1:])), reverse=True)

    def host_stalls(self, start: float, end: float) -> str:
        """The three longest gaps between host frames in [start, end], as text."""
        gaps = self.host_gaps(start, end)[:3]
        return f'longest gaps between host frames: {[round(1e3 * g) for g in gaps]} ms'

    def last_command_frame(self, t_safe: float) -> float:
        """Time of the last torque frame of a command before the safe state at ``t_safe``
        (the frame before the safe state's own zero torque frame)."""
        times = [t for t, _ in self.vsem.torque_frames(t_safe - 5.0) if t <= t_safe]
        return times[-2]

    def assert_held_safe(self, t_safe: float, seconds: float = 0.5) -> None:
        """For ``seconds`` after ``t_safe``: only zero torque frames, no enable frame."""
        self.vsem.spin(seconds)
        assert all(f.torque == 0.0 for _, f in self.vsem.torque_frames(t_safe))
        assert not [f for _, f in self.vsem.recorder.of(proto.EnableCommand, t_safe) if f.enable]

    def assert_frames_within_limits(self) -> None:
        """Every torque frame on the bus so far is within ``safety.max_torque``."""
        over = [f.torque for _, f in self.vsem.torque_frames()
                if abs(f.torque) > LIMITS.max_torque + TORQUE_QUANTUM]
        assert not over, f'{len(over)} torque frames above {LIMITS.max_torque} N*m: {over[:5]}'

    def driver_sees_only_allowed_publishers(self, since: float) -> bool:
        """The driver's last ``/diagnostics`` since ``since`` lists only allowed command
        publishers: its own view of the graph, which lags this process's by up to a second
        (an enable is refused while the driver still sees an intruder)."""
        statuses = self.statuses(DRIVER_STATUS, since)
        if not statuses:
            return False
        values = {kv.key: kv.value for kv in statuses[-1].values}
        publishers = {p for p in values.get(KEY_COMMAND_PUBLISHERS, '').split(
            COMMAND_PUBLISHERS_SEPARATOR) if p}
        return publishers <= ALLOWED_PUBLISHERS

    def recover(self, timeout: float = 15.0) -> None:
        """The operator re-enables once, after the cause is gone (a fault latched): when the
        device is heard again (a state frame, a heartbeat and a status frame without fault
        bits since now) and only the allowed nodes publish commands. The enable must be
        granted and the loop must run again; nothing is retried."""
        vsem = self.vsem
        start = time.monotonic()
        if vsem.states and vsem.last_state().driver_fault_bits:
            def heard():
                statuses = vsem.recorder.of(proto.DeviceStatus, start)
                return bool(vsem.recorder.of(proto.DeviceState, start)
                            and vsem.recorder.of(proto.DeviceHeartbeat, start)
                            and statuses and not statuses[-1][1].fault_bits
                            and vsem.node.count_publishers(TOPIC_TORQUE_COMMAND) <= 2
                            and self.driver_sees_only_allowed_publishers(start))
            assert vsem.spin_until(heard, timeout), self.evidence(start)
            response = vsem.set_enabled(True)
            assert response.success, f'{response.message}\n{self.evidence(start)}'
        assert vsem.spin_until(lambda: self.running_since(start), timeout), self.evidence(start)
