"""One trial of ``closed_loop`` through the live graph: the graph, the recorder and the player as
child processes, and the settings of the task.

``run_trial`` starts ``scripts/start_graph.sh --sim --no-acquisition`` (its own process group, the
caller's ``ROS_DOMAIN_ID``, loopback discovery unless the caller chose otherwise), ``bag_record``
of every graph topic, enables the driver, runs ``bag_play`` of the trial (waiting for the graph's
subscribers), then stops recorder and graph with SIGINT (then SIGTERM and SIGKILL if they do not
stop: ``emg_ankle_control.processes``; also on errors and Ctrl-C). Weight-bearing tasks run the
closed loop (msk_node ``angle_source=prosthesis``, the simulator's human coupling of
``config/sim/person.yaml``); the seated task runs open loop (``angle_source=intact``, no
coupling; paper Fig. 3).
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from emg_ankle_control import dds, profiles, resources
from emg_ankle_control.processes import GRAPH_STOP_WAITS_S, Child, ProcessError
from emg_ankle_control.recordings import bagio
from emg_ankle_control.cli.bag_play import load_messages
from emg_ankle_control.names import MSK_NODE, TOPIC_RAW_EMG, TOPIC_TYPES
from vsem_driver.ros.interface import SIM_NODE, TOPIC_INTACT_JOINT_STATES
from vsem_driver.ros.stamps import NS_PER_S
from vsem_driver.ros.interface import SERVICE_SET_ENABLED, driver_name

#: Tasks without ground contact: open loop on the intact angle, no human coupling (Fig. 3).
OPEN_LOOP_TASKS = ('seated',)
#: The simulator's human coupling in the weight-bearing tasks (vsem_sim_node parameters of
#: config/sim/person.yaml, which start_graph.sh --sim passes; docs/simulator.md):
#: the intact torque loads the prosthesis (s = 1) and the user steers it toward the intact
#: posture through socket and ground (K_h, B_h); docs/closed_loop.md.
def human_coupling() -> dict:
    return yaml.safe_load((resources.config_dir() / profiles.SIMULATED_PERSON)
                          .read_text())[SIM_NODE]['ros__parameters']


#: Gain on the model torque in the open-loop seated task (msk_node ``torque_scale``): the
#: walking-fitted model asks the free foot for up to 51 N*m there, beyond what the virtual wall
#: of the driver holds on a free foot (about 30 N*m, docs/safety.md), so the foot would reach
#: the range-of-motion limit; 0.3 keeps the largest command near 15 N*m (docs/closed_loop.md).
OPEN_LOOP_TORQUE_SCALE = 0.3
#: Every topic of the graph, recorded (types given: subscribed before the first message).
RECORDED_TOPICS = TOPIC_TYPES
ENABLE_SERVICE = driver_name(SERVICE_SET_ENABLED)
ENABLE_TIMEOUT_S = 20.0
GRAPH_START_TIMEOUT_S = 90.0
RECORDER_READY_TIMEOUT_S = 30.0
SETTLE_AFTER_PLAY_S = 1.0   # the last commands and states reach the recorder
PROGRESS_PERIOD_S = 5.0
POLL_PERIOD_S = 0.2         # the children and their output are polled this often


class ClosedLoopError(ValueError):
    """A run that cannot go on; the message names the trial and where to look (log path)."""


# -- child processes ---------------------------------------------------------------------------
def _report(line: str) -> None:
    print(f'closed_loop: {line}', file=sys.stderr, flush=True)


def _stop(child: Child, group: bool = False) -> int:
    """SIGINT (``group``: to the child's whole process group, so that a foreground command of a
    script stops too), then SIGTERM and SIGKILL (:mod:`emg_ankle_control.processes`)."""
    return child.stop(GRAPH_STOP_WAITS_S, group=group, report=_report)


def _wait_until(done, watched: Child, deadline: float, stopped, late: str,
                tick=lambda: None) -> None:
    """Poll ``done()`` every ``POLL_PERIOD_S`` (calling ``tick()`` between polls) until it holds.

    Raises ClosedLoopError(``stopped()``) when ``watched`` exits first and ClosedLoopError(``late``)
    after ``deadline`` (``time.monotonic()``)."""
    while not done():
        if not watched.running():
            raise ClosedLoopError(stopped())
        if time.monotonic() > deadline:
            raise ClosedLoopError(late)
        tick()
        time.sleep(POLL_PERIOD_S)


def _wait_for(child: Child, condition, timeout: float, what: str) -> None:
    """Wait until ``condition(child's output)`` holds, at most ``timeout`` s."""
    try:
        child.wait_ready(condition, timeout, what, tick=lambda: time.sleep(POLL_PERIOD_S))
    except ProcessError as error:
        raise ClosedLoopError(str(error)) from None


def child_environment() -> dict:
    """The caller's environment with the loopback DDS profile (or the caller's own profile:
    :func:`emg_ankle_control.dds.launcher_environment`); refused when the profile is missing."""
    env = dds.launcher_environment(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    env[resources.ROOT_ENV] = str(resources.workspace_dir())
    return env


def _tool(name: str) -> str:
    return str(resources.executable(name))


def graph_settings(task: str) -> list[str]:
    """``--set`` arguments of start_graph.sh for the task: closed or open loop, coupling."""
    if task in OPEN_LOOP_TASKS:
        settings = ['--set', f'{MSK_NODE}:angle_source:=intact',
                    '--set', f'{MSK_NODE}:torque_scale:={OPEN_LOOP_TORQUE_SCALE!r}']
        coupling = dict.fromkeys(human_coupling(), 0.0)   # the foot hangs free
    else:
        settings = ['--set', f'{MSK_NODE}:angle_source:=prosthesis']
        coupling = human_coupling()
    for name, value in coupling.items():
        settings += ['--set', f'{SIM_NODE}:{name}:={value!r}']
    return settings


def player_subscribers(task: str, played_topics) -> list[str]:
    """``bag_play --subscribers`` of the task: every consumer of a played topic, so none misses
    the bag's first messages (the recorder alone may match the player before the graph does)."""
    consumers = {TOPIC_RAW_EMG: 2,   # the activation node and the recorder
                 TOPIC_INTACT_JOINT_STATES: 2 if task in OPEN_LOOP_TASKS else 1}  # (+ msk node)
    return [f'{topic}={count}' for topic, count in consumers.items() if topic in played_topics]


def enable_prosthesis() -> str:
    """Call the driver's ``~/set_enabled(true)`` (the operator's "go"): clears faults latched
    while the graph started (a stall of the loaded machine) and arms the driver. Returns the
    driver's answer; ``ClosedLoopError`` if it refuses or does not answer."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from emg_ankle_msgs.srv import SetEnabled
    from vsem_driver.ros.runtime import make_executor
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor(context=context)
    node = rclpy.create_node('closed_loop', context=context)
    try:
        client = node.create_client(SetEnabled, ENABLE_SERVICE)
        executor.add_node(node)
        deadline = time.monotonic() + ENABLE_TIMEOUT_S
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise ClosedLoopError(f'{ENABLE_SERVICE} did not appear within '
                                      f'{ENABLE_TIMEOUT_S:g} s')
            executor.spin_once(timeout_sec=0.05)
        future = client.call_async(SetEnabled.Request(enable=True))
        while not future.done():
            if time.monotonic() > deadline:
                raise ClosedLoopError(f'{ENABLE_SERVICE} did not answer within '
                                      f'{ENABLE_TIMEOUT_S:g} s')
            executor.spin_once(timeout_sec=0.05)
        response = future.result()
        if not response.success:
            raise ClosedLoopError(f'{ENABLE_SERVICE} refused: {response.message}')
        return response.message
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def played_counts(bag: Path, duration: float | None) -> dict[str, int]:
    """Messages per topic ``bag_play --duration`` publishes (its own selection)."""
    counts: dict[str, int] = {}
    for message in load_messages(bag, None, 0.0, duration):
        counts[message.topic] = counts.get(message.topic, 0) + 1
    return counts


# -- one trial ---------------------------------------------------------------------------------
@dataclass
class TrialRun:
    """What ``run_trial`` produced."""

    name: str
    task: str
    mode: str
    recording: Path
    played: dict[str, int]
    logs: Path


def run_trial(bag: Path, task: str, label: str, params_yaml: Path, args, env: dict,
              extra_settings: list[str]) -> TrialRun:
    """Graph up, recorder, player, everything stopped; returns where the recording is."""
    trial_dir = args.output / bag.name
    recording = trial_dir / 'recording'
    logs = trial_dir / 'logs'
    if recording.exists():
        raise ClosedLoopError(f'{recording} exists already: remove it or choose another --output')
    mode = 'open loop (intact angle)' if task in OPEN_LOOP_TASKS else \
        'closed loop (prosthesis angle, human coupling)'
    children: list[Child] = []
    started = time.monotonic()
    try:
        print(f'closed_loop: {label}: starting the graph, {mode} (logs: {logs})', flush=True)
        graph = Child.start('start_graph.sh', [
            str(resources.start_graph_script()), '--sim', '--no-acquisition',
            '--params', str(params_yaml), '--log-dir', str(logs), *graph_settings(task),
            *extra_settings],
            logs / 'start_graph.log', env)
        children.append(graph)
        _wait_for(graph, lambda text: resources.GRAPH_UP in text,
                  GRAPH_START_TIMEOUT_S, f'graph ({resources.GRAPH_UP})')
        recorder = Child.start('bag_record', [
            _tool('bag_record'), str(recording), '--task', task, '--topics',
            *(f'{topic}={msgtype}' for topic, msgtype in RECORDED_TOPICS.items())],
            logs / 'bag_record.log', env)
        children.append(recorder)
        _wait_for(recorder, lambda text: text.count('bag_record: recording ') >=
                  len(RECORDED_TOPICS), RECORDER_READY_TIMEOUT_S, 'subscriptions of the recorder')
        print(f'closed_loop: {label}: graph and recorder up after '
              f'{time.monotonic() - started:.1f} s; prosthesis: {enable_prosthesis()}', flush=True)
        played = played_counts(bag, args.duration)
        length = (args.duration or bagio.bag_info(bag).duration_ns / NS_PER_S) / args.rate
        print(f'closed_loop: {label}: playing {bag} ({length:.1f} s)', flush=True)
        player_argv = [_tool('bag_play'), str(bag), '--rate', repr(args.rate),
                       '--wait-for-subscribers', '30', '--subscribers',
                       *player_subscribers(task, played)]
        if args.duration is not None:
            player_argv += ['--duration', repr(args.duration)]
        player = Child.start('bag_play', player_argv, logs / 'bag_play.log', env)
        children.append(player)
        next_progress = time.monotonic() + PROGRESS_PERIOD_S

        def report_progress() -> None:
            nonlocal next_progress
            if time.monotonic() >= next_progress:
                lines = [line for line in player.text().splitlines() if line.startswith(
                    'bag_play:')]
                if lines:
                    print(f'closed_loop: {label}: {lines[-1]}', flush=True)
                next_progress += PROGRESS_PERIOD_S

        _wait_until(lambda: not player.running(), graph, time.monotonic() + length + 90.0,
                    lambda: f'{label}: the graph stopped during playback (log: {graph.log})',
                    f'{label}: bag_play did not finish within {length + 90:.0f} s (log: '
                    f'{player.log})', report_progress)
        if player.process.returncode != 0:
            raise ClosedLoopError(f'{label}: bag_play failed with status '
                                  f'{player.process.returncode} (log: {player.log})')
        time.sleep(SETTLE_AFTER_PLAY_S)
        print(f'closed_loop: {label}: stopping recorder and graph', flush=True)
        if _stop(recorder) != 0:
            raise ClosedLoopError(f'{label}: bag_record failed (log: {recorder.log})')
        _stop(graph)
        print(f'closed_loop: {label}: done in {time.monotonic() - started:.1f} s', flush=True)
        return TrialRun(bag.name, task, mode, recording, played, logs)
    finally:
        for child in reversed(children):  # player, recorder, graph: nothing left running
            _stop(child, group=True)
