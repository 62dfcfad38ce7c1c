"""Tests of vsem_driver.device.transport and vsem_driver.sim.loopback_server: the loopback bus
server and its clients (real processes)."""
from __future__ import annotations

import contextlib
import signal
import socket
import struct
import subprocess
import threading
import time

import can
import pytest
from can.interfaces import virtual

from emg_ankle_control import processes
from rosgraph import executable
from vsem_driver.device.transport import BusReader, TransportError, open_bus
from vsem_driver.sim import loopback_server
from vsem_driver.sim.loopback_server import main as server_main
from vsem_driver.sim.loopback_server import make_server


@contextlib.contextmanager
def running_server(**popen_args):
    """A can_loopback_server process on a free 127.0.0.1 port, once it listens; yields
    (process, url) and kills it at the end."""
    # the test reads its stdout and stderr pipes (a Child writes a log)
    process = subprocess.Popen([str(executable('vsem_driver', 'can_loopback_server')),
                                '--port', '0', '--lifetime', '60'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               **popen_args)
    try:
        line = process.stdout.readline()
        assert line.startswith('listening on ws://127.0.0.1:'), line + process.stderr.read()
        yield process, line.split()[-1]
    finally:
        process.kill()
        process.wait(5)


def vanish(bus) -> None:
    """End a client's connection as a killed process does: a reset (linger 0), no websocket
    close."""
    bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack('ii', 1, 0))
    bus.socket.close()


@pytest.fixture
def server(child_processes):
    with running_server() as process_and_url:
        yield process_and_url


@pytest.mark.smoke
def test_every_client_gets_every_other_clients_frames_in_order(server):
    _, url = server
    buses = [open_bus('remote', url) for _ in range(3)]
    try:
        for k in range(200):
            buses[0].send(can.Message(arbitration_id=0x110, data=[k], is_extended_id=False))
            buses[1].send(can.Message(arbitration_id=0x020, data=[k], is_extended_id=False))
        received = {index: [] for index in range(3)}
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not (
                len(received[0]) == len(received[1]) == 200 and len(received[2]) == 400):
            for index, bus in enumerate(buses):
                message = bus.recv(0.01)
                if message is not None:
                    received[index].append((message.arbitration_id, message.data[0]))
        assert received[0] == [(0x020, k) for k in range(200)]    # not its own frames
        assert received[1] == [(0x110, k) for k in range(200)]
        for ident in (0x110, 0x020):
            assert [d for i, d in received[2] if i == ident] == list(range(200))
    finally:
        for bus in buses:
            bus.shutdown()


def test_killed_server_is_a_can_operation_error(server):
    process, url = server
    bus = open_bus('remote', url)
    errors = []
    reader = BusReader(bus, on_frame=lambda message, lag, received: None, on_error=errors.append)
    process.send_signal(signal.SIGKILL)
    process.wait(5)
    deadline = time.monotonic() + 5
    while not errors and time.monotonic() < deadline:
        time.sleep(0.01)
    reader.stop()
    assert reader.failed and isinstance(errors[0], can.CanOperationError)
    assert len(errors) == 1   # the reader stopped at the first error
    with pytest.raises(can.CanOperationError, match='closed'):
        for _ in range(100):   # the kernel may accept a few writes before the reset
            bus.send(can.Message(arbitration_id=0x020, data=[0, 0, 0], is_extended_id=False))
            time.sleep(0.01)
    bus.shutdown()


def test_a_client_that_vanishes_is_no_traceback_and_the_bus_goes_on(server):
    """Clients whose connection is reset (as when a process is killed, or stops while the server
    relays to it) leave the server serving the others, and its stderr without a traceback."""
    process, url = server
    for _ in range(3):
        vanish(open_bus('remote', url))
    sender, receiver = open_bus('remote', url), open_bus('remote', url)
    try:
        sender.send(can.Message(arbitration_id=0x110, data=[7], is_extended_id=False))
        message = receiver.recv(5.0)
        assert message is not None and list(message.data) == [7]
    finally:
        sender.shutdown()
        receiver.shutdown()
    time.sleep(0.5)   # the reset connections' threads end
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=10)
    assert process.returncode == 0, err
    assert 'Traceback' not in err and 'Exception occurred' not in err, err


def test_a_client_that_vanishes_leaves_nothing_on_the_shared_channel(monkeypatch):
    """A reset connection's bus leaves the shared virtual channel and the server forgets it: no
    frame is queued for a client that is gone (python-can-remote alone kept both, and the server
    grew by 18 MB over 40 killed clients in 10 s beside a 500 Hz sender)."""
    # as in the server's process: a relay thread whose client has gone ends with a log line
    monkeypatch.setattr(threading, 'excepthook', loopback_server.client_gone_in_thread)
    channel = 'vanishing_clients'
    server = make_server(0, channel=channel)
    threading.Thread(target=server.serve_forever, kwargs={'poll_interval': 0.05},
                     daemon=True).start()
    url = 'ws://127.0.0.1:%d/' % server.server_address[1]
    sender, receiver = open_bus('remote', url), open_bus('remote', url)
    try:
        for _ in range(5):
            vanish(open_bus('remote', url))
        deadline = time.monotonic() + 10
        k = 0
        while time.monotonic() < deadline and (len(server.clients) > 2
                                               or len(virtual.channels[channel]) > 2):
            sender.send(can.Message(arbitration_id=0x110, data=[k % 256], is_extended_id=False))
            k += 1
            time.sleep(0.002)   # the relay to a vanished client fails on a frame
        assert len(server.clients) == 2, server.clients
        assert len(virtual.channels[channel]) == 2   # the sender's and the receiver's queues
        sender.send(can.Message(arbitration_id=0x110, data=[7], is_extended_id=False))
        message = None
        while message is None or list(message.data) != [7]:
            message = receiver.recv(5.0)
            assert message is not None
    finally:
        sender.shutdown()
        receiver.shutdown()
        server.shutdown()
        server.server_close()


def test_server_stops_on_sigint_when_started_with_it_ignored(child_processes):
    """A background job of a non-interactive shell (or a process under nohup) starts with SIGINT
    ignored, and so does every child it starts: Ctrl-C still stops the server, with status 0."""
    with running_server(preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) as (
            process, _):
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=10)
        assert process.returncode == 0 and 'Traceback' not in err, err


def test_server_refuses_a_non_loopback_address(capsys):
    assert server_main(['--port', '0', '--host', '0.0.0.0']) == 2
    err = capsys.readouterr().err
    assert err.startswith('error: loopback server: host ') and "'0.0.0.0'" in err
    assert err.count('\n') == 1


def test_server_stops_by_itself_after_its_lifetime(child_processes):
    # runs to completion: nothing to stop
    process = processes.run([str(executable('vsem_driver', 'can_loopback_server')), '--port',
                             '0', '--lifetime', '0.5'], capture_output=True, text=True,
                            timeout=20)
    assert process.returncode == 0 and 'listening on ws://127.0.0.1:' in process.stdout


@pytest.mark.parametrize('interface, channel, match', [
    ('remote', 'ws://192.0.2.1:54701/', 'not a loopback address'),
    ('remote', 'ws://127.0.0.1:1/', "channel='ws://127.0.0.1:1/'"),     # nobody listening
    ('no_such_interface', 'x', "interface='no_such_interface'"),
])
def test_open_bus_errors_name_interface_and_channel(interface, channel, match):
    with pytest.raises(TransportError, match=match):
        open_bus(interface, channel)
