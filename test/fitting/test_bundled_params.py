"""config/fitted_subject06.yaml: loads as the nodes load it and predicts held-out real strides."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from emg_ankle_control.cli.evaluate import evaluate_trial
from emg_ankle_control.evaluation.windows import TimeRange
from emg_ankle_control.model.parameters import load_yaml
from emg_ankle_control.recordings.trial_io import load_trial
from rosgraph import REAL_WALKING

ROOT = Path(__file__).resolve().parents[2]
REAL_TRIAL = REAL_WALKING


def test_bundled_parameters_predict_the_held_out_40_percent():
    params = load_yaml(ROOT / 'config' / 'fitted_subject06.yaml')
    trial = load_trial(REAL_TRIAL)
    split = float(trial.time[0] + 0.6 * (trial.time[-1] - trial.time[0]))
    result = evaluate_trial(trial, params, 'walking', TimeRange(split, None))
    # docs/fitting.md: R² 0.936, NRMSE 0.088 on the averaged strides (paper: 0.821, 0.117).
    assert result.repetitions >= 14
    assert result.r2 > 0.9 and result.nrmse < 0.1
    assert np.isfinite(result.r2_samplewise) and result.r2_samplewise > 0.8
