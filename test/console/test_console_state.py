"""The console's ROS-free logic: rates, traces, graph presence, diagnostics, calibration steps,
parameter ranges and the text plots, driven with made-up times."""
from __future__ import annotations

import pytest

from emg_ankle_control.console import plot, state
from emg_ankle_control.console.recording import Recording, RecordingError
from emg_ankle_control.model import parameters as model_parameters
from emg_ankle_control.model.emg_quality import QUALITY_TEXT
from emg_ankle_control.nodes.msk_node import PARAMETERS as MSK_PARAMETERS
from emg_ankle_control.nodes.msk_node import MskNode
from vsem_driver.device.safety.limits import SafetyLimits, SafetyLimitsError
from vsem_driver.node.parameters import PARAMETERS as DRIVER_PARAMETERS
from vsem_driver.ros.node_parameters import descriptor


def test_rate_over_the_window():
    meter = state.RateMeter(window=2.0)
    for k in range(200):               # 100 /s for 2 s
        meter.add(k * 0.01)
    assert meter.rate(1.99) == pytest.approx(100.0, abs=0.5)
    assert meter.rate(10.0) == 0.0     # silence empties the window


def test_trace_keeps_the_window_and_resamples_oldest_first():
    trace = state.Trace(window=1.0)
    for k in range(24):               # times exact in binary: no rounding at the bin edges
        trace.add(k * 0.125, float(k))
    assert trace.latest() == 23.0
    assert trace.resampled(2.875, bins=8) == [16.0, 17.0, 18.0, 19.0, 20.0, 21.0, 22.0, 23.0]
    # bins before the first point have no value; later empty bins repeat the last one
    trace = state.Trace(window=1.0)
    trace.add(0.55, 1.0)
    assert trace.resampled(1.0, bins=10) == [1.0] * 5


def test_graph_lost_after_one_second_and_back():
    watch = state.GraphWatch()
    assert watch.lost(0.0) and watch.status(0.0) == 'waiting for the graph: no nodes'
    watch.saw_nodes(['msk_node', 'vsem_driver_node'])
    watch.message(10.0)
    assert not watch.lost(10.99) and watch.status(10.5) == 'live'
    assert watch.lost(11.0)
    assert watch.status(11.2) == 'GRAPH LOST: no message for 1.2 s'
    watch.saw_nodes([])
    assert watch.status(11.2) == 'GRAPH LOST: no message for 1.2 s, no graph nodes'
    watch.saw_nodes(state.GRAPH_NODES)
    watch.message(20.0)
    assert watch.status(20.1) == 'live'
    assert watch.presence() == {name: True for name in state.GRAPH_NODES}
    watch.saw_nodes(['msk_node'])
    assert [name for name, up in watch.presence().items() if not up] == [
        'emg_acquisition_node', 'activation_node', 'vsem_driver_node']


def test_driver_status_from_its_key_values():
    status = state.driver_status(2, 'safe state: FAULT_WATCHDOG: no command', {
        'driver_faults': 'FAULT_WATCHDOG', 'device_faults': '', 'device_enabled': 'False',
        'command_publishers': '/msk_node, /intruder', 'stalls_in_window': '1',
        'stale_commands_dropped_after_stall': '3', 'stale_commands_dropped': 'x',
        'messages_dropped_unpublished': '0'})
    assert status.command_publishers == ('/msk_node', '/intruder')
    assert not status.device_enabled and status.stalls_in_window == 1
    assert status.stale_commands_dropped_after_stall == 3 and status.stale_commands_dropped == 0
    assert state.driver_status(0, 'enabled', {}).command_publishers == ()


# the chain a driver latched in a console test on a loaded machine (CI, 2026-12-24)
FAULT_CHAIN = ('no torque command for 1004 ms (command_timeout = 200 ms): longer than '
               'ride_through_max_stall = 1 s, latched; then no device state frame for 100 ms '
               '(state_timeout = 100 ms); then no device heartbeat for 205 ms '
               '(device_heartbeat_timeout = 200 ms); then ankle angle = 0.354 rad is outside the '
               'range of motion [-0.52, 0.35] rad')


