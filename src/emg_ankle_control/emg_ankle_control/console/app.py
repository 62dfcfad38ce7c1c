"""``console``: the operator console of a session (Textual), attached to a running graph.

    console [--record-dir DIR] [--window S]

Shows, refreshed 10 times a second, what :class:`~emg_ankle_control.console.ros_link.RosLink`
knows, and turns keys into its requests. The screen holds no state of the graph: it draws a
:class:`~emg_ankle_control.console.ros_link.View`. Keys (the footer lists them):

- ``x`` disarm, at once, never asked twice (a priority binding that only sets the ROS thread's
  disarm flag); ``a`` arm and ``c`` clear a fault, each confirmed with ``y``;
- ``m`` a guided MVC calibration (confirmed: it disarms first), then ``w`` writes the values
  found to the parameter file and applies them, ``u`` keeps the old ones;
- ``r`` starts a recording under a trial name (``bag_record``), ``r`` again stops it;
- ``p`` changes a run-time parameter of the short list; ``q`` quits (a recording it started is
  finished first).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Footer, Input, ProgressBar, Static

from emg_ankle_control.console import plot, state
from emg_ankle_control.console.recording import Recording, RecordingError
from emg_ankle_control.console.ros_link import RATE_TOPICS, RosLink, View
from emg_ankle_control.names import BAG_RECORD_NODE, EMG_CHANNELS

REFRESH_S = 0.1
PLOT_HEIGHT = 9
TORQUE_RANGE = 120.0   # N*m, +- (the driver's default saturation, config/*/vsem_driver.yaml)
BAR_WIDTH = 30
RECORDER_START_S = 30.0   # longest wait for bag_record to come up before it is stopped


class Confirm(ModalScreen[bool]):
    """A question answered with y (yes) or anything else (no)."""

    BINDINGS = [Binding('y', 'answer(True)', 'yes'), Binding('n', 'answer(False)', 'no'),
                Binding('escape', 'answer(False)', 'no')]

    def __init__(self, question: str):
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        yield Static(f'{self.question}\n\n[b]y[/b] yes    [b]n[/b] / Esc no', id='dialog')

    def action_answer(self, answer: bool) -> None:
        self.dismiss(answer)


class Ask(ModalScreen[str | None]):
    """A line of text (Enter), or nothing (Esc)."""

    BINDINGS = [Binding('escape', 'cancel', 'cancel')]

    def __init__(self, question: str):
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(id='dialog'):
            yield Static(self.question)
            yield Input()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value.strip())

    def action_cancel(self) -> None:
        self.dismiss(None)


class Choose(ModalScreen[int | None]):
    """One of a numbered list, by its number key (Esc: none)."""

    BINDINGS = [Binding('escape', 'cancel', 'cancel')]

    def __init__(self, title: str, items: list[str]):
        super().__init__()
        self.title_text, self.items = title, items

    def compose(self) -> ComposeResult:
        lines = [f'[b]{i}[/b]  {item}' for i, item in enumerate(self.items, 1)]
        yield Static('\n'.join([self.title_text, '', *lines, '', 'Esc: none']), id='dialog')

    def on_key(self, event) -> None:
        if event.character and event.character.isdigit() and \
                1 <= int(event.character) <= len(self.items):
            event.stop()
            self.dismiss(int(event.character) - 1)

    def action_cancel(self) -> None:
        self.dismiss(None)


class ConsoleApp(App):
    CSS = """
    Screen { layout: vertical; }
    #status { height: 1; background: $boost; }
    #body { height: 1fr; }
    #left { width: 62; }
    #right { width: 1fr; }
    .panel { border: round $primary; padding: 0 1; height: auto; width: 100%; }
    #log { height: 10; border: round $secondary; padding: 0 1; }
    #calibration_bar { height: 1; }
    ModalScreen { align: center middle; }
    #dialog { width: 80; height: auto; border: thick $warning; background: $surface;
              padding: 1 2; }
    """
    BINDINGS = [
        Binding('x', 'disarm', 'DISARM', priority=True),
        Binding('a', 'arm', 'arm'),
        Binding('c', 'clear', 'clear fault'),
        Binding('m', 'calibrate', 'MVC calibration'),
        Binding('w', 'apply_calibration', 'write MVC', show=False),
        Binding('u', 'discard_calibration', 'keep old MVC', show=False),
        Binding('r', 'record', 'record on/off'),
        Binding('p', 'parameter', 'parameter'),
        Binding('q', 'quit_console', 'quit'),
    ]

    def __init__(self, link: RosLink, recording: Recording):
        super().__init__()
        self.link, self.recording = link, recording

    def compose(self) -> ComposeResult:
        yield Static(id='status')
        with Horizontal(id='body'):
            with Vertical(id='left'):
                yield Static(id='nodes', classes='panel')
                yield Static(id='device', classes='panel')
                yield Static(id='emg', classes='panel')
                with Vertical(id='calibration_panel', classes='panel'):
                    yield Static(id='calibration')
                    yield ProgressBar(total=1.0, show_eta=False, id='calibration_bar')
            with Vertical(id='right'):
                yield Static(id='torque', classes='panel')
                yield Static(id='angle', classes='panel')
                yield Static(id='rates', classes='panel')
        yield Static(id='log')
        yield Footer()

    def on_mount(self) -> None:
        self.title = 'emg-ankle operator console'
        for panel, title in (('nodes', 'nodes'), ('device', 'device'), ('emg', 'EMG'),
                             ('calibration_panel', 'MVC calibration'),
                             ('torque', 'torque, N*m (last seconds)'),
                             ('angle', 'ankle angle, rad (clinical, + dorsiflexion)'),
                             ('rates', 'messages and latency'), ('log', 'actions')):
            self.query_one(f'#{panel}').border_title = title
        self.set_interval(REFRESH_S, self.refresh_view)

    # -- drawing -----------------------------------------------------------------------------
    def plot_width(self) -> int:
        return max(20, self.size.width - 62 - 8)

    def refresh_view(self) -> None:
        view = self.link.view(self.plot_width())
        self.query_one('#status', Static).update(self.status_line(view))
        self.query_one('#nodes', Static).update(nodes_text(view))
        self.query_one('#device', Static).update(device_text(view))
        self.query_one('#emg', Static).update(emg_text(view))
        self.query_one('#torque', Static).update(torque_text(view, self.plot_width()))
        self.query_one('#angle', Static).update(angle_text(view, self.plot_width()))
        self.query_one('#rates', Static).update(rates_text(view))
        phase, step, left, done, found, previous, message = view.calibration
        self.query_one('#calibration', Static).update(
            calibration_text(phase, step, left, found, previous, message))
        self.query_one('#calibration_bar', ProgressBar).update(progress=done)
        self.query_one('#log', Static).update('\n'.join(view.log))

    def status_line(self, view: View) -> str:
        graph = f'[b reverse red] {view.graph} [/]' if view.lost else f'[b green]{view.graph}[/]'
        if self.recording.running() and not view.recorder_on_graph:
            record = f'[b]REC {self.recording.trial}: bag_record starting[/]'
        elif self.recording.running():
            record = f'[b red]REC {self.recording.trial} {self.recording.elapsed():.0f} s[/]'
        elif view.recorder_on_graph:
            record = '[b]recording: on (another bag_record on the graph)[/]'
        else:
            record = 'recording: off'
        return f' emg-ankle console   graph: {graph}   {record}'

    # -- actions -----------------------------------------------------------------------------
    def action_disarm(self) -> None:
        self.link.disarm()

    def _confirmed(self, question: str, then) -> None:
        self.push_screen(Confirm(question), lambda yes: then() if yes else None)

    def action_arm(self) -> None:
        self._confirmed('ARM the prosthesis? The motor follows the model torque.',
                        lambda: self.link.request('arm'))

    def action_clear(self) -> None:
        self._confirmed('Clear the latched fault and ARM the prosthesis?',
                        lambda: self.link.request('clear'))

    def action_calibrate(self) -> None:
        duration = self.link.calibration.plan.duration

        def start():
            self.link.disarm()
            self.link.request('calibrate')
        self._confirmed(f'Start an MVC calibration ({duration:g} s)? The prosthesis is DISARMED '
                        'first; arm it again afterwards.', start)

    def action_apply_calibration(self) -> None:
        self.link.request('confirm_calibration')

    def action_discard_calibration(self) -> None:
        self.link.request('discard_calibration')

    def action_record(self) -> None:
        if self.recording.running():
            self.link.note(f'recording {self.recording.trial}: stopping')
            self.run_worker(self._stop_recording, thread=True)
            return

        def start(trial):
            if not trial:
                return
            try:
                bag = self.recording.start(trial)
            except RecordingError as error:
                self.link.note(f'recording: {error}')
                return
            self.link.note(f'recording {trial}: bag_record into {bag}')
        self.push_screen(Ask(f'Trial name (the bag goes to {self.recording.directory}/NAME):'),
                         start)

    def _stop_recording(self) -> None:
        """Stop once ``bag_record`` is on the graph: before, it may not yet have its SIGINT
        handler (a loaded machine takes seconds to import rclpy), and would die unfinished."""
        deadline = time.monotonic() + RECORDER_START_S
        while (self.recording.running() and not self.link.sees_node(BAG_RECORD_NODE)
               and time.monotonic() < deadline):
            time.sleep(0.1)
        self.link.note(f'recording: {self.recording.stop()}')

    def action_parameter(self) -> None:
        ranges = [self.link.parameter_range(p) for p in state.RUNTIME_PARAMETERS]
        items = [f'{p.node} {p.name} in {state.range_text(allowed)}: {p.what}'
                 for p, allowed in zip(state.RUNTIME_PARAMETERS, ranges)]

        def chosen(index):
            if index is None:
                return
            parameter, allowed = state.RUNTIME_PARAMETERS[index], ranges[index]

            def entered(text):
                if not text:
                    return
                value, refusal = state.check_parameter(parameter, allowed, text)
                if refusal:
                    self.link.note(f'{parameter.node}: REFUSED: {refusal}')
                else:
                    self.link.request('set_parameter', parameter, value)
            self.push_screen(Ask(f'{parameter.node} {parameter.name} in '
                                 f'{state.range_text(allowed)}; new value:'), entered)
        self.push_screen(Choose('Run-time parameter to change:', items), chosen)

    def action_quit_console(self) -> None:
        if not self.recording.running():
            self.exit()
            return
        self.link.note(f'recording {self.recording.trial}: finishing it, then quitting')

        def stop_and_exit():
            self._stop_recording()
            self.call_from_thread(self.exit)
        self.run_worker(stop_and_exit, thread=True)


# -- the panels, as text --------------------------------------------------------------------
def nodes_text(view: View) -> str:
    lines = [f'{name:<24} {"[green]up[/]" if up else "[b red]MISSING[/]"}'
             for name, up in view.presence.items()]
    if view.other_nodes:
        lines.append('also: ' + ', '.join(view.other_nodes))
    return '\n'.join(lines)


def device_text(view: View) -> str:
    state_msg, driver = view.prosthesis, view.driver
    if state_msg is None:
        lines = ['no /prosthesis/state yet']
    else:
        armed = ('[b green]ARMED[/]' if state_msg.enabled and not state_msg.safe_state
                 else '[b yellow]DISARMED (safe state)[/]')
        lines = [f'{armed}   motor enabled: {state_msg.enabled}',
                 f'fault: {state.fault_summary(state_msg.fault_text) or "none"}']
    if driver is not None:
        lines += [f'driver: {state.fault_summary(driver.message)}',
                  f'driver faults: {driver.driver_faults or "none"}',
                  f'device faults: {driver.device_faults or "none"}',
                  f'ride-through: stalls in window {driver.stalls_in_window}, stale dropped '
                  f'{driver.stale_commands_dropped_after_stall}',
                  f'torque publishers: {", ".join(driver.command_publishers) or "none"}']
    return '\n'.join(lines)


def emg_text(view: View) -> str:
    lines = []
    for channel in EMG_CHANNELS:
        problems = view.quality.get(channel, [])
        quality = '[b red]' + ', '.join(problems) + '[/]' if problems else '[green]ok[/]'
        activation = view.activation.get(channel, 0.0)
        lines.append(f'{channel:<24} quality: {quality}')
        lines.append(f'  activation {activation:5.3f} {plot.bar(activation, BAR_WIDTH)}|')
    return '\n'.join(lines)


def _latest(values: list[float]) -> str:
    return f'{values[-1]:+8.2f}' if values else '     ---'


def torque_text(view: View, width: int) -> str:
    rows = plot.plot([(view.device_torque, 'o'), (view.model_torque, '*')], -TORQUE_RANGE,
                     TORQUE_RANGE, width, PLOT_HEIGHT, levels=[(0.0, '-')])
    head = (f'* model {_latest(view.model_torque)}   o prosthesis (loadcell) '
            f'{_latest(view.device_torque)}   range +-{TORQUE_RANGE:g}')
    return '\n'.join([head, *rows])


def angle_text(view: View, width: int) -> str:
    if view.limits is None:
        low, high, margin = -0.6, 0.6, 0.0
        head = f'angle {_latest(view.angle)}   range of motion: not read yet'
    else:
        low, high, margin = view.limits
        angle = view.angle[-1] if view.angle else math.nan
        to_wall = min(angle - (low + margin), (high - margin) - angle)
        head = (f'angle {_latest(view.angle)}   range of motion [{low:+.2f}, {high:+.2f}], '
                f'soft margin {margin:.2f}: {to_wall:+.3f} rad to the wall')
    pad = 0.1 * (high - low)
    levels = [(low, '='), (high, '=')]
    if margin:
        levels += [(low + margin, '.'), (high - margin, '.')]
    rows = plot.plot([(view.angle, '*')], low - pad, high + pad, width, PLOT_HEIGHT, levels)
    return '\n'.join([head, *rows])


def rates_text(view: View) -> str:
    lines = [f'{topic:<24} {view.rates[topic]:7.1f} /s' for topic in RATE_TOPICS]
    latency = '---' if view.latency is None else f'{1e3 * view.latency:.1f} ms'
    lines.append(f'EMG stamp -> torque command here: {latency}')
    if view.command_latency is not None:
        lines.append(f'driver command latency: {1e3 * view.command_latency:.1f} ms')
    return '\n'.join(lines)


def calibration_text(phase, step, left, found, previous, message) -> str:
    if phase is state.CalibrationPhase.COLLECTING:
        return f'[b]{step.text.upper()}[/]   {left:4.1f} s'
    if phase is state.CalibrationPhase.REVIEW:
        return (f'found: tibialis anterior {found[0]:.6g} V (now {previous[0]:.6g} V)\n'
                f'found: gastrocnemius {found[1]:.6g} V (now {previous[1]:.6g} V)\n'
                '[b]w[/b] write to the parameter file and apply\n[b]u[/b] keep the old values')
    if phase is state.CalibrationPhase.IDLE:
        return 'press m: relax, then 3 maximal contractions per muscle'
    return f'{phase.value}: {message}'


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='console', description=__doc__.splitlines()[0])
    parser.add_argument('--record-dir', type=Path, default=Path('recordings'),
                        help='where recordings go, one bag per trial name (default: recordings)')
    parser.add_argument('--window', type=float, default=5.0,
                        help='seconds shown by the plots (default 5)')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not 1.0 <= args.window <= 60.0:
        print(f'error: --window = {args.window:g} s is outside [1, 60] s', file=sys.stderr)
        return 2
    link = RosLink(window=args.window)
    link.start()
    try:
        ConsoleApp(link, Recording(args.record_dir)).run()
    finally:
        link.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())
