"""Smoke test of the benchmarks: every figure is computed and the JSON has the schema; the
driver-path and loopback-transport benchmarks (``python -m bench.driver``,
``python -m bench.can_transport``, from the checkout's root) run and print their figures.

Short runs (a small slice of the trials, live runs of a few seconds); no timing assertions.
"""
from __future__ import annotations

import json
import math
import os
import re
import sys

import pytest

from emg_ankle_control import processes
from bench import figures as bench_figures
from bench import fit, live, model
from bench.figures import Figure, Results, source_revision
from rosgraph import ROOT, next_domain_id, without_sys_nice

FIGURE_KEYS = {'name', 'value', 'unit', 'target', 'met', 'note'}


def _not_finite(figures):
    return {f.name: f.value for f in figures if not math.isfinite(f.value)}


def test_figure_meets_its_target_and_the_json_has_the_schema(tmp_path, child_processes):
    figures = [Figure('a', 3.0, 'ms', '<= 2'), Figure('b', 1500.0, 'x', '>= 1000'),
               Figure('c', float('nan'), 'ms', '<= 2'), Figure('d', 1.0, 'ratio')]
    assert [f.met for f in figures] == [False, True, None, None]
    results = Results({'quick': True}, revision=source_revision(ROOT))
    results.add(figures)
    results.write(tmp_path / 'results.json')
    runs = json.loads((tmp_path / 'results.json').read_text())['runs']
    assert len(runs) == 1
    data = runs[0]
    assert {'commit', 'dirty', 'date', 'machine', 'settings', 'figures'} <= set(data)
    # runs to completion: nothing to stop
    head = processes.run(['git', '-C', str(ROOT), 'rev-parse', 'HEAD'], capture_output=True,
                         text=True, timeout=30).stdout.strip()
    assert data['commit'] == head
    assert data['machine']['nproc'] >= 1 and data['machine']['cpu_model']
    assert [set(entry) for entry in data['figures']] == [FIGURE_KEYS] * 4
    assert [entry['met'] for entry in data['figures']] == [False, True, None, None]
    assert data['figures'][2]['value'] is None
    table = bench_figures.table(figures)
    assert table.count('\n') == 5 and '**no**' in table and 'n/a' in table


def test_a_run_is_added_to_the_stored_runs_the_old_format_included(tmp_path, child_processes):
    path = tmp_path / 'results.json'
    old = {'date': '2026-12-18T11:51:50+00:00', 'machine': {'nproc': 2}, 'settings': {},
           'figures': [], 'details': {}}
    path.write_text(json.dumps(old))
    Results({'quick': True}, revision={'commit': 'abc', 'dirty': False}).write(path)
    Results({'quick': False}, revision={'commit': 'def', 'dirty': True}).write(path)
    runs = json.loads(path.read_text())['runs']
    assert [run['commit'] for run in runs] == [None, 'abc', 'def']
    assert runs[0]['date'] == old['date'] and runs[2]['dirty'] is True
    assert not (tmp_path / 'results.json.partial').exists()


def test_model_figures_are_all_computed():
    figures, details = model.run(quick=True)
    assert not _not_finite(figures)
    names = {f.name for f in figures}
    assert {'model.batch.real_time_factor', 'model.streaming.per_sample_1',
            'model.streaming.per_sample_10', 'scaling.batch.per_sample_100x_over_1x'} <= names
    assert set(details['streaming_stage_us_per_sample_1']) == {
        'emg_processing', 'activation_dynamics', 'muscle_model'}


@pytest.mark.timeout(240)
def test_fit_figures_are_all_computed_on_a_slice():
    figures, summary = fit.run(seeds=1, train_fraction=0.03, progress=lambda text: None)
    values = {f.name: f.value for f in figures}
    # "to 1 %" is NaN only for a method that never came within 1 % of the best run
    reached = {name for name in values if name.endswith('_to_1pct') and math.isfinite(values[name])}
    assert reached, values
    assert {name for name in _not_finite(figures) if not name.endswith('_to_1pct')} <= {
        'fit.speedup_to_1pct_time', 'fit.speedup_to_1pct_evaluations'}
    assert math.isfinite(values['fit.speedup_to_1pct_time']) == (len(reached) == 4)
    assert min(values['fit.de.final_error_over_best'],
               values['fit.de_scipy.final_error_over_best']) == 1.0
    assert values['fit.objective_cost_per_sample'] > 0
    assert summary['methods']['de']['runs'] == 1


