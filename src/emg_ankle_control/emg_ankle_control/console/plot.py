"""Text plots of the console: traces on a fixed value range, with marked levels, and bars.

A fixed range (not one scaled to the data, as a sparkline is) keeps the limits where they are:
the ankle angle is drawn between the ends of the range of motion, with the soft-limit walls as
lines. ROS-free and deterministic, so the plots are unit tested as strings.
"""
from __future__ import annotations

import math


def value_row(value: float, low: float, high: float, height: int) -> int:
    """Row of ``value`` (0 = top = ``high``), clipped into the plot."""
    fraction = (value - low) / (high - low)
    return min(height - 1, max(0, round((1.0 - fraction) * (height - 1))))


def plot(traces: list[tuple[list[float], str]], low: float, high: float, width: int,
         height: int, levels: list[tuple[float, str]] = ()) -> list[str]:
    """``height`` lines of ``width`` characters: each trace (values, mark), newest at the right.

    ``levels`` (value, character) are drawn as horizontal lines under the traces; a trace with
    more values than ``width`` shows its last ``width``.
    """
    if not (high > low and width > 0 and height > 1):
        raise ValueError(f'plot range [{low}, {high}] of {width} x {height} is empty')
    rows = [[' '] * width for _ in range(height)]
    for value, character in levels:
        if low <= value <= high:
            rows[value_row(value, low, high, height)] = [character] * width
    for values, mark in traces:
        shown = values[-width:]
        offset = width - len(shown)
        for column, value in enumerate(shown):
            if math.isfinite(value):
                rows[value_row(value, low, high, height)][offset + column] = mark
    return [''.join(row) for row in rows]


def bar(fraction: float, width: int) -> str:
    """A bar of ``width`` characters filled to ``fraction`` (clipped to [0, 1]) in eighths."""
    if not math.isfinite(fraction):
        fraction = 0.0
    eighths = round(min(1.0, max(0.0, fraction)) * width * 8)
    full, part = divmod(eighths, 8)
    partial = ' ▏▎▍▌▋▊▉'[part] if full < width else ''
    return ('█' * full + partial).ljust(width)
