"""The driver's safety logic, pure: no ROS, no CAN, explicit time (docs/safety.md).

:class:`SafetySupervisor` sits between the torque commands and the device. It is driven by
events carrying their time ``t`` (s, any monotonic clock): :meth:`~SafetySupervisor.on_command`,
``on_device_state``, ``on_device_status``, ``on_device_heartbeat``, ``on_can_error``, and by the
periodic :meth:`~SafetySupervisor.tick`. Each returns a :class:`TorqueOutput`: the torque
reference the device must hold, whether its motor must be enabled, the latched faults.

Rules (each latches a ``FAULT_*`` bit of ``ProsthesisState.msg``; the constants below equal
them): torque saturation to ``+-max_torque``; torque rate limit; command watchdog; NaN / inf /
out-of-range commands rejected; ankle range of motion; device heartbeat and state timeouts;
device fault bits; the device's motor found off while the driver drives it; CAN errors;
unauthorised command publishers and unauthenticated commands (judged by
:mod:`vsem_driver.command_auth`, reported here). Any latched fault means the safe
state: zero torque, motor disabled. Faults stay latched until
:meth:`~SafetySupervisor.request_enable`, which clears them only when no cause persists, and
refuses with the reason otherwise.

Modes: ``DISABLED`` (the initial mode, after a fault and after ``request_disable``); ``ARMED``
(enable granted, waiting for the first fresh command: the motor is not enabled without a live
command stream); ``ACTIVE`` (motor enabled, the watchdog runs).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields

# Fault bits, equal to the FAULT_* constants of emg_ankle_msgs/msg/ProsthesisState.msg.
FAULT_WATCHDOG = 1
FAULT_INVALID_COMMAND = 2
FAULT_RANGE_OF_MOTION = 4
FAULT_HEARTBEAT = 8
FAULT_DEVICE = 16
FAULT_CAN = 32
FAULT_STALE_STATE = 64
FAULT_UNAUTHORISED = 128
FAULT_MOTOR_OFF = 256

FAULT_NAMES = {FAULT_WATCHDOG: 'watchdog', FAULT_INVALID_COMMAND: 'invalid_command',
               FAULT_RANGE_OF_MOTION: 'range_of_motion', FAULT_HEARTBEAT: 'heartbeat',
               FAULT_DEVICE: 'device', FAULT_CAN: 'can', FAULT_STALE_STATE: 'stale_state',
               FAULT_UNAUTHORISED: 'unauthorised', FAULT_MOTOR_OFF: 'motor_off'}


def describe_faults(faults: int) -> str:
    """Names of the set fault bits, e.g. ``'watchdog|can'`` ('' when none)."""
    return '|'.join(name for bit, name in FAULT_NAMES.items() if faults & bit)


class SafetyLimitsError(ValueError):
    """A safety limit is outside its allowed range; the message names field, value and range."""


# field: (unit, low, high, low inclusive) -- the allowed range of each limit
_RANGES = {
    'max_torque': ('N*m', 0.0, 500.0, False),
    'command_limit': ('N*m', 0.0, 2000.0, False),
    'max_torque_rate': ('N*m/s', 0.0, 100000.0, False),
    'command_timeout': ('s', 0.0, 5.0, False),
    'min_ankle_angle': ('rad', -math.pi / 2, 0.0, True),
    'max_ankle_angle': ('rad', 0.0, math.pi / 2, False),
    'device_heartbeat_timeout': ('s', 0.0, 5.0, False),
    'state_timeout': ('s', 0.0, 5.0, False),
    'motor_enable_timeout': ('s', 0.0, 5.0, False),
}


@dataclass(frozen=True)
class SafetyLimits:
    """Validated safety limits of the driver (docs/safety.md); defaults fit a transtibial ankle.

    Parameters
    ----------
    max_torque : float
        Saturation of the torque sent to the device, N*m (symmetric, +-).
    command_limit : float
        Commands with ``|torque|`` above this (N*m, >= ``max_torque``) are invalid: rejected,
        never sent, and latched as ``FAULT_INVALID_COMMAND``. Between ``max_torque`` and this a
        command is saturated.
    max_torque_rate : float
        Largest change of the sent torque per second, N*m/s.
    command_timeout : float
        Watchdog: longest time without a fresh command while the motor is enabled, s.
    min_ankle_angle, max_ankle_angle : float
        Range of motion, clinical ankle angle (rad, + dorsiflexion); outside it: safe state.
    device_heartbeat_timeout : float
        Longest time without a device heartbeat frame, s.
    state_timeout : float
        Longest time without a device state frame (encoder), s.
    motor_enable_timeout : float
        Longest time after the motor was enabled (mode ``ACTIVE``) during which a status frame
        may still report it off (frames already on their way), s; later such a frame means the
        device switched its motor off (its host-heartbeat timeout) or never enabled it.
    """

    max_torque: float = 120.0
    command_limit: float = 400.0
    max_torque_rate: float = 2000.0
    command_timeout: float = 0.2
    min_ankle_angle: float = -0.52
    max_ankle_angle: float = 0.35
    device_heartbeat_timeout: float = 0.2
    state_timeout: float = 0.1
    motor_enable_timeout: float = 0.1

    def __post_init__(self):
        for item in fields(self):
            value = getattr(self, item.name)
            unit, low, high, low_inclusive = _RANGES[item.name]
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and math.isfinite(value) and value <= high
                  and (value >= low if low_inclusive else value > low))
            if not ok:
                bracket = '[' if low_inclusive else '('
                raise SafetyLimitsError(f'{item.name} = {value!r} {unit} is outside '
                                        f'{bracket}{low:g}, {high:g}] {unit}')
        if self.command_limit < self.max_torque:
            raise SafetyLimitsError(
                f'command_limit = {self.command_limit:g} N*m is outside [max_torque = '
                f'{self.max_torque:g}, 2000] N*m: a command the driver would saturate cannot be '
                f'invalid')


@dataclass(frozen=True)
class TorqueOutput:
    """What the device must do now.

    Attributes
    ----------
    torque_to_send : float
        Torque reference, N*m, after saturation and rate limit; 0 in the safe state.
    enable : bool
        The motor must be enabled; false is the safe state (with zero torque).
    faults : int
        Latched ``FAULT_*`` bits.
    text : str
        Reason of the latest fault, '' when none.
    """

    torque_to_send: float
    enable: bool
    faults: int
    text: str

    @property
    def safe_state(self) -> bool:
        return not self.enable


class Mode(enum.Enum):
    DISABLED = 'disabled'
    ARMED = 'armed'
    ACTIVE = 'active'


class SafetySupervisor:
    """The safety rules of docs/safety.md as a state machine driven by explicit time.

    Parameters
    ----------
    limits : SafetyLimits
        The validated limits.
    t : float
        Start time, s (the device timeouts count from the first frame of the device).

    Examples
    --------
    >>> supervisor = SafetySupervisor(SafetyLimits(), t=0.0)
    >>> supervisor.on_device_heartbeat(0.0); supervisor.on_device_state(0.0, 0.0, 0.0)
    >>> supervisor.request_enable(0.0)[0]
    True
    >>> supervisor.on_command(0.01, 500.0).enable      # beyond command_limit: rejected
    False
    """

    def __init__(self, limits: SafetyLimits, t: float):
        self.limits = limits
        self.mode = Mode.DISABLED
        self._faults = 0
        self._text = ''
        self._sent_torque = 0.0
        self._sent_t = t
        self._command_t: float | None = None
        self._active_t: float | None = None
        self._heartbeat_t: float | None = None
        self._state_t: float | None = None
        self._angle: float | None = None
        self._device_fault_bits = 0
        self._device_fault_text = ''
        self._bus_closed = ''
        self._send_failing = ''   # the last frame the driver sent failed: why
        self._intruders: tuple[str, ...] = ()

    # -- state -------------------------------------------------------------------------------
    @property
    def faults(self) -> int:
        """Latched ``FAULT_*`` bits."""
        return self._faults

    @property
    def fault_text(self) -> str:
        return self._text

    def _latch(self, bit: int, text: str) -> None:
        if not self._faults & bit:
            self._faults |= bit
            self._text = text
        self.mode = Mode.DISABLED
        self._sent_torque = 0.0

    def _output(self) -> TorqueOutput:
        enable = self.mode is Mode.ACTIVE and self._faults == 0
        return TorqueOutput(self._sent_torque if enable else 0.0, enable, self._faults, self._text)

    def _check_timeouts(self, t: float) -> None:
        limits = self.limits
        if self.mode is Mode.ACTIVE and t - self._command_t > limits.command_timeout:
            self._latch(FAULT_WATCHDOG,
                        f'no torque command for {1e3 * (t - self._command_t):.0f} ms '
                        f'(command_timeout = {1e3 * limits.command_timeout:g} ms)')
        if self._heartbeat_t is not None and \
                t - self._heartbeat_t > limits.device_heartbeat_timeout:
            self._latch(FAULT_HEARTBEAT,
                        f'no device heartbeat for {1e3 * (t - self._heartbeat_t):.0f} ms '
                        f'(device_heartbeat_timeout = {1e3 * limits.device_heartbeat_timeout:g}'
                        f' ms)')
        if self._state_t is not None and t - self._state_t > limits.state_timeout:
            self._latch(FAULT_STALE_STATE,
                        f'no device state frame for {1e3 * (t - self._state_t):.0f} ms '
                        f'(state_timeout = {1e3 * limits.state_timeout:g} ms)')

    # -- events ------------------------------------------------------------------------------
    def on_command(self, t: float, torque: float) -> TorqueOutput:
        """A fresh torque command (N*m, + dorsiflexion) arrived at ``t``.

        Invalid commands (NaN, inf, ``|torque| > command_limit``) are rejected and latched.
        A valid command in mode ``ARMED`` enables the motor (mode ``ACTIVE``). In ``ACTIVE`` the
        returned ``torque_to_send`` is the command saturated to ``+-max_torque`` and rate
        limited from the previous sent torque: one torque frame per fresh command.
        """
        limits = self.limits
        if not (isinstance(torque, (int, float)) and math.isfinite(torque)
                and abs(torque) <= limits.command_limit):
            self._latch(FAULT_INVALID_COMMAND,
                        f'torque command = {torque!r} N*m is outside [-{limits.command_limit:g},'
                        f' {limits.command_limit:g}] N*m: rejected')
            return self.tick(t)
        self._command_t = t
        self._check_timeouts(t)
        if self.mode is Mode.ARMED and self._faults == 0:
            self.mode = Mode.ACTIVE
            self._active_t = t
            self._sent_torque = 0.0
            self._sent_t = t
        if self.mode is Mode.ACTIVE and self._faults == 0:
            target = min(max(torque, -limits.max_torque), limits.max_torque)
            max_step = limits.max_torque_rate * max(0.0, t - self._sent_t)
            step = min(max(target - self._sent_torque, -max_step), max_step)
            self._sent_torque = min(max(self._sent_torque + step, -limits.max_torque),
                                    limits.max_torque)
            self._sent_t = t
        return self._output()

    def on_device_state(self, t: float, angle: float, velocity: float) -> TorqueOutput:
        """An encoder state frame: ankle angle (rad, clinical) and velocity (rad/s)."""
        del velocity  # no velocity limit (docs/safety.md)
        self._state_t = t
        self._angle = angle
        limits = self.limits
        if not limits.min_ankle_angle <= angle <= limits.max_ankle_angle:
            self._latch(FAULT_RANGE_OF_MOTION,
                        f'ankle angle = {angle:.3f} rad is outside the range of motion '
                        f'[{limits.min_ankle_angle:g}, {limits.max_ankle_angle:g}] rad')
        return self.tick(t)

    def on_device_status(self, t: float, enabled: bool, fault_bits: int,
                         description: str = '', host_timeout: bool = False) -> TorqueOutput:
        """A status frame: device motor enabled, device fault bits (``description``: names),
        the device's host-heartbeat timeout.

        The motor reported off while ``ACTIVE`` (later than ``motor_enable_timeout`` after the
        enable) latches ``FAULT_MOTOR_OFF``: the device switched it off by itself (or never
        enabled it), so the commands would move nothing while the driver believes they do.
        """
        self._device_fault_bits = fault_bits
        self._device_fault_text = description or f'0x{fault_bits:04X}'
        if fault_bits:
            self._latch(FAULT_DEVICE, f'device reports faults 0x{fault_bits:04X} '
                                      f'({self._device_fault_text})')
        elif (not enabled and self.mode is Mode.ACTIVE
              and t - self._active_t > self.limits.motor_enable_timeout):
            why = ('it reports a host heartbeat timeout' if host_timeout else
                   'no device fault bit is set')
            self._latch(FAULT_MOTOR_OFF,
                        f'the device reports its motor off {1e3 * (t - self._active_t):.0f} ms '
                        f'after the driver enabled it ({why}; motor_enable_timeout = '
                        f'{1e3 * self.limits.motor_enable_timeout:g} ms)')
        return self.tick(t)

    def on_device_heartbeat(self, t: float) -> TorqueOutput:
        """A device heartbeat frame."""
        self._heartbeat_t = t
        return self.tick(t)

    def on_can_error(self, t: float, text: str, bus_closed: bool = False,
                     send_failed: bool = False) -> TorqueOutput:
        """A CAN error: error frame, malformed frame, send failure; ``bus_closed``: bus is gone;
        ``send_failed``: a frame could not be sent (enable is refused until one can)."""
        if bus_closed:
            self._bus_closed = text
        if send_failed:
            self._send_failing = text
        self._latch(FAULT_CAN, text)
        return self.tick(t)

    def on_frame_sent(self) -> None:
        """A frame went out on the bus: sending works (again)."""
        self._send_failing = ''

    def on_command_publishers(self, t: float, intruders: tuple[str, ...]) -> TorqueOutput:
        """The publishers of the command topic that are not allowed, now (empty: none).

        Any intruder latches ``FAULT_UNAUTHORISED``; enable is refused while one is present.
        """
        self._intruders = tuple(intruders)
        if intruders:
            self._latch(FAULT_UNAUTHORISED, f'torque commands published by a node that is not '
                                            f'allowed: {", ".join(intruders)}')
        return self.tick(t)

    def on_unauthenticated_command(self, t: float, text: str) -> TorqueOutput:
        """A command refused by the authentication (``text``: why); it is never sent."""
        self._latch(FAULT_UNAUTHORISED, f'{text}: rejected')
        return self.tick(t)

    def tick(self, t: float) -> TorqueOutput:
        """Periodic check of the watchdog and the device timeouts at ``t``."""
        self._check_timeouts(t)
        return self._output()

    # -- requests ----------------------------------------------------------------------------
    def persisting_causes(self, t: float) -> list[str]:
        """Reasons why the motor cannot be enabled at ``t`` (empty when it can)."""
        limits = self.limits
        causes = []
        if self._heartbeat_t is None:
            causes.append('no heartbeat received from the device')
        elif t - self._heartbeat_t > limits.device_heartbeat_timeout:
            causes.append(f'device heartbeat lost for {1e3 * (t - self._heartbeat_t):.0f} ms')
        if self._state_t is None:
            causes.append('no state frame received from the device')
        elif t - self._state_t > limits.state_timeout:
            causes.append(f'device state frames lost for {1e3 * (t - self._state_t):.0f} ms')
        if self._angle is not None and \
                not limits.min_ankle_angle <= self._angle <= limits.max_ankle_angle:
            causes.append(f'ankle angle = {self._angle:.3f} rad is outside '
                          f'[{limits.min_ankle_angle:g}, {limits.max_ankle_angle:g}] rad')
        if self._device_fault_bits:
            causes.append(f'device reports faults 0x{self._device_fault_bits:04X} '
                          f'({self._device_fault_text})')
        if self._intruders:
            causes.append(f'torque commands published by a node that is not allowed: '
                          f'{", ".join(self._intruders)}')
        if self._bus_closed:
            causes.append(f'CAN bus closed ({self._bus_closed}): re-configure the driver')
        elif self._send_failing:
            causes.append(f'CAN frames cannot be sent ({self._send_failing})')
        return causes

    def request_enable(self, t: float) -> tuple[bool, str]:
        """Enable request: clears the latched faults if no cause persists, mode ``ARMED``.

        Returns
        -------
        (bool, str)
            Whether it was granted, and why not (or what happens next).
        """
        self._check_timeouts(t)
        causes = self.persisting_causes(t)
        if causes:
            return False, 'enable refused: ' + '; '.join(causes)
        cleared = describe_faults(self._faults)
        self._faults = 0
        self._text = ''
        self.mode = Mode.ARMED
        self._sent_torque = 0.0
        self._sent_t = t
        self._command_t = None
        return True, ('armed: the motor is enabled with the first fresh torque command'
                      + (f' (cleared faults: {cleared})' if cleared else ''))

    def request_disable(self, t: float) -> TorqueOutput:
        """Disable request: the safe state without a fault (mode ``DISABLED``)."""
        self.mode = Mode.DISABLED
        self._sent_torque = 0.0
        self._sent_t = t
        return self.tick(t)
