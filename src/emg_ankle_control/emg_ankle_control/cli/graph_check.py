"""``python -m emg_ankle_control.cli.graph_check``: what ``scripts/start_graph.sh`` checks before
it starts anything (docs/safety.md, "Profiles").

    graph_check --profile device|sim [--bench-emg] [--dry-run]
                --node NAME FILE [FILE ...] [--node NAME FILE ...]

Each ``--node`` names a node of the graph and its ``--params-file`` files in the order the node
gets them. The node's effective parameters are those files merged as rcl merges them, over the
node's declared defaults (:func:`emg_ankle_control.profiles.effective_parameters`).

- ``--profile device`` (the real prosthesis): refuses, with one line per reason and exit status
  2, recorded EMG without ``--bench-emg``, model parameters without measured MVC values, the
  simulator's driver settings (its bus, autostart, its looser timeouts), an ``msk_node``
  ``velocity_cutoff`` looser than the device profile's, and a CAN bus that cannot be opened
  (it is opened and closed again here, before any node opens it). With ``--bench-emg`` it
  prints that the EMG is not the person's.
- ``--dry-run``: prints each node's effective parameters as YAML under its name, after the same
  checks.

Exit status: 0 when the graph may start, 2 when it is refused (or the arguments are wrong).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

from .. import profiles, resources
from ..model.parameters import SCHEMA
from ..names import ACTIVATION_NODE, EMG_ACQUISITION_NODE, MSK_NODE
from vsem_driver.ros.interface import DRIVER_NODE, SIM_NODE

PREFIX = 'start_graph.sh'


def declared_defaults(node: str) -> dict[str, Any]:
    """The parameters ``node`` declares, with their defaults (from the node's own tables)."""
    model = {spec.name: spec.default for spec in SCHEMA}
    if node == DRIVER_NODE:
        from vsem_driver.node.parameters import PARAMETERS
        return {name: default for name, (default, *_) in PARAMETERS.items()}
    if node == SIM_NODE:
        from vsem_driver.sim.sim_node import PARAMETERS
        return {name: default for name, (default, *_) in PARAMETERS.items()}
    if node == EMG_ACQUISITION_NODE:
        from ..nodes.emg_acquisition_node import PARAMETERS
        return {name: default for name, (default, *_) in PARAMETERS.items()}
    if node == ACTIVATION_NODE:
        from ..nodes.activation_node import PARAMETERS
        return {**model, **{name: default for name, (default, *_) in PARAMETERS.items()}}
    if node == MSK_NODE:
        from ..nodes.msk_node import PARAMETERS
        return {**model, **{name: default for name, (default, *_) in PARAMETERS.items()}}
    return {}


def bus_refusal(driver: dict[str, Any]) -> str:
    """Why the driver's CAN bus cannot be opened ('' when it opens); it is closed again."""
    from vsem_driver.device.transport import TransportError, open_bus
    interface, channel = driver['can_interface'], driver['can_channel']
    try:
        bus = open_bus(interface, channel)
    except TransportError as error:
        return (f'the device\'s CAN bus cannot be opened: {error} (is the device connected and '
                f'its interface up? for socketcan: ip link set {channel} up type can bitrate ...)')
    bus.shutdown()
    return ''


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='graph_check', description=__doc__.splitlines()[0])
    parser.add_argument('--profile', choices=(profiles.DEVICE.name, profiles.SIMULATOR.name),
                        required=True)
    parser.add_argument('--bench-emg', action='store_true',
                        help='device profile: recorded EMG allowed (a bench test)')
    parser.add_argument('--dry-run', action='store_true',
                        help='print every node\'s effective parameters')
    parser.add_argument('--node', nargs='+', action='append', default=[],
                        metavar=('NAME', 'FILE'), help='a node and its parameter files, in order')
    return parser


def command(profile: str, nodes: dict[str, list[Path]], bench_emg: bool, dry_run: bool) -> int:
    effective = {name: profiles.effective_parameters(name, files, declared_defaults(name))
                 for name, files in nodes.items()}
    refusals = []
    if profile == profiles.DEVICE.name:
        if DRIVER_NODE not in effective or MSK_NODE not in effective:
            raise ValueError(f'--profile device needs --node {DRIVER_NODE} and --node {MSK_NODE}')
        device_driver = profiles.effective_parameters(
            DRIVER_NODE, [resources.config_dir() / profiles.DEVICE.driver],
            declared_defaults(DRIVER_NODE))
        device_model = profiles.effective_parameters(
            MSK_NODE, [resources.config_dir() / profiles.DEVICE.graph],
            declared_defaults(MSK_NODE))
        refusals = profiles.device_refusals(effective.get(EMG_ACQUISITION_NODE),
                                            effective[MSK_NODE], effective[DRIVER_NODE],
                                            device_driver, device_model, bench_emg)
        if not refusals:   # the bus last: it is the device's, opened only for good settings
            refusals += filter(None, [bus_refusal(effective[DRIVER_NODE])])
    if dry_run:
        for name, parameters in effective.items():
            print(profiles.as_yaml(name, parameters), end='')
    for reason in refusals:
        print(f'{PREFIX}: refused: {reason}', file=sys.stderr)
    if refusals:
        return 2
    if profile == profiles.DEVICE.name and bench_emg:
        source = (effective[EMG_ACQUISITION_NODE]['source'] if EMG_ACQUISITION_NODE in effective
                  else 'a bag player')
        print(f'{PREFIX}: BENCH TEST (--bench-emg): the EMG comes from {source}, not from the '
              f'person wearing the prosthesis', file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    nodes = {}
    for name, *files in args.node:
        if not files:
            parser.error(f'--node {name} needs its parameter files')
        nodes[name] = [Path(f) for f in files]
    try:
        return command(args.profile, nodes, args.bench_emg, args.dry_run)
    except (profiles.ProfileError, resources.ResourceError, ValueError) as error:
        print(f'{PREFIX}: {error}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
