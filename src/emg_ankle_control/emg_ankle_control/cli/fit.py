"""``fit``: fit the musculoskeletal model to a subject's trials (paper, section II.E, eq. 13).

    fit TRIAL... --output PARAMS.yaml [--params BASE.yaml] [--envelope | --raw-emg] [--seed N]
        [--fix NAME=VALUE ...] [--fit-fraction F | --train-range T0:T1] [--method NAME]
        [--feasible-range=LOW:HIGH] [--report REPORT.json] [--columns field=column,...]
        [--side r|l] [--quiet] [--debug]

Fits F_max, l_o, r_max of both muscles, the shared theta_ref / theta_max and each muscle's delay
d and shape factor A (``parameters.FIT_PARAMETERS``) within their ``SCHEMA`` ranges (Table I),
minimising the mean squared torque error over the training window of every trial (and, with
``--feasible-range``, keeping the geometry defined over those ankle angles too). The other
parameters (the EMG settings and MVC values of ``calibrate``) come from ``--params``. Writes a ROS 2
parameter YAML that ``msk_node`` and ``predict`` load unchanged, prints the fit report (and
writes it as JSON with ``--report``); progress goes to stderr. docs/fitting.md has the method.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from .common import add_trial_options, run_command, trial_options, warn_if_uncalibrated
from ..evaluation.windows import WHOLE, fraction_ranges, parse_time_range
from ..fitting.errors import FitError
from ..fitting.fit import FitResult, fit, parse_fixed
from ..fitting.search import DEFAULT_METHOD, METHODS
from ..model.conventions import radians_from_degrees
from ..model.parameters import FIT_PARAMETERS, MskParameters, load_yaml, write_yaml
from ..recordings.trial_io import REQUIRED_FOR_TORQUE, load_trial


def parse_feasible_range(text: str) -> tuple[float, float]:
    """``LOW:HIGH`` in degrees (clinical, + dorsiflexion) -> (low, high) in rad."""
    low, sep, high = text.partition(':')
    try:
        if not sep:
            raise ValueError
        return (float(radians_from_degrees(float(low))),
                float(radians_from_degrees(float(high))))
    except ValueError:
        raise FitError(f'--feasible-range {text!r} is not LOW:HIGH in degrees, e.g. '
                       '--feasible-range=-40:35') from None


def header(result: FitResult, base: Path | None, feasible: str | None = None) -> str:
    """The comment block of the written parameter file: how it was made."""
    trials = ', '.join(f'{t["name"]} [{t["time_range"]} s]' for t in result.trials)
    fixed = ', '.join(f'{k}={v}' for k, v in result.fixed.items()) or 'none'
    channels = '; '.join(f'{t["name"]}: {", ".join(t["channels"])}' for t in result.trials
                         if t.get('channels'))
    text = (f'Fitted by `fit` (emg-ankle, eq. 13): method {result.method}, seed {result.seed}\n'
            f'trials: {trials}\n'
            + (f'EMG channels: {channels}\n' if channels else '')
            + f'other parameters from: {base or "the defaults"}\n'
            f'fixed: {fixed}\n'
            + (f'geometry defined (a fibre in both muscles) over clinical ankle angles '
               f'{feasible} deg\n' if feasible else '')
            + f'training error {result.error:.6g} N^2 m^2, RMSE {result.rmse:.4g} N m, '
            f'R^2 {result.r2:.4f}; on a bound: {", ".join(result.on_bound) or "none"}')
    if result.params.emg.normalisation != 'mvc':
        text += '\nEMG NOT MVC-normalised: emg.mvc_* are the peaks of a trial (emg.normalisation)'
    return text


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='fit', description='Fit the EMG-driven musculoskeletal model (Shah et al.) to '
        'trials with a reference ankle torque, by minimising eq. 13.')
    parser.add_argument('trials', nargs='+', type=Path, metavar='TRIAL',
                        help='CSV, OpenSim .sto/.mot file or directory, or rosbag2 bag')
    parser.add_argument('--output', '-o', type=Path, required=True,
                        help='fitted parameters, ROS 2 parameter YAML')
    parser.add_argument('--params', type=Path, metavar='BASE.yaml',
                        help='parameters that are not fitted (EMG settings, MVC values of '
                        'calibrate, ...); default: the defaults of docs/model.md')
    add_trial_options(parser)
    parser.add_argument('--seed', type=int, default=0, help='seed of the search (default 0)')
    parser.add_argument('--fix', action='append', default=[], metavar='NAME=VALUE',
                        help='hold a parameter at a value (any model parameter, e.g. '
                        'dorsiflexor.delay=0.05 or geometry=consistent); repeatable. Fitted by '
                        'default: ' + ', '.join(FIT_PARAMETERS))
    window = parser.add_mutually_exclusive_group()
    window.add_argument('--fit-fraction', type=float, metavar='F',
                        help='fit on the first fraction F (0-1) of each trial')
    window.add_argument('--train-range', metavar='T0:T1',
                        help='fit on the samples of each trial with T0 <= t < T1 (s; an end may '
                        'be empty)')
    parser.add_argument('--method', default=DEFAULT_METHOD, choices=tuple(METHODS),
                        help=f'global search (default {DEFAULT_METHOD}; docs/fitting.md)')
    parser.add_argument('--feasible-range', metavar='LOW:HIGH',
                        help='clinical ankle angles (deg, + dorsiflexion) over which the fitted '
                        'geometry must leave both muscles a fibre, besides the training samples '
                        '(the angles of the tasks the model will run, e.g. '
                        '--feasible-range=-40:35)')
    parser.add_argument('--report', type=Path, help='write the fit report as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    parser.add_argument('--debug', action='store_true', help='show tracebacks')
    return parser


def run(args: argparse.Namespace) -> int:
    """Do the work of ``fit``; returns the exit code. Raises ValueError / OSError on bad input."""
    fixed = parse_fixed(args.fix)
    feasible = (None if args.feasible_range is None
                else parse_feasible_range(args.feasible_range))
    base = MskParameters.default() if args.params is None else load_yaml(args.params)
    trials = [load_trial(path, params=base, require=REQUIRED_FOR_TORQUE, **trial_options(args))
              for path in args.trials]
    warn_if_uncalibrated('fit', trials, base)
    if args.fit_fraction is not None:
        ranges = [fraction_ranges(t.time, args.fit_fraction)[0] for t in trials]
    elif args.train_range is not None:
        ranges = [parse_time_range(args.train_range, field='--train-range')] * len(trials)
    else:
        ranges = [WHOLE] * len(trials)

    def progress(text: str) -> None:
        if not args.quiet:
            print(f'fit: {text}', file=sys.stderr, flush=True)

    result = fit(trials, ranges, base=base, fixed=fixed, method=args.method, seed=args.seed,
                 feasible_range=feasible, progress=progress)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    write_yaml(result.params, args.output,
               header_comment=header(result, args.params, args.feasible_range))
    print(result.summary())
    if result.on_bound:
        print('parameters on a bound: ' + ', '.join(
            f'{name} ({side})' for name, side in result.on_bound.items()))
    if args.report is not None:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(json.dumps(result.to_dict(), indent=2) + '\n')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse ``argv`` and run the fit; bad input: ``error: ...``, exit 2."""
    return run_command(build_parser(), run, argv)


if __name__ == '__main__':
    sys.exit(main())
