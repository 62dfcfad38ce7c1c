"""The simulated VSeM ankle prosthesis, pure (no ROS, no bus): dynamics and firmware;
docs/simulator.md.

:class:`SimulatedVsem` is the mechanics, :class:`SimulatedFirmware` the device's side of the
protocol (what it does with the host's frames).

Two inertias coupled by the series elastic element (SEA), all angles at the ankle joint, clinical
convention (rad, 0 = foot perpendicular to the shank, + dorsiflexion), torques + dorsiflexion:

    motor side:  J_m dw_m/dt = tau_motor - tau_s - b_m w_m
    joint side:  J_j dw/dt   = tau_s - k_j theta - b_j w + tau_stop + tau_ext
    series element (what the loadcell measures):  tau_s = k_s (theta_m - theta) + b_s (w_m - w)

``tau_motor`` follows the torque reference through a transport delay and a first-order torque
loop of finite bandwidth, saturated at ``max_motor_torque``; a disabled motor gives no torque.
The end stops are stiff one-sided springs with damping while penetrating. ``tau_ext`` is the
human / ground torque: :func:`human_coupling_torque` (the weight-bearing coupling of the seed
paper's closed-loop tasks) plus a free external input. Integration: semi-implicit (symplectic)
Euler with a fixed step; the joint-side damping (b_j, end stop, human coupling) is integrated
implicitly so that any damping the coupling asks for stays stable.

Measurements: encoder angle quantised to ``encoder_counts`` per revolution, velocity of the
joint, loadcell torque with seeded Gaussian noise, motor current ``tau_motor / torque_constant``.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from . import protocol as proto
from .interface import DEVICE_FAULT_COMMAND_COUNTER, DEVICE_FAULT_COMMAND_RANGE


class SimParameterError(ValueError):
    """A simulator parameter is outside its allowed range (message: field, value, range)."""


def _check_ranges(instance, ranges: dict) -> None:
    for item in fields(instance):
        value = getattr(instance, item.name)
        unit, low, high = ranges[item.name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or not low <= value <= high:
            raise SimParameterError(f'{item.name} = {value!r} {unit} is outside '
                                    f'[{low:g}, {high:g}] {unit}')


_PARAMETER_RANGES = {
    'joint_inertia': ('kg*m^2', 1e-4, 1.0),
    'joint_damping': ('N*m*s/rad', 0.0, 50.0),
    'joint_stiffness': ('N*m/rad', 0.0, 1000.0),
    'motor_inertia': ('kg*m^2', 1e-3, 10.0),
    'motor_damping': ('N*m*s/rad', 0.0, 100.0),
    'series_stiffness': ('N*m/rad', 10.0, 5000.0),
    'series_damping': ('N*m*s/rad', 0.0, 20.0),
    'end_stop_min': ('rad', -1.2, 0.0),
    'end_stop_max': ('rad', 0.0, 1.2),
    'end_stop_stiffness': ('N*m/rad', 100.0, 20000.0),
    'end_stop_damping': ('N*m*s/rad', 0.0, 100.0),
    'torque_bandwidth': ('Hz', 0.5, 500.0),
    'transport_delay': ('s', 0.0, 0.1),
    'max_motor_torque': ('N*m', 1.0, 500.0),
    'encoder_counts': ('counts/rev', 256, 2 ** 24),
    'loadcell_noise': ('N*m', 0.0, 20.0),
    'torque_constant': ('N*m/A', 0.01, 100.0),
    'step': ('s', 1e-5, 0.002),
}


@dataclass(frozen=True)
class SimParameters:
    """Physical parameters of the simulated VSeM (assumed, generic powered ankle; see docs).

    Sized like published powered transtibial ankle-foot prostheses (about 1 kg foot, series
    elastic actuator, peak torque 100-150 N*m, plantarflexion to about 30 deg, dorsiflexion to
    about 20 deg); they are not measured values of the VSeM.
    """

    joint_inertia: float = 0.012       # kg*m^2, foot + ankle output about the joint
    joint_damping: float = 0.5         # N*m*s/rad, joint friction
    joint_stiffness: float = 40.0      # N*m/rad, passive return toward 0 rad (foot, cosmesis)
    motor_inertia: float = 0.05        # kg*m^2, motor + gear reflected to the joint
    motor_damping: float = 2.0         # N*m*s/rad, reflected motor / gear friction
    series_stiffness: float = 600.0    # N*m/rad, series elastic element
    series_damping: float = 1.0        # N*m*s/rad
    end_stop_min: float = -0.60        # rad (-34 deg), plantarflexion end stop
    end_stop_max: float = 0.40         # rad (+23 deg), dorsiflexion end stop
    end_stop_stiffness: float = 3000.0  # N*m/rad
    end_stop_damping: float = 5.0      # N*m*s/rad, while penetrating
    torque_bandwidth: float = 30.0     # Hz, first-order motor torque loop
    transport_delay: float = 0.002     # s, torque reference to motor torque
    max_motor_torque: float = 150.0    # N*m, actuator peak torque at the joint
    encoder_counts: int = 16384        # counts per revolution (14-bit absolute encoder)
    loadcell_noise: float = 0.2        # N*m, standard deviation
    torque_constant: float = 5.0       # N*m/A at the joint (motor constant x gear ratio)
    step: float = 0.0005               # s, integration step

    def __post_init__(self):
        _check_ranges(self, _PARAMETER_RANGES)
        if not isinstance(self.encoder_counts, int):
            raise SimParameterError(f'encoder_counts = {self.encoder_counts!r} counts/rev is not '
                                    f'an integer in [256, {2 ** 24}]')
        # Stiffest joint-side mode of the explicit part (semi-implicit Euler: w * step < 2).
        stiffness = (self.joint_stiffness + self.series_stiffness + self.end_stop_stiffness
                     + HumanCoupling.MAX_STIFFNESS)
        omega_step = math.sqrt(stiffness / self.joint_inertia) * self.step
        if omega_step >= 1.0:
            raise SimParameterError(
                f'step = {self.step:g} s is too long for joint_inertia = {self.joint_inertia:g} '
                f'kg*m^2 and the stiffnesses (w*step = {omega_step:.2f}, allowed < 1): shorten it')


@dataclass(frozen=True)
class HumanCoupling:
    """Weight-bearing coupling of the user to the prosthesis (docs/simulator.md).

    ``tau_ext = -load_scale * tau_intact + stiffness (theta_intact - theta)
    + damping (w_intact - w)``; all zero disables it (the seated open-loop task).
    """

    MAX_STIFFNESS = 2000.0
    stiffness: float = 0.0    # K_h, N*m/rad
    damping: float = 0.0      # B_h, N*m*s/rad
    load_scale: float = 0.0   # s, dimensionless (1: the intact torque loads the prosthesis)

    def __post_init__(self):
        _check_ranges(self, {'stiffness': ('N*m/rad', 0.0, self.MAX_STIFFNESS),
                             'damping': ('N*m*s/rad', 0.0, 200.0),
                             'load_scale': ('', 0.0, 2.0)})

    @property
    def active(self) -> bool:
        return bool(self.stiffness or self.damping or self.load_scale)


@dataclass(frozen=True)
class IntactJoint:
    """Intact-side ankle: clinical angle (rad), velocity (rad/s), inverse-dynamics torque (N*m)."""

    angle: float
    velocity: float
    torque: float


def human_coupling_torque(coupling: HumanCoupling, intact: IntactJoint | None, angle: float,
                          velocity: float) -> float:
    """External torque of the user on the prosthesis, N*m, + dorsiflexion.

    ``-s * tau_intact + K_h (theta_intact - theta) + B_h (w_intact - w)``; 0 without intact data.
    In a weight-bearing task the intact ankle's muscles balance the body's load, so the load on
    the prosthesis is the opposite of the intact torque; the spring-damper stands for the user
    steering the prosthesis toward the intact posture through the socket and the ground.
    """
    if intact is None or not coupling.active:
        return 0.0
    return (-coupling.load_scale * intact.torque
            + coupling.stiffness * (intact.angle - angle)
            + coupling.damping * (intact.velocity - velocity))


@dataclass(frozen=True)
class Measurement:
    """What the device's sensors report."""

    angle: float           # rad, encoder (quantised)
    velocity: float        # rad/s
    loadcell_torque: float  # N*m, series element torque + noise
    motor_current: float   # A


