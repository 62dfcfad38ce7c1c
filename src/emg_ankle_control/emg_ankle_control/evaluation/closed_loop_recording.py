"""A recording of the running graph on one time base, and what the driver did (section II.H).

A recording (``bag_record`` of the graph's topics during ``closed_loop``, or ``ros2 bag record``
on a real system) is read and put on one time base for ``closed_loop.analyse_recording``:

- **time base**: the ``/ankle/torque_command`` stamps (the acquisition time of the EMG sample
  each command was computed from; the player restamps the EMG to its publication time), made
  uniform at their median rate over the span every stream covers. Every other stream is
  linearly interpolated onto it from its own header stamps: ``/emg/activation`` (sample ``k`` of
  a packet at ``stamp + k / sample_rate``), ``/intact/joint_states`` (angle, inverse-dynamics
  torque; restamped by the player like the EMG), ``/prosthesis/state`` (encoder angle, loadcell
  torque; stamped by the driver when the state frame arrived), ``/intact/grf`` when present.
  All stamps come from the wall clock of one machine (or of hosts synchronised by NTP/PTP).
- **safety**: torque commands above the driver's ``max_torque`` (saturated), the largest torque
  the driver wrote (``commanded_torque``), and every driver / device fault seen in
  ``/prosthesis/state`` with its onset, during the commands or after them (the watchdog that
  ends every trial when the EMG stops).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from emg_ankle_control.recordings import bagio
from emg_ankle_control.codec import (ActivationPacketError, AnkleSeriesError, activation_arrays,
                                     ankle_series, sample_time_ns)
from emg_ankle_control.names import TOPIC_ACTIVATION, TOPIC_INTACT_GRF, TOPIC_TYPES
from vsem_driver.ros.interface import (TOPIC_INTACT_JOINT_STATES, TOPIC_PROSTHESIS_STATE,
                                       TOPIC_TORQUE_COMMAND)
from vsem_driver.ros.interface import THEN_FAULT, describe_faults
from vsem_driver.ros.stamps import NS_PER_S, ns_age_s, stamp_to_ns

#: Largest share of the commands' span the device may spend in the safe state for the trial's
#: rows to describe the running loop (above it they compare a stopped device: a fault, not the
#: model, sets the numbers)
MAX_SAFE_STATE_FRACTION = 0.05
#: Topics the analysis needs, with their types.
REQUIRED_TOPICS = {topic: TOPIC_TYPES[topic] for topic in (
    TOPIC_ACTIVATION, TOPIC_TORQUE_COMMAND, TOPIC_PROSTHESIS_STATE)}
#: Topics used where the recording has them: the intact side (Table III's reference).
OPTIONAL_TOPICS = {topic: TOPIC_TYPES[topic] for topic in (
    TOPIC_INTACT_JOINT_STATES, TOPIC_INTACT_GRF)}


@dataclass(frozen=True)
class ClosedLoopSeries:
    """Every signal of a recording on the uniform torque-command time base.

    Angles rad (clinical, + dorsiflexion), torques N·m (+ dorsiflexion), activations 0..1,
    ``time`` s from the first sample of the common span, ``stamp0_ns`` its wall-clock stamp;
    ``intact_*`` None in a recording without the intact side.
    """

    time: np.ndarray
    sample_rate: float
    stamp0_ns: int
    activation_dorsiflexor: np.ndarray
    activation_plantarflexor: np.ndarray
    model_torque: np.ndarray
    intact_angle: np.ndarray | None
    intact_torque: np.ndarray | None
    prosthesis_angle: np.ndarray
    prosthesis_torque: np.ndarray
    commanded_torque: np.ndarray
    grf_vertical: np.ndarray | None


@dataclass(frozen=True)
class SafetySummary:
    """What the driver did with the commands (from ``/prosthesis/state`` and the commands)."""

    commands: int
    max_abs_command: float
    commands_above_max_torque: int
    max_abs_commanded: float
    faults_before: dict[str, float]   # fault name -> first onset (s on the series' time), before
    faults_during: dict[str, float]   # the first command, while commands came, and after the
    faults_after: dict[str, float]    # last one (the end-of-trial watchdog)
    safe_state_fraction: float        # of the state messages within the commands' span
    fault_texts: list[str] = field(default_factory=list)

    @property
    def loop_ran(self) -> bool:
        """The device was in the safe state for at most :data:`MAX_SAFE_STATE_FRACTION` of the
        commands' span (no state message in it: nothing says otherwise)."""
        return not self.safe_state_fraction > MAX_SAFE_STATE_FRACTION


