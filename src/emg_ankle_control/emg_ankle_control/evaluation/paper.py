"""The paper's published accuracy figures, for side-by-side comparison (Shah et al., Tables II and
III, section III.B)."""
from __future__ import annotations

from typing import NamedTuple


class PaperAccuracy(NamedTuple):
    """One row of Table II (offline ankle torque prediction accuracy) or of Table III."""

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

#: Real-time rows per task (Table III, weight-bearing closed loop; the seated open-loop angle of
#: section III.B), keyed by the comparison names of ``evaluation.closed_loop.COMPARISONS``.
TABLE_III: dict[str, dict[str, PaperAccuracy]] = {
    'standing_on_toes': {
        'angle': PaperAccuracy('Ankle angle vs Prosthesis angle', 0.1461, 0.9572),
        'model_vs_intact': PaperAccuracy('Model predicted torque vs Intact side torque',
                                         0.2223, 0.8671),
        'model_vs_prosthesis': PaperAccuracy('Model predicted torque vs Prosthesis torque',
                                             0.1044, 0.9689),
    },
    'sit_to_stand': {
        'angle': PaperAccuracy('Ankle angle vs Prosthesis angle', 0.1752, 0.6071),
        'model_vs_intact': PaperAccuracy('Model predicted torque vs Intact side torque',
                                         0.41, 0.7012),
        'model_vs_prosthesis': PaperAccuracy('Model predicted torque vs Prosthesis torque',
                                             0.1287, 0.8921),
    },
    'seated': {
        'angle': PaperAccuracy('Ankle angle vs Prosthesis angle (open loop, III.B)',
                               0.1935, 0.7749),
    },
}
