"""A small trial synthesised by the project's model itself, for fitting tests."""
from __future__ import annotations

import numpy as np

from emg_ankle_control.model import MskParameters, predict_batch, replace
from emg_ankle_control.recordings.trial import Trial

RATE = 100.0
#: The "true" parameters of the synthetic subject: Table I values, other delays / shape factors.
TRUTH = {'dorsiflexor.max_isometric_force': 1500.0, 'plantarflexor.max_isometric_force': 4200.0,
         'dorsiflexor.delay': 0.05, 'plantarflexor.delay': 0.08,
         'dorsiflexor.shape_factor': -1.5, 'plantarflexor.shape_factor': -0.8}


def gait_like_trial(seconds: float = 12.0, truth: dict | None = None,
                    torque_scale: float = 1.0) -> tuple[Trial, MskParameters]:
    """Envelopes and angle of a walking-like cycle (1.1 s), the torque the model predicts plus
    0.5 N·m of measurement noise (so the best error is not 0, as with real data).

    Returns the trial and the parameters that made it (``torque_scale`` multiplies the
    reference torque afterwards, to make a subject the bounds cannot fit).
    """
    params = replace(MskParameters.default(), **(TRUTH if truth is None else truth))
    time = np.arange(0.0, seconds, 1.0 / RATE)
    phase = 2 * np.pi * time / 1.1
    rng = np.random.default_rng(42)
    ta = 0.05 + 0.5 * np.maximum(np.cos(phase), 0.0) ** 2 + 0.02 * rng.random(time.size)
    gas = 0.03 + 0.8 * np.maximum(np.sin(phase - 0.6), 0.0) ** 3 + 0.02 * rng.random(time.size)
    angle = np.deg2rad(5.0 * np.sin(phase) - 4.0 * np.sin(2 * phase + 0.3))
    torque = (predict_batch(params, RATE, ta, gas, angle, envelope=True).torque
              + rng.normal(0.0, 0.5, time.size))
    return Trial('synthetic', time, ta, gas, angle, True, torque_scale * torque, None,
                 'walking', synthetic=True), params