# -- reading ---------------------------------------------------------------------------------------
def _stamp(message) -> int:
    return stamp_to_ns(message.header.stamp)


def read_topics(path: Path) -> tuple[dict[str, list], dict[str, int]]:
    """The deserialised messages of ``REQUIRED_TOPICS`` and ``OPTIONAL_TOPICS`` per topic, and
    the recorded messages per topic; ``BagError`` for a missing or mistyped topic."""
    info = bagio.bag_info(path)
    for topic, msgtype in REQUIRED_TOPICS.items():
        if topic not in info.topics:
            raise bagio.BagError(f'{path}: required topic {topic} ({msgtype}) is missing; '
                                 f'topics: {", ".join(sorted(info.topics)) or "none"}')
        if info.topics[topic][0] != msgtype:
            raise bagio.BagError(f'{path}: topic {topic} has type {info.topics[topic][0]}, '
                                 f'expected {msgtype}')
    for topic, msgtype in OPTIONAL_TOPICS.items():
        if topic in info.topics and info.topics[topic][0] != msgtype:
            raise bagio.BagError(f'{path}: topic {topic} has type {info.topics[topic][0]}, '
                                 f'expected {msgtype}')
    wanted = [*REQUIRED_TOPICS, *OPTIONAL_TOPICS]
    messages: dict[str, list] = {topic: [] for topic in wanted}
    for message in bagio.iter_messages(path, wanted):
        messages[message.topic].append(message.deserialize())
    for topic in REQUIRED_TOPICS:
        if len(messages[topic]) < 2:
            raise bagio.BagError(f'{path}: topic {topic} has {len(messages[topic])} messages: '
                                 'at least 2 are needed')
    counts = {topic: count for topic, (_, count) in sorted(info.topics.items())}
    return messages, counts


def _sorted(stamps: np.ndarray, *values: np.ndarray) -> tuple[np.ndarray, ...]:
    """Sort by stamp and drop repeated stamps (keep the first)."""
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order]
    keep = np.concatenate(([True], np.diff(stamps) > 0))
    return (stamps[keep], *(v[order][keep] for v in values))


