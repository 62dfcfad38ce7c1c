"""What the operator console knows about the graph, without ROS: plain values and clocks.

The ROS side (:mod:`emg_ankle_control.console.ros_link`) feeds these objects with the messages
it receives and the node names it sees, always with a ``now`` in seconds of one monotonic clock;
the screen (:mod:`emg_ankle_control.console.app`) only reads them. Everything here is
deterministic in ``now``, so the unit tests drive it with made-up times.

- :class:`RateMeter`, :class:`Trace`: message rates and the scrolling plots of the last seconds;
- :class:`GraphWatch`: the graph is lost after ``LOST_AFTER_S`` without any message, and which of
  the graph's nodes are up;
- :func:`driver_status`, :func:`emg_quality`: the driver's and the activation node's
  ``/diagnostics`` as fields; :func:`fault_summary`: a latched fault chain, short;
- :class:`CalibrationGuide`: the steps of a guided MVC calibration (paper II.B: rest, then three
  maximal contractions of each muscle) and what happens to the values found;
- :data:`RUNTIME_PARAMETERS`, :func:`check_parameter`: the short list of run-time parameters,
  checked against the ranges their nodes' descriptors give, refused with the text the node gives.
"""
from __future__ import annotations

import collections
import dataclasses
import enum
import math
from pathlib import Path

from emg_ankle_control.model import parameters as model_parameters
from emg_ankle_control.model.emg_quality import QUALITY_TEXT
from emg_ankle_control.codec import quality_problems
from emg_ankle_control.names import (EMG_CHANNELS, GRAPH_NODES, MSK_NODE, PARAMETER_MAX_ANGLE_AGE,
                                     PARAMETER_TORQUE_SCALE)
from vsem_driver.ros.interface import (COMMAND_PUBLISHERS_SEPARATOR, DRIVER_NODE,
                                       KEY_COMMAND_PUBLISHERS, KEY_DEVICE_ENABLED,
                                       KEY_DEVICE_FAULTS, KEY_DRIVER_FAULTS,
                                       KEY_MESSAGES_DROPPED_UNPUBLISHED, KEY_STALE_COMMANDS_DROPPED,
                                       KEY_STALE_COMMANDS_DROPPED_AFTER_STALL, KEY_STALLS_IN_WINDOW,
                                       THEN_FAULT, safety_parameter)
from vsem_driver.ros.parameter_fields import Range

# No message on any topic of the loop for this long: the graph is shown as lost.
LOST_AFTER_S = 1.0


class RateMeter:
    """Messages per second over the last ``window`` s."""

    def __init__(self, window: float = 2.0):
        self.window = window
        self._times: collections.deque[float] = collections.deque()

    def add(self, now: float) -> None:
        self._times.append(now)
        self._forget(now)

    def _forget(self, now: float) -> None:
        while self._times and self._times[0] < now - self.window:
            self._times.popleft()

    def rate(self, now: float) -> float:
        self._forget(now)
        return len(self._times) / self.window


class Trace:
    """The values of one signal over the last ``window`` s, for a scrolling plot."""

    def __init__(self, window: float = 5.0):
        self.window = window
        self._points: collections.deque[tuple[float, float]] = collections.deque()

    def add(self, now: float, value: float) -> None:
        self._points.append((now, value))
        while self._points and self._points[0][0] < now - self.window:
            self._points.popleft()

    def latest(self) -> float | None:
        return self._points[-1][1] if self._points else None

    def resampled(self, now: float, bins: int) -> list[float]:
        """``bins`` values for the last ``window`` s, oldest first: the last value of each bin,
        the previous bin's where a bin holds none (nothing before the first point: no value)."""
        start = now - self.window
        out: list[float] = []
        points = iter(self._points)
        point = next(points, None)
        value = math.nan
        for index in range(bins):
            end = start + (index + 1) * self.window / bins
            while point is not None and point[0] <= end:
                value = point[1]
                point = next(points, None)
            out.append(value)
        return [v for v in out if not math.isnan(v)]


class GraphWatch:
    """Is the graph there: the last message time and the node names last seen."""

    def __init__(self, lost_after: float = LOST_AFTER_S):
        self.lost_after = lost_after
        self.last_message: float | None = None
        self.nodes: set[str] = set()

    def message(self, now: float) -> None:
        self.last_message = now

    def saw_nodes(self, names) -> None:
        self.nodes = {name for name in names}

    def silence(self, now: float) -> float | None:
        """Seconds since the last message (None: never one)."""
        return None if self.last_message is None else now - self.last_message

    def lost(self, now: float) -> bool:
        silence = self.silence(now)
        return silence is None or silence >= self.lost_after

    def status(self, now: float) -> str:
        silence = self.silence(now)
        if silence is None:
            return 'waiting for the graph' + ('' if self.nodes else ': no nodes')
        if silence >= self.lost_after:
            nodes = '' if self.nodes & set(GRAPH_NODES) else ', no graph nodes'
            return f'GRAPH LOST: no message for {silence:.1f} s{nodes}'
        return 'live'

    def presence(self) -> dict[str, bool]:
        """Each node of :data:`GRAPH_NODES`: up (True) or missing."""
        return {name: name in self.nodes for name in GRAPH_NODES}


