"""The pipeline: eq. 12, MuscleModel against a hand evaluation, streaming == batch."""
import math

import numpy as np
import pytest

from emg_ankle_control.model import msk
from emg_ankle_control.model.activation import ActivationDynamics
from emg_ankle_control.model.emg import EmgProcessor
from emg_ankle_control.model.parameters import MskParameters, replace


def test_eq12_by_hand():
    assert msk.ankle_torque(1000.0, 0.04, 2000.0, 0.05) == pytest.approx(-60.0)


def hand_muscle(p, m, theta_ref, theta_max, a, theta, theta_rate, sign=1.0):
    """Eqs. 3-11 for one muscle with the math module, written out from the paper."""
    c = p.contraction
    r = m.max_moment_arm * math.cos(theta - theta_max)
    l_mt = (m.optimal_fibre_length * math.cos(m.pennation_at_optimal) + m.tendon_slack_length
            + sign * m.max_moment_arm * (math.sin(theta_max - theta)
                                         - math.sin(theta_max - theta_ref)))
    thickness = m.optimal_fibre_length * math.sin(m.pennation_at_optimal)
    l_ce = math.sqrt((l_mt - m.tendon_slack_length) ** 2 + thickness ** 2)
    phi = math.asin(thickness / l_ce)
    v_ce = -sign * r * theta_rate * math.cos(phi)
    vmax = c.max_velocity * m.optimal_fibre_length
    if v_ce < 0:
        f_v = (vmax + v_ce) / (vmax - c.shape_k * v_ce)
    else:
        f_v = c.force_n + (c.force_n - 1) * (v_ce - vmax) / (7.56 * c.shape_k * v_ce + vmax)
    f_l = math.exp(-((m.optimal_fibre_length - l_ce) / (m.optimal_fibre_length * c.width)) ** 2)
    f_pe = (m.max_isometric_force * ((l_ce - m.optimal_fibre_length)
                                     / (m.optimal_fibre_length * c.passive_strain)) ** 2
            if l_ce > m.optimal_fibre_length else 0.0)
    return (m.max_isometric_force * f_l * f_v * a + f_pe) * math.cos(phi), r, l_ce, v_ce


@pytest.mark.parametrize('geometry', ['paper', 'consistent'])
@pytest.mark.parametrize('angle, velocity', [(0.0, 0.0), (0.2, -1.5), (-0.3, 2.0)])
def test_muscle_model_matches_the_equations_written_out(geometry, angle, velocity):
    p = replace(MskParameters.default(), geometry=geometry)
    theta, rate = math.pi / 2 - angle, -velocity
    sign = -1.0 if geometry == 'consistent' else 1.0
    d_force, d_arm, d_len, d_vel = hand_muscle(p, p.dorsiflexor, p.theta_max, p.theta_ref, 0.3,
                                               theta, rate, sign)
    p_force, p_arm, p_len, p_vel = hand_muscle(p, p.plantarflexor, p.theta_ref, p.theta_max, 0.6,
                                               theta, rate)
    sample = msk.MuscleModel(p).evaluate(0.3, 0.6, angle, velocity)
    assert sample.dorsiflexor.fibre_length == pytest.approx(d_len, rel=1e-12)
    assert sample.plantarflexor.fibre_velocity == pytest.approx(p_vel, rel=1e-12, abs=1e-15)
    assert sample.dorsiflexor.fibre_velocity == pytest.approx(d_vel, rel=1e-12, abs=1e-15)
    assert sample.plantarflexor.total_force == pytest.approx(p_force, rel=1e-12)
    assert sample.torque == pytest.approx(d_force * d_arm - p_force * p_arm, rel=1e-12)
    assert sample.torque == pytest.approx(sample.dorsiflexor_torque + sample.plantarflexor_torque)
    assert np.ndim(sample.torque) == 0


def test_more_plantarflexor_activation_means_more_plantarflexion_torque():
    model = msk.MuscleModel(MskParameters.default())
    torques = model.evaluate(0.1, np.linspace(0, 1, 5), 0.05, 0.0).torque
    assert np.all(np.diff(torques) < 0)


def test_velocity_estimator_backward_difference_across_packets():
    estimator = msk.AngleVelocityEstimator(100.0)
    first = estimator.process([0.1, 0.12])
    second = estimator.process([0.11])
    assert list(first) == pytest.approx([0.0, 2.0])
    assert list(second) == pytest.approx([-1.0])


