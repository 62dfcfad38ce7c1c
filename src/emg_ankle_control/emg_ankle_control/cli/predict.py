"""``predict``: run the musculoskeletal model over a recorded trial and write the prediction CSV.

    predict INPUT [--params FILE.yaml] --output OUT.csv [--envelope | --raw-emg]
            [--columns field=column,...] [--debug]

INPUT is a CSV file, an OpenSim ``.sto``/``.mot`` file or directory, or a rosbag2 bag
(``trial_io.load_trial``). The output has ``time``, the ankle angle and velocity used, the
envelopes and activations, ``torque`` (N*m, + dorsiflexion), the two terms of eq. 12 and every
muscle-state field of both muscles (``dorsiflexor_fibre_length``, ...).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import resources
from .common import run_command
from ..model import MskParameters, load_yaml, predict_batch
from ..model.msk import MskResult, MuscleState
from ..model.parameters import MUSCLES
from ..trial import Trial
from ..trial_io import load_trial, parse_columns

DEFAULT_PARAMS = 'msk_params.yaml'   # in resources.config_dir()


def prediction_table(trial: Trial, result: MskResult) -> dict[str, np.ndarray]:
    """Output columns, in order, of a prediction of ``trial``."""
    columns = {
        'time': trial.time,
        'ankle_angle': trial.ankle_angle,
        'ankle_velocity': result.ankle_velocity,
        'envelope_ta': result.envelope_dorsiflexor,
        'envelope_gas': result.envelope_plantarflexor,
        'activation_ta': result.activation_dorsiflexor,
        'activation_gas': result.activation_plantarflexor,
        'torque': result.torque,
    }
    for muscle in MUSCLES:
        state: MuscleState = getattr(result, muscle)
        for field in dataclasses.fields(MuscleState):
            columns[f'{muscle}_{field.name}'] = getattr(state, field.name)
    return columns


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns as a CSV with a header row (17 significant digits)."""
    table = np.column_stack(list(columns.values()))
    np.savetxt(path, table, delimiter=',', header=','.join(columns), comments='', fmt='%.17g')


def predict(input_path: Path, params_path: Path, output: Path, *, envelope: bool | None,
            columns: dict[str, str] | None) -> int:
    """Do the work of ``predict``; returns the exit code. Raises ValueError on bad input."""
    params: MskParameters = load_yaml(params_path)
    trial = load_trial(input_path, envelope=envelope, columns=columns)
    result = predict_batch(params, trial.sample_rate, trial.emg_ta, trial.emg_gas,
                           trial.ankle_angle, envelope=trial.is_envelope)
    write_csv(output, prediction_table(trial, result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='predict', description='Predict the ankle torque of a trial with the EMG-driven '
        'musculoskeletal model (Shah et al.).')
    parser.add_argument('input', type=Path, help='CSV, OpenSim .sto/.mot file or directory, or '
                        'rosbag2 bag')
    parser.add_argument('--params', type=Path, help='ROS 2 parameter YAML (default: '
                        f'config/{DEFAULT_PARAMS} of ${resources.ROOT_ENV} or of the installed '
                        'package)')
    parser.add_argument('--output', '-o', type=Path, required=True, help='output CSV file')
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument('--envelope', dest='envelope', action='store_const', const=True,
                      help='the EMG columns are MVC-normalised envelopes')
    kind.add_argument('--raw-emg', dest='envelope', action='store_const', const=False,
                      help='the EMG columns are raw EMG in V')
    parser.add_argument('--columns', default='',
                        help='trial field=column name overrides, e.g. emg_ta=TA,ankle_angle=angle')
    parser.add_argument('--debug', action='store_true', help='show tracebacks')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run :func:`predict`; on bad input print ``error: ...``, return 2."""
    def command(args) -> int:
        params = args.params or resources.config_dir() / DEFAULT_PARAMS
        return predict(args.input, params, args.output, envelope=args.envelope,
                       columns=parse_columns(args.columns) or None)
    return run_command(build_parser(), command, argv)


if __name__ == '__main__':
    sys.exit(main())
