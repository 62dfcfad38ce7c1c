"""Readers of recorded trials: CSV, OpenSim ``.sto``/``.mot`` (one file or a directory), rosbag2.

Every reader returns a :class:`~emg_ankle_control.trial.Trial` in SI units and the clinical angle
convention, or raises :class:`TrialError` with one line naming the file, the column and the line.
Text files must be UTF-8; the time base must be strictly increasing and uniform, at 1 Hz to
100 kHz (``MIN_SAMPLE_RATE``, ``model.parameters.MAX_SAMPLE_RATE``).
"""
from __future__ import annotations

import csv
import dataclasses
import io
from pathlib import Path
from typing import Mapping

import numpy as np

from .model.conventions import radians_from_degrees
from .model.parameters import MAX_SAMPLE_RATE
from .trial import Trial

# Trial field -> column name of a project CSV file.
CSV_COLUMNS = {'emg_ta': 'emg_ta', 'emg_gas': 'emg_gas', 'ankle_angle': 'ankle_angle',
               'ankle_torque': 'ankle_torque', 'grf_vertical': 'grf_vertical'}
# Trial field -> column of the OpenSim files of the CEINMS-RT walking data (SOURCE.md there).
OPENSIM_COLUMNS = {'emg_ta': 'tib_ant_r', 'emg_gas': 'med_gas_r', 'ankle_angle': 'ankle_angle_r',
                   'ankle_torque': 'ankle_angle_r_moment', 'grf_vertical': 'ground_force_vy'}
REQUIRED = ('emg_ta', 'emg_gas', 'ankle_angle')
OPENSIM_SUFFIXES = ('.sto', '.mot')
MIN_SAMPLES = 10
# Sample rates a trial may have, Hz (the model's upper limit).
MIN_SAMPLE_RATE = 1.0
# |clinical angle| above this (rad, 143 deg) can only be degrees.
MAX_ANGLE = 2.5
# Sample intervals may differ from their median by this fraction (text rounding of times).
UNIFORM_TOLERANCE = 1e-3


class TrialError(ValueError):
    """A trial file that cannot be read as a trial; the message names file, column and line."""


class _Table:
    """Named numeric columns of one text file, with the file line of every row."""

    def __init__(self, path: Path, names: list[str], rows: np.ndarray, first_line: int,
                 in_degrees: bool) -> None:
        self.path, self.names, self.rows = path, names, rows
        self.first_line, self.in_degrees = first_line, in_degrees

    def column(self, name: str) -> np.ndarray:
        values = self.rows[:, self.names.index(name)]
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise TrialError(f'{self.path}: column {name!r} line {self.first_line + bad[0]}: '
                             f'{values[bad[0]]} is not a finite number')
        return values


def _parse_rows(path: Path, names: list[str], lines: list[list[str]], first_line: int,
                in_degrees: bool = False) -> _Table:
    rows = np.empty((len(lines), len(names)))
    for index, fields in enumerate(lines):
        line = first_line + index
        if len(fields) != len(names):
            raise TrialError(f'{path}: line {line}: {len(fields)} values, expected {len(names)}')
        for column, text in enumerate(fields):
            try:
                rows[index, column] = float(text)
            except ValueError:
                raise TrialError(f'{path}: column {names[column]!r} line {line}: {text!r} is not '
                                 f'a number') from None
    return _Table(path, names, rows, first_line, in_degrees)


def _read_text(path: Path) -> str:
    """The file as text (UTF-8), or TrialError naming the file and what is wrong."""
    try:
        return path.read_bytes().decode('utf-8')
    except OSError as exc:
        raise TrialError(f'{path}: cannot read: {exc.strerror}') from None
    except UnicodeDecodeError as exc:
        raise TrialError(f'{path}: byte {exc.start} (0x{exc.object[exc.start]:02x}) is not '
                         f'UTF-8 text: not a text trial file') from None


def _read_csv_table(path: Path) -> _Table:
    try:
        records = [r for r in csv.reader(io.StringIO(_read_text(path), newline='')) if r]
    except csv.Error as exc:
        raise TrialError(f'{path}: not a CSV file ({exc})') from None
    if not records:
        raise TrialError(f'{path}: empty file')
    names = [name.strip() for name in records[0]]
    return _parse_rows(path, names, [[f.strip() for f in r] for r in records[1:]], 2)


