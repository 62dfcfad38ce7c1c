"""Print the measured times to safe state of the fault suite as a markdown table.

``python test/faults/fault_table.py LOG`` reads the JSON lines ``fault_loop.record_time`` appended
to LOG (one per case and repeat) and prints, per case: repeats, max and median time, the bound.
"""
from __future__ import annotations

import json
import statistics
import sys


def table(lines: list[str]) -> str:
    cases: dict[str, list[float]] = {}
    bounds: dict[str, float] = {}
    for line in lines:
        if line.strip():
            row = json.loads(line)
            cases.setdefault(row['case'], []).append(row['seconds'])
            bounds[row['case']] = row['bound']
    out = ['| case | repeats | max (ms) | median (ms) | bound (ms) |', '|---|---|---|---|---|']
    for case, times in cases.items():
        out.append(f'| {case} | {len(times)} | {1e3 * max(times):.1f} | '
                   f'{1e3 * statistics.median(times):.1f} | {1e3 * bounds[case]:.0f} |')
    return '\n'.join(out)


if __name__ == '__main__':
    with open(sys.argv[1]) as file:
        print(table(file.readlines()))
