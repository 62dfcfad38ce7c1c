"""config/fitted_subject06.yaml: loads as the nodes load it and predicts held-out real strides;
config/fitted_virtual_subject.yaml: the virtual subject's walking fit, defined over the angles of
its other tasks."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from emg_ankle_control.cli.evaluate import evaluate_trial
from emg_ankle_control.evaluation.windows import TimeRange
from emg_ankle_control.recordings import bagio
from emg_ankle_control.model import MuscleModel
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


def test_virtual_subject_fit_reproduces_its_walking_and_holds_its_mvc_values():
    params = load_yaml(ROOT / 'config' / 'fitted_virtual_subject.yaml')
    # calibrate bags/mvc_calibration (docs/closed_loop.md: TA 0.4351 mV, GAS 0.3211 mV)
    assert params.emg.normalisation == 'mvc'
    assert round(params.emg.mvc_dorsiflexor * 1e3, 4) == 0.4351
    assert round(params.emg.mvc_plantarflexor * 1e3, 4) == 0.3211
    angles = np.deg2rad(np.arange(-40.0, 35.5, 0.5))   # fit --feasible-range=-40:35
    zeros = np.zeros_like(angles)
    MuscleModel(params).evaluate(zeros, zeros, angles, zeros)   # no GeometryError
    walking = bagio.read_trial(ROOT / 'bags' / 'walking')
    result = evaluate_trial(walking, params, 'walking', TimeRange(None, None))
    # the training trial (header: R² 0.8805 sample-wise)
    assert result.repetitions >= 28 and result.r2 > 0.85 and result.r2_samplewise > 0.85