@dataclasses.dataclass(frozen=True)
class DriverStatus:
    """The driver's ``/diagnostics`` status (``vsem_driver.node.driver_node``)."""

    level: int
    message: str
    driver_faults: str
    device_faults: str
    device_enabled: bool
    command_publishers: tuple[str, ...]
    stalls_in_window: int
    stale_commands_dropped_after_stall: int
    stale_commands_dropped: int
    messages_dropped_unpublished: int


def _integer(values: dict, key: str) -> int:
    try:
        return int(values.get(key, '0'))
    except ValueError:
        return 0


def driver_status(level: int, message: str, values: dict[str, str]) -> DriverStatus:
    """Fields of the driver's diagnostic status from its level, message and key-values."""
    publishers = tuple(p for p in values.get(KEY_COMMAND_PUBLISHERS, '').split(
        COMMAND_PUBLISHERS_SEPARATOR) if p)
    return DriverStatus(
        level=level, message=message, driver_faults=values.get(KEY_DRIVER_FAULTS, ''),
        device_faults=values.get(KEY_DEVICE_FAULTS, ''),
        device_enabled=values.get(KEY_DEVICE_ENABLED, '') == str(True),
        command_publishers=publishers,
        stalls_in_window=_integer(values, KEY_STALLS_IN_WINDOW),
        stale_commands_dropped_after_stall=_integer(values,
                                                    KEY_STALE_COMMANDS_DROPPED_AFTER_STALL),
        stale_commands_dropped=_integer(values, KEY_STALE_COMMANDS_DROPPED),
        messages_dropped_unpublished=_integer(values, KEY_MESSAGES_DROPPED_UNPUBLISHED))


def fault_summary(text: str) -> str:
    """The first reason of a latched fault chain (``'A; then B; then C'``: the cause of the
    safe state) and how many latched after it, e.g. ``'A (then 2 more)'``.

    The device panel stays a few lines high, whatever the chain: the panels below it (the MVC
    calibration's results) stay on the screen. The whole chain is in ``/prosthesis/state`` and
    the driver's log; the names of every latched fault are on the panel's ``driver faults``.
    """
    first, *later = text.split(THEN_FAULT)
    return f'{first} (then {len(later)} more)' if later else first


def emg_quality(message: str) -> dict[str, list[str]]:
    """Per EMG channel, the quality problems the activation node's status message names.

    The node names each current problem by its text
    (:data:`~emg_ankle_control.model.emg_quality.QUALITY_TEXT`) and channel
    (:func:`emg_ankle_control.codec.quality_message`); a channel without one is ``[]`` (good).
    """
    found: dict[str, list[str]] = {channel: [] for channel in EMG_CHANNELS}
    kinds = {text: kind for kind, text in QUALITY_TEXT.items()}
    for text, channel in quality_problems(message):
        if text in kinds and channel in found:
            found[channel].append(kinds[text])
    return found


# -- guided MVC calibration ---------------------------------------------------------------------
# What the person does, per muscle: the words on the screen.
CALIBRATION_MUSCLES = (('tibialis anterior', 'pull the toes up, as hard as you can'),
                       ('gastrocnemius', 'push the toes down, as hard as you can'))


@dataclasses.dataclass(frozen=True)
class CalibrationStep:
    text: str
    start: float     # s after the collection started
    duration: float  # s


@dataclasses.dataclass(frozen=True)
class CalibrationPlan:
    """Timing of the guided collection (paper II.B: three maximal contractions per muscle).

    The collection ends with a longer rest, so that the last contraction's envelope falls back
    and its peak is a clear one (``model.emg.mvc_peaks_across``).
    """

    relax: float = 3.0
    contraction: float = 3.0
    rest: float = 3.0
    repetitions: int = 3
    final_rest: float = 6.0

    def steps(self) -> list[CalibrationStep]:
        steps, t = [CalibrationStep('relax both muscles', 0.0, self.relax)], self.relax
        for muscle, action in CALIBRATION_MUSCLES:
            for repetition in range(1, self.repetitions + 1):
                steps.append(CalibrationStep(
                    f'{muscle} {repetition}/{self.repetitions}: {action}', t, self.contraction))
                t += self.contraction
                last = muscle == CALIBRATION_MUSCLES[-1][0] and repetition == self.repetitions
                pause = self.final_rest if last else self.rest
                steps.append(CalibrationStep('relax', t, pause))
                t += pause
        return steps

    @property
    def duration(self) -> float:
        last = self.steps()[-1]
        return last.start + last.duration


class CalibrationPhase(enum.Enum):
    IDLE = 'idle'
    COLLECTING = 'collecting'       # the activation node collects; the screen guides
    REVIEW = 'review'               # values found, shown, not applied nor written
    APPLIED = 'applied'             # written to the parameter file and applied
    DISCARDED = 'discarded'
    FAILED = 'failed'               # refused by the node (fewer than three clear peaks, ...)