class SimulatedVsem:
    """State and fixed-step integration of the simulated prosthesis.

    Parameters
    ----------
    parameters : SimParameters
    seed : int
        Seed of the loadcell noise (numpy ``default_rng``).
    angle : float
        Initial joint and motor angle, rad.
    """

    def __init__(self, parameters: SimParameters, seed: int = 0, angle: float = 0.0):
        self.parameters = parameters
        self.angle = angle
        self.velocity = 0.0
        self.motor_angle = angle
        self.motor_velocity = 0.0
        self.motor_torque = 0.0
        self.time = 0.0
        delay_steps = round(parameters.transport_delay / parameters.step)
        self._delay_line = deque([0.0] * delay_steps)
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * parameters.torque_bandwidth
                                     * parameters.step)
        self._rng = np.random.default_rng(seed)
        self._encoder_quantum = 2.0 * math.pi / parameters.encoder_counts

    @property
    def series_torque(self) -> float:
        """Torque through the series elastic element into the foot, N*m (loadcell, no noise)."""
        p = self.parameters
        return (p.series_stiffness * (self.motor_angle - self.angle)
                + p.series_damping * (self.motor_velocity - self.velocity))

    def step(self, torque_reference: float, enabled: bool, external_torque: float = 0.0,
             coupling: HumanCoupling = HumanCoupling(), intact: IntactJoint | None = None) -> None:
        """Advance one integration step of ``parameters.step`` seconds.

        Parameters
        ----------
        torque_reference : float
            Torque reference of the motor, N*m (saturated at ``max_motor_torque``).
        enabled : bool
            Motor enabled; when false the motor gives no torque and the delay line empties.
        external_torque : float
            Free external torque on the joint, N*m (added to the human coupling).
        coupling, intact
            Human coupling and the intact-side joint it follows.
        """
        p = self.parameters
        dt = p.step
        if enabled:
            reference = min(max(torque_reference, -p.max_motor_torque), p.max_motor_torque)
            self._delay_line.append(reference)
            delayed = self._delay_line.popleft()
            self.motor_torque += self._alpha * (delayed - self.motor_torque)
        else:
            self._delay_line = deque([0.0] * len(self._delay_line))
            self.motor_torque = 0.0
        spring = self.series_torque
        # Joint side: stiffness terms explicit, damping terms implicit.
        stop_torque, stop_damping = 0.0, 0.0
        if self.angle > p.end_stop_max:
            stop_torque = -p.end_stop_stiffness * (self.angle - p.end_stop_max)
            stop_damping = p.end_stop_damping if self.velocity > 0 else 0.0
        elif self.angle < p.end_stop_min:
            stop_torque = -p.end_stop_stiffness * (self.angle - p.end_stop_min)
            stop_damping = p.end_stop_damping if self.velocity < 0 else 0.0
        human = 0.0
        human_damping = 0.0
        if intact is not None and coupling.active:
            # human_coupling_torque with its damping term -B_h w taken implicitly
            human = human_coupling_torque(coupling, intact, self.angle, 0.0)
            human_damping = coupling.damping
        joint_force = spring - p.joint_stiffness * self.angle + stop_torque + human \
            + external_torque
        joint_damping = p.joint_damping + stop_damping + human_damping
        self.velocity = ((self.velocity + dt * joint_force / p.joint_inertia)
                         / (1.0 + dt * joint_damping / p.joint_inertia))
        motor_force = self.motor_torque - spring
        self.motor_velocity = ((self.motor_velocity + dt * motor_force / p.motor_inertia)
                               / (1.0 + dt * p.motor_damping / p.motor_inertia))
        self.angle += dt * self.velocity
        self.motor_angle += dt * self.motor_velocity
        self.time += dt

    def measure(self) -> Measurement:
        """Sensor readings now (draws one loadcell noise sample)."""
        p = self.parameters
        noise = self._rng.normal(0.0, p.loadcell_noise) if p.loadcell_noise else 0.0
        quantum = self._encoder_quantum
        return Measurement(angle=round(self.angle / quantum) * quantum,
                           velocity=self.velocity,
                           loadcell_torque=self.series_torque + noise,
                           motor_current=self.motor_torque / p.torque_constant)


