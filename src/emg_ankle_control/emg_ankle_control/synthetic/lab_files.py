"""The virtual subject's trials as a gait lab exports them: files on different clocks.

``write_lab_trial`` writes one synthetic trial as a gait lab exports it (docs/fitting.md, "Your
own data") into a folder: raw EMG (V, signed) at the generator's rate (2 kHz by default) in
``emg.sto`` or ``emg.csv`` with a ``Time`` column and the lab headers ``TA_{s}`` / ``MG_{s}``;
the ankle angle (``ik.mot``, degrees, ``inDegrees=yes``) and the inverse-dynamics moment
(``id.sto``) at 100 Hz and the vertical ground reaction force (``grf.mot``) at 1 kHz, each over a
time window of its own inside the EMG's. ``write_lab_mvc`` writes the MVC recording beside it
(three maximal contractions per muscle, EMG only). ``python -m
emg_ankle_control.synthetic.lab_files OUTPUT`` writes both (docs/fitting.md, "Your own data").
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from emg_ankle_control.model.conventions import degrees_from_radians
from emg_ankle_control.recordings.trial_io import opensim_columns

from .subject import SyntheticTrial, generate_mvc_recording, generate_trial

# EMG column headers of the lab files ({s}: side), rows of SyntheticTrial.emg.
EMG_HEADERS = ('TA_{s}', 'MG_{s}')
KINEMATICS_RATE = 100.0  # Hz, ik.mot and id.sto (motion capture, paper II.F)
GRF_RATE = 1000.0        # Hz, grf.mot (force plates, paper II.F)
# Windows of the other streams inside the EMG's, s after its start and before its end.
WINDOWS = {'ik.mot': (0.5, 0.8), 'id.sto': (0.3, 0.4), 'grf.mot': (0.2, 0.2)}


def _opensim(path: Path, title: str, names: list[str], columns: list[np.ndarray],
             in_degrees: bool) -> None:
    table = np.column_stack(columns)
    header = (f'{title}\nversion=1\nnRows={len(table)}\nnColumns={len(names)}\n'
              f'inDegrees={"yes" if in_degrees else "no"}\nendheader\n' + '\t'.join(names))
    np.savetxt(path, table, fmt='%.10g', delimiter='\t', header=header, comments='')


def _resample(generated: SyntheticTrial, values: np.ndarray, rate: float,
              window: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """``values`` sampled at ``rate`` from ``window[0]`` s to ``window[1]`` s before the end."""
    time = generated.time
    start, end = time[0] + window[0], time[-1] - window[1]
    step = int(round(generated.sample_rate / rate))
    index = np.arange(int(round(start * generated.sample_rate)),
                      int(round(end * generated.sample_rate)) + 1, step)
    return time[index], values[index]


def _write_emg(path: Path, time: np.ndarray, emg: np.ndarray, side: str) -> None:
    names = ['Time', *(header.format(s=side) for header in EMG_HEADERS)]
    if path.suffix == '.csv':
        np.savetxt(path, np.column_stack([time, *emg]), fmt='%.10g', delimiter=',',
                   header=','.join(names), comments='')
    else:
        _opensim(path, 'raw EMG, V', names, [time, *emg], in_degrees=False)


def write_lab_trial(folder: str | Path, generated: SyntheticTrial, *, side: str = 'r',
                    emg_format: str = 'sto') -> dict[str, Path]:
    """Write ``generated`` as lab files into ``folder`` (created); returns name -> path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {'emg': folder / f'emg.{emg_format}', 'ik.mot': folder / 'ik.mot',
             'id.sto': folder / 'id.sto', 'grf.mot': folder / 'grf.mot'}
    columns = opensim_columns(side)
    _write_emg(paths['emg'], generated.time, generated.emg, side)
    time, angle = _resample(generated, degrees_from_radians(generated.ankle_angle),
                            KINEMATICS_RATE, WINDOWS['ik.mot'])
    _opensim(paths['ik.mot'], 'Coordinates', ['time', columns['ankle_angle']], [time, angle],
             in_degrees=True)
    time, torque = _resample(generated, generated.ankle_torque, KINEMATICS_RATE,
                             WINDOWS['id.sto'])
    _opensim(paths['id.sto'], 'Inverse Dynamics Generalized Forces',
             ['time', columns['ankle_torque']], [time, torque], in_degrees=False)
    if generated.grf_vertical is not None:
        time, force = _resample(generated, generated.grf_vertical, GRF_RATE, WINDOWS['grf.mot'])
        _opensim(paths['grf.mot'], 'ground reaction forces',
                 ['time', columns['grf_vertical']], [time, force], in_degrees=False)
    else:
        del paths['grf.mot']
    return paths


def write_lab_mvc(path: str | Path, generated: SyntheticTrial, *, side: str = 'r') -> Path:
    """Write the EMG of an MVC recording (``generate_mvc_recording``) as one lab file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_emg(path, generated.time, generated.emg, side)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m emg_ankle_control.synthetic.lab_files',
        description='Write a virtual-subject trial and its MVC recording as lab files: '
        'OUTPUT/trial/ (emg, ik.mot, id.sto, grf.mot on their own clocks) and OUTPUT/mvc.EXT.')
    parser.add_argument('output', type=Path)
    parser.add_argument('--task', default='sit_to_stand', help='synthetic task (default '
                        '%(default)s)')
    parser.add_argument('--seed', type=int, default=1, help='seed (default %(default)s)')
    parser.add_argument('--sample-rate', type=float, default=2000.0, help='EMG rate, Hz')
    parser.add_argument('--emg-format', choices=('sto', 'csv'), default='sto')
    parser.add_argument('--side', choices=('r', 'l'), default='r')
    args = parser.parse_args(argv)
    trial = generate_trial(args.task, args.seed, args.sample_rate)
    paths = write_lab_trial(args.output / 'trial', trial, side=args.side,
                            emg_format=args.emg_format)
    mvc = write_lab_mvc(args.output / f'mvc.{args.emg_format}',
                        generate_mvc_recording(args.seed + 1, args.sample_rate), side=args.side)
    for path in [*paths.values(), mvc]:
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
