"""Ankle angle, inverse-dynamics torque and vertical GRF of the virtual subject's tasks.

A task is a sequence of keyframes per repetition; between two keyframes every quantity moves on a
minimum-jerk path (zero velocity and acceleration at each keyframe), so the angle is smooth and its
velocity and acceleration exist. Each repetition rescales the keyframe durations and amplitudes
at random (seeded) to give per-repetition variability. Values are for the project's reference
subject (75 kg, 175 cm, paper II.F), per leg, clinical angle (+ dorsiflexion), torque +
dorsiflexion; the ranges and their sources are in docs/synthetic_subject.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emg_ankle_control.model.conventions import radians_from_degrees

BODY_MASS = 75.0          # kg, the paper's participant (II.F)
GRAVITY = 9.81            # m/s^2
BODY_WEIGHT = BODY_MASS * GRAVITY

# Foot segment (Winter, Biomechanics and Motor Control of Human Movement, 4th ed., table 4.1):
# mass 0.0145 M; centre of mass about 5 cm anterior of the ankle axis; moment of inertia about the
# ankle axis ~0.01 kg m^2 (radius of gyration 0.475 of a ~0.15 m segment, plus the parallel axis).
FOOT_MASS = 0.0145 * BODY_MASS
FOOT_COM_ANTERIOR = 0.05  # m
FOOT_INERTIA_AT_ANKLE = 0.01  # kg m^2


@dataclass(frozen=True)
class Keyframe:
    """One posture of a repetition, reached ``duration`` s after the previous keyframe.

    ``angle_deg``: clinical ankle angle (deg, + dorsiflexion); ``torque``: inverse-dynamics ankle
    torque (N m, + dorsiflexion; ignored for non-weight-bearing tasks, whose torque is the foot's
    own dynamics); ``grf``: vertical ground reaction force under this foot as a fraction of body
    weight. A quantity given as None has no knot at this keyframe: it moves on from its previous
    knot to its next one without stopping (in walking the angle, the torque and the force each
    reach their extremes at other phases of the stride).
    """

    duration: float
    angle_deg: float | None
    torque: float | None
    grf: float | None


@dataclass(frozen=True)
class TaskSpec:
    """Keyframes of one repetition (the first, the rest posture, gives every quantity) and the
    muscle-drive settings.

    ``weight_bearing`` False: the foot is free (seated, paper Fig. 3); the torque is then computed
    from the foot's inertia and weight (``foot_torque``). ``co_contraction``: baseline activation
    of both muscles (fraction of MVC); ``movement_drive``: extra activation of the muscle that
    moves the joint, at the repetition's peak speed (fraction of MVC). ``rest_before``: s at the
    rest posture before the first repetition; ``rest_between``: range (s) of the rest drawn
    between repetitions (0 for walking: one stride follows the other). ``duration_variability``:
    the share of the trial's variability that scales the keyframe durations (walking: strides
    vary less in time than in size).
    """

    name: str
    keyframes: tuple[Keyframe, ...]
    weight_bearing: bool
    co_contraction: float
    movement_drive: float
    rest_before: float = 1.0
    rest_between: tuple[float, float] = (0.6, 1.4)
    duration_variability: float = 1.0


# Quiet standing: half the body weight per foot, centre of pressure ~4-5 cm in front of the
# ankle -> about -17 N m per leg (Winter 1995, Gait & Posture 3:193-214).
_STAND = (3.0, -17.0, 0.5)

# Treadmill walking at 1.0 m/s, one stride (heel strike to the next heel strike of the same foot)
# per repetition: 1.1 s (~109 steps/min), stance 62 %. Phases in % of the stride and values of the
# normal-cadence ensemble averages of Winter (1991, The Biomechanics and Motor Control of Human
# Gait, 2nd ed., ankle angle, moment and vertical force) and Perry (1992, Gait Analysis: Normal
# and Pathological Function, phases and TA activity); moment ~ -1.47 N m/kg x 75 kg at its peak.
# Each quantity has knots at its own extremes only (None elsewhere), so none stops mid-stance.
WALKING_STRIDE = 1.1  # s
_WALKING_PHASES = (
    # % stride, angle deg, torque N m, GRF BW
    (0.0, 0.0, 0.0, 0.0),         # heel strike
    (4.0, None, 8.0, None),       # loading response: dorsiflexor moment, TA lowers the foot
    (8.0, -5.0, None, None),      # foot flat
    (13.0, None, None, 1.1),      # weight acceptance: first force peak
    (30.0, None, None, 0.78),     # mid-stance: force valley
    (45.0, 10.0, None, None),     # maximal dorsiflexion, the shank rotating over the foot
    (50.0, None, -110.0, 1.08),   # peak plantarflexor moment and second force peak
    (62.0, None, 0.0, 0.0),       # toe-off
    (65.0, -18.0, None, None),    # maximal plantarflexion after push-off
    (80.0, 1.0, 1.0, None),       # mid-swing: TA has brought the foot back for clearance
    (100.0, 0.0, 0.0, 0.0),       # next heel strike
)


def stride_keyframes(stride: float, phases) -> tuple[Keyframe, ...]:
    """Keyframes of one stride of ``stride`` s from ``(percent, angle_deg, torque, grf)`` rows."""
    percents = [row[0] for row in phases]
    return tuple(Keyframe((percent - previous) / 100.0 * stride, *values)
                 for previous, (percent, *values) in zip([0.0, *percents], phases))


TASKS: dict[str, TaskSpec] = {
    'sit_to_stand': TaskSpec(
        name='sit_to_stand',
        keyframes=(
            Keyframe(0.0, 8.0, -3.0, 0.12),      # seated, feet loaded by the legs only
            Keyframe(0.6, 12.0, 6.0, 0.25),      # trunk lean: TA pulls the shank forward
            Keyframe(0.4, 15.0, -20.0, 0.55),    # seat-off
            Keyframe(0.5, 8.0, -40.0, 0.58),     # extension, peak plantarflexor moment
            Keyframe(0.6, *_STAND),              # standing
            Keyframe(1.5, *_STAND),              # hold
            Keyframe(0.8, 12.0, -30.0, 0.55),    # stand-to-sit, controlled descent
            Keyframe(0.5, 10.0, -8.0, 0.2),      # seat contact
            Keyframe(0.5, 8.0, -3.0, 0.12),      # seated
        ),
        weight_bearing=True, co_contraction=0.04, movement_drive=0.04),
    'standing_on_toes': TaskSpec(
        name='standing_on_toes',
        keyframes=(
            Keyframe(0.0, *_STAND),
            Keyframe(0.5, -4.0, -56.0, 0.57),    # push-off of the heel raise
            Keyframe(0.5, -24.0, -50.0, 0.5),    # on the toes
            Keyframe(1.2, -26.0, -48.0, 0.5),    # hold: COP under the metatarsal heads
            Keyframe(0.8, -10.0, -44.0, 0.46),   # lowering
            Keyframe(0.5, *_STAND),
        ),
        weight_bearing=True, co_contraction=0.05, movement_drive=0.03),
    'squatting': TaskSpec(
        name='squatting',
        keyframes=(
            Keyframe(0.0, *_STAND),
            Keyframe(1.5, 25.0, -30.0, 0.47),    # descent
            Keyframe(0.5, 27.0, -32.0, 0.5),     # bottom
            Keyframe(0.8, 14.0, -38.0, 0.56),    # ascent, peak plantarflexor moment
            Keyframe(0.8, *_STAND),
        ),
        weight_bearing=True, co_contraction=0.06, movement_drive=0.03),
    'seated': TaskSpec(
        name='seated',
        keyframes=(
            Keyframe(0.0, 0.0, 0.0, 0.0),        # foot hanging free, knee ~90 deg
            Keyframe(0.8, 15.0, 0.0, 0.0),       # active dorsiflexion
            Keyframe(0.4, 15.0, 0.0, 0.0),
            Keyframe(1.0, -30.0, 0.0, 0.0),      # active plantarflexion
            Keyframe(0.4, -30.0, 0.0, 0.0),
            Keyframe(0.6, 0.0, 0.0, 0.0),
        ),
        weight_bearing=False, co_contraction=0.05, movement_drive=0.25, rest_before=0.8),
    'walking': TaskSpec(
        name='walking',
        keyframes=stride_keyframes(WALKING_STRIDE, _WALKING_PHASES),
        weight_bearing=True, co_contraction=0.04, movement_drive=0.2, rest_before=0.0,
        rest_between=(0.0, 0.0), duration_variability=0.3),
}


@dataclass(frozen=True)
class Kinetics:
    """Ankle kinematics and kinetics of one synthetic trial on its uniform time base."""

    time: np.ndarray
    ankle_angle: np.ndarray      # rad, + dorsiflexion
    ankle_velocity: np.ndarray   # rad/s
    ankle_torque: np.ndarray     # N m, + dorsiflexion
    grf_vertical: np.ndarray     # N, + up
    repetition_starts: np.ndarray  # s, start of each repetition's movement


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of the normalised time s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 + s * (-15.0 + 6.0 * s))


def _keyframe_path(time: np.ndarray, knot_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Minimum-jerk path through ``values`` at ``knot_times`` (constant outside)."""
    path = np.full_like(time, values[0])
    for start, end, v0, v1 in zip(knot_times[:-1], knot_times[1:], values[:-1], values[1:]):
        inside = (time >= start) & (time < end)
        path[inside] = v0 + (v1 - v0) * minimum_jerk((time[inside] - start) / (end - start))
    path[time >= knot_times[-1]] = values[-1]
    return path


