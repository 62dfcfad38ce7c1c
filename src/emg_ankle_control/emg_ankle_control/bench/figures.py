"""Benchmark figures: one measured value with its unit and target, the table and the JSON file.

``bench/results.json`` holds ``{"machine": {...}, "date": ..., "settings": {...},
"figures": [{"name", "value", "unit", "target", "met", ...}, ...]}``: ``target`` is a string
such as ``">= 1000"`` (or null for a figure that is only reported), ``met`` is true / false
against it (null without a target, or when the value could not be measured: NaN is written as
null).
"""
from __future__ import annotations

import datetime
import json
import math
import operator
import os
import platform
from dataclasses import asdict, dataclass, field
from pathlib import Path

_COMPARISONS = {'>=': operator.ge, '<=': operator.le}


@dataclass(frozen=True)
class Figure:
    """One benchmark figure.

    Attributes
    ----------
    name : str
        Short dotted name, e.g. ``model.batch.real_time_factor``.
    value : float
        The measured value (NaN when it could not be measured).
    unit : str
        Unit of ``value`` and of the target.
    target : str or None
        ``'>= X'`` or ``'<= X'``; None for a figure without a target.
    note : str
        How it was measured, in a few words (shown in docs/benchmarks.md).
    """

    name: str
    value: float
    unit: str
    target: str | None = None
    note: str = ''

    @property
    def met(self) -> bool | None:
        """Whether ``value`` meets ``target`` (None: no target, or no value)."""
        if self.target is None or not math.isfinite(self.value):
            return None
        op, bound = self.target.split()
        return bool(_COMPARISONS[op](self.value, float(bound)))

    def as_json(self) -> dict:
        entry = asdict(self)
        entry['value'] = self.value if math.isfinite(self.value) else None
        entry['met'] = self.met
        return entry


def machine() -> dict:
    """CPU count, CPU model and Python / OS of this computer."""
    model = platform.processor() or ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'nproc': os.cpu_count(), 'cpu_model': model, 'python': platform.python_version(),
            'system': f'{platform.system()} {platform.release()}'}


@dataclass
class Results:
    """Figures of one benchmark run, with the machine, date and settings."""

    settings: dict
    figures: list[Figure] = field(default_factory=list)
    details: dict = field(default_factory=dict)

    def add(self, figures: list[Figure]) -> None:
        self.figures.extend(figures)

    def as_json(self) -> dict:
        return {'date': datetime.datetime.now().astimezone().isoformat(timespec='seconds'),
                'machine': machine(), 'settings': self.settings,
                'figures': [f.as_json() for f in self.figures], 'details': self.details}

    def write(self, path: str | Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(clean(self.as_json()), indent=2, allow_nan=False) + '\n')


def format_value(value: float) -> str:
    """A figure's value with 3-4 significant digits (``n/a`` when not measured)."""
    if not math.isfinite(value):
        return 'n/a'
    if value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f'{value:.3g}'
    return f'{value:.4g}' if abs(value) < 1000 else f'{value:.0f}'


def table(figures: list[Figure]) -> str:
    """The figures as a Markdown table (name, value, unit, target, met)."""
    lines = ['| figure | value | unit | target | met |', '|---|---|---|---|---|']
    for f in figures:
        met = {True: 'yes', False: '**no**', None: ''}[f.met]
        lines.append(f'| {f.name} | {format_value(f.value)} | {f.unit} | {f.target or ""} '
                     f'| {met} |')
    return '\n'.join(lines)


def clean(value):
    """``value`` (nested dicts / lists of numbers) with NaN and inf replaced by None."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