def test_a_fault_chain_is_shown_by_its_cause():
    assert state.fault_summary(FAULT_CHAIN) == (
        'no torque command for 1004 ms (command_timeout = 200 ms): longer than '
        'ride_through_max_stall = 1 s, latched (then 3 more)')
    assert state.fault_summary('no torque command for 1004 ms') == 'no torque command for 1004 ms'
    assert state.fault_summary('') == ''
    driver = f'safe state: watchdog|range_of_motion|heartbeat|stale_state: {FAULT_CHAIN}'
    assert state.fault_summary(driver).endswith('latched (then 3 more)')


def test_emg_quality_from_the_activation_node_message():
    # the message as activation_node._report_quality builds it
    message = '; '.join(sorted([f'{QUALITY_TEXT["flat"]}: tibialis_anterior',
                                f'{QUALITY_TEXT["mains"]}: tibialis_anterior',
                                f'{QUALITY_TEXT["saturated"]}: gastrocnemius_medialis']))
    assert state.emg_quality(message) == {'tibialis_anterior': ['flat', 'mains'],
                                          'gastrocnemius_medialis': ['saturated']}
    assert state.emg_quality('EMG quality ok') == {'tibialis_anterior': [],
                                                   'gastrocnemius_medialis': []}


def test_calibration_plan_three_contractions_per_muscle():
    plan = state.CalibrationPlan()
    steps = plan.steps()
    contractions = [s.text for s in steps if 'as hard as you can' in s.text]
    assert len(contractions) == 6
    assert contractions[0].startswith('tibialis anterior 1/3')
    assert contractions[-1].startswith('gastrocnemius 3/3')
    assert all(a.start + a.duration == pytest.approx(b.start) for a, b in zip(steps, steps[1:]))
    assert plan.duration == pytest.approx(3.0 + 6 * 3.0 + 5 * 3.0 + 6.0)


def test_calibration_guide_steps_and_results():
    guide = state.CalibrationGuide()
    assert guide.step(0.0) == (None, 0.0, 0.0)
    guide.start(100.0, previous=(1e-4, 2e-4))
    step, left, done = guide.step(101.0)
    assert step.text == 'relax both muscles' and left == pytest.approx(2.0)
    step, left, done = guide.step(104.0)
    assert step.text.startswith('tibialis anterior 1/3')
    assert done == pytest.approx(4.0 / guide.plan.duration)
    step, _, done = guide.step(100.0 + guide.plan.duration + 1.0)
    assert 'computes the peaks' in step.text and done == 1.0
    with pytest.raises(ValueError):
        guide.start(101.0, None)           # one at a time
    with pytest.raises(ValueError):
        guide.confirm()                    # nothing found yet
    guide.result(True, 'MVC ...', (3e-5, 1.4e-4))
    assert guide.phase is state.CalibrationPhase.REVIEW and guide.found == (3e-5, 1.4e-4)
    assert guide.confirm() == (3e-5, 1.4e-4)
    assert guide.phase is state.CalibrationPhase.APPLIED
    guide.start(200.0, None)
    guide.result(False, 'tibialis_anterior: 2 clear peaks', (0.0, 0.0))
    assert guide.phase is state.CalibrationPhase.FAILED and not guide.busy
    with pytest.raises(ValueError):
        guide.discard()
    guide.start(300.0, None)
    guide.result(True, '', (1.0, 1.0))
    guide.discard()
    assert guide.phase is state.CalibrationPhase.DISCARDED



def test_confirmed_mvc_values_are_written_into_the_parameter_file(tmp_path):
    path = tmp_path / 'me.yaml'
    model_parameters.write_yaml(model_parameters.MskParameters.default(), path)
    assert state.write_mvc(str(path), (3e-5, 1.4e-4)) == f'calibration: written to {path}'
    written = model_parameters.load_yaml(path)
    assert (written.emg.mvc_dorsiflexor, written.emg.mvc_plantarflexor) == (3e-5, 1.4e-4)
    assert state.write_mvc('', (3e-5, 1.4e-4)) == (
        'calibration: not written: the activation node has no parameter_file')
    missing = tmp_path / 'none' / 'me.yaml'
    assert state.write_mvc(str(missing), (3e-5, 1.4e-4)).startswith('calibration: NOT written: ')
    assert not missing.exists()

