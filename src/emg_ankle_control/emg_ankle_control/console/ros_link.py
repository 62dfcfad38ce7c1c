"""The console's ROS 2 side: one node, in a context of its own, spun by a thread of its own.

The thread runs ``executor.spin_once(timeout)`` in a loop (the project's executor,
``vsem_driver.ros.runtime.make_executor``; see there why not ``spin()`` or a multi-threaded one)
until its stop flag is set. Every rclpy call happens in that thread: the screen asks for
actions through :meth:`RosLink.request` (a queue) and reads what the link knows through
:meth:`RosLink.view`, both thread-safe. The disarm request has a path of its own: an event the
loop checks before anything else, so a busy display never delays it by more than one
``SPIN_TIMEOUT_S``.

What it can never do: command torque. It creates no publisher (rclpy's ``/parameter_events``
one aside); its subscriptions are best effort (a slow or stopped console never holds back a
publisher of the loop).
"""
from __future__ import annotations

import dataclasses
import os
import queue
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from emg_ankle_control.console import state
from emg_ankle_control.model.parameters import MVC_PARAMETERS
from emg_ankle_control.codec import ActivationPacketError, activation_arrays
from emg_ankle_control.names import (ACTIVATION_NODE, BAG_RECORD_NODE, EMG_CHANNELS, GRAPH_NODES,
                                     MSK_NODE, SERVICE_CALIBRATE_MVC, TOPIC_ACTIVATION,
                                     TOPIC_RAW_EMG, monitor_qos_profile)
from emg_ankle_msgs.msg import (AnkleTorque, CommandLatency, EmgSamples, MuscleActivation,
                                ProsthesisState)
from emg_ankle_msgs.srv import CalibrateMvc, SetEnabled
from vsem_driver.ros.interface import (DRIVER_NODE, DRIVER_STATUS_NAME, SERVICE_SET_ENABLED,
                                       TOPIC_COMMAND_LATENCY, TOPIC_DIAGNOSTICS,
                                       TOPIC_PROSTHESIS_STATE, TOPIC_TORQUE_COMMAND, driver_name,
                                       full_name, safety_parameter)
from vsem_driver.ros.stamps import stamp_age_s
from vsem_driver.ros.runtime import make_executor

SPIN_TIMEOUT_S = 0.02
NODE_LIST_PERIOD_S = 0.2
# Every n-th message of a 1 kHz topic is decoded for the plots (all are counted for the rate).
DECODE_EVERY = 10
ANSWER_TIMEOUT_S = 30.0   # a node that just ended a long callback (calibrate_mvc) can be slow
SET_ENABLED = driver_name(SERVICE_SET_ENABLED)
CALIBRATE = full_name(ACTIVATION_NODE, SERVICE_CALIBRATE_MVC)
COMMAND_LATENCY = driver_name(TOPIC_COMMAND_LATENCY)
LIMIT_PARAMETERS = tuple(safety_parameter(field) for field in
                         ('min_ankle_angle', 'max_ankle_angle', 'soft_limit_margin'))
RATE_TOPICS = (TOPIC_RAW_EMG, TOPIC_ACTIVATION, TOPIC_TORQUE_COMMAND, TOPIC_PROSTHESIS_STATE)
LOG_LINES = 8


@dataclasses.dataclass(frozen=True)
class View:
    """What the screen shows, taken at one instant (plain values: no locks, no ROS)."""

    now: float
    graph: str
    lost: bool
    presence: dict[str, bool]
    other_nodes: list[str]
    rates: dict[str, float]
    latency: float | None           # s, EMG acquisition -> torque command at the console
    command_latency: float | None   # s, the driver's ~/command_latency (when it publishes it)
    activation: dict[str, float]
    quality: dict[str, list[str]]
    activation_status: str
    model_torque: list[float]       # last seconds, oldest first
    device_torque: list[float]
    angle: list[float]
    limits: tuple[float, float, float] | None   # (min, max, soft margin) rad
    prosthesis: ProsthesisState | None
    driver: state.DriverStatus | None
    recorder_on_graph: bool
    calibration: tuple[state.CalibrationPhase, state.CalibrationStep | None, float, float,
                       tuple[float, float] | None, tuple[float, float] | None, str]
    log: list[str]


