"""Raw-EMG quality watch (model/emg_quality.py): electrode off, saturation, mains, as a stream."""
import numpy as np
import pytest

from emg_ankle_control.model.emg_quality import EmgQualityMonitor, QualityError, QualitySettings

FS = 1000.0
SETTINGS = QualitySettings()
WINDOW_SAMPLES = round(SETTINGS.window * FS)


def _emg(amplitude: float, n: int, seed: int = 0) -> np.ndarray:
    """Two channels of noise-like EMG on a 2 mV electrode offset (within the 10 mV range)."""
    return 2e-3 + np.random.default_rng(seed).normal(0.0, amplitude, (2, n))


def _flags_per_sample(raw: np.ndarray) -> dict[str, np.ndarray]:
    """Each indicator after every sample, fed one sample at a time: (kinds) -> (channels, n)."""
    monitor = EmgQualityMonitor(SETTINGS, FS)
    steps = [monitor.process(raw[:, k:k + 1]) for k in range(raw.shape[1])]
    return {kind: np.array([step[kind] for step in steps]).T for kind in steps[0]}


@pytest.mark.parametrize('amplitude', [1e-5, 1e-3, 5e-3])
def test_flat_line_is_named_one_window_after_it_starts_whatever_came_before(amplitude):
    raw = _emg(amplitude, 3000)
    hold, resume = 1000, 2000
    raw[:, hold:resume] = raw[:, hold - 1:hold]   # the electrode comes off: the value holds
    flat = _flags_per_sample(raw)['flat']
    # the change at sample `hold` is the first zero one: WINDOW_SAMPLES of them end here
    first = hold + WINDOW_SAMPLES - 1
    assert not flat[:, :first].any()
    assert flat[:, first:resume].all()
    assert not flat[:, resume:].any()   # named off again at the first sample that moves


def test_packets_equal_one_pass():
    rng = np.random.default_rng(3)
    raw = _emg(1e-3, 4000, seed=3)
    raw[0, 800:1500] = raw[0, 799]                              # flat tibialis
    raw[1, 2000:2600] = np.clip(raw[1, 2000:2600] * 100, -0.01, 0.01)   # saturated
    t = np.arange(3000, 3800) / FS
    raw[0, 3000:3800] += 5e-3 * np.sin(2 * np.pi * SETTINGS.mains_frequency * t)   # mains
    per_sample = _flags_per_sample(raw)
    for kind, flags in per_sample.items():
        assert flags.any(), f'{kind} never flagged: the test would not compare anything'
    monitor = EmgQualityMonitor(SETTINGS, FS)
    cuts = np.sort(rng.choice(np.arange(1, raw.shape[1]), 150, replace=False))
    ends = np.append(cuts, raw.shape[1]) - 1
    for chunk, end in zip(np.split(raw, cuts, axis=1), ends):
        for kind, values in monitor.process(chunk).items():
            assert np.array_equal(values, per_sample[kind][:, end]), (kind, end)


def test_clean_emg_raises_nothing_and_each_fault_only_its_own_flag():
    clean = _flags_per_sample(_emg(1e-3, 3000))
    assert not any(values[:, WINDOW_SAMPLES:].any() for values in clean.values())
    raw = _emg(1e-3, 3000)
    raw[1] = np.clip(raw[1] * 100, -0.01, 0.01)
    t = np.arange(3000) / FS
    raw[0] += 5e-3 * np.sin(2 * np.pi * SETTINGS.mains_frequency * t)
    flags = _flags_per_sample(raw)
    settled = slice(2000, None)
    assert flags['saturated'][1, settled].all() and not flags['saturated'][0, settled].any()
    assert flags['mains'][0, settled].all()
    assert not flags['flat'][:, settled].any()


@pytest.mark.parametrize('field, value, words', [
    ('window', 0.0, 'quality.window = 0.0 is outside [0.01, 10.0]'),
    ('flat_level', -1e-7, 'quality.flat_level = -1e-07 is outside [0.0, 1.0]'),
    ('mains_frequency', 100.0, 'quality.mains_frequency = 100.0 is outside [40.0, 70.0]'),
])
def test_bad_setting_is_named_with_its_range(field, value, words):
    with pytest.raises(QualityError, match=words.replace('[', r'\[').replace(']', r'\]')):
        QualitySettings(**{field: value})


def test_sample_rate_too_low_for_the_mains_band_is_refused():
    with pytest.raises(QualityError, match='sample_rate = 100.0 Hz is too low'):
        EmgQualityMonitor(SETTINGS, 100.0)
