"""``calibrate``: the MVC values ``emg.mvc_*`` of a subject from an MVC recording (paper, II.B).

    calibrate MVC_RECORDING --output PARAMS.yaml [--params BASE.yaml] [--envelope | --raw-emg]
              [--columns field=column,...] [--side r|l] [--debug]
    calibrate --mvc-from-trial TRIAL --output PARAMS.yaml [...]

The recording (any format of ``trial_io``: CSV, OpenSim ``.sto``/``.mot``, C3D, a directory, a
rosbag2 bag such as ``bags/mvc_calibration``; only its EMG is read) holds the paper's three maximal contractions of each muscle. Each channel's raw
EMG goes through the chain of II.B with MVC 1 (its electrodes enveloped and summed for a lumped
channel), and its MVC value is the mean of the three highest clear peaks of that envelope
(``model.emg.mvc_peaks``); a channel without three clear peaks is refused. The values are
written with every other parameter of ``--params`` (default: the defaults) into PARAMS.yaml,
with ``emg.normalisation: mvc`` and ``emg.mvc_source`` naming the recording and the day (the
device path refuses parameters without it); the peaks used are printed and kept in the file's
header.

``--mvc-from-trial`` is for trials without an MVC recording: the MVC value of each channel is the
peak of the trial's own envelope, so the envelopes the model sees are normalised to the trial, not
to MVC. The file says so (``emg.normalisation: trial_peak``), and ``fit`` and ``evaluate`` repeat
it in their reports.
"""
from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from .common import add_trial_options, run_command, trial_options
from ..model.emg import CalibrationError, mvc_peaks, unit_mvc
from ..model.parameters import (MVC_PARAMETERS, MVC_SOURCE_PARAMETER, MskParameters,
                                ParameterError, load_yaml, replace, write_yaml)
from ..recordings.trial_io import read_emg

# Model channel -> (parameter, description in messages).
CHANNELS = tuple(zip(MVC_PARAMETERS, ('dorsiflexor (TA)', 'plantarflexor (GAS)')))


def calibrate(source: Path, base: MskParameters, from_trial: bool,
              reading: dict) -> tuple[MskParameters, list[str]]:
    """Parameters with the MVC values of ``source`` and the report lines (one per channel).

    Raises
    ------
    CalibrationError
        Envelopes instead of raw EMG, or (MVC recording) a channel without three clear peaks;
        the message names the file.
    """
    recording = read_emg(source, **reading)
    if recording.is_envelope:
        raise CalibrationError(
            f'{source}: holds envelopes, calibrate needs raw EMG (the MVC values divide the '
            'envelopes the model makes of raw EMG; envelope trials are used as they are)')
    envelopes = recording.envelopes(unit_mvc(base))
    rate, time = recording.sample_rate, recording.time
    values, lines = {}, []
    for row, column, (name, muscle) in zip(envelopes, recording.channels, CHANNELS):
        if from_trial:
            peaks = np.array([int(np.argmax(row))])
            how = 'peak of the trial'
        else:
            peaks = mvc_peaks(row, rate, f'{source}: {muscle} {column}')
            how = 'mean of the peaks'
        values[name] = float(np.mean(row[peaks]))
        at = ', '.join(f'{time[i]:.3f} s ({row[i]:.4g})' for i in peaks)
        lines.append(f'{name} = {values[name]:.6g}: {how} at {at} of the envelope of {column}')
    normalisation = 'trial_peak' if from_trial else 'mvc'
    measured = f'calibrate {source} on {datetime.date.today().isoformat()} ({normalisation})'
    try:
        params = replace(base, **values, **{'emg.normalisation': normalisation,
                                            MVC_SOURCE_PARAMETER: measured})
    except ParameterError as error:
        raise CalibrationError(f'{source}: {error}') from None
    return params, lines


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='calibrate', description='Write the MVC values emg.mvc_* of an MVC recording (three '
        'maximal contractions per muscle, Shah et al. II.B) into a parameter YAML.')
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('recording', type=Path, nargs='?', metavar='MVC_RECORDING',
                        help='CSV, OpenSim .sto/.mot or C3D file, a directory of them, or a '
                        'rosbag2 bag')
    source.add_argument('--mvc-from-trial', type=Path, metavar='TRIAL',
                        help='no MVC recording: use the peaks of this trial (NOT MVC-normalised)')
    parser.add_argument('--output', '-o', type=Path, required=True,
                        help='parameter YAML to write')
    parser.add_argument('--params', type=Path, metavar='BASE.yaml',
                        help='the other parameters (EMG settings, ...); default: the defaults')
    add_trial_options(parser)
    parser.add_argument('--debug', action='store_true', help='show tracebacks')
    return parser


def run(args: argparse.Namespace) -> int:
    """Do the work of ``calibrate``; returns the exit code. Raises ValueError on bad input."""
    base = MskParameters.default() if args.params is None else load_yaml(args.params)
    from_trial = args.mvc_from_trial is not None
    source = args.mvc_from_trial if from_trial else args.recording
    params, lines = calibrate(source, base, from_trial, trial_options(args))
    kind = ('the peaks of a trial, NOT MVC-normalised (emg.normalisation: trial_peak)'
            if from_trial else 'an MVC recording (emg.normalisation: mvc)')
    header = '\n'.join([f'Calibrated by `calibrate` (emg-ankle, II.B) from {kind}: {source}',
                        f'other parameters from: {args.params or "the defaults"}', *lines])
    args.output.parent.mkdir(parents=True, exist_ok=True)
    write_yaml(params, args.output, header_comment=header)
    for line in lines:
        print(f'calibrate: {line}')
    if from_trial:
        print('calibrate: NOT MVC-normalised: the envelopes are normalised to this trial\'s peaks')
    print(f'calibrate: wrote {args.output}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse ``argv`` and calibrate; bad input: ``error: ...``, exit 2."""
    return run_command(build_parser(), run, argv)


if __name__ == '__main__':
    sys.exit(main())
