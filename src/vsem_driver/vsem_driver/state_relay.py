"""The driver's ROS output, published by a child process: no DDS write in the CAN process.

rclpy's ``Publisher.publish`` calls ``rcl_publish`` without releasing the interpreter lock, and a
Fast DDS write can block for ~335 ms near a start-up (docs/benchmarks.md). In the process that
owns the CAN bus such a write would stop the CAN reader, the heartbeat and the watchdog with it,
and the driver would latch the safe state for a device that is talking. So the driver hands
every message it publishes (``/prosthesis/state``, ``/prosthesis/joint_states``,
``/diagnostics``, ``~/command_latency``) to :class:`StateRelay`: a thread of its own pickles
what waits into a pipe, in one write (``put`` only appends to a queue and never waits), and a
child process (``multiprocessing``, *spawn*: a fresh interpreter with its own ROS context, node
``<driver>_relay``) publishes it. A stalled write stalls only the child.

Nothing is dropped while fewer than ``capacity`` messages wait in the queue (2000: 2 s of state
and joint state at 500 Hz); beyond it the oldest goes, and is counted. The child ignores SIGINT
(a Ctrl-C reaches the whole process group: what the driver queued before it stops must still go
out, and its stop must not look like a lost relay) and ends when the driver closes the pipe or
dies. If the child dies, ``on_lost`` is called once with the reason: the driver then goes to its
safe state (nobody can see its state any more).
"""
from __future__ import annotations

import collections
import multiprocessing
import signal
import threading
from typing import Any, Callable

from .interface import StreamQos

DEFAULT_CAPACITY = 2000


def _relay_main(connection, node_name: str, namespace: str,
                topics: dict[str, tuple[type, str, StreamQos]]) -> None:
    """Child process: publish every batch of ``(key, message)`` received until the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(node_name, namespace=namespace)
    publishers = {key: node.create_publisher(kind, topic, qos.profile())
                  for key, (kind, topic, qos) in topics.items()}
    try:
        while True:
            try:
                batch = connection.recv()
            except (EOFError, OSError):
                return   # the driver closed the pipe, or died
            for key, message in batch:
                publishers[key].publish(message)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


class StateRelay:
    """Publishes the driver's messages from a child process (module docstring).

    Parameters
    ----------
    node_name, namespace : str
        The child's ROS node name and namespace.
    topics : dict
        ``key -> (message type, absolute topic name, :class:`~vsem_driver.interface.StreamQos`)``.
    on_lost : callable
        Called once, from the relay's thread, with the reason, if the child dies while the
        driver runs.
    capacity : int
        Messages queued at the most; beyond it the oldest is dropped and counted in ``dropped``.
    """

    def __init__(self, node_name: str, namespace: str,
                 topics: dict[str, tuple[type, str, StreamQos]], on_lost: Callable[[str], None],
                 capacity: int = DEFAULT_CAPACITY):
        if capacity < 1:
            raise ValueError(f'state relay capacity = {capacity} must be at least 1')
        context = multiprocessing.get_context('spawn')
        receiver, self._sender = context.Pipe(duplex=False)
        self.process = context.Process(target=_relay_main, name=node_name, daemon=True,
                                       args=(receiver, node_name, namespace, topics))
        self.process.start()   # messages put meanwhile wait in the pipe: nothing is lost
        receiver.close()
        self._on_lost = on_lost
        self._capacity = capacity
        self._items: collections.deque = collections.deque()
        self._condition = threading.Condition()
        self._stopping = False
        self.dropped = 0
        self.lost = ''
        self._thread = threading.Thread(target=self._run, name=f'{node_name}-sender',
                                        daemon=True)
        self._thread.start()

    def put(self, key: str, message: Any) -> None:
        """Queue ``message`` for the topic ``key``; returns at once (ignored once stopped)."""
        with self._condition:
            if self._stopping or self.lost:
                return
            if len(self._items) >= self._capacity:
                self._items.popleft()
                self.dropped += 1
            self._items.append((key, message))
            self._condition.notify()

    def stop(self, timeout: float = 2.0) -> None:
        """Send what is queued (``timeout`` s at the most), close the pipe, end the child."""
        with self._condition:
            self._stopping = True
            self._condition.notify()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)
        self._sender.close()
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout)

    def _run(self) -> None:
        while True:
            with self._condition:
                while not self._items and not self._stopping:
                    self._condition.wait()
                if not self._items:
                    return
                batch = list(self._items)   # all that waits, in one write: fewer wake-ups
                self._items.clear()
            try:
                self._sender.send(batch)   # blocks only this thread while the child catches up
            except (OSError, ValueError) as error:   # BrokenPipeError: the child died
                with self._condition:
                    stopping = self._stopping
                    self.lost = (f'state relay process {self.process.name} died (exit code '
                                 f'{self.process.exitcode}): {type(error).__name__}')
                    self._items.clear()
                if not stopping:
                    self._on_lost(self.lost)
                return
