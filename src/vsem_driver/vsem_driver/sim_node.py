"""vsem_sim_node: a simulated VSeM ankle prosthesis speaking the CAN protocol of the device.

The device loop runs in a thread of its own at the protocol's ``device_state`` rate: it reads
the host frames waiting on the bus, integrates :class:`~vsem_driver.sim_model.SimulatedVsem` up
to the present in fixed steps, and sends state + loadcell frames every cycle, status and
heartbeat frames at their rates. What the device does with the host's frames is
:class:`~vsem_driver.sim_model.SimulatedFirmware` (docs/simulator.md); malformed host frames are
ignored (and logged).

ROS inputs: ``/prosthesis/external_torque`` (std_msgs/Float64, N*m, + dorsiflexion),
``/intact/joint_states`` (joint ``ankle``; the human coupling, parameters ``human_*``), and
fault injection by the parameter ``inject_fault`` or the topic ``/vsem_sim/inject_fault``
(std_msgs/String): ``silence``, ``corrupt``, ``fault_bits:<n>``, ``motor_off`` (the motor switches
off once, no fault bit: a device-side reset), ``clear``.
"""
from __future__ import annotations

import math
import threading
import time
import traceback

import can
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from . import protocol as proto
from .interface import (EVENT_QOS, STREAM_QOS, TOPIC_EXTERNAL_TORQUE, TOPIC_INTACT_JOINT_STATES,
                        TOPIC_SIM_INJECT_FAULT, ankle_sample)
from .node_parameters import (BUS_PARAMETERS, dataclass_table, declare_parameters, group,
                              values)
from .runtime import NodeConfigurationError, run_node
from .sim_model import (HumanCoupling, IntactJoint, SimParameterError, SimParameters,
                        SimulatedFirmware, SimulatedVsem)
from .transport import TransportError, open_bus

# Longest stretch of simulated time caught up in one cycle; beyond it the model skips ahead.
MAX_CATCH_UP_S = 0.05
# Measuring ranges of the simulated sensors (within the protocol's fixed-point fields).
SENSOR_VELOCITY_RANGE = 30.0  # rad/s
SENSOR_TORQUE_RANGE = 300.0   # N*m
SENSOR_CURRENT_RANGE = 300.0  # A


def _clip(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)

_MODEL_DESCRIPTIONS = {
    'joint_inertia': 'foot + ankle inertia about the joint, kg*m^2',
    'joint_damping': 'joint friction, N*m*s/rad',
    'joint_stiffness': 'passive joint stiffness toward 0 rad, N*m/rad',
    'motor_inertia': 'motor + gear inertia reflected to the joint, kg*m^2',
    'motor_damping': 'reflected motor friction, N*m*s/rad',
    'series_stiffness': 'series elastic element, N*m/rad',
    'series_damping': 'series elastic element damping, N*m*s/rad',
    'end_stop_min': 'plantarflexion end stop, rad (clinical)',
    'end_stop_max': 'dorsiflexion end stop, rad (clinical)',
    'end_stop_stiffness': 'end stop stiffness, N*m/rad',
    'end_stop_damping': 'end stop damping while penetrating, N*m*s/rad',
    'torque_bandwidth': 'first-order motor torque loop bandwidth, Hz',
    'transport_delay': 'torque reference to motor torque delay, s',
    'max_motor_torque': 'actuator peak torque at the joint, N*m',
    'encoder_counts': 'encoder counts per revolution',
    'loadcell_noise': 'loadcell noise standard deviation, N*m',
    'torque_constant': 'motor torque per ampere at the joint, N*m/A',
    'step': 'integration step, s',
}

PARAMETERS = {
    **BUS_PARAMETERS,
    'can_interface': ('remote', BUS_PARAMETERS['can_interface'][1]),
    'can_channel': ('ws://127.0.0.1:54701/', BUS_PARAMETERS['can_channel'][1]),
    'seed': (0, 'seed of the loadcell noise'),
    'initial_angle': (0.0, 'initial ankle angle, rad (clinical)'),
    'host_heartbeat_timeout': (0.2, 'the motor is switched off when no host heartbeat came for '
                                    'this long, s'),
    'human_coupling_stiffness': (0.0, 'K_h of the human coupling, N*m/rad (run-time settable)'),
    'human_coupling_damping': (0.0, 'B_h of the human coupling, N*m*s/rad (run-time settable)'),
    'human_load_scale': (0.0, 's of the human coupling: 1 = the intact torque loads the '
                              'prosthesis (run-time settable)'),
    'inject_fault': ('', 'fault injection: silence | corrupt | fault_bits:<n> | motor_off | clear '
                         '(run-time settable)'),
    **dataclass_table(SimParameters, 'model', _MODEL_DESCRIPTIONS),
}
_RUNTIME = ('human_coupling_stiffness', 'human_coupling_damping', 'human_load_scale',
            'inject_fault')