def _read_opensim_table(path: Path) -> _Table:
    lines = _read_text(path).splitlines()
    end = next((i for i, line in enumerate(lines) if line.strip().lower() == 'endheader'), None)
    if end is None or end + 1 >= len(lines):
        raise TrialError(f"{path}: no 'endheader' line followed by column names (not an OpenSim "
                         f'storage file)')
    header = {key.strip().lower(): value.strip().lower()
              for key, _, value in (line.partition('=') for line in lines[:end]) if value}
    names = lines[end + 1].split()
    body = [line.split() for line in lines[end + 2:] if line.strip()]
    return _parse_rows(path, names, body, end + 3, header.get('indegrees') == 'yes')


def _time_base(table: _Table) -> np.ndarray:
    if 'time' not in table.names:
        raise TrialError(f"{table.path}: missing column 'time'")
    time = table.column('time')
    if time.size < MIN_SAMPLES:
        raise TrialError(f'{table.path}: {time.size} rows, a trial needs at least {MIN_SAMPLES}')
    step = np.diff(time)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        raise TrialError(f"{table.path}: column 'time' line {table.first_line + bad[0] + 1}: "
                         f'{time[bad[0] + 1]:g} s is not after {time[bad[0]]:g} s')
    median = float(np.median(step))
    if not MIN_SAMPLE_RATE <= 1.0 / median <= MAX_SAMPLE_RATE:
        raise TrialError(f"{table.path}: column 'time': sample period {median:g} s is "
                         f'{1.0 / median:g} Hz, outside [{MIN_SAMPLE_RATE:g}, '
                         f'{MAX_SAMPLE_RATE:g}] Hz')
    bad = np.flatnonzero(np.abs(step - median) > UNIFORM_TOLERANCE * median)
    if bad.size:
        raise TrialError(f"{table.path}: column 'time' line {table.first_line + bad[0] + 1}: "
                         f'step {step[bad[0]]:g} s differs from the sample period {median:g} s '
                         f'(the time base must be uniform)')
    return time


def _angle(table: _Table, name: str) -> np.ndarray:
    angle = table.column(name)
    if table.in_degrees:
        return radians_from_degrees(angle)
    bad = np.flatnonzero(np.abs(angle) > MAX_ANGLE)
    if bad.size:
        raise TrialError(f'{table.path}: column {name!r} line {table.first_line + bad[0]}: '
                         f'{angle[bad[0]]:g} looks like degrees (|angle| > {MAX_ANGLE} rad); '
                         f'the ankle angle must be in rad')
    return angle


def _columns(defaults: Mapping[str, str], overrides: Mapping[str, str] | None) -> dict[str, str]:
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise TrialError(f'columns: unknown trial field {unknown[0]!r} (known: '
                         f'{", ".join(defaults)})')
    return {**defaults, **overrides}


def _trial(name: str, time: np.ndarray, values: dict[str, np.ndarray | None],
           envelope: bool) -> Trial:
    return Trial(name=name, time=time, emg_ta=values['emg_ta'], emg_gas=values['emg_gas'],
                 ankle_angle=values['ankle_angle'], is_envelope=envelope,
                 ankle_torque=values.get('ankle_torque'), grf_vertical=values.get('grf_vertical'))


def read_csv(path: str | Path, *, envelope: bool,
             columns: Mapping[str, str] | None = None) -> Trial:
    """A trial from a CSV file with a header row.

    Columns: ``time`` (s), ``emg_ta``, ``emg_gas`` (V raw, or envelopes when ``envelope``),
    ``ankle_angle`` (clinical, rad), optional ``ankle_torque`` (N*m, + dorsiflexion) and
    ``grf_vertical`` (N). ``columns`` maps trial fields to other column names.
    """
    path = Path(path)
    table = _read_csv_table(path)
    mapping = _columns(CSV_COLUMNS, columns)
    time = _time_base(table)
    values: dict[str, np.ndarray | None] = {}
    for field, column in mapping.items():
        if column not in table.names:
            if field in REQUIRED or (columns and field in columns):
                raise TrialError(f'{path}: missing column {column!r}')
            values[field] = None
        else:
            values[field] = (_angle(table, column) if field == 'ankle_angle'
                             else table.column(column))
    return _trial(path.stem, time, values, envelope)