def series_from_messages(path: Path, messages: dict[str, list]) -> ClosedLoopSeries:
    """Put the recorded streams on the uniform torque-command time base (module docstring)."""
    commands = messages[TOPIC_TORQUE_COMMAND]
    command_stamps, model_torque = _sorted(
        np.array([_stamp(m) for m in commands], dtype=np.int64),
        np.array([m.torque for m in commands], dtype=float))

    activation_stamps, activations = [], []
    for m in messages[TOPIC_ACTIVATION]:
        try:
            activations.append(activation_arrays(m)[2])
        except ActivationPacketError as error:
            raise bagio.BagError(f'{path}: {TOPIC_ACTIVATION} {error}') from None
        activation_stamps.append([sample_time_ns(m, k) for k in range(m.samples_per_channel)])
    activation = np.concatenate(activations, axis=1)
    activation_stamps, activation_ta, activation_gas = _sorted(
        np.concatenate(activation_stamps).astype(np.int64), activation[0], activation[1])

    intact = messages[TOPIC_INTACT_JOINT_STATES]
    if intact:
        try:
            joint_stamps, intact_angle, _, intact_torque = ankle_series(intact)
        except AnkleSeriesError as error:
            raise bagio.BagError(f'{path}: {TOPIC_INTACT_JOINT_STATES} {error}') from None
        if intact_torque is None:
            raise bagio.BagError(f'{path}: {TOPIC_INTACT_JOINT_STATES} carries no effort '
                                 '(inverse-dynamics torque) for the ankle')
        joint_stamps, intact_angle, intact_torque = _sorted(joint_stamps, intact_angle,
                                                            intact_torque)

    states = messages[TOPIC_PROSTHESIS_STATE]
    state_stamps, prosthesis_angle, prosthesis_torque, commanded = _sorted(
        np.array([_stamp(m) for m in states], dtype=np.int64),
        np.array([m.ankle_angle for m in states], dtype=float),
        np.array([m.loadcell_torque for m in states], dtype=float),
        np.array([m.commanded_torque for m in states], dtype=float))

    streams = [command_stamps, activation_stamps, state_stamps]
    if intact:
        streams.append(joint_stamps)
    grf = messages.get(TOPIC_INTACT_GRF) or []
    if grf:
        grf_stamps, grf_values = _sorted(np.array([_stamp(m) for m in grf], dtype=np.int64),
                                         np.array([m.wrench.force.z for m in grf], dtype=float))
        streams.append(grf_stamps)
    start = max(s[0] for s in streams)
    stop = min(s[-1] for s in streams)
    period_ns = float(np.median(np.diff(command_stamps)))
    if not stop - start > 2 * period_ns:
        raise bagio.BagError(f'{path}: the streams have no common time span (torque commands '
                             f'{command_stamps[0] / NS_PER_S:.3f}–'
                             f'{command_stamps[-1] / NS_PER_S:.3f} s, '
                             f'prosthesis state {state_stamps[0] / NS_PER_S:.3f}–'
                             f'{state_stamps[-1] / NS_PER_S:.3f} s, activations '
                             f'{activation_stamps[0] / NS_PER_S:.3f}–'
                             f'{activation_stamps[-1] / NS_PER_S:.3f} s)')
    grid = start + np.arange(int((stop - start) // period_ns) + 1) * period_ns

    def on_grid(stamps, values):
        return np.interp(grid - start, (stamps - start).astype(float), values)

    return ClosedLoopSeries(
        time=ns_age_s(start, grid), sample_rate=NS_PER_S / period_ns, stamp0_ns=int(start),
        activation_dorsiflexor=on_grid(activation_stamps, activation_ta),
        activation_plantarflexor=on_grid(activation_stamps, activation_gas),
        model_torque=on_grid(command_stamps, model_torque),
        intact_angle=on_grid(joint_stamps, intact_angle) if intact else None,
        intact_torque=on_grid(joint_stamps, intact_torque) if intact else None,
        prosthesis_angle=on_grid(state_stamps, prosthesis_angle),
        prosthesis_torque=on_grid(state_stamps, prosthesis_torque),
        commanded_torque=on_grid(state_stamps, commanded),
        grf_vertical=on_grid(grf_stamps, grf_values) if grf else None)


def safety_summary(messages: dict[str, list], stamp0_ns: int, max_torque: float
                   ) -> SafetySummary:
    """Commands, saturation and the faults of ``/prosthesis/state`` (module docstring)."""
    torques = np.array([m.torque for m in messages[TOPIC_TORQUE_COMMAND]], dtype=float)
    last_command = max(_stamp(m) for m in messages[TOPIC_TORQUE_COMMAND])
    first_command = min(_stamp(m) for m in messages[TOPIC_TORQUE_COMMAND])
    before: dict[str, float] = {}
    during: dict[str, float] = {}
    after: dict[str, float] = {}
    texts: list[str] = []
    seen = 0
    safe, within = 0, 0
    for state in sorted(messages[TOPIC_PROSTHESIS_STATE], key=_stamp):
        stamp = _stamp(state)
        if first_command <= stamp <= last_command:
            within += 1
            safe += bool(state.safe_state)
        bits = state.driver_fault_bits
        names = [name for name in describe_faults(bits & ~seen).split('|') if name]
        if state.device_fault_bits:
            names.append(f'device_bits_{state.device_fault_bits}')
        for name in names:
            target = (before if stamp < first_command else
                      during if stamp <= last_command else after)
            target.setdefault(name, ns_age_s(stamp0_ns, stamp))
        if bits & ~seen and state.fault_text and state.fault_text not in texts:
            if texts and state.fault_text.startswith(texts[-1] + THEN_FAULT):
                texts[-1] = state.fault_text        # a later fault of the same latch
            else:
                texts.append(state.fault_text)
        seen = bits
    commanded = np.array([m.commanded_torque for m in messages[TOPIC_PROSTHESIS_STATE]])
    return SafetySummary(
        commands=int(torques.size), max_abs_command=float(np.max(np.abs(torques))),
        commands_above_max_torque=int(np.sum(np.abs(torques) > max_torque)),
        max_abs_commanded=float(np.max(np.abs(commanded))),
        faults_before=before, faults_during=during, faults_after=after,
        safe_state_fraction=safe / within if within else float('nan'), fault_texts=texts)

