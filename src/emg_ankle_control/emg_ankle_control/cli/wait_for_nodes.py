"""``python -m emg_ankle_control.cli.wait_for_nodes NODE... [--timeout S]``.

Waits until every named node is visible in the ROS graph (what ``ros2 node list`` would show) and
exits 0, or exits 1 naming the missing nodes when the timeout passes. ``start_graph.sh`` uses it
to know the graph is up; it needs no ros2cli.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy


def command(names: list[str], timeout: float) -> int:
    rclpy.init()
    node = rclpy.create_node('wait_for_nodes')
    try:
        deadline = time.monotonic() + timeout
        wanted = {name.lstrip('/') for name in names}
        while True:
            present = {name for name, _ in node.get_node_names_and_namespaces()}
            missing = sorted(wanted - present)
            if not missing:
                return 0
            if time.monotonic() > deadline:
                print(f'error: nodes not up after {timeout:g} s: {", ".join(missing)}',
                      file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('nodes', nargs='+', help='node names, e.g. msk_node')
    parser.add_argument('--timeout', type=float, default=30.0, help='seconds (default 30)')
    args = parser.parse_args(argv)
    return command(args.nodes, args.timeout)


if __name__ == '__main__':
    sys.exit(main())
