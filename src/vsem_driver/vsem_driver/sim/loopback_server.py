"""The loopback CAN bus server: ``can_loopback_server`` (python-can-remote, loopback only).

Driver, simulator and test processes exchange real CAN frames through it: a python-can-remote
server bound to 127.0.0.1 whose clients all share one python-can ``virtual`` channel, so every
frame a client sends reaches every other client, in order (one TCP stream per client). Clients
open it with :func:`~vsem_driver.device.transport.open_bus` ``('remote',
'ws://127.0.0.1:<port>/')``. The choice and its measured latency are in docs/vsem_protocol.md
("Transport").
"""
from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from can_remote import RemoteServer
from can_remote.websocket import WebsocketClosed

from ..device.transport import TransportError, check_loopback

LOOPBACK_HOST = '127.0.0.1'
#: Name of the virtual channel the loopback server's clients share.
LOOPBACK_CHANNEL = 'vsem'

logger = logging.getLogger(__name__)


#: What python-can-remote raises in a connection's threads when the client has gone away without
#: closing its websocket (killed, reset, or stopping while the server relays to it).
CLIENT_GONE_ERRORS = (OSError, WebsocketClosed)


class LoopbackServer(RemoteServer):
    """python-can-remote's server; a client whose connection breaks is a log line, and leaves
    nothing behind.

    When a client goes away, python-can-remote's close handshake raises in the connection's
    thread, and ``socketserver`` would print that as a traceback. The client is gone, which its
    peers see as the bus going quiet; it is not a fault of the server. Any other error in a
    connection's thread is still printed with its traceback. (Its relay thread, which sends the
    bus's frames to the client, fails the same way: :func:`client_gone_in_thread` handles that
    one.)

    A connection that ends that way skips python-can-remote's clean-up (0.3.0): its relay thread
    dies before it shuts the connection's bus down, and the connection stays in the server's
    list of clients. Its virtual bus then stays on the shared channel, and every frame sent
    afterwards is queued for it, never read: the server grew by 18 MB over 40 killed clients
    in 10 s beside one 500 Hz sender, by 0.2 MB with this clean-up. :meth:`shutdown_request`,
    which ``socketserver`` calls once a connection has ended however it ended, shuts the bus
    down and forgets the connection.
    """

    def shutdown_request(self, request):
        # python-can-remote 0.3.0 (requirements.txt): a connection is a RemoteServerProtocol in
        # ``clients``, its websocket's ``socket`` the request's
        for protocol in [p for p in self.clients if p._ws.socket is request]:
            self.clients.remove(protocol)
            protocol.running = False
            protocol.bus.shutdown()   # idempotent (python-can); off the shared channel
        super().shutdown_request(request)

    def handle_error(self, request, client_address):
        error = sys.exc_info()[1]
        if isinstance(error, CLIENT_GONE_ERRORS):
            logger.info('client %s:%s left: %s', *client_address[:2], error)
            return
        super().handle_error(request, client_address)


def client_gone_in_thread(args: threading.ExceptHookArgs) -> None:
    """``threading.excepthook`` of the server process: a thread that relays frames to a client
    that has gone ends with a log line; any other error keeps its traceback."""
    if isinstance(args.exc_value, CLIENT_GONE_ERRORS):
        name = args.thread.name if args.thread is not None else 'a thread'
        logger.info('%s: client left: %s', name, args.exc_value)
        return
    threading.__excepthook__(args)


def make_server(port: int = 0, host: str = LOOPBACK_HOST,
                channel: str = LOOPBACK_CHANNEL) -> LoopbackServer:
    """A python-can-remote server on ``host:port`` (loopback only) sharing a virtual channel."""
    check_loopback(host, 'loopback server')
    if not 0 <= port <= 65535:
        raise TransportError(f'loopback server: port {port} is outside [0, 65535]')
    try:
        return LoopbackServer(host, port, interface='virtual', channel=channel)
    except OSError as error:
        raise TransportError(f'loopback server: cannot listen on {host}:{port}: '
                             f'{error.strerror}') from None


def main(argv: list[str] | None = None) -> int:
    """``can_loopback_server``: serve the loopback CAN bus until Ctrl-C, SIGTERM or --lifetime.

    Prints ``listening on ws://127.0.0.1:<port>/`` once ready (``--port 0`` picks a free port).
    """
    parser = argparse.ArgumentParser(
        prog='can_loopback_server',
        description='Loopback-only CAN bus server (python-can-remote over a virtual channel) for '
                    'tests and demos: connect with can_interface=remote, '
                    'can_channel=ws://127.0.0.1:<port>/')
    parser.add_argument('--port', type=int, required=True, help='TCP port (0: a free port)')
    parser.add_argument('--host', default=LOOPBACK_HOST,
                        help='loopback address to bind (default 127.0.0.1; never 0.0.0.0)')
    parser.add_argument('--channel', default=LOOPBACK_CHANNEL, help='virtual channel name')
    parser.add_argument('--lifetime', type=float, default=None,
                        help='stop by itself after this many seconds (default: run until stopped)')
    parser.add_argument('--debug', action='store_true', help='log connections; tracebacks')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.debug else logging.WARNING,
                        format='%(asctime)s %(name)s: %(message)s')
    if args.lifetime is not None and not args.lifetime > 0:
        print(f'error: --lifetime = {args.lifetime} s is not allowed: it must be > 0',
              file=sys.stderr)
        return 2
    try:
        server = make_server(args.port, args.host, args.channel)
    except TransportError as error:
        if args.debug:
            raise
        print(f'error: {error}', file=sys.stderr)
        return 2
    threading.excepthook = client_gone_in_thread
    # Ctrl-C stops the server even when it was started with SIGINT ignored (as a background job
    # of a non-interactive shell, or under nohup, and its children): Python then installs no
    # KeyboardInterrupt handler of its own
    signal.signal(signal.SIGINT, signal.default_int_handler)
    host, port = server.server_address[:2]
    timer = None
    try:   # a Ctrl-C from here on, even before serving, is a stop
        print(f'listening on ws://{host}:{port}/', flush=True)
        if args.lifetime is not None:
            def end_of_lifetime():
                print(f'lifetime of {args.lifetime:g} s reached: stopping', flush=True)
                server.shutdown()
            timer = threading.Timer(args.lifetime, end_of_lifetime)
            timer.daemon = True
            timer.start()
        server.serve_forever(poll_interval=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        if timer is not None:
            timer.cancel()
        server.server_close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