def read_opensim(path_or_dir: str | Path, *, columns: Mapping[str, str] | None = None,
                 envelope: bool = True) -> Trial:
    """A trial from an OpenSim storage file, or a directory of them on one time base.

    Parameters
    ----------
    path_or_dir : path
        A ``.sto``/``.mot`` file, or a directory whose ``.sto``/``.mot`` files are merged (each
        trial column is taken from the one file that has it; every file used must have the same
        time column).
    columns : mapping, optional
        Trial field -> column name, overriding ``OPENSIM_COLUMNS`` (the CEINMS-RT names
        ``tib_ant_r``, ``med_gas_r``, ``ankle_angle_r``, ``ankle_angle_r_moment``,
        ``ground_force_vy``). Optional fields not found are None unless named here.
    envelope : bool
        Whether the EMG columns are envelopes (True for OpenSim EMG files such as emgFilt.sto).

    Notes
    -----
    Angles of a file whose header says ``inDegrees=yes`` are converted to rad.
    """
    path = Path(path_or_dir)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in OPENSIM_SUFFIXES)
        if not files:
            raise TrialError(f'{path}: no .sto or .mot files')
    elif path.exists():
        files = [path]
    else:
        raise TrialError(f'{path}: no such file or directory')
    tables = [_read_opensim_table(f) for f in files]
    mapping = _columns(OPENSIM_COLUMNS, columns)
    time: np.ndarray | None = None
    reference: _Table | None = None
    values: dict[str, np.ndarray | None] = {}
    for field, column in mapping.items():
        holders = [t for t in tables if column in t.names]
        if len(holders) > 1:
            raise TrialError(f'{path}: column {column!r} is in both {holders[0].path.name} and '
                             f'{holders[1].path.name}')
        if not holders:
            if field in REQUIRED or (columns and field in columns):
                raise TrialError(f'{path}: missing column {column!r} (in none of '
                                 f'{", ".join(f.name for f in files)})')
            values[field] = None
            continue
        table = holders[0]
        table_time = _time_base(table)
        if time is None:
            time, reference = table_time, table
        elif table_time.shape != time.shape or not np.allclose(
                table_time, time, rtol=0.0, atol=UNIFORM_TOLERANCE * (time[1] - time[0])):
            raise TrialError(f'{table.path}: time base ({table_time.size} rows, '
                             f'{table_time[0]:g}-{table_time[-1]:g} s) differs from '
                             f'{reference.path.name} ({time.size} rows, '
                             f'{time[0]:g}-{time[-1]:g} s)')
        values[field] = _angle(table, column) if field == 'ankle_angle' else table.column(column)
    assert time is not None  # REQUIRED columns were found
    return _trial(path.stem if path.is_file() else path.name, time, values, envelope)


def _is_bag(path: Path) -> bool:
    return path.suffix.lower() == '.mcap' or (path.is_dir() and (path / 'metadata.yaml').exists())


def load_trial(path: str | Path, *, envelope: bool | None = None,
               columns: Mapping[str, str] | None = None) -> Trial:
    """Read a trial, choosing the reader by the path.

    ``.csv`` -> :func:`read_csv`; ``.sto``/``.mot`` or a directory of them -> :func:`read_opensim`;
    a rosbag2 directory (``metadata.yaml``) or ``.mcap`` file -> ``bagio.read_trial``.
    ``envelope=None`` is each format's default: raw EMG for CSV, envelopes for OpenSim, as
    recorded for bags; True or False overrides it.
    """
    path = Path(path)
    if _is_bag(path):
        from .bagio import read_trial  # rosbags is only imported when a bag is read
        trial = read_trial(path)
        if envelope is not None and envelope != trial.is_envelope:
            trial = dataclasses.replace(trial, is_envelope=envelope)
        return trial
    if path.suffix.lower() == '.csv':
        return read_csv(path, envelope=bool(envelope), columns=columns)
    if path.suffix.lower() in OPENSIM_SUFFIXES or path.is_dir():
        return read_opensim(path, columns=columns, envelope=True if envelope is None else envelope)
    if not path.exists():
        raise TrialError(f'{path}: no such file or directory')
    raise TrialError(f'{path}: unknown trial format (expected .csv, .sto, .mot, an OpenSim '
                     f'directory, a rosbag2 directory or .mcap)')


def parse_columns(text: str) -> dict[str, str]:
    """``'emg_ta=TA,ankle_angle=angle'`` -> ``{'emg_ta': 'TA', 'ankle_angle': 'angle'}``."""
    pairs = {}
    for item in filter(None, (part.strip() for part in text.split(','))):
        field, sep, column = item.partition('=')
        if not sep or not field.strip() or not column.strip():
            raise TrialError(f'columns: {item!r} is not field=column')
        pairs[field.strip()] = column.strip()
    return pairs


__all__ = ['CSV_COLUMNS', 'OPENSIM_COLUMNS', 'TrialError', 'load_trial', 'parse_columns',
           'read_csv', 'read_opensim']