class SimulatedFirmware:
    """The device's side of the protocol, pure: decoded host frames in; the motor's enable, the
    torque reference and the latched fault bits out (docs/simulator.md).

    - the motor is enabled by an enable frame only while the host heartbeat is fresh (at most
      ``host_timeout`` s old) and no fault bit is set; a disable frame, a host heartbeat timeout
      or a fault bit switch it off (:meth:`update`);
    - a torque frame whose rolling counter did not advance by one latches the
      ``command_counter`` bit, a reference beyond ``max_motor_torque`` the ``command_range`` bit;
      both are cleared by the next enable frame, or by a disable frame once a status frame has
      reported them (:meth:`status_sent`: the host is then in its safe state and may re-enable);
      after a host heartbeat timeout the counter resynchronises on the next torque frame (a new
      host session: a restarted driver).
    """

    def __init__(self, protocol: proto.Protocol, host_timeout: float, max_motor_torque: float):
        self._protocol = protocol
        self._host_timeout = host_timeout
        self._max_motor_torque = max_motor_torque
        self.enabled = False
        self.reference = 0.0            # torque reference, N*m
        self.latched_bits = 0
        self._latched_reported = False  # a status frame has carried the latched bits
        self._host_heartbeat_t: float | None = None
        self._command_counter: int | None = None

    def host_alive(self, now: float) -> bool:
        return self._host_heartbeat_t is not None and \
            now - self._host_heartbeat_t <= self._host_timeout

    def on_host_frame(self, now: float, frame, injected_bits: int) -> str:
        """A decoded host frame at ``now``; ``injected_bits``: the fault bits injected at the
        device. Returns why the frame was rejected ('' when it was not)."""
        if isinstance(frame, proto.HostHeartbeat):
            self._host_heartbeat_t = now
        elif isinstance(frame, proto.EnableCommand):
            if frame.enable:
                self.latched_bits = 0
                self._command_counter = None
                self.enabled = self.host_alive(now) and not injected_bits
                self.reference = 0.0
            else:
                self.enabled = False
                if self._latched_reported:   # the host has seen them: it is in its safe state
                    self.latched_bits = 0
                    self._command_counter = None
        elif isinstance(frame, proto.TorqueCommand):
            if not self.host_alive(now):
                self._command_counter = None   # a new host session: resynchronise
            try:
                proto.check_counter(self._protocol, frame, self._command_counter)
            except proto.CounterError as error:
                self.latched_bits |= DEVICE_FAULT_COMMAND_COUNTER
                self._command_counter = None
                return f'torque frame rejected: {error}'
            self._command_counter = frame.counter
            if abs(frame.torque) > self._max_motor_torque:
                self.latched_bits |= DEVICE_FAULT_COMMAND_RANGE
            else:
                self.reference = frame.torque
        return ''

    def update(self, now: float, injected_bits: int, switch_off: bool = False) -> int:
        """The fault bits the device reports now; a fault bit, a stale host heartbeat or
        ``switch_off`` (a device-side reset) switch the motor off."""
        fault_bits = injected_bits | self.latched_bits
        if not self.host_alive(now):
            self._command_counter = None   # the host session ended: resynchronise
        if fault_bits or not self.host_alive(now) or switch_off:
            self.enabled = False
        return fault_bits

    def status_sent(self) -> None:
        """A status frame with the fault bits of :meth:`update` went out."""
        self._latched_reported = bool(self.latched_bits)

    def motor_off(self) -> None:
        """The motor stops (the device lost its bus)."""
        self.enabled = False