def _node_reason(parameter: state.RuntimeParameter, value: float) -> str:
    """What the node itself says of ``value``."""
    if parameter.node == 'msk_node':
        return MskNode._check_node_parameters_values({parameter.name: value})
    try:
        SafetyLimits(**{parameter.name.split('.', 1)[1]: value})
    except SafetyLimitsError as error:
        return f'safety.{error}'
    return ''


def _declared_range(parameter: state.RuntimeParameter) -> state.Range:
    """The range the console reads from the node's descriptor of ``parameter``."""
    table = MSK_PARAMETERS if parameter.node == 'msk_node' else DRIVER_PARAMETERS
    default, description, allowed = table[parameter.name]
    return state.parameter_range(descriptor(description, allowed).additional_constraints)


@pytest.mark.parametrize('parameter', state.RUNTIME_PARAMETERS, ids=lambda p: p.name)
def test_parameter_ranges_refused_as_the_node_refuses(parameter):
    allowed = _declared_range(parameter)
    outside = [allowed.high + 0.5, allowed.low - 0.5]
    if not allowed.low_inclusive:
        outside.append(allowed.low)
    for value in outside:
        accepted, reason = state.check_parameter(parameter, allowed, repr(value))
        assert accepted is None and reason == _node_reason(parameter, value)
    inside = (allowed.low + allowed.high) / 2
    assert state.check_parameter(parameter, allowed, repr(inside)) == (inside, '')
    assert _node_reason(parameter, inside) == ''
    assert state.check_parameter(parameter, allowed, 'half')[1] == \
        f"{parameter.name} = 'half' is not a number"


def test_no_range_is_shown_or_checked_before_the_node_gives_one():
    parameter = state.RUNTIME_PARAMETERS[0]
    assert state.parameter_range('') is None
    assert state.range_text(None) == 'range unknown'
    assert state.check_parameter(parameter, None, '1.5') == (1.5, '')
    assert state.check_parameter(parameter, None, 'half')[1] == \
        f"{parameter.name} = 'half' is not a number"


def test_the_range_text_of_a_descriptor_reads_back():
    for allowed in (state.Range('N*m', 0.0, 500.0, False), state.Range('', 0.0, 1.0),
                    state.Range('s', 1e-05, 0.002)):
        assert state.parameter_range(allowed.text()) == allowed


def test_plot_on_a_fixed_range_with_levels():
    rows = plot.plot([([0.0, 1.0, -1.0], '*')], -1.0, 1.0, width=5, height=3,
                     levels=[(0.0, '-')])
    assert rows == ['   * ', '--*--', '    *']
    # clipped into the plot, the newest at the right, at most width values
    assert plot.plot([([5.0] * 9, 'o')], 0.0, 1.0, width=4, height=2) == ['oooo', '    ']
    with pytest.raises(ValueError):
        plot.plot([], 1.0, 1.0, 4, 2)


def test_bar_in_eighths():
    assert plot.bar(0.0, 4) == '    '
    assert plot.bar(1.0, 4) == '████'
    assert plot.bar(0.5, 4) == '██  '
    assert plot.bar(0.53125, 4) == '██▏ '
    assert plot.bar(7.0, 2) == '██' and plot.bar(float('nan'), 2) == '  '


def test_recording_refuses_bad_names_and_existing_bags(tmp_path):
    recording = Recording(tmp_path)
    (tmp_path / 'trial1').mkdir()
    for name, reason in (('../up', 'trial name'), ('', 'trial name'), ('trial1', 'exists')):
        with pytest.raises(RecordingError, match=reason):
            recording.start(name)
    with pytest.raises(RecordingError, match='no recording'):
        recording.stop()