def test_velocity_low_pass_sample_by_sample_equals_the_whole_array():
    """Irregular stamps (state frames arrive in bursts) and a stamp that goes back."""
    rng = np.random.default_rng(5)
    stamps = np.cumsum(rng.uniform(0.0, 0.004, 3000))
    stamps[1500:] -= 2.0
    velocity = rng.normal(0.0, 1.0, 3000)
    whole = msk.VelocityLowPass(1.0).process(stamps, velocity)
    streaming = msk.VelocityLowPass(1.0)
    one_by_one = [streaming.process(t, v)[0] for t, v in zip(stamps, velocity)]
    np.testing.assert_array_equal(one_by_one, whole)


def test_velocity_low_pass_is_first_order_at_its_cutoff():
    """A step settles with the time constant 1 / (2 pi cutoff); a sine at the cutoff passes at
    1 / sqrt(2); the first sample passes unchanged; cutoff 0 passes everything."""
    stamps = np.arange(0.0, 5.0, 0.002)
    step = msk.VelocityLowPass(2.0).process(stamps, np.r_[0.0, np.ones(stamps.size - 1)])
    tau = 1.0 / (2.0 * math.pi * 2.0)
    assert step[0] == 0.0
    assert np.interp(tau, stamps, step) == pytest.approx(1.0 - math.exp(-1.0), abs=1e-3)
    sine = msk.VelocityLowPass(2.0).process(stamps, np.sin(2.0 * math.pi * 2.0 * stamps))
    assert np.ptp(sine[stamps > 3.0]) / 2.0 == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-2)
    assert msk.VelocityLowPass(3.0).process([7.0], [1.5])[0] == 1.5
    raw = np.sin(stamps)
    np.testing.assert_array_equal(msk.VelocityLowPass(0.0).process(stamps, raw), raw)


@pytest.mark.parametrize('cutoff', [-1.0, 51.0, math.nan])
def test_velocity_low_pass_refuses_a_cutoff_outside_its_range(cutoff):
    with pytest.raises(ValueError, match=r'velocity_cutoff = .* Hz is outside \[0, 50\] Hz'):
        msk.VelocityLowPass(cutoff)


@pytest.mark.parametrize('envelope', [False, True])
def test_streaming_equals_batch_on_long_random_input(envelope):
    fs, n = 1000.0, 40000
    rng = np.random.default_rng(11)
    params = replace(MskParameters.default(), **{'dorsiflexor.delay': 0.013,
                                                 'plantarflexor.delay': 0.051,
                                                 'emg.mvc_dorsiflexor': 2e-3,
                                                 'emg.mvc_plantarflexor': 3e-3})
    burst = 1 + np.sin(np.arange(n) / 400.0)
    emg = (rng.normal(0, 1e-3, (2, n)) * burst if not envelope
           else rng.uniform(0, 1, (2, n)))
    angle = 0.25 * np.sin(np.arange(n) / 160.0) + 0.01 * rng.normal(size=n)
    batch = msk.predict_batch(params, fs, emg[0], emg[1], angle, envelope=envelope)

    processor, dynamics = EmgProcessor(params, fs), ActivationDynamics(params, fs)
    velocity, model = msk.AngleVelocityEstimator(fs), msk.MuscleModel(params)
    cuts = np.sort(rng.choice(np.arange(1, n), 3000, replace=False))
    torque, fibre = [], []
    for chunk, angles in zip(np.split(emg, cuts, axis=1), np.split(angle, cuts)):
        envelopes = chunk if envelope else processor.process(chunk)
        _, activation = dynamics.process(envelopes)
        sample = model.evaluate(activation[0], activation[1], angles, velocity.process(angles))
        torque.append(sample.torque)
        fibre.append(sample.plantarflexor.fibre_velocity)
    assert np.allclose(np.concatenate(torque), batch.torque, rtol=1e-9, atol=1e-12)
    assert np.allclose(np.concatenate(fibre), batch.plantarflexor.fibre_velocity, rtol=1e-9,
                       atol=1e-15)


def test_predict_activation_is_the_first_half_of_predict_batch():
    rng = np.random.default_rng(1)
    e = rng.uniform(0, 1, (2, 500))
    params = MskParameters.default()
    stages = msk.predict_activation(params, 100.0, e[0], e[1], envelope=True)
    result = msk.predict_batch(params, 100.0, e[0], e[1], np.zeros(500), envelope=True,
                               ankle_velocity=np.zeros(500))
    assert np.array_equal(stages.activation[1], result.activation_plantarflexor)
    assert np.array_equal(stages.envelope[0], e[0])    # envelopes are used unchanged
