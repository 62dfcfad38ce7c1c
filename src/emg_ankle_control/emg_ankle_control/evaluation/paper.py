"""The paper's published accuracy figures, for side-by-side comparison (Shah et al., Table II)."""
from __future__ import annotations

from typing import NamedTuple


class PaperAccuracy(NamedTuple):
    """One row of Table II: offline ankle torque prediction accuracy."""

    label: str
    nrmse: float
    r2: float


#: Table II rows per task name of ``Trial.task``; walking compares with the 1.0 m/s row (the
#: speed of the bundled real trial).
TABLE_II: dict[str, PaperAccuracy] = {
    'walking': PaperAccuracy('Walking 1 m/s', 0.1173, 0.8210),
    'sit_to_stand': PaperAccuracy('Sit to stand', 0.1695, 0.7792),
    'standing_on_toes': PaperAccuracy('Standing on toes', 0.1656, 0.6842),
    'squatting': PaperAccuracy('Squatting', 0.1882, 0.6205),
}
