"""CAN bus creation (python-can), a frame reader thread, and the client of the loopback bus.

Production: ``open_bus('socketcan', 'can0')`` — any python-can interface and channel work.

Tests and the demo: driver, simulator and a recording test process are separate processes that
exchange real CAN frames through the loopback server (:mod:`vsem_driver.sim.loopback_server`), a
python-can-remote server bound to 127.0.0.1 whose clients all share one python-can ``virtual``
channel: every frame a client sends reaches every other client, in order (one TCP stream per
client). Clients open it with ``open_bus('remote', 'ws://127.0.0.1:<port>/')``. The choice and
its measured latency are in docs/vsem_protocol.md ("Transport");
``python -m bench.can_transport`` repeats the measurement.

The remote client raises plain socket/websocket exceptions when the server goes away;
:class:`LoopbackBus` turns them into ``can.CanOperationError`` so that callers see one error type
for "the bus is gone", whatever the interface (SocketCAN raises ``CanOperationError`` too).
"""
from __future__ import annotations

import ipaddress
import threading
import time
from typing import Callable
from urllib.parse import urlparse

import can
from can_remote import RemoteBus
from can_remote.websocket import WebsocketClosed

from .reader_timing import FrameLag, trusted_lag

READ_TIMEOUT_S = 0.1


class TransportError(RuntimeError):
    """The bus cannot be opened; the message names the interface, channel and the cause."""


class LoopbackBus(RemoteBus):
    """python-can-remote client restricted to a loopback server, with uniform errors.

    Socket and websocket failures (server killed, connection reset) are raised as
    ``can.CanOperationError``.
    """

    def recv(self, timeout=None):
        try:
            return super().recv(timeout)
        except (WebsocketClosed, OSError, ValueError) as error:
            raise can.CanOperationError(f'loopback bus {self.channel} closed: {error}') from None

    def send(self, msg, timeout=None):
        try:
            super().send(msg, timeout)
        except (WebsocketClosed, OSError, ValueError) as error:
            raise can.CanOperationError(f'loopback bus {self.channel} closed: {error}') from None

    def shutdown(self):
        try:
            super().shutdown()
        except (WebsocketClosed, OSError, ValueError, can.CanError):
            # The server is already gone: nothing left to close on its side.
            can.BusABC.shutdown(self)


def check_loopback(host: str, what: str) -> None:
    """Raise :class:`TransportError` unless ``host`` is a loopback address (``what``: whose)."""
    try:
        loopback = host == 'localhost' or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise TransportError(f'{what}: host {host!r} is not a loopback address (127.0.0.1, ::1 '
                             f'or localhost): the remote transport is for local tests and demos')


def open_bus(interface: str = 'socketcan', channel: str = 'can0', **kwargs) -> can.BusABC:
    """Open a CAN bus with python-can.

    Parameters
    ----------
    interface : str
        python-can interface name: ``socketcan`` (production), ``remote`` (the loopback server,
        :mod:`vsem_driver.sim.loopback_server`), ``virtual`` (one process only), or any other
        python-can interface.
    channel : str
        Interface channel: ``can0``; for ``remote`` the server URL ``ws://127.0.0.1:<port>/``.
    **kwargs
        Passed to the python-can bus (e.g. ``bitrate``).

    Returns
    -------
    can.BusABC
        The open bus; the caller shuts it down.

    Raises
    ------
    TransportError
        The bus cannot be opened (unknown interface, missing device, no server, not loopback).
    """
    try:
        if interface == 'remote':
            url = channel if '://' in channel else f'ws://{channel}'
            check_loopback(urlparse(url).hostname or '', f'can_channel {channel!r}')
            return LoopbackBus(url, **kwargs)
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except TransportError:
        raise
    except (can.CanError, OSError, ValueError, ImportError, AssertionError) as error:
        raise TransportError(
            f'cannot open CAN bus interface={interface!r} channel={channel!r}: {error}') from None


class BusReader:
    """A thread that receives frames from ``bus`` and hands each to ``on_frame(message, lag,
    received)``.

    ``lag`` is how long ago the frame was on the bus when the thread got it (s, by its bus
    timestamp: :func:`~vsem_driver.device.reader_timing.trusted_lag`; None: untimed), computed
    once here, and ``received`` is that moment on ``time.monotonic()``: the frame's age at a later
    ``now`` is ``lag + now - received`` (the thread can be paused between the two). The
    reader's ``lag`` collects the lags (:class:`~vsem_driver.device.reader_timing.FrameLag`).
    Unlike ``can.Notifier`` it stops at the first bus error (after calling ``on_error`` once):
    a closed or failed bus is reported, never spun on. Error frames (``is_error_frame``) are
    passed to ``on_frame`` like any frame; the caller decides what they mean.
    """

    def __init__(self, bus: can.BusABC,
                 on_frame: Callable[[can.Message, float | None, float], None],
                 on_error: Callable[[Exception], None], name: str = 'can-reader'):
        self._bus = bus
        self._on_frame = on_frame
        self._on_error = on_error
        self._stop = threading.Event()
        self.failed = False
        self.lag = FrameLag()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                message = self._bus.recv(READ_TIMEOUT_S)
            except (can.CanError, OSError) as error:
                if not self._stop.is_set():
                    self.failed = True
                    self._on_error(error)
                return
            if message is not None and not self._stop.is_set():
                wall, received = time.time(), time.monotonic()
                lag = trusted_lag(wall, message.timestamp)
                self.lag.add(lag, wall)
                self._on_frame(message, lag, received)

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread (returns within about ``READ_TIMEOUT_S``)."""
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)
