"""The safety rules as a state machine, :class:`SafetySupervisor`: pure, explicit time.

The rules, the modes and the ride-through of stalls are described in the package docstring
(:mod:`vsem_driver.device.safety`) and in docs/safety.md.
"""
from __future__ import annotations

import math
from collections import deque

from ...ros.interface import (FAULT_CAN, FAULT_DEVICE, FAULT_HEARTBEAT, FAULT_INVALID_COMMAND,
                              FAULT_MOTOR_OFF, FAULT_RANGE_OF_MOTION, FAULT_STALE_STATE,
                              FAULT_UNAUTHORISED, FAULT_WATCHDOG, THEN_FAULT, describe_faults)
from .limits import SafetyLimits
from .output import Mode, TorqueOutput
from .range_envelope import STATE_PERIOD_S, RangeEnvelope

#: A stall ends only once every stream is fresh with margin: its newest message is at most this
#: fraction of its timeout old. A reader catching up on a backlog after a stall delivers frames
#: just under the timeout, then over it again; resuming on those would switch the motor on and
#: off within milliseconds, and count each as a new stall.
RESUME_FRESHNESS = 0.5


class SafetySupervisor:
    """The safety rules of docs/safety.md as a state machine driven by explicit time.

    Parameters
    ----------
    limits : SafetyLimits
        The validated limits.
    t : float
        Start time, s (the device timeouts count from the first frame of the device).
    state_period : float
        The device's state frame period, s (the protocol's rate), for the envelope of the range
        of motion.

    Examples
    --------
    >>> supervisor = SafetySupervisor(SafetyLimits(), t=0.0)
    >>> supervisor.on_device_heartbeat(0.0); supervisor.on_device_state(0.0, 0.0, 0.0)
    >>> supervisor.request_enable(0.0)[0]
    True
    >>> supervisor.on_command(0.01, 500.0).enable      # beyond command_limit: rejected
    False
    """

    def __init__(self, limits: SafetyLimits, t: float,
                 state_period: float = STATE_PERIOD_S):
        self.limits = limits
        self.mode = Mode.DISABLED
        self._faults = 0
        self._text = ''
        self._sent_torque = 0.0
        self._sent_t = t
        self._command = 0.0                  # the last valid command, N*m
        self._command_t: float | None = None
        self._active_t: float | None = None
        self._motor_confirmed = False   # a status frame has reported the motor on since then
        # the driver switched the motor off and no status frame has reported it off since: an
        # "on" until then may have left the device before it read the disable
        self._off_unreported = False
        self._heartbeat_t: float | None = None
        self._state_t: float | None = None
        self._angle: float | None = None
        self._velocity = 0.0
        self._envelope = RangeEnvelope(limits, state_period)
        self._wall_in_use = False            # the envelope clips the command
        # (fault bit, text, onset) of the stall being ridden through
        self._stall: tuple[int, str, float] | None = None
        self._stall_onsets: deque[float] = deque()
        self.stalls_total = 0          # stalls ridden through since this supervisor began
        self.faults_latched_total = 0  # latches of a fault bit not latched before
        self.stale_commands_dropped = 0      # commands queued during a stall, never sent
        self._device_fault_bits = 0
        self._device_fault_text = ''
        self._device_host_timeout = False   # the last status: the device misses the host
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

    @property
    def torque_bounds(self) -> tuple[float, float]:
        """(lowest, highest) torque the envelope of the range of motion allows now, N*m."""
        return self._envelope.bounds()

    @property
    def stalls_in_window(self) -> int:
        """Stalls ridden through within the ``ride_through_window`` before the last check."""
        return len(self._stall_onsets)

    def _forget_old_stalls(self, t: float) -> None:
        """Drop the stall onsets older than ``ride_through_window`` at ``t``."""
        while self._stall_onsets and t - self._stall_onsets[0] > self.limits.ride_through_window:
            self._stall_onsets.popleft()

    def _switch_off(self) -> None:
        """Before a change of mode to the safe state: from ``ACTIVE`` the motor is switched off
        (the output's enable goes false, the session sends the device a disable)."""
        if self.mode is Mode.ACTIVE:
            self._off_unreported = True

    def _latch(self, bit: int, text: str) -> None:
        self._switch_off()
        if not self._faults & bit:
            # first out: the fault that took the device to the safe state stays named first
            self._text = f'{self._text}{THEN_FAULT}{text}' if self._faults else text
            self._faults |= bit
            self.faults_latched_total += 1
        self.mode = Mode.DISABLED
        self._sent_torque = 0.0
        self._stall = None

    def _output(self, torque_frame: bool = False) -> TorqueOutput:
        enable = self.mode is Mode.ACTIVE and self._faults == 0
        return TorqueOutput(self._sent_torque if enable else 0.0, enable, self._faults,
                            self._text, torque_frame and enable,
                            self._stall[1] if self._stall else '')

    def _silences(self, t: float, fraction: float = 1.0) -> list[tuple[int, str, float]]:
        """(fault bit, text, time of the last message) of each stream silent past ``fraction``
        of its timeout."""
        limits = self.limits
        found = []
        if self.mode in (Mode.ACTIVE, Mode.STALLED) and self._command_t is not None and \
                t - self._command_t > fraction * limits.command_timeout:
            found.append((FAULT_WATCHDOG,
                          f'no torque command for {1e3 * (t - self._command_t):.0f} ms '
                          f'(command_timeout = {1e3 * limits.command_timeout:g} ms)',
                          self._command_t))
        if self._heartbeat_t is not None and \
                t - self._heartbeat_t > fraction * limits.device_heartbeat_timeout:
            found.append((FAULT_HEARTBEAT,
                          f'no device heartbeat for {1e3 * (t - self._heartbeat_t):.0f} ms '
                          f'(device_heartbeat_timeout = '
                          f'{1e3 * limits.device_heartbeat_timeout:g} ms)', self._heartbeat_t))
        if self._state_t is not None and t - self._state_t > fraction * limits.state_timeout:
            found.append((FAULT_STALE_STATE,
                          f'no device state frame for {1e3 * (t - self._state_t):.0f} ms '
                          f'(state_timeout = {1e3 * limits.state_timeout:g} ms)', self._state_t))
        return found

    def _check_timeouts(self, t: float) -> None:
        limits = self.limits
        self._forget_old_stalls(t)
        silences = self._silences(t)
        if self.mode is Mode.ACTIVE and silences:
            self._begin_stall(t, silences[0][0], silences[0][1])
            return
        # STALLED, or the motor off (DISABLED, ARMED: enabling waits while a stream is silent,
        # request_enable refuses and a command in ARMED is held): a stream silent for longer
        # than ride_through_max_stall is gone, and latches
        for bit, text, last in silences:
            if t - last > limits.ride_through_max_stall:
                self._latch(bit, f'{text}: longer than ride_through_max_stall = '
                                 f'{limits.ride_through_max_stall:g} s, latched')
        if self._device_deaf() and t - self._stall[2] > limits.ride_through_max_stall:
            self._latch(FAULT_MOTOR_OFF, f'the device reports a host heartbeat timeout for '
                                         f'{1e3 * (t - self._stall[2]):.0f} ms: '
                                         f'longer than ride_through_max_stall = '
                                         f'{limits.ride_through_max_stall:g} s, latched')

    def _device_deaf(self) -> bool:
        """Riding through a motor-off stall while the device still reports its host-heartbeat
        timeout: the device does not hear the host yet, an enable now would be lost."""
        return self._stall is not None and self._stall[0] == FAULT_MOTOR_OFF \
            and self._device_host_timeout

    def _begin_stall(self, t: float, bit: int, text: str) -> None:
        """A stream stalled while ``ACTIVE``: ride through (safe state, no fault), or latch when
        ``ride_through_count`` stalls happened within ``ride_through_window`` already."""
        limits = self.limits
        self._forget_old_stalls(t)
        count = len(self._stall_onsets) + 1
        if count > limits.ride_through_count:
            self._latch(bit, f'{text}: stall {count} within {limits.ride_through_window:g} s '
                             f'(ride_through_count = {limits.ride_through_count}), latched')
            return
        self._stall_onsets.append(t)
        self.stalls_total += 1
        self._switch_off()
        self.mode = Mode.STALLED
        self._sent_torque = 0.0
        self._stall = (bit, f'riding through: {text} (stall {count} of '
                            f'{limits.ride_through_count} allowed within '
                            f'{limits.ride_through_window:g} s)', t)

    def _send_limited(self, t: float) -> None:
        """The next torque to send: the command saturated to ``+-max_torque``, rate limited from
        the torque sent before, then held inside the envelope of the range of motion
        (:class:`~vsem_driver.device.safety.range_envelope.RangeEnvelope`). The envelope acts after
        the rate
        limit: the torque toward a limit is cut at once, as the safe state's zero torque is."""
        limits = self.limits
        target = min(max(self._command, -limits.max_torque), limits.max_torque)
        max_step = limits.max_torque_rate * max(0.0, t - self._sent_t)
        limited = self._sent_torque + min(max(target - self._sent_torque, -max_step), max_step)
        low, high = self._envelope.bounds()
        self._sent_torque = min(max(limited, low), high)
        self._wall_in_use = not low <= target <= high
        self._sent_t = t

    # -- events ------------------------------------------------------------------------------
    def on_command(self, t: float, torque: float, age: float | None = None) -> TorqueOutput:
        """A fresh torque command (N*m, + dorsiflexion) arrived at ``t``; ``age``: how old its
        header stamp is, s (None: unknown).

        Invalid commands (NaN, inf, ``|torque| > command_limit``) are rejected and latched.
        A valid command in mode ``ARMED`` enables the motor (mode ``ACTIVE``) once the device
        streams are fresh with margin (the newest frame of each at most ``RESUME_FRESHNESS`` of
        its timeout old; until then it is held). In ``STALLED`` it resumes (the motor enabled
        again, the torque ramping from zero) on the same condition, when the command is at most
        ``resume_command_age`` old (an older one is dropped: it was queued during the stall). In
        ``ACTIVE`` the returned ``torque_to_send`` is the command saturated to
        ``+-max_torque``, rate limited from the previous sent torque and held inside the envelope
        of the range of motion: one torque frame per fresh command.
        """
        limits = self.limits
        if not (isinstance(torque, (int, float)) and math.isfinite(torque)
                and abs(torque) <= limits.command_limit):
            self._latch(FAULT_INVALID_COMMAND,
                        f'torque command = {torque!r} N*m is outside [-{limits.command_limit:g},'
                        f' {limits.command_limit:g}] N*m: rejected')
            return self.tick(t)
        self._check_timeouts(t)   # a gap before this command is a stall before it is used
        if self.mode is Mode.STALLED and age is not None and age > limits.resume_command_age:
            self.stale_commands_dropped += 1
            return self._output()
        self._command_t = t
        self._command = float(torque)
        fresh = not self._silences(t, RESUME_FRESHNESS)
        if self.mode is Mode.STALLED and self._faults == 0 and fresh and not self._device_deaf():
            self.mode = Mode.ARMED   # resumes below, from zero torque
            self._stall = None
        if self.mode is Mode.ARMED and self._faults == 0 and fresh:
            self.mode = Mode.ACTIVE
            self._active_t = t
            self._motor_confirmed = False
            self._sent_torque = 0.0
            self._sent_t = t
        if self.mode is Mode.ACTIVE and self._faults == 0:
            self._send_limited(t)
            return self._output(torque_frame=True)
        return self._output()

    def on_device_state(self, t: float, angle: float, velocity: float,
                        sent: float | None = None) -> TorqueOutput:
        """An encoder state frame: ankle angle (rad, clinical) and velocity (rad/s), read at
        ``t`` and sent by the device at ``sent`` (None: at ``t``): ``state_timeout`` runs from
        ``sent``.

        Outside the range of motion: latched. Every frame updates the envelope of the range of
        motion; while it clips the command, or the torque sent is outside it, the torque is
        recomputed and a torque frame is due (``torque_frame``), so the envelope acts at the
        state rate, not only the command rate.
        """
        self._state_t = t if sent is None else min(t, sent)
        self._angle = angle
        self._velocity = velocity
        self._envelope.update(t, angle, velocity)
        limits = self.limits
        if not limits.min_ankle_angle <= angle <= limits.max_ankle_angle:
            self._latch(FAULT_RANGE_OF_MOTION,
                        f'ankle angle = {angle:.3f} rad is outside the range of motion '
                        f'[{limits.min_ankle_angle:g}, {limits.max_ankle_angle:g}] rad')
        self._check_timeouts(t)
        low, high = self._envelope.bounds()
        if self.mode is Mode.ACTIVE and self._faults == 0 and \
                (self._wall_in_use or not low <= self._sent_torque <= high):
            self._send_limited(t)
            return self._output(torque_frame=True)
        return self._output()

    def on_device_status(self, t: float, enabled: bool, fault_bits: int,
                         description: str = '', host_timeout: bool = False) -> TorqueOutput:
        """A status frame: device motor enabled, device fault bits (``description``: names),
        the device's host-heartbeat timeout.

        The motor reported off while ``ACTIVE`` is ``FAULT_MOTOR_OFF``: the device switched it off
        by itself (or never enabled it), so the commands would move nothing while the driver
        believes they do. Until a status frame has reported the motor on after the enable, an off
        is taken as a frame sent before the device read the enable (the frame reader can lag the
        bus), for at most ``motor_enable_timeout``. An "on" confirms the motor only once a status
        frame has reported the driver's last switch-off (a stall ridden through, a latch, a
        disable): before that it may have left the device before the device read the disable, and
        the "off" after it is then the disable, not the device. An off with the device's
        host-heartbeat timeout is a stall between the driver and the device (the device missed the
        host's frames for its timeout): ridden through like a stream stall (safe state; once a
        status frame no longer reports the timeout, the next command enables the motor again, a
        heartbeat first, and the torque ramps from zero), within the ``ride_through_count`` budget
        and ``ride_through_max_stall``; any other off latches.
        """
        self._device_fault_bits = fault_bits
        self._device_fault_text = description or f'0x{fault_bits:04X}'
        self._device_host_timeout = bool(host_timeout)
        if fault_bits:
            self._latch(FAULT_DEVICE, f'device reports faults 0x{fault_bits:04X} '
                                      f'({self._device_fault_text})')
        elif enabled and self.mode is Mode.ACTIVE and not self._off_unreported:
            self._motor_confirmed = True
        elif (not enabled and self.mode is Mode.ACTIVE and (
                self._motor_confirmed or t - self._active_t > self.limits.motor_enable_timeout)):
            why = ('it reports a host heartbeat timeout' if host_timeout else
                   'no device fault bit is set')
            text = (f'the device reports its motor off {1e3 * (t - self._active_t):.0f} ms '
                    f'after the driver enabled it ({why}; motor_enable_timeout = '
                    f'{1e3 * self.limits.motor_enable_timeout:g} ms)')
            if host_timeout:
                self._begin_stall(t, FAULT_MOTOR_OFF, text)
            else:
                self._latch(FAULT_MOTOR_OFF, text)
        if not enabled:
            self._off_unreported = False
        return self.tick(t)

    def on_device_heartbeat(self, t: float, sent: float | None = None) -> TorqueOutput:
        """A device heartbeat frame, read at ``t`` and sent at ``sent`` (None: at ``t``):
        ``device_heartbeat_timeout`` runs from ``sent``."""
        self._heartbeat_t = t if sent is None else min(t, sent)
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

        While ``ACTIVE`` with no fault it changes nothing: the motor stays enabled and the
        torque goes on. (Re-arming would switch the motor off for a command period and back on,
        and a status frame the device sent before it read the "off" would then confirm the
        new enable, so the "off" after it would latch ``FAULT_MOTOR_OFF``.)

        Returns
        -------
        (bool, str)
            Whether it was granted, and why not (or what happens next).
        """
        self._check_timeouts(t)
        if self.mode is Mode.ACTIVE and self._faults == 0:
            return True, 'already active: the motor is enabled and follows the torque commands'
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
        self._stall = None
        self._stall_onsets.clear()
        return True, ('armed: the motor is enabled with the first fresh torque command'
                      + (f' (cleared faults: {cleared})' if cleared else ''))

    def request_disable(self, t: float) -> TorqueOutput:
        """Disable request: the safe state without a fault (mode ``DISABLED``)."""
        self._switch_off()
        self.mode = Mode.DISABLED
        self._stall = None
        self._sent_torque = 0.0
        self._sent_t = t
        return self.tick(t)