def parse_fault(text: str) -> tuple[str, int | None]:
    """Parse a fault injection: ``(mode, fault_bits)``; mode ``''`` leaves the mode as it is.

    ``silence`` / ``corrupt`` / ``deaf`` -> (mode, None); ``fault_bits:<n>`` -> ('', n);
    ``motor_off`` -> ('motor_off', None) (an event, not a mode);
    ``clear`` -> ('normal', 0); ``''`` -> ('', None) (nothing to do).
    """
    text = text.strip()
    if not text:
        return '', None
    if text in ('silence', 'corrupt', 'deaf', 'motor_off'):
        return text, None
    if text == 'clear':
        return 'normal', 0
    if text.startswith('fault_bits:'):
        try:
            bits = int(text.split(':', 1)[1], 0)
        except ValueError:
            bits = -1
        if not 1 <= bits <= 0xFFFF:
            raise ValueError(f'inject_fault = {text!r}: fault bits must be an integer in '
                             f'[1, 65535]')
        return '', bits
    raise ValueError(f'inject_fault = {text!r} is not one of: silence, corrupt, deaf, '
                     f'fault_bits:<n>, motor_off, clear')


class VsemSimNode(Node):
    """The simulated device: CAN frames in and out, ROS inputs for the load and the faults."""

    def __init__(self):
        super().__init__('vsem_sim_node')
        declare_parameters(self, PARAMETERS)
        params = values(self, PARAMETERS)
        try:
            self._protocol = proto.load_protocol(params['protocol_file'])
            self._model = SimulatedVsem(SimParameters(**group(params, 'model')),
                                        seed=params['seed'], angle=params['initial_angle'])
            self._coupling = self._make_coupling(params)
            if not 0 < params['host_heartbeat_timeout'] <= 5:
                raise ValueError(f'host_heartbeat_timeout = {params["host_heartbeat_timeout"]} '
                                 f's is outside (0, 5] s')
            mode, bits = parse_fault(params['inject_fault'])
            self._bus = open_bus(params['can_interface'], params['can_channel'])
        except (proto.ProtocolError, SimParameterError, TransportError, ValueError) as error:
            raise NodeConfigurationError(str(error)) from None
        self._lock = threading.Lock()
        self._mode = 'normal' if mode in ('', 'motor_off') else mode
        self._injected_bits = bits or 0
        self._switch_off = threading.Event()   # inject_fault motor_off, for the device thread
        self._external_torque = 0.0
        # the user stands still in the neutral posture until the first /intact/joint_states:
        # a worn prosthesis is held by its user from the start (human coupling on), not free
        self._intact = IntactJoint(0.0, 0.0, 0.0)
        # device state, owned by the device thread
        self._firmware = SimulatedFirmware(self._protocol, params['host_heartbeat_timeout'],
                                           self._model.parameters.max_motor_torque)
        self._counters = {frame_type: 0 for frame_type in proto.DEVICE_FRAMES}
        self._bus_failed = False

        self.create_subscription(Float64, TOPIC_EXTERNAL_TORQUE, self._on_external_torque,
                                 STREAM_QOS.profile())
        self.create_subscription(JointState, TOPIC_INTACT_JOINT_STATES, self._on_intact,
                                 STREAM_QOS.profile())
        self.create_subscription(String, TOPIC_SIM_INJECT_FAULT, self._on_inject_fault,
                                 EVENT_QOS.profile())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._device_loop, name='vsem-sim', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'simulated VSeM on {params["can_interface"]} {params["can_channel"]}, state frames '
            f'at {self._protocol.device_state.rate_hz:g} Hz')

    # -- ROS side ----------------------------------------------------------------------------
    @staticmethod
    def _make_coupling(params) -> HumanCoupling:
        return HumanCoupling(stiffness=params['human_coupling_stiffness'],
                             damping=params['human_coupling_damping'],
                             load_scale=params['human_load_scale'])

    def _on_external_torque(self, msg: Float64) -> None:
        if math.isfinite(msg.data):
            with self._lock:
                self._external_torque = msg.data
        else:
            self.get_logger().warning(f'{TOPIC_EXTERNAL_TORQUE} = {msg.data} N*m ignored: '
                                      f'not finite')

    def _on_intact(self, msg: JointState) -> None:
        ankle = ankle_sample(msg)
        if ankle is None:
            return
        intact = IntactJoint(ankle.angle, ankle.velocity,
                             0.0 if ankle.effort is None else ankle.effort)
        if all(math.isfinite(v) for v in (intact.angle, intact.velocity, intact.torque)):
            with self._lock:
                self._intact = intact

    def _on_inject_fault(self, msg: String) -> None:
        try:
            self._inject(msg.data)
        except ValueError as error:
            self.get_logger().error(str(error))

    def _inject(self, text: str) -> None:
        mode, bits = parse_fault(text)
        with self._lock:
            if mode == 'motor_off':
                self._switch_off.set()
            elif mode:
                self._mode = mode
            if bits is not None:
                self._injected_bits = bits
        self.get_logger().warning(f'fault injection: {text!r}')

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        proposed = {p.name: p.value for p in parameters}
        frozen = sorted(set(proposed) - set(_RUNTIME))
        if frozen:
            return SetParametersResult(successful=False,
                                       reason=f'{frozen[0]} is read at start only; run-time '
                                              f'parameters: {", ".join(_RUNTIME)}')
        try:
            coupling = self._make_coupling(values(self, _RUNTIME[:3], proposed))
            if 'inject_fault' in proposed:
                self._inject(proposed['inject_fault'])
        except (SimParameterError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        with self._lock:
            self._coupling = coupling
        return SetParametersResult(successful=True)

    # -- device side (thread) ----------------------------------------------------------------
    def _send(self, frame) -> None:
        self._send_message(proto.encode(self._protocol, frame))

    def _send_message(self, message: can.Message) -> None:
        if self._bus_failed:
            return
        try:
            self._bus.send(message)
        except can.CanError as error:
            self._bus_lost(error)

    def _bus_lost(self, error: Exception) -> None:
        self._bus_failed = True
        self._firmware.motor_off()
        self.get_logger().error(f'CAN bus lost, the simulated motor is off: {error}')

    def _next(self, frame_type) -> int:
        counter = self._counters[frame_type]
        self._counters[frame_type] = proto.next_counter(counter)
        return counter

    def _receive(self, now: float) -> None:
        """Every host frame waiting on the bus, to the firmware (read and dropped while
        ``deaf``: the device misses the host's frames)."""
        with self._lock:
            injected, deaf = self._injected_bits, self._mode == 'deaf'
        while not self._bus_failed:
            try:
                message = self._bus.recv(0.0)
            except can.CanError as error:
                self._bus_lost(error)
                return
            if message is None:
                return
            if message.is_error_frame or deaf:
                continue
            try:
                rejected = self._firmware.on_host_frame(
                    now, proto.decode(self._protocol, message), injected)
            except proto.ProtocolError as error:
                self.get_logger().warning(f'host frame ignored: {error}',
                                          throttle_duration_sec=1.0)
                continue
            if rejected:
                self.get_logger().error(rejected)

    def _device_loop(self) -> None:
        try:
            self._run_device()
        except Exception:  # the device "crashes": the driver sees its frames stop
            self.get_logger().fatal(f'simulated device stopped:\n{traceback.format_exc()}')

    def _run_device(self) -> None:
        protocol = self._protocol
        period = 1.0 / protocol.device_state.rate_hz
        status_period = 1.0 / protocol.device_status.rate_hz
        heartbeat_period = 1.0 / protocol.device_heartbeat.rate_hz
        dt = self._model.parameters.step
        start = time.monotonic()
        model_t = next_cycle = next_status = next_heartbeat = start
        while not self._stop.is_set():
            now = time.monotonic()
            self._receive(now)
            with self._lock:
                external, coupling, intact = self._external_torque, self._coupling, self._intact
                mode, injected = self._mode, self._injected_bits
            switch_off = self._switch_off.is_set()
            fault_bits = self._firmware.update(now, injected, switch_off)
            if switch_off:
                self._switch_off.clear()
            if now - model_t > MAX_CATCH_UP_S:
                model_t = now - MAX_CATCH_UP_S
            while model_t + dt <= now:
                self._model.step(self._firmware.reference, self._firmware.enabled, external,
                                 coupling, intact)
                model_t += dt
            if mode != 'silence':
                self._send_state(mode == 'corrupt')
                if now >= next_status:
                    self._send(proto.DeviceStatus(self._firmware.enabled,
                                                  not self._firmware.host_alive(now), fault_bits,
                                                  self._next(proto.DeviceStatus)))
                    self._firmware.status_sent()
                    next_status += status_period
                if now >= next_heartbeat:
                    self._send(proto.DeviceHeartbeat(self._next(proto.DeviceHeartbeat)))
                    next_heartbeat += heartbeat_period
            next_status = max(next_status, now - status_period)
            next_heartbeat = max(next_heartbeat, now - heartbeat_period)
            next_cycle = max(next_cycle + period, time.monotonic() - period)
            self._stop.wait(max(0.0, next_cycle - time.monotonic()))

    def _send_state(self, corrupt: bool) -> None:
        measurement = self._model.measure()
        state = proto.DeviceState(measurement.angle,
                                  _clip(measurement.velocity, SENSOR_VELOCITY_RANGE),
                                  self._next(proto.DeviceState))
        if corrupt:
            # malformed on purpose: the state frame one byte short
            message = proto.encode(self._protocol, state)
            self._send_message(can.Message(arbitration_id=message.arbitration_id,
                                           is_extended_id=message.is_extended_id,
                                           data=message.data[:-1]))
        else:
            self._send(state)
        self._send(proto.DeviceLoadcell(_clip(measurement.loadcell_torque, SENSOR_TORQUE_RANGE),
                                        _clip(measurement.motor_current, SENSOR_CURRENT_RANGE),
                                        self._next(proto.DeviceLoadcell)))

    def destroy_node(self):
        self._stop.set()
        self._thread.join(2.0)
        try:
            self._bus.shutdown()
        except can.CanError as error:
            self.get_logger().warning(f'CAN bus shutdown: {error}')
        super().destroy_node()


def main(args=None) -> int:
    return run_node(VsemSimNode, args=args)