class CalibrationGuide:
    """The steps of one guided MVC calibration and the values it found.

    ``start`` -> COLLECTING (the console has called the activation node's ``calibrate_mvc``);
    ``result`` -> REVIEW with the MVC values found, or FAILED with the node's reason;
    ``confirm`` -> APPLIED, ``discard`` -> DISCARDED. Only REVIEW takes confirm or discard.
    """

    def __init__(self, plan: CalibrationPlan = CalibrationPlan()):
        self.plan = plan
        self.phase = CalibrationPhase.IDLE
        self.started: float | None = None
        self.found: tuple[float, float] | None = None    # (TA, GAS) V
        self.previous: tuple[float, float] | None = None
        self.message = ''

    @property
    def busy(self) -> bool:
        return self.phase in (CalibrationPhase.COLLECTING, CalibrationPhase.REVIEW)

    def start(self, now: float, previous: tuple[float, float] | None) -> None:
        if self.busy:
            raise ValueError(f'a calibration is {self.phase.value}')
        self.phase, self.started, self.previous = CalibrationPhase.COLLECTING, now, previous
        self.found, self.message = None, ''

    def step(self, now: float) -> tuple[CalibrationStep | None, float, float]:
        """(the step at ``now``, its seconds left, the fraction of the collection done)."""
        if self.phase is not CalibrationPhase.COLLECTING:
            return None, 0.0, 1.0 if self.phase is not CalibrationPhase.IDLE else 0.0
        elapsed = now - self.started
        for step in self.plan.steps():
            if elapsed < step.start + step.duration:
                return step, step.start + step.duration - elapsed, elapsed / self.plan.duration
        return (CalibrationStep('the activation node computes the peaks', self.plan.duration, 0.0),
                0.0, 1.0)

    def result(self, success: bool, message: str, found: tuple[float, float]) -> None:
        if self.phase is not CalibrationPhase.COLLECTING:
            raise ValueError(f'no calibration is collecting (it is {self.phase.value})')
        self.message = message
        if success:
            self.phase, self.found = CalibrationPhase.REVIEW, found
        else:
            self.phase = CalibrationPhase.FAILED

    def confirm(self) -> tuple[float, float]:
        if self.phase is not CalibrationPhase.REVIEW:
            raise ValueError(f'nothing to apply (the calibration is {self.phase.value})')
        self.phase = CalibrationPhase.APPLIED
        return self.found

    def discard(self) -> None:
        if self.phase is not CalibrationPhase.REVIEW:
            raise ValueError(f'nothing to discard (the calibration is {self.phase.value})')
        self.phase = CalibrationPhase.DISCARDED


def write_mvc(path: str, found: tuple[float, float]) -> str:
    """Write the MVC values ``found`` (V, tibialis anterior and gastrocnemius) into the
    parameter file ``path`` (the activation node's ``parameter_file``, empty: none) once the
    operator has confirmed them; returns the action log's line of the outcome."""
    if not path:
        return 'calibration: not written: the activation node has no parameter_file'
    try:
        params = model_parameters.with_mvc(model_parameters.load_yaml(path), found)
        model_parameters.write_yaml(
            params, path, header_comment='MVC values written by the operator console '
            '(calibrate_mvc: mean of the three highest clear envelope peaks per muscle)')
    except (OSError, model_parameters.ParameterError) as error:
        return f'calibration: NOT written: {error}'
    return f'calibration: written to {Path(path)}'


# -- run-time parameters ----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RuntimeParameter:
    """One parameter the console offers to change; its range is its node's (its descriptor)."""

    node: str
    name: str
    what: str


RUNTIME_PARAMETERS = (
    RuntimeParameter(MSK_NODE, PARAMETER_TORQUE_SCALE,
                     'gain on the model torque before it is commanded'),
    RuntimeParameter(MSK_NODE, PARAMETER_MAX_ANGLE_AGE,
                     'an older ankle angle means no torque command'),
    RuntimeParameter(DRIVER_NODE, safety_parameter('max_torque'),
                     'saturation of the torque sent (read on configure)'),
)


def parameter_range(additional_constraints: str) -> Range | None:
    """The range a node's descriptor gives (``additional_constraints``, written by
    ``vsem_driver.ros.node_parameters.descriptor``); None when it gives none."""
    return Range.from_text(additional_constraints)


def range_text(allowed: Range | None) -> str:
    """The range as the console shows it; no range known (its node is not up): 'range unknown'."""
    return allowed.text() if allowed is not None else 'range unknown'


def check_parameter(parameter: RuntimeParameter, allowed: Range | None,
                    text: str) -> tuple[float | None, str]:
    """``(value, '')`` for an accepted entry, ``(None, reason)`` for a refused one.

    ``allowed``: the range of the node's descriptor (None: not known, only the number is
    checked). The reasons are the node's own (``Range.refusal``); the node still checks what it
    is sent.
    """
    try:
        value = float(text)
    except ValueError:
        return None, f'{parameter.name} = {text!r} is not a number'
    if allowed is not None and not allowed.contains(value):
        return None, allowed.refusal(parameter.name, value)
    return value, ''