@pytest.mark.timeout(300)
def test_live_runs_measure_latency_loss_and_cpu(tmp_path, child_processes):
    # the default 10-sample packets: with 1-sample packets the graph needs both cores of the
    # test machine and falls seconds behind its clock while the suite runs (docs/benchmarks.md)
    graph = live.run_graph(3.0, samples_per_packet=10, domain_id=next_domain_id(),
                           log_dir=tmp_path)
    bare = live.run_bare_chain(3.0, samples_per_packet=10, domain_id=next_domain_id())
    for run in (graph, bare):
        summary = run.summary()
        assert run.commands > 0, summary
        # frames are measured, or the run says why there were none (e.g. a driver fault)
        assert run.frames > 0 or run.problems, summary
        assert math.isfinite(summary['latency_ms']['p99']) == (run.latency.size > 0)
        assert all(math.isfinite(value) and value > 0 for value in run.cpu.values()), run.cpu
    assert set(live.GRAPH_NODES) | set(live.HARDWARE) == set(graph.cpu)
    assert len(bare.cpu) == len(live.RELAY_STAGES)
    assert bare.frames > 0
    # the driver and the simulator print their reader timing when the graph stops
    assert set(graph.reader_timing) == {live.DRIVER_NODE, live.SIM_NODE}, graph.reader_timing
    for timing in graph.reader_timing.values():
        assert timing['frames_read'] > 0 and 0.0 <= timing['reader_lag_p99_ms'] \
            <= timing['reader_lag_max_ms'], timing
    # normal scheduling: every process of both runs says so in the summary
    for run in (graph, bare):
        assert set(run.scheduling) == set(run.cpu)
        assert set(run.scheduling.values()) == {'SCHED_OTHER'}, run.scheduling
    # figure assembly (the same short runs stand in for every configuration)
    keys = ('graph_1', 'bare_1', 'graph_10', 'bare_10', 'graph_2000', 'graph_4000')
    runs = {key: graph if key.startswith('graph') else bare for key in keys}
    figures = live.figures_from_runs(runs)
    names = [f.name for f in figures]
    assert len(names) == len(set(names)) == 2 * 16 + 3
    runs.update(graph_10_realtime=graph, bare_10_realtime=bare)
    names = [f.name for f in live.figures_from_runs(runs)]
    assert len(names) == len(set(names)) == 3 * 16 + 3
    assert 'live.x10_realtime.overhead_p99_graph_over_bare' in names
    assert {f.name for f in figures if f.target} >= {
        'live.x1.latency_p99', 'live.x1.latency_max', 'live.x1.overhead_p99_graph_over_bare',
        'live.x1.cpu_graph', 'live.x1.lost_emg_packets', 'live.x10.latency_p99',
        'live.x1.reader_lag_p99_driver', 'live.x1.reader_lag_max_simulator'}
    bare_only = [f for f in figures if 'bare_chain' in f.name]
    assert not _not_finite(bare_only)


def test_transport_stall_benchmark_measures_both_transports(monkeypatch, child_processes):
    """The publish()-stall benchmark (docs/benchmarks.md) runs real publisher and subscriber
    processes for both transport settings and reports a duration for every run; only the
    LOCALHOST setting maps Fast DDS's shared memory, the project's profile does not."""
    from bench import transport
    monkeypatch.setenv(live.DOMAIN_ENV, str(next_domain_id()))
    lines = []
    results = transport.run(['localhost', 'profile'], runs=1, seconds=3.0,
                            progress=lines.append)
    assert set(results) == {'localhost', 'profile'} and len(lines) == 2
    assert results['localhost'][0]['shared_memory'] is True
    assert results['profile'][0]['shared_memory'] is False
    for (run,) in results.values():
        assert run['publishes'] > 500 and run['subscriber_stops'] >= 1
        assert 0 < run['p999_ms'] <= run['max_ms']


def _run_benchmark(module: str, *args: str) -> str:
    """``python -m bench.MODULE ARGS`` on a ROS domain of its own; its output."""
    # runs to completion: nothing to stop
    done = processes.run([sys.executable, '-m', f'bench.{module}', *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, **{live.DOMAIN_ENV: str(next_domain_id())}))
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