class RosLink:
    """The console's node and its thread; :meth:`start`, then :meth:`view` / :meth:`request`."""

    def __init__(self, window: float = 5.0, domain_id: int | None = None):
        self._window = window
        self._domain_id = domain_id
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._disarm = threading.Event()
        self._requests: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self.graph = state.GraphWatch()
        self.rates = {topic: state.RateMeter() for topic in RATE_TOPICS}
        self.traces = {name: state.Trace(window) for name in ('model', 'device', 'angle')}
        self.latency = state.Trace(1.0)
        self.command_latency = state.Trace(1.0)
        self.activation = {channel: 0.0 for channel in EMG_CHANNELS}
        self.quality = {channel: [] for channel in EMG_CHANNELS}
        self.activation_status = ''
        self.prosthesis: ProsthesisState | None = None
        self.driver: state.DriverStatus | None = None
        self.limits: tuple[float, float, float] | None = None
        self.calibration = state.CalibrationGuide()
        self.log: list[str] = []
        self._counters = {topic: 0 for topic in RATE_TOPICS}
        self._pending: list[tuple] = []   # (future, deadline, handler, what)
        self._disarm_pending = False
        self._limits_asked = False
        # the ranges of state.RUNTIME_PARAMETERS, from their nodes' descriptors while they are up
        self._ranges: dict[tuple[str, str], state.Range | None] = {}
        self._ranges_asked: set[str] = set()
        self._calibration_file = ''

    # -- the screen's side (any thread) ------------------------------------------------------
    def start(self) -> None:
        self._context = Context()
        rclpy.init(context=self._context, domain_id=self._domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        # no /rosout publisher, no parameter services: rclpy's /parameter_events publisher is
        # the only one it has
        self._node = rclpy.create_node(f'operator_console_{os.getpid()}', context=self._context,
                                       enable_rosout=False, start_parameter_services=False)
        self._build()
        self._executor = make_executor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._run, name='ros', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def disarm(self) -> None:
        """Disarm now: taken by the ROS thread before any other work (no queue, no screen)."""
        self._disarm.set()

    def request(self, action: str, *args) -> None:
        """Ask the ROS thread for ``action``: arm, clear, calibrate, confirm_calibration,
        discard_calibration, set_parameter (RuntimeParameter, value)."""
        self._requests.put((action, args))

    def note(self, text: str) -> None:
        with self._lock:
            self._note(text)

    def parameter_range(self, parameter: state.RuntimeParameter) -> state.Range | None:
        """The range of ``parameter`` its node's descriptor gives (None: its node is not up, or
        not asked yet)."""
        with self._lock:
            return self._ranges.get((parameter.node, parameter.name))

    def sees_node(self, name: str) -> bool:
        with self._lock:
            return name in self.graph.nodes

    def view(self, bins: int) -> View:
        """The state now; the traces resampled to ``bins`` values over the window."""
        now = time.monotonic()
        with self._lock:
            guide = self.calibration
            step, left, done = guide.step(now)
            return View(
                now=now, graph=self.graph.status(now), lost=self.graph.lost(now),
                presence=self.graph.presence(),
                other_nodes=sorted(self.graph.nodes - set(GRAPH_NODES)),
                rates={topic: meter.rate(now) for topic, meter in self.rates.items()},
                latency=self.latency.latest(), command_latency=self.command_latency.latest(),
                activation=dict(self.activation),
                quality={k: list(v) for k, v in self.quality.items()},
                activation_status=self.activation_status,
                model_torque=self.traces['model'].resampled(now, bins),
                device_torque=self.traces['device'].resampled(now, bins),
                angle=self.traces['angle'].resampled(now, bins), limits=self.limits,
                prosthesis=self.prosthesis, driver=self.driver,
                recorder_on_graph=BAG_RECORD_NODE in self.graph.nodes,
                calibration=(guide.phase, step, left, done, guide.found, guide.previous,
                             guide.message),
                log=list(self.log[-LOG_LINES:]))

    # -- the ROS thread ----------------------------------------------------------------------
    def _note(self, text: str) -> None:   # with the lock held
        self.log.append(f'{time.strftime("%H:%M:%S")} {text}')
        del self.log[:-100]

    def _build(self) -> None:
        node = self._node
        qos = monitor_qos_profile()
        for topic, kind in ((TOPIC_RAW_EMG, None), (TOPIC_ACTIVATION, MuscleActivation),
                            (TOPIC_TORQUE_COMMAND, AnkleTorque),
                            (TOPIC_PROSTHESIS_STATE, ProsthesisState)):
            node.create_subscription(
                kind or EmgSamples, topic,
                lambda data, topic=topic, kind=kind: self._on_stream(topic, kind, data),
                qos, raw=True)
        node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, self._on_diagnostics, qos)
        node.create_subscription(CommandLatency, COMMAND_LATENCY, self._on_command_latency, qos)
        self._set_enabled = node.create_client(SetEnabled, SET_ENABLED)
        self._calibrate = node.create_client(CalibrateMvc, CALIBRATE)
        self._parameters = {name: AsyncParameterClient(node, name)
                            for name in (ACTIVATION_NODE, MSK_NODE, DRIVER_NODE)}

    def _run(self) -> None:
        next_nodes = 0.0
        try:
            while not self._stop.is_set() and self._context.ok():
                if self._disarm.is_set() or self._disarm_pending:
                    self._disarm.clear()
                    self._send_disarm()
                self._serve_requests()
                self._executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
                now = time.monotonic()
                self._check_pending(now)
                if now >= next_nodes:
                    next_nodes = now + NODE_LIST_PERIOD_S
                    self._update_nodes()
        finally:
            self._executor.shutdown()
            self._node.destroy_node()
            rclpy.try_shutdown(context=self._context)

    def _on_stream(self, topic: str, kind, data: bytes) -> None:
        now = time.monotonic()
        self._counters[topic] += 1
        message = None
        if kind is not None and self._counters[topic] % DECODE_EVERY == 1:
            message = deserialize_message(data, kind)
        with self._lock:
            self.rates[topic].add(now)
            self.graph.message(now)
            if isinstance(message, MuscleActivation):
                try:
                    last = activation_arrays(message)[2][:, -1]
                except ActivationPacketError:
                    pass   # a malformed packet: the last good values stay
                else:
                    self.activation = dict(zip(EMG_CHANNELS, last.tolist()))
            elif isinstance(message, AnkleTorque):
                self.traces['model'].add(now, message.torque)
                self.latency.add(now, stamp_age_s(message.header.stamp,
                                                  self._node.get_clock().now().nanoseconds))
            elif isinstance(message, ProsthesisState):
                self.traces['device'].add(now, message.loadcell_torque)
                self.traces['angle'].add(now, message.ankle_angle)
                self.prosthesis = message
    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        with self._lock:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == DRIVER_STATUS_NAME:
                    self.driver = state.driver_status(status.level, status.message, values)
                elif status.name == ACTIVATION_NODE:
                    self.activation_status = status.message
                    self.quality = state.emg_quality(status.message)

    def _on_command_latency(self, msg: CommandLatency) -> None:
        with self._lock:
            self.command_latency.add(time.monotonic(), msg.latency)

    def _update_nodes(self) -> None:
        names = {name for name, _ in self._node.get_node_names_and_namespaces()}
        with self._lock:
            self.graph.saw_nodes(names - {self._node.get_name()})
            driver_up = DRIVER_NODE in names
            if not driver_up:
                self.limits, self._limits_asked = None, False
        if driver_up and not self._limits_asked:
            self._limits_asked = True
            self._call_parameters(DRIVER_NODE, list(LIMIT_PARAMETERS), self._got_limits)
        for node in {parameter.node for parameter in state.RUNTIME_PARAMETERS}:
            if node not in names:
                with self._lock:
                    self._ranges = {key: r for key, r in self._ranges.items() if key[0] != node}
                self._ranges_asked.discard(node)
            elif node not in self._ranges_asked:
                self._describe_parameters(node)

    def _describe_parameters(self, node: str) -> None:
        """Ask ``node`` for the descriptors of its run-time parameters (their ranges)."""
        client = self._parameters[node]
        if not client.services_are_ready():
            return   # asked again at the next node list
        self._ranges_asked.add(node)
        names = [p.name for p in state.RUNTIME_PARAMETERS if p.node == node]

        def answer(response):
            with self._lock:
                for name, descriptor in zip(names, response.descriptors):
                    self._ranges[node, name] = state.parameter_range(
                        descriptor.additional_constraints)
                self._note(f'{node}: ranges read: ' + ', '.join(
                    f'{name} {state.range_text(self._ranges.get((node, name)))}'
                    for name in names))
        self._wait(client.describe_parameters(names), answer, what=f'{node} descriptors')

    def _got_limits(self, response) -> None:
        values = [p.double_value for p in response.values]
        with self._lock:
            if len(values) == 3:
                self.limits = tuple(values)
            else:
                self._limits_asked = False

    # -- answers -----------------------------------------------------------------------------
    def _wait(self, future, handler, timeout: float = ANSWER_TIMEOUT_S, what: str = '') -> None:
        self._pending.append((future, time.monotonic() + timeout, handler, what))

    def _check_pending(self, now: float) -> None:
        pending, self._pending = self._pending, []
        for future, deadline, handler, what in pending:
            if future.done():
                handler(future.result())
            elif now > deadline:
                self.note(f'{what}: no answer within the deadline')
                if what == 'calibration':
                    with self._lock:
                        self.calibration.result(False, 'no answer from the activation node', (0, 0))
            else:
                self._pending.append((future, deadline, handler, what))

    def _call_parameters(self, node: str, names: list[str], handler) -> None:
        client = self._parameters[node]
        if client.services_are_ready():
            self._wait(client.get_parameters(names), handler, what=f'{node} parameters')
        elif node == DRIVER_NODE:
            self._limits_asked = False

    # -- actions -----------------------------------------------------------------------------
    def _send_disarm(self) -> None:
        if not self._set_enabled.service_is_ready():
            if not self._disarm_pending:
                self.note('DISARM: the driver\'s set_enabled is not there: retrying')
            self._disarm_pending = True
            return
        self._disarm_pending = False
        self._wait(self._set_enabled.call_async(SetEnabled.Request(enable=False)),
                   lambda r: self.note(f'disarm: {r.message}'), what='disarm')
        self.note('DISARM sent')

    def _serve_requests(self) -> None:
        while True:
            try:
                action, args = self._requests.get_nowait()
            except queue.Empty:
                return
            getattr(self, f'_do_{action}')(*args)

    def _enable(self, what: str) -> None:
        if not self._set_enabled.service_is_ready():
            self.note(f'{what}: refused here: {SET_ENABLED} is not available')
            return

        def answer(response):
            self.note(f'{what}: {"done" if response.success else "REFUSED"}: {response.message}')
        self._wait(self._set_enabled.call_async(SetEnabled.Request(enable=True)), answer,
                   what=what)

    def _do_arm(self) -> None:
        self._enable('arm')

    def _do_clear(self) -> None:
        self._enable('clear fault')

    def _do_set_parameter(self, parameter: state.RuntimeParameter, value: float) -> None:
        client = self._parameters[parameter.node]
        what = f'{parameter.node} {parameter.name} = {value:g}'
        if not client.services_are_ready():
            self.note(f'{what}: {parameter.node} is not available')
            return

        def answer(response):
            result = response.results[0]
            self.note(f'{what}: {"set" if result.successful else "REFUSED by the node"}'
                      f'{": " + result.reason if result.reason else ""}')
        self._wait(client.set_parameters([Parameter(parameter.name, value=value)]), answer,
                   what=what)

    # calibration: previous values -> collection (measure only) -> review -> apply, write
    def _do_calibrate(self) -> None:
        with self._lock:
            busy = self.calibration.busy
        if busy:
            self.note('calibration: one is running already')
            return
        client = self._parameters[ACTIVATION_NODE]
        if not (client.services_are_ready() and self._calibrate.service_is_ready()):
            self.note('calibration: the activation node is not available')
            return
        self._wait(client.get_parameters([*MVC_PARAMETERS, 'parameter_file']),
                   self._start_collection, what='calibration parameters')

    def _start_collection(self, response) -> None:
        mvc = tuple(p.double_value for p in response.values[:2])
        self._calibration_file = response.values[2].string_value
        with self._lock:
            self.calibration.start(time.monotonic(), mvc)
            duration = self.calibration.plan.duration
            self._note(f'calibration: collecting {duration:g} s (activation output paused)')
        future = self._calibrate.call_async(CalibrateMvc.Request(duration=duration,
                                                                 write_yaml=False,
                                                                 measure_only=True))
        self._wait(future, self._collected, timeout=duration + 30.0, what='calibration')

    def _collected(self, response) -> None:
        values = (response.mvc_dorsiflexor, response.mvc_plantarflexor)
        # the panel's text of the values, whatever becomes of them (applied or discarded); the
        # node's own words, which say they are not applied yet, go to the action log
        text = (f'MVC tibialis anterior {values[0]:.6g} V, gastrocnemius {values[1]:.6g} V'
                if response.success else response.message)
        with self._lock:
            self.calibration.result(response.success, text, values)
            self._note(f'calibration: {response.message}')

    def _set_mvc(self, values: tuple[float, float], done: str, then=None) -> None:
        def answer(response):
            failed = [r.reason for r in response.results if not r.successful]
            self.note(f'calibration: REFUSED by the node: {"; ".join(failed)}' if failed
                      else done)
            if not failed and then is not None:
                then()
        self._wait(self._parameters[ACTIVATION_NODE].set_parameters(
            [Parameter(name, value=float(v)) for name, v in zip(MVC_PARAMETERS, values)]),
            answer, what='calibration values')

    def _do_confirm_calibration(self) -> None:
        with self._lock:
            try:
                found = self.calibration.confirm()
            except ValueError as error:
                self._note(f'calibration: {error}')
                return
        self._set_mvc(found, 'calibration: applied',
                      then=lambda: self.note(state.write_mvc(self._calibration_file, found)))

    def _do_discard_calibration(self) -> None:
        with self._lock:
            try:
                self.calibration.discard()
            except ValueError as error:
                self._note(f'calibration: {error}')
                return
            self._note('calibration: discarded (the previous MVC values stay)')
