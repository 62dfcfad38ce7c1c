"""Live benchmark: the node graph at 1 kHz on the simulated VSeM, beside a bare rclpy relay chain.

Graph run: ``scripts/start_graph.sh --sim`` on a ROS domain of its own (loopback discovery):
synthetic EMG acquisition -> activation -> MSK -> driver -> simulated VSeM over the loopback CAN
bus, with ``--set`` for the sample rate and packet size, the driver's
``publish_command_latency``, the synthetic subject's sit-to-stand on the simulated person of
``config/sim/person.yaml`` and device / watchdog timeouts of 1 s (``BENCH_TIMEOUTS``). A probe
in this process subscribes:

- ``/vsem_driver_node/command_latency`` (``CommandLatency``): per torque frame written, its
  command's sequence number and the seconds from the ``AnkleTorque`` stamp (acquisition time of
  the packet's last EMG sample) to the return of ``bus.send()`` of the frame;
- ``/emg/raw`` and ``/ankle/torque_command``: sequence gaps (lost packets / withheld commands),
  and which torque commands stamped in the window got their frame (by sequence number).

CPU per process: ``psutil`` CPU time over the measured window / wall time (100 % = one core);
the driver's figure includes its state-relay child process.

Bare run: the four processes of :mod:`bench.relay` (same message types and
sizes, executor and QoS), measured by the same probe on ``/bench/...``.

Real-time runs (``realtime``): the graph with ``start_graph.sh --realtime PRIORITY`` (its four
control nodes raised to SCHED_FIFO once the graph is up, the simulated hardware not) and the
bare chain's four processes raised the same way once their stream runs (:func:`raise_to_fifo`):
the same scheduling for both chains (docs/realtime.md).

Every run is bounded: the processes get a lifetime, and are stopped (SIGINT, then SIGTERM and
SIGKILL: :mod:`emg_ankle_control.processes`) at the end of the window.
"""
from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import psutil
import yaml

from emg_ankle_control import dds, profiles, resources
from emg_ankle_control.processes import GRAPH_STOP_WAITS_S, Child, ProcessError, stop
from emg_ankle_control.names import EMG_ACQUISITION_NODE, GRAPH_NODES, TOPIC_RAW_EMG
from vsem_driver.ros.interface import (DRIVER_NODE, SAFETY_PARAMETER_GROUP, SIM_NODE, STREAM_QOS,
                                       TOPIC_COMMAND_LATENCY, TOPIC_TORQUE_COMMAND, driver_name)
from vsem_driver.ros.stamps import stamp_to_ns
from vsem_driver.device.reader_timing import parse_timing_text

from . import relay
from .can_transport import BUS_SERVER
from .figures import Figure, scheduling_of
from .relay import LATENCY_TOPIC, hop_topic

#: The simulated hardware (the CPU target counts the control processes, GRAPH_NODES, apart).
HARDWARE = (SIM_NODE, BUS_SERVER)
RELAY_STAGES = relay.STAGES
#: The topic prefix of the bare relay chain (``relay --prefix``).
RELAY_PREFIX = relay.DEFAULT_PREFIX
#: The synthetic task of the benchmark, sit-to-stand (intact ankle 0.04-0.27 rad), on the
#: simulated person of config/sim/person.yaml, which start_graph.sh --sim passes: the one person
#: of the demo and the tests, within the driver's configured range of motion.
BENCH_TASK = {f'{EMG_ACQUISITION_NODE}:synthetic_task': 'sit_to_stand'}
#: Device and watchdog timeouts of the benchmark, s (config: 0.1-0.2 s), and the longest wait for
#: the command publisher's node name (0.5 s). A stall of a few hundred ms on a shared CPU would
#: otherwise latch a fault and stop the torque frames for the rest of the run; with these, a
#: stall shows as latency (the max) instead.
BENCH_TIMEOUTS = {f'{DRIVER_NODE}:command_publisher_grace': '5.0',
                  f'{DRIVER_NODE}:{SAFETY_PARAMETER_GROUP}.command_timeout': '1.0',
                  f'{DRIVER_NODE}:{SAFETY_PARAMETER_GROUP}.device_heartbeat_timeout': '1.0',
                  f'{DRIVER_NODE}:{SAFETY_PARAMETER_GROUP}.state_timeout': '1.0',
                  f'{DRIVER_NODE}:{SAFETY_PARAMETER_GROUP}.ride_through_max_stall': '5.0',
                  f'{SIM_NODE}:host_heartbeat_timeout': '1.0'}