def foot_torque(ankle_angle: np.ndarray, ankle_acceleration: np.ndarray) -> np.ndarray:
    """Inverse-dynamics torque of a free foot (seated, shank vertical), N m, + dorsiflexion.

    ``I * alpha + m g d cos(angle)``: the joint holds the foot's weight (which would plantarflex
    it) and accelerates its inertia.
    """
    return (FOOT_INERTIA_AT_ANKLE * ankle_acceleration
            + FOOT_MASS * GRAVITY * FOOT_COM_ANTERIOR * np.cos(ankle_angle))


def task_kinetics(spec: TaskSpec, repetitions: int, sample_rate: float,
                  rng: np.random.Generator, variability: float = 0.1) -> Kinetics:
    """Angle, velocity, torque and GRF of ``repetitions`` repetitions of ``spec``.

    Every repetition's keyframe durations are scaled by one factor and its excursions from the
    rest posture by another, ``1 + spec.duration_variability * variability * N(0, 1)`` and
    ``1 + variability * N(0, 1)``, the normal deviates clipped to +-2.5 sigma; the rest between
    repetitions is drawn from ``spec.rest_between`` (0.6-1.4 s). Each quantity follows its
    minimum-jerk path through the keyframes that give it (``Keyframe``).
    """
    rest = spec.keyframes[0]
    fields = ('angle_deg', 'torque', 'grf')
    knots = {name: ([0.0], [getattr(rest, name)]) for name in fields}
    starts = []
    clock = spec.rest_before
    scales = np.array([spec.duration_variability, 1.0]) * variability
    for _ in range(repetitions):
        time_scale, size_scale = 1.0 + scales * np.clip(rng.standard_normal(2), -2.5, 2.5)
        starts.append(clock)
        for name, (times, values) in knots.items():
            times.append(clock)
            values.append(getattr(rest, name))
        for frame in spec.keyframes[1:]:
            clock += frame.duration * time_scale
            for name, (times, values) in knots.items():
                value = getattr(frame, name)
                if value is not None:
                    times.append(clock)
                    values.append(getattr(rest, name) + size_scale * (value - getattr(rest, name)))
        clock += rng.uniform(*spec.rest_between)
    n = int(round(clock * sample_rate)) + 1
    time = np.arange(n) / sample_rate
    path = {name: _keyframe_path(time, np.asarray(times), np.asarray(values))
            for name, (times, values) in knots.items()}
    angle = radians_from_degrees(path['angle_deg'])
    velocity = np.gradient(angle, time)
    if spec.weight_bearing:
        ankle_torque = path['torque']
    else:
        ankle_torque = foot_torque(angle, np.gradient(velocity, time))
    grf_vertical = path['grf'] * BODY_WEIGHT
    return Kinetics(time, angle, velocity, ankle_torque, grf_vertical, np.asarray(starts))
