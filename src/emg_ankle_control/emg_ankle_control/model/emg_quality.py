"""Quality of the raw EMG: electrode off, saturation and mains interference, as a stream.

Not part of the paper's model: a guard in front of it. The activation node runs it on every raw
packet and reports on ``/diagnostics`` what it finds; the model still runs (a flat channel gives
zero activation by itself, a saturated or mains-contaminated one is bounded by the driver's
torque limits), but the operator is told.

Every indicator carries its state across packets, so packet by packet equals one pass:

- *electrode off*: every sample-to-sample change of a channel over the last ``window`` seconds
  is below ``flat_level`` (V): a flat line, whatever its DC offset. A run length, not an average:
  it is named ``window`` after the line goes flat however large the EMG was before (an average
  of the change would take longer the stronger the preceding contraction). A channel held at
  the rail is flat too, but it is named saturated, not electrode off;
- *saturation*: the exponential moving average (``scipy.signal.lfilter`` with carried state,
  time constant ``window``, as for mains below) of the fraction of samples at or beyond
  ``saturation_level`` (V) exceeds 5 %;
- *mains interference*: the power in a narrow band around ``mains_frequency`` (a second-order
  ``scipy.signal.iirpeak`` filter, Q = 10) exceeds ``mains_fraction`` of the channel's power
  above 20 Hz (a 2nd-order Butterworth high-pass removes offset and motion artefact).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

SATURATED_FRACTION = 0.05
MAINS_Q = 10.0
POWER_HIGHPASS_HZ = 20.0
# How each indicator is named on /diagnostics (the activation node; the operator console reads it).
QUALITY_TEXT = {'flat': 'electrode off (flat line)', 'saturated': 'EMG saturated',
                'mains': 'mains interference'}


class QualityError(ValueError):
    """A quality setting outside its range; the message names it."""


@dataclass(frozen=True)
class QualitySettings:
    """Thresholds of :class:`EmgQualityMonitor` (node parameters ``quality.*``)."""

    window: float = 0.2             # s, flat run length and time constant of the averages
    flat_level: float = 1e-7        # V, |x[k] - x[k-1]| below this for window s: electrode off
    saturation_level: float = 0.01  # V, |x| at or beyond this counts as saturated
    mains_frequency: float = 50.0   # Hz (60 in the Americas)
    mains_fraction: float = 0.5     # of the channel's power in the mains band

    def __post_init__(self):
        checks = (('window', self.window, 0.01, 10.0), ('flat_level', self.flat_level, 0.0, 1.0),
                  ('saturation_level', self.saturation_level, 1e-6, 100.0),
                  ('mains_frequency', self.mains_frequency, 40.0, 70.0),
                  ('mains_fraction', self.mains_fraction, 0.01, 1.0))
        for name, value, low, high in checks:
            if not low <= value <= high:
                raise QualityError(f'quality.{name} = {value} is outside [{low}, {high}]')


class EmgQualityMonitor:
    """Streaming quality indicators of raw EMG blocks (channels, n).

    Parameters
    ----------
    settings : QualitySettings
    sample_rate : float
        Hz; the mains band must lie below Nyquist.
    channels : int
        Number of rows of every block.
    """

    def __init__(self, settings: QualitySettings, sample_rate: float, channels: int = 2):
        if not sample_rate > 2.5 * settings.mains_frequency:
            raise QualityError(f'sample_rate = {sample_rate} Hz is too low to watch '
                               f'{settings.mains_frequency} Hz mains interference')
        self.settings = settings
        self._flat_samples = max(1, round(settings.window * sample_rate))
        decay = np.exp(-1.0 / (settings.window * sample_rate))
        self._average = ([1.0 - decay], [1.0, -decay])
        self._peak = signal.iirpeak(settings.mains_frequency, MAINS_Q, fs=sample_rate)
        self._highpass = signal.butter(2, POWER_HIGHPASS_HZ, 'highpass', fs=sample_rate)
        self._previous = None
        # states: flat run length, peak filter, high-pass, averages of saturated, mains, total power
        self._flat_run = np.zeros(channels, dtype=int)
        self._peak_state = np.zeros((channels, 2))
        self._highpass_state = np.zeros((channels, 2))
        self._average_states = np.zeros((3, channels, 1))

    def _smooth(self, index: int, values: np.ndarray) -> np.ndarray:
        out, self._average_states[index] = signal.lfilter(
            *self._average, values, axis=-1, zi=self._average_states[index])
        return out

    def _count_flat_run(self, raw: np.ndarray) -> None:
        """Carry, per channel, the number of consecutive changes below ``flat_level``."""
        if self._previous is None:
            self._previous = raw[:, :1]
        change = np.abs(np.diff(raw, axis=1, prepend=self._previous))
        self._previous = raw[:, -1:]
        moved = change >= self.settings.flat_level
        # the run since the last change that moved (argmax of the reversed row), or longer by n
        self._flat_run = np.where(moved.any(axis=1), np.argmax(moved[:, ::-1], axis=1),
                                  self._flat_run + raw.shape[1])

    def process(self, raw: np.ndarray) -> dict[str, np.ndarray]:
        """Indicators at the last sample of ``raw`` (channels, n): bool arrays per channel.

        Returns ``{'flat': ..., 'saturated': ..., 'mains': ...}``.
        """
        raw = np.asarray(raw, dtype=float)
        self._count_flat_run(raw)
        saturated = (np.abs(raw) >= self.settings.saturation_level).astype(float)
        mains, self._peak_state = signal.lfilter(*self._peak, raw, axis=-1, zi=self._peak_state)
        above, self._highpass_state = signal.lfilter(*self._highpass, raw, axis=-1,
                                                     zi=self._highpass_state)
        saturated_fraction = self._smooth(0, saturated)[:, -1]
        mains_power = self._smooth(1, mains ** 2)[:, -1]
        total_power = self._smooth(2, above ** 2)[:, -1]
        is_saturated = saturated_fraction > SATURATED_FRACTION
        return {   # a channel held at the rail is saturated, not an electrode off
            'flat': (self._flat_run >= self._flat_samples) & ~is_saturated,
            'saturated': is_saturated,
            'mains': mains_power > self.settings.mains_fraction * total_power,
        }
