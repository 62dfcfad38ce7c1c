"""``python -m emg_ankle_control.cli.wait_for_nodes NODE... [--timeout S] [--activate NODE]``.

Waits until every named node is visible in the ROS graph (what ``ros2 node list`` would show);
with ``--activate``, then brings that lifecycle node to ``active`` through its lifecycle
services (configure, then activate, as ``ros2 lifecycle set`` would). Exits 0, or 1 naming the
missing nodes or the transition that failed. ``start_graph.sh`` uses it to know the graph is
up, and to start the device profile's driver (autostart: false); it needs no ros2cli.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

#: The transitions from each state on the way to active.
NEXT_TRANSITION = {State.PRIMARY_STATE_UNCONFIGURED: Transition.TRANSITION_CONFIGURE,
                   State.PRIMARY_STATE_INACTIVE: Transition.TRANSITION_ACTIVATE}


class BringUpError(RuntimeError):
    """A lifecycle node did not reach active (one line: which transition, what to read)."""


def _call(node, client, request, deadline: float):
    if not client.wait_for_service(timeout_sec=max(0.0, deadline - time.monotonic())):
        raise BringUpError(f'{client.srv_name} is not offered')
    future = client.call_async(request)
    while not future.done():
        if time.monotonic() > deadline:
            raise BringUpError(f'{client.srv_name} did not answer')
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.result()


def activate(node, name: str, deadline: float) -> None:
    """Bring the lifecycle node ``name`` to active (configure and activate as needed)."""
    get_state = node.create_client(GetState, f'/{name}/get_state')
    change_state = node.create_client(ChangeState, f'/{name}/change_state')
    while True:
        state = _call(node, get_state, GetState.Request(), deadline).current_state
        if state.id == State.PRIMARY_STATE_ACTIVE:
            return
        transition = NEXT_TRANSITION.get(state.id)
        if transition is None:
            raise BringUpError(f'{name} is {state.label}: it cannot be activated (its log says '
                               f'why)')
        response = _call(node, change_state,
                         ChangeState.Request(transition=Transition(id=transition)), deadline)
        if not response.success:
            step = 'configure' if transition == Transition.TRANSITION_CONFIGURE else 'activate'
            raise BringUpError(f'{name} refused to {step} (its log says why)')


def command(names: list[str], timeout: float, activate_nodes: list[str] = ()) -> int:
    rclpy.init()
    node = rclpy.create_node('wait_for_nodes')
    try:
        deadline = time.monotonic() + timeout
        wanted = {name.lstrip('/') for name in names} | {n.lstrip('/') for n in activate_nodes}
        while True:
            present = {name for name, _ in node.get_node_names_and_namespaces()}
            missing = sorted(wanted - present)
            if not missing:
                break
            if time.monotonic() > deadline:
                print(f'error: nodes not up after {timeout:g} s: {", ".join(missing)}',
                      file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.1)
        for name in activate_nodes:
            activate(node, name.lstrip('/'), deadline)
        return 0
    except BringUpError as error:
        print(f'error: {error}', file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('nodes', nargs='+', help='node names, e.g. msk_node')
    parser.add_argument('--timeout', type=float, default=30.0, help='seconds (default 30)')
    parser.add_argument('--activate', action='append', default=[], metavar='NODE',
                        help='a lifecycle node to bring to active once the nodes are up')
    args = parser.parse_args(argv)
    return command(args.nodes, args.timeout, args.activate)


if __name__ == '__main__':
    sys.exit(main())
