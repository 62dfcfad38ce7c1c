"""The DDS environment of every ROS process the project starts: Fast DDS on loopback only.

One place for it (docs/networking.md). ``config/fastdds_loopback.xml`` is a Fast DDS profile:
UDPv4 on 127.0.0.1 only, no shared-memory transport, no multicast, discovery through unicast
initial peers on 127.0.0.1. It is loaded with ``FASTRTPS_DEFAULT_PROFILES_FILE`` and
``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``, so that the profile, not rmw_fastrtps,
decides the transports (with ``LOCALHOST`` rmw_fastrtps adds its own shared-memory transport,
and ``FASTDDS_BUILTIN_TRANSPORTS`` is then ignored).

Fail closed: ``SYSTEM_DEFAULT`` without a profile multicasts discovery on the network
interface, so a missing profile file is an error (:class:`DdsEnvironmentError`), never a
fallback. A graph split across hosts uses a profile of its own, named by
``FASTRTPS_DEFAULT_PROFILES_FILE`` (:func:`launcher_environment` keeps the caller's).
``scripts/env.sh`` does the same for the shell.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

from . import resources

PROFILE_FILE_NAME = 'fastdds_loopback.xml'
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


class DdsEnvironmentError(RuntimeError):
    """The loopback DDS environment cannot be set up (the message says which file is missing)."""


def default_profile(root: Path | None = None) -> Path:
    """``config/fastdds_loopback.xml`` of a checkout ``root``, else of the installed package
    (:func:`emg_ankle_control.resources.config_dir`)."""
    if root is not None:
        return Path(root) / 'config' / PROFILE_FILE_NAME
    try:
        return resources.config_dir() / PROFILE_FILE_NAME
    except resources.ResourceError as error:
        raise DdsEnvironmentError(f'{error} (refusing to start ROS processes without the '
                                  f'loopback-only DDS profile)') from None


def with_profile(base: Mapping[str, str], profile: Path) -> dict[str, str]:
    """``base`` with the DDS settings of ``profile``; refused when the file is missing."""
    profile = Path(profile)
    if not profile.is_file():
        raise DdsEnvironmentError(
            f'Fast DDS profile {profile} not found: refusing to start ROS processes (without '
            f'it, ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT would multicast on the network)')
    env = dict(base)
    for name in PROFILE_VARIABLES:
        env[name] = str(profile.resolve())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('FASTDDS_BUILTIN_TRANSPORTS', None)   # the profile says which transports
    return env


def loopback_environment(base: Mapping[str, str], root: Path | None = None) -> dict[str, str]:
    """``base`` with the project's loopback profile, whatever ``base`` says (tests, benchmarks)."""
    return with_profile(base, default_profile(root))


def launcher_environment(base: Mapping[str, str], root: Path | None = None) -> dict[str, str]:
    """``base`` with the caller's profile if it names one (a graph across hosts), else the
    project's loopback profile (``closed_loop``, tools that start graphs)."""
    chosen = base.get('FASTRTPS_DEFAULT_PROFILES_FILE')
    return with_profile(base, Path(chosen) if chosen else default_profile(root))


# -- checks of a running process (Linux /proc), used by the tests and the benchmark ------------
def maps_fastdds_shared_memory(pid: int) -> bool:
    """Whether process ``pid`` maps a Fast DDS shared-memory segment (``/dev/shm/fastrtps_*``)."""
    with open(f'/proc/{pid}/maps') as maps:
        return any('/dev/shm/fastrtps' in line for line in maps)


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """Local (address, port) of every IPv4 / IPv6 UDP socket that process ``pid`` holds."""
    inodes = set()
    for fd in Path(f'/proc/{pid}/fd').iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue   # closed meanwhile
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    sockets = []
    for table, width in (('udp', 8), ('udp6', 32)):
        try:
            lines = Path(f'/proc/{pid}/net/{table}').read_text().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            columns = line.split()
            if columns[9] not in inodes:
                continue
            address_hex, port_hex = columns[1].split(':')
            sockets.append((_address(address_hex, width), int(port_hex, 16)))
    return sockets


def _address(hex_text: str, width: int) -> str:
    """The text of a /proc/net/udp* address (little-endian 32-bit words)."""
    import ipaddress
    words = [bytes.fromhex(hex_text[i:i + 8])[::-1] for i in range(0, width, 8)]
    return str(ipaddress.ip_address(b''.join(words)))
