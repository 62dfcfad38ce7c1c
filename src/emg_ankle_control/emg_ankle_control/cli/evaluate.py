"""``evaluate``: offline torque prediction accuracy as in the paper (Table II, Fig. 2).

    evaluate TRIAL... --params PARAMS.yaml [--envelope | --raw-emg] [--task NAME]
             [--eval-range T0:T1] [--json OUT.json] [--markdown OUT.md] [--figures DIR]
             [--columns field=column,...] [--side r|l] [--debug]

Predicts each trial's ankle torque with the model (over the whole trial; the window only selects
samples), cuts the window into repetitions (``evaluation.segmentation``), normalises them to
0-100 %, averages them and reports R² and NRMSE of the averaged curves (and sample-wise) per trial
and pooled per task, beside the paper's Table II. ``--figures`` writes one Fig. 2-style PNG per
task. Parameters whose MVC values are a trial's own peaks (``emg.normalisation: trial_peak``)
are marked in every output as not MVC-normalised.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from .common import add_trial_options, run_command, trial_options, warn_if_uncalibrated
from ..evaluation.errors import EvaluationError
from ..evaluation.figures import save_comparison_figure
from ..evaluation.offline import TorqueEvaluation, evaluate_torque, markdown_table, pool_by_task
from ..evaluation.paper import TABLE_II
from ..evaluation.segmentation import TASKS
from ..evaluation.windows import WHOLE, parse_time_range, window_slice
from ..model import load_yaml, predict_batch
from ..recordings.trial import Trial
from ..recordings.trial_io import REQUIRED_FOR_TORQUE, load_trial


def evaluate_trial(trial: Trial, params, task: str | None, eval_range) -> TorqueEvaluation:
    """Predict ``trial`` with ``params`` and evaluate the window ``eval_range``."""
    task = task or trial.task
    if task is None:
        raise EvaluationError(f'trial {trial.name!r} has no task: give --task, one of '
                              + ', '.join(TASKS))
    if trial.ankle_torque is None:
        raise EvaluationError(f'trial {trial.name!r} has no reference ankle_torque to compare')
    result = predict_batch(params, trial.sample_rate, trial.emg_ta, trial.emg_gas,
                           trial.ankle_angle, envelope=trial.is_envelope)
    window = window_slice(trial.time, eval_range, field='--eval-range', min_samples=10)
    grf = None if trial.grf_vertical is None else np.asarray(trial.grf_vertical)[window]
    return evaluate_torque(
        trial.name, task, trial.sample_rate, np.asarray(trial.ankle_torque)[window],
        result.torque[window], angle=np.asarray(trial.ankle_angle)[window], grf_vertical=grf,
        time_range=f'{trial.time[window.start]:g}:{trial.time[window.stop - 1]:g}')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='evaluate', description='Evaluate the ankle torque predicted by the EMG-driven '
        'musculoskeletal model against the reference torque (Shah et al., Table II, Fig. 2).')
    parser.add_argument('trials', nargs='+', type=Path, metavar='TRIAL',
                        help='CSV, OpenSim .sto/.mot file or directory, or rosbag2 bag')
    parser.add_argument('--params', type=Path, required=True,
                        help='model parameters, ROS 2 parameter YAML')
    add_trial_options(parser)
    parser.add_argument('--task', choices=TASKS,
                        help="task of every trial (default: each trial's own)")
    parser.add_argument('--eval-range', metavar='T0:T1',
                        help='evaluate the samples with T0 <= t < T1 (s; an end may be empty)')
    parser.add_argument('--json', type=Path, help='write the results as JSON')
    parser.add_argument('--markdown', type=Path, help='write the results table as Markdown')
    parser.add_argument('--figures', type=Path, metavar='DIR',
                        help='write a Fig. 2-style PNG per task into DIR')
    parser.add_argument('--debug', action='store_true', help='show tracebacks')
    return parser


def run(args: argparse.Namespace) -> int:
    """Do the work of ``evaluate``; returns the exit code. Raises ValueError / OSError."""
    params = load_yaml(args.params)
    eval_range = (WHOLE if args.eval_range is None
                  else parse_time_range(args.eval_range, field='--eval-range'))
    trials = [load_trial(path, params=params, require=REQUIRED_FOR_TORQUE, **trial_options(args))
              for path in args.trials]
    warn_if_uncalibrated('evaluate', trials, params)
    evaluations = [evaluate_trial(trial, params, args.task, eval_range) for trial in trials]
    tasks = pool_by_task(evaluations)
    table = markdown_table(evaluations + [t for t in tasks if len(evaluations) > len(tasks)])
    normalisation = params.emg.normalisation
    if normalisation != 'mvc' and not all(trial.is_envelope for trial in trials):
        table += (f'\nEMG NOT MVC-normalised: {args.params} has emg.normalisation = '
                  f'{normalisation} (emg.mvc_* are the peaks of a trial)\n')
    print(table, end='')
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(f'Parameters: `{args.params}`\n\n{table}')
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            'params': str(args.params), 'emg_normalisation': normalisation,
            'trials': [e.to_dict() for e in evaluations],
            'tasks': [t.to_dict() for t in tasks]}, indent=2) + '\n')
    if args.figures is not None:
        for task in tasks:
            path = save_comparison_figure(
                args.figures / f'{task.task}.png', task.reference, task.predicted,
                title=f'{task.task}: {task.name}', r2=task.r2, nrmse=task.nrmse,
                paper=TABLE_II.get(task.task))
            print(f'figure: {path}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse ``argv`` and evaluate; bad input: ``error: ...``, exit 2."""
    return run_command(build_parser(), run, argv)


if __name__ == '__main__':
    sys.exit(main())