WARMUP_S = 3.0
DRAIN_S = 2.0
#: s the measurement waits at most, after its window, for the graph to catch up with it (a
#: command stamped after the window's end); the graph lags seconds behind on a loaded machine
CATCH_UP_TIMEOUT_S = 60.0
START_TIMEOUT_S = 45.0
#: ROS domain of the benchmark (the tests use 1-100, scripts/demo.sh 101); $EMG_ANKLE_BENCH_DOMAIN
#: (:data:`DOMAIN_ENV`) overrides it.
DEFAULT_DOMAIN = 102
DOMAIN_ENV = 'EMG_ANKLE_BENCH_DOMAIN'
#: SCHED_FIFO priority of the real-time runs (docs/realtime.md: below a PREEMPT_RT kernel's
#: interrupt threads, 50)
REALTIME_PRIORITY = 40


def realtime_refusal(priority: int = REALTIME_PRIORITY) -> str:
    """Why this process may not start SCHED_FIFO processes at ``priority`` ('' if it may)."""
    try:
        # runs to completion: nothing to stop
        permitted = subprocess.run(['chrt', '--fifo', str(priority), 'true'],
                                   capture_output=True).returncode == 0
    except FileNotFoundError:
        return 'chrt (util-linux) is not installed'
    if permitted:
        return ''
    return (f'SCHED_FIFO priority {priority} is not permitted for this user (rtprio limit '
            f'{resource.getrlimit(resource.RLIMIT_RTPRIO)[0]}, no CAP_SYS_NICE: docs/realtime.md)')


def raise_to_fifo(processes, priority: int) -> None:
    """Every thread of each of ``processes`` to SCHED_FIFO ``priority`` (what ``chrt --fifo
    --all-tasks --pid`` does; ``start_graph.sh --realtime`` raises the graph's control nodes so
    once they are up: an interpreter started under SCHED_FIFO keeps the normal processes off the
    CPU while it starts, docs/realtime.md)."""
    for process in processes:
        for task in Path(f'/proc/{process.pid}/task').iterdir():
            os.sched_setscheduler(int(task.name), os.SCHED_FIFO, os.sched_param(priority))


def bench_domain(default: int = DEFAULT_DOMAIN) -> int:
    """The ROS domain of a benchmark's processes: ``$EMG_ANKLE_BENCH_DOMAIN``, else ``default``."""
    return int(os.environ.get(DOMAIN_ENV, default))


@dataclass
class Topics:
    """Topic names a run is measured on."""

    raw: str
    command: str
    latency: str


GRAPH_TOPICS = Topics(TOPIC_RAW_EMG, TOPIC_TORQUE_COMMAND, driver_name(TOPIC_COMMAND_LATENCY))
BARE_TOPICS = Topics(hop_topic(RELAY_PREFIX, 0), hop_topic(RELAY_PREFIX, 2),
                     f'{RELAY_PREFIX}/{LATENCY_TOPIC}')


@dataclass
class Recording:
    """What the probe received: (sequence, stamp ns, receipt ns) rows and latency rows."""

    raw: list = field(default_factory=list)
    command: list = field(default_factory=list)
    latency: list = field(default_factory=list)  # (sequence, latency s, receipt ns)