@pytest.mark.timeout(150)
def test_driver_path_benchmark_prints_its_figures(child_processes):
    """bench.driver (docs/benchmarks.md): every command of the stream reaches a torque frame
    and both latencies are measured."""
    out = _run_benchmark('driver', '--seconds', '2', '--rate', '200')
    published, frames = map(int, re.search(
        r'commands published after the enable frame (\d+), torque frames (\d+)', out).groups())
    assert published > 0 and frames > 0, out
    for path in ('command -> torque frame', 'state frame -> /prosthesis/state'):
        assert re.search(rf'{re.escape(path)}: n=[1-9]\d*', out), out


@pytest.mark.timeout(150)
def test_loopback_transport_benchmark_prints_its_figures(child_processes):
    """bench.can_transport (docs/vsem_protocol.md): each client receives the other's frames and
    the recorder both streams, with latencies."""
    out = _run_benchmark('can_transport', '--seconds', '2')
    rows = re.findall(r'(client 0x\w+|recorder) <- (0x\w+): (\d+)/(\d+) frames', out)
    assert {(who, source) for who, source, _, _ in rows} == {
        ('client 0x110', '0x020'), ('client 0x020', '0x110'),
        ('recorder', '0x020'), ('recorder', '0x110')}, out
    assert all(int(received) > 0 and int(sent) > 0 for _, _, received, sent in rows), out


def test_commands_without_frame_counts_the_commands_whose_frame_never_came():
    """Frames are matched to their commands by sequence number: a frame whose latency message
    arrives late, or after the window, still belongs to its command, and a frame of a command
    outside the window counts for nothing; the count can never be negative."""
    period_ns = 10_000_000
    stamps = [int(3e9 + k * period_ns) for k in range(200)]
    commands = [(k, stamp, stamp + 2_000_000) for k, stamp in enumerate(stamps)]
    # every command's frame but those of 50..52, reported half a second late
    latency = [(k, 0.0015, stamp + 500_000_000) for k, stamp in enumerate(stamps)
               if k not in (50, 51, 52)]
    window = (stamps[20] + 3, stamps[150] + 3)   # commands 21..150
    n_commands, frames, without_frame = live._commands_and_frames(commands, latency, window)
    assert (n_commands, len(frames), without_frame) == (130, 127, 3)
    # frames with no command in the window (a command the probe missed) are not counted
    assert live._commands_and_frames(commands[:100], latency, window)[1:] == (
        [(0.0015, stamps[k] + 500_000_000) for k in range(21, 100) if k not in (50, 51, 52)], 3)


def test_realtime_bare_chain_runs_under_sched_fifo(child_processes):
    refusal = live.realtime_refusal()
    if refusal:
        pytest.skip(refusal)
    bare = live.run_bare_chain(3.0, samples_per_packet=10, domain_id=next_domain_id(),
                               realtime=live.REALTIME_PRIORITY)
    assert bare.frames > 0, bare.summary()
    assert set(bare.scheduling.values()) == {f'SCHED_FIFO {live.REALTIME_PRIORITY}'}, \
        bare.scheduling
    assert 'SCHED_FIFO' in bare.label


def test_realtime_refusal_names_the_priority_and_the_limit(child_processes):
    """Without CAP_SYS_NICE and with an rtprio limit of 0, SCHED_FIFO is refused with a reason."""
    code = ('from bench import live; import sys; '
            'sys.stdout.write(live.realtime_refusal(40))')
    # runs to completion: nothing to stop
    result = processes.run(
        without_sys_nice() + ['bash', '-c', f'ulimit -r 0 && exec {sys.executable} -c "{code}"'],
        cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'SCHED_FIFO priority 40 is not permitted' in result.stdout
    assert 'rtprio limit 0' in result.stdout


def test_oversleep_detectors_run_beside_a_load(child_processes):
    """``bench.oversleep``: the normal and (where permitted) the SCHED_FIFO detector both report,
    and the load's status is said."""
    # runs to completion: nothing to stop
    done = processes.run([sys.executable, '-m', 'bench.oversleep',
                          '--seconds', '2', '--', sys.executable, '-c', 'pass'], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert re.search(r'^normal: \d+ sleeps, worst oversleep [\d.]+ ms', done.stdout, re.M), \
        done.stdout
    assert 'ended with status 0' in done.stdout
    assert re.search(r'^SCHED_FIFO 50: \d+ sleeps', done.stdout, re.M) or \
        'no SCHED_FIFO detector' in done.stdout, done.stdout