class Probe:
    """An rclpy node of this process on the run's domain, recording the measured topics."""

    def __init__(self, domain_id: int, topics: Topics) -> None:
        import rclpy
        from rclpy.context import Context
        from emg_ankle_msgs.msg import AnkleTorque, CommandLatency, EmgSamples
        from vsem_driver.ros.runtime import make_executor
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('bench_probe', context=self.context)
        self.executor = make_executor(context=self.context)
        self.executor.add_node(self.node)
        self.clock = self.node.get_clock()
        self.recording = Recording()
        self.topics = topics

        self.samples_per_packet: set[int] = set()

        def stamped(rows):
            def callback(msg):
                rows.append((msg.sequence, stamp_to_ns(msg.header.stamp),
                             self.clock.now().nanoseconds))
            return callback

        record_raw = stamped(self.recording.raw)

        def raw(msg):
            self.samples_per_packet.add(msg.samples_per_channel)
            record_raw(msg)

        def latency(msg):
            self.recording.latency.append((msg.sequence, msg.latency,
                                           self.clock.now().nanoseconds))

        self.node.create_subscription(EmgSamples, topics.raw, raw, STREAM_QOS.profile())
        self.node.create_subscription(AnkleTorque, topics.command,
                                      stamped(self.recording.command), STREAM_QOS.profile())
        self.node.create_subscription(CommandLatency, topics.latency, latency,
                                      STREAM_QOS.profile())

    def nodes_on_domain(self) -> list[str]:
        return [name for name, _ in self.node.get_node_names_and_namespaces()
                if name != 'bench_probe']

    def spin(self, seconds: float, until=None, alive=None) -> bool:
        """Spin for ``seconds`` or until ``until()``; False if ``alive()`` turns false."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if until is not None and until():
                return True
            if alive is not None and not alive():
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return until is None or until()

    def close(self) -> None:
        self.node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


def _cpu_seconds(process: psutil.Process) -> float:
    """User + system CPU s of ``process``; 0 for one that has ended meanwhile."""
    try:
        times = process.cpu_times()
    except psutil.Error:
        return 0.0
    return times.user + times.system


class _Cpu:
    """CPU seconds of named processes, their children included (the driver's state relay),
    between ``start()`` and ``stop()``."""

    def __init__(self, processes: dict[str, psutil.Process]) -> None:
        self.processes = processes

    def _times(self) -> dict[str, float]:
        times = {}
        for name, process in self.processes.items():
            try:
                own = process.cpu_times()
                children = process.children(recursive=True)
            except psutil.Error:
                times[name] = float('nan')
                continue
            times[name] = own.user + own.system + sum(map(_cpu_seconds, children))
        return times

    def start(self) -> None:
        self._start, self._t0 = self._times(), time.monotonic()

    def stop(self) -> dict[str, float]:
        end, wall = self._times(), time.monotonic() - self._t0
        return {name: 100.0 * (end[name] - self._start[name]) / wall for name in end}


def graph_processes(root_pid: int) -> dict[str, psutil.Process]:
    """The node processes started by start_graph.sh (``root_pid``), by node name."""
    found = {}
    for child in psutil.Process(root_pid).children(recursive=True):
        try:
            cmdline = child.cmdline()
        except psutil.Error:
            continue
        for name in GRAPH_NODES + HARDWARE:
            if any(Path(part).name == name for part in cmdline[:2]):
                found[name] = child
    return found


def environment(domain_id: int) -> dict:
    """The environment of a benchmark's processes: loopback DDS on ``domain_id``."""
    env = dds.loopback_environment(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')
    return env


@dataclass
class RunResult:
    """One measured run: latencies (s), loss counts, CPU per process (% of one core) and each
    process's scheduling policy."""

    label: str
    seconds: float
    latency: np.ndarray
    raw_gaps: int
    command_gaps: int
    commands: int
    frames: int
    #: commands stamped in the window whose torque frame never came (by sequence number)
    commands_without_frame: int
    cpu: dict
    stages: dict
    problems: list
    scheduling: dict = field(default_factory=dict)
    #: by node (driver, simulator): the stop line of vsem_driver.device.reader_timing, start to stop
    reader_timing: dict = field(default_factory=dict)

    def summary(self) -> dict:
        ms = 1e3 * self.latency
        percentile = (lambda q: float(np.percentile(ms, q))) if ms.size else (lambda q: np.nan)
        return {'label': self.label, 'seconds': self.seconds, 'frames': self.frames,
                'commands': self.commands, 'latency_ms': {
                    'p50': percentile(50), 'p99': percentile(99),
                    'max': float(ms.max()) if ms.size else np.nan},
                'lost_emg_packets': self.raw_gaps, 'lost_commands': self.command_gaps,
                'commands_without_frame': self.commands_without_frame,
                'cpu_percent': self.cpu, 'scheduling': self.scheduling, 'stages_ms': self.stages,
                'reader_timing': self.reader_timing, 'problems': self.problems}


def _commands_and_frames(command_rows: list, latency_rows: list,
                         window: tuple[int, int]) -> tuple[int, list, int]:
    """The commands stamped in ``window`` (ns), the (latency s, receipt ns) of their torque
    frames, matched by sequence number, and how many of those commands have no frame (>= 0)."""
    sequences = {seq for seq, stamp, _ in command_rows if window[0] <= stamp < window[1]}
    frames = [(value, receipt) for seq, value, receipt in latency_rows if seq in sequences]
    framed = {seq for seq, _, _ in latency_rows if seq in sequences}
    return len(sequences), frames, len(sequences - framed)


def _gaps(rows: list, window: tuple[int, int]) -> int:
    """Sequence numbers missing between the first and last row stamped within ``window``."""
    sequences = sorted({seq for seq, stamp, _ in rows if window[0] <= stamp < window[1]})
    if len(sequences) < 2:
        return 0
    return (sequences[-1] - sequences[0] + 1) - len(sequences)


def _measure(probe: Probe, label: str, seconds: float, processes: dict[str, psutil.Process],
             alive, samples_per_packet: int, when_running=None) -> RunResult:
    """Wait for the latency stream, call ``when_running()``, warm up, and measure ``seconds``."""
    problems = []
    recording = probe.recording
    if not probe.spin(START_TIMEOUT_S, until=lambda: len(recording.latency) > 100, alive=alive):
        problems.append(f'no {probe.topics.latency} messages within {START_TIMEOUT_S:g} s')
    if when_running is not None:
        when_running()
    probe.spin(WARMUP_S, alive=alive)
    scheduling = {name: scheduling_of(process.pid) for name, process in processes.items()}
    cpu = _Cpu(processes)
    cpu.start()
    start = probe.clock.now().nanoseconds
    running = probe.spin(seconds, alive=alive)
    end = probe.clock.now().nanoseconds
    usage = cpu.stop()
    if not running:
        problems.append('a process of the run stopped during the measurement')
    expected = samples_per_packet
    if probe.samples_per_packet != {expected}:
        problems.append(f'EMG packets of {sorted(probe.samples_per_packet)} samples, expected '
                        f'{expected}: the run is not valid')
    for topic in (probe.topics.raw, probe.topics.command):
        if probe.node.count_publishers(topic) > 1:
            problems.append(f'{probe.node.count_publishers(topic)} publishers on {topic}: another '
                            f'graph shares the ROS domain, the run is not valid')
    # let the messages of the window's last packets arrive: the graph and the probe may lag the
    # stamps by seconds on a busy CPU, so the wait follows the command stream past the window
    if not probe.spin(CATCH_UP_TIMEOUT_S, alive=alive,
                      until=lambda: recording.command and recording.command[-1][1] >= end):
        problems.append(f'no command stamped after the window within {CATCH_UP_TIMEOUT_S:g} s')
    probe.spin(DRAIN_S, alive=alive)
    window = (start, end)
    commands, frames_in, without_frame = _commands_and_frames(recording.command,
                                                              recording.latency, window)
    latency = np.array([value for value, _ in frames_in])
    stages = {}
    for name, rows in (('stamp_to_raw_at_probe', recording.raw),
                       ('stamp_to_command_at_probe', recording.command)):
        delays = np.array([(receipt - stamp) * 1e-6 for _, stamp, receipt in rows
                           if window[0] <= stamp < window[1]])
        if delays.size:
            stages[name] = {'p50': float(np.percentile(delays, 50)),
                            'p99': float(np.percentile(delays, 99))}
    if commands and not frames_in and not problems:
        # an overloaded graph: its commands are so late that no frame of the window's came in
        lag = stages['stamp_to_command_at_probe']['p50'] * 1e-3
        problems.append(f'{commands} commands stamped in the window, none of their torque frames '
                        f'came in: the graph ran {lag:.1f} s behind its acquisition clock '
                        f'(stamp -> command, p50), it lacks CPU')
    return RunResult(label, (window[1] - window[0]) * 1e-9, latency,
                     _gaps(recording.raw, window), _gaps(recording.command, window), commands,
                     len(frames_in), without_frame, usage, stages, problems, scheduling)


def reader_timing(node_logs: Path) -> dict:
    """The reader timing the driver and the simulator printed when they stopped
    (:func:`vsem_driver.device.reader_timing.timing_text`), from their logs in ``node_logs``; a node
    that printed none is left out (it did not stop cleanly)."""
    timing = {}
    for node in (DRIVER_NODE, SIM_NODE):
        log = node_logs / f'{node}.log'
        values = parse_timing_text(log.read_text(errors='replace')) if log.exists() else None
        if values is not None:
            timing[node] = values
    return timing


def _bench_graph_file(path: Path, rate: float, samples_per_packet: int) -> Path:
    """The simulator profile's graph file with the acquisition's sample rate and packet size,
    written to ``path``."""
    graph = yaml.safe_load((resources.config_dir() / profiles.SIMULATOR.graph).read_text())
    acquisition = graph[EMG_ACQUISITION_NODE]['ros__parameters']
    acquisition['sample_rate'] = float(rate)
    acquisition['samples_per_packet'] = int(samples_per_packet)
    path.write_text(yaml.safe_dump(graph, sort_keys=False))
    return path


def _scheduling_text(realtime: int | None) -> str:
    """', SCHED_FIFO <priority>' for a real-time run, '' for normal scheduling."""
    return f', SCHED_FIFO {realtime}' if realtime else ''


def _label(chain: str, rate: float, samples_per_packet: int, realtime: int | None) -> str:
    return f'{chain} {rate:g} Hz x{samples_per_packet}{_scheduling_text(realtime)}'


def run_graph(seconds: float, rate: float = 1000.0, samples_per_packet: int = 1,
              domain_id: int | None = None, log_dir: Path | None = None,
              realtime: int | None = None) -> RunResult:
    """The graph with the simulated VSeM (module docstring), measured for ``seconds``;
    ``realtime``: the control nodes' SCHED_FIFO priority (None: normal scheduling)."""
    domain_id = domain_id or bench_domain()
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='emg_ankle_bench_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    label = _label('graph', rate, samples_per_packet, realtime)
    graph_file = _bench_graph_file(log_dir / f'{label.replace(" ", "_")}.graph.yaml', rate,
                                   samples_per_packet)
    settings = {
        f'{DRIVER_NODE}:publish_command_latency': 'true',
        **BENCH_TASK,
        **BENCH_TIMEOUTS,
    }
    node_logs = log_dir / label.replace(' ', '_')
    command = [str(resources.start_graph_script()), '--sim', '--graph', str(graph_file),
               '--log-dir', str(node_logs)]
    for key, value in settings.items():
        command += ['--set', f'{key}:={value}']
    if realtime:
        command += ['--realtime', str(realtime)]
    probe = Probe(domain_id, GRAPH_TOPICS)
    try:
        busy = probe.spin(1.5, until=lambda: bool(probe.nodes_on_domain()))
        if busy:
            raise RuntimeError(f'ROS domain {domain_id} is in use ({probe.nodes_on_domain()}): '
                               f'set {DOMAIN_ENV} to a free one')
        graph = Child.start('start_graph.sh', command, log_dir / f'{label.replace(" ", "_")}.out',
                            environment(domain_id))
        try:
            try:
                graph.wait_ready('graph up', START_TIMEOUT_S, tick=lambda: probe.spin(0.05))
            except ProcessError as error:
                raise RuntimeError(f'the graph did not come up: {error}: '
                                   f'{graph.text()[-2000:]}') from None
            processes = graph_processes(graph.pid)
            result = _measure(probe, label, seconds, processes, alive=graph.running,
                              samples_per_packet=samples_per_packet)
            # faults of the driver up to the end of the measurement (not of the shutdown)
            result.problems += sorted(set(re.findall(r'safe state: [^\n]*', graph.text())))[:5]
        finally:
            graph.stop(GRAPH_STOP_WAITS_S)   # SIGINT: start_graph.sh stops its nodes
        result.reader_timing = reader_timing(node_logs)
        return result
    finally:
        probe.close()


def run_bare_chain(seconds: float, rate: float = 1000.0, samples_per_packet: int = 1,
                   domain_id: int | None = None, realtime: int | None = None) -> RunResult:
    """The four relay processes of :mod:`.relay`, measured like the graph; ``realtime``: their
    SCHED_FIFO priority (None: normal scheduling)."""
    domain_id = domain_id or bench_domain()
    label = _label('bare chain', rate, samples_per_packet, realtime)
    lifetime = START_TIMEOUT_S + WARMUP_S + seconds + 20.0
    probe = Probe(domain_id, BARE_TOPICS)
    log_dir = Path(tempfile.mkdtemp(prefix='emg_ankle_bench_'))
    started: list[Child] = []
    try:
        if probe.spin(1.5, until=lambda: bool(probe.nodes_on_domain())):
            raise RuntimeError(f'ROS domain {domain_id} is in use ({probe.nodes_on_domain()}): '
                               f'set {DOMAIN_ENV} to a free one')
        # downstream first, so the chain is connected when the source starts
        for stage in reversed(RELAY_STAGES):
            started.append(Child.start(
                f'relay_{stage}', [sys.executable, '-m', relay.__name__, stage, '--prefix',
                                   RELAY_PREFIX, '--rate', str(rate), '--samples-per-packet',
                                   str(samples_per_packet), '--lifetime', str(lifetime)],
                log_dir / f'relay_{stage}.log', environment(domain_id)))
            if stage == 'activation':
                probe.spin(1.0)
        processes = {child.name: psutil.Process(child.pid) for child in started}
        # raised once running, as start_graph.sh --realtime raises the graph's control nodes
        return _measure(probe, label, seconds, processes,
                        alive=lambda: all(child.running() for child in started),
                        samples_per_packet=samples_per_packet,
                        when_running=(lambda: raise_to_fifo(processes.values(), realtime))
                        if realtime else None)
    finally:
        stop({child.name: child.pid for child in started})   # all at once
        for child in started:
            child.stop()   # reaped
        probe.close()


def _latency_figures(prefix: str, run: RunResult, note: str) -> list[Figure]:
    s = run.summary()
    lat = s['latency_ms']
    return [
        Figure(f'{prefix}.latency_p50', lat['p50'], 'ms', None, note),
        Figure(f'{prefix}.latency_p99', lat['p99'], 'ms', '<= 2', note),
        Figure(f'{prefix}.latency_max', lat['max'], 'ms', '<= 10', note),
        Figure(f'{prefix}.lost_emg_packets', s['lost_emg_packets'], 'packets', '<= 0',
               'sequence gaps on /emg/raw at the probe'),
        Figure(f'{prefix}.lost_commands', s['lost_commands'], 'commands', '<= 0',
               'sequence gaps on /ankle/torque_command at the probe'),
        Figure(f'{prefix}.commands_without_frame', s['commands_without_frame'], 'commands',
               '<= 0', 'torque commands stamped in the window whose torque frame was never '
               'written (matched by sequence)'),
    ]


def _cpu(run: RunResult, names) -> float:
    return float(sum(run.cpu.get(name, np.nan) for name in names))


class Comparison(NamedTuple):
    """A graph run and the bare-chain run it is measured against (run keys of :func:`run`), at
    1 kHz with ``samples_per_packet``; ``realtime``: their SCHED_FIFO priority (None: normal)."""

    graph: str
    bare: str
    samples_per_packet: int
    realtime: int | None


#: The measured configurations of the live figures, by figure prefix; the real-time pair runs only
#: where this user may use SCHED_FIFO.
COMPARISONS = {
    'live.x1': Comparison('graph_1', 'bare_1', 1, None),
    'live.x10': Comparison('graph_10', 'bare_10', 10, None),
    'live.x10_realtime': Comparison('graph_10_realtime', 'bare_10_realtime', 10,
                                    REALTIME_PRIORITY),
}


def run(seconds: float = 60.0, scaling_seconds: float = 20.0, progress=print
        ) -> tuple[list[Figure], dict]:
    """All live runs, one after the other: graph and bare chain with 1 and 10 samples per packet
    at 1 kHz, both again with 10 under SCHED_FIFO :data:`REALTIME_PRIORITY` (if permitted), then
    the graph at 2 and 4 kHz (1 sample per packet) for the CPU scaling."""
    refusal = realtime_refusal()
    if refusal:
        progress(f'live: the real-time runs are skipped: {refusal}')
    plan = [(key, runner, seconds, 1000.0, comparison.samples_per_packet, comparison.realtime)
            for comparison in COMPARISONS.values() if not (comparison.realtime and refusal)
            for key, runner in ((comparison.graph, run_graph), (comparison.bare, run_bare_chain))]
    plan += [(f'graph_{rate:g}', run_graph, scaling_seconds, rate, 1, None)
             for rate in (2000.0, 4000.0)]
    runs = {}
    for key, runner, duration, rate, packet, realtime in plan:
        progress(f'live: {key}: {rate:g} Hz, {packet} sample(s) per message'
                 f'{_scheduling_text(realtime)}, {duration:g} s')
        started = time.monotonic()
        runs[key] = runner(duration, rate, packet, realtime=realtime)
        summary = runs[key].summary()
        progress(f'  latency {summary["latency_ms"]}, lost {summary["lost_emg_packets"]} / '
                 f'{summary["lost_commands"]}, commands - frames '
                 f'{summary["commands_without_frame"]}, {time.monotonic() - started:.0f} s')
        for problem in summary['problems']:
            progress(f'  problem: {problem}')
    details = {key: run.summary() for key, run in runs.items()}
    if refusal:
        details['realtime_skipped'] = refusal
    return figures_from_runs(runs), details


def figures_from_runs(runs: dict[str, RunResult]) -> list[Figure]:
    """The live figures from the runs of :func:`run` (keys ``graph_1``, ``bare_1``,
    ``graph_10``, ``bare_10``, optionally ``graph_10_realtime`` and ``bare_10_realtime``,
    ``graph_2000``, ``graph_4000``)."""
    figures = []
    for name, comparison in COMPARISONS.items():
        if comparison.graph not in runs:
            continue
        graph, bare = runs[comparison.graph], runs[comparison.bare]
        packet = comparison.samples_per_packet
        scheduling = _scheduling_text(comparison.realtime)
        figures += _latency_figures(
            name, graph, f'acquisition stamp -> bus.send() returned, 1 kHz, {packet} sample(s)'
                         f'/message{scheduling}, {graph.seconds:.0f} s')
        figures.append(Figure(f'{name}.bare_chain_latency_p99',
                              bare.summary()['latency_ms']['p99'], 'ms', None,
                              f'4 bare rclpy relay processes, same messages, executor, QoS'
                              f'{scheduling}'))
        figures.append(Figure(f'{name}.overhead_p99_graph_over_bare',
                              graph.summary()['latency_ms']['p99']
                              / bare.summary()['latency_ms']['p99'], 'ratio', '<= 1.5',
                              'graph p99 / bare chain p99, same run'))
        figures.append(Figure(f'{name}.overhead_max_graph_over_bare',
                              graph.summary()['latency_ms']['max']
                              / bare.summary()['latency_ms']['max'], 'ratio', '<= 2',
                              'graph max / bare chain max, same run'))
        for node, who in ((DRIVER_NODE, 'driver'), (SIM_NODE, 'simulator')):
            timing = graph.reader_timing.get(node, {})
            for statistic, target in (('p99', '<= 5'), ('max', '<= 20')):
                figures.append(Figure(
                    f'{name}.reader_lag_{statistic}_{who}',
                    timing.get(f'reader_lag_{statistic}_ms', np.nan), 'ms', target,
                    f'{who}: frame read - its bus timestamp, start to stop of the graph'))
        figures.append(Figure(f'{name}.cpu_graph', _cpu(graph, GRAPH_NODES), '% of one core',
                              '<= 100', 'acquisition + activation + MSK + driver (psutil)'))
        figures.append(Figure(f'{name}.cpu_simulated_hardware', _cpu(graph, HARDWARE),
                              '% of one core', None, 'VSeM simulator + loopback CAN server'))
        figures.append(Figure(f'{name}.cpu_bare_chain', _cpu(bare, bare.cpu), '% of one core',
                              None, 'the 4 relay processes'))
    for rate, key in ((1000, 'graph_1'), (2000, 'graph_2000'), (4000, 'graph_4000')):
        figures.append(Figure(f'scaling.cpu_graph_{rate // 1000}khz',
                              _cpu(runs[key], GRAPH_NODES), '% of one core', None,
                              f'graph at {rate} Hz, 1 sample/message (4 control nodes)'))
    return figures
