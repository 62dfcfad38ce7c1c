"""The two configurations of the graph and what the device one refuses (docs/safety.md,
"Profiles"); ROS-free.

- The **device profile** (``config/device/``): the real VSeM on its CAN bus, a person wearing it.
  ``scripts/start_graph.sh`` without ``--sim`` reads only its files, the person's model
  parameters (``--params``) and the user's ``--set`` overrides.
- The **simulator profile** (``config/sim/``): the simulated VSeM on the loopback bus, the
  simulated person, this development machine's timeouts. Its files say which settings differ
  from the device's, and why (``test/test_profiles.py`` checks the list).

:func:`effective_parameters` merges ROS 2 parameter files the way rcl does, so that
``start_graph.sh --dry-run`` prints what each node will run with; :func:`device_refusals` are the
reasons the device path refuses to start.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping, NamedTuple

import yaml

from .model.parameters import MVC_PARAMETERS, MVC_SOURCE_PARAMETER
from .names import MSK_NODE, PARAMETER_VELOCITY_CUTOFF


class Profile(NamedTuple):
    """The files of one profile, relative to ``config/``."""
    name: str
    driver: str
    graph: str


DEVICE = Profile('device', 'device/vsem_driver.yaml', 'device/graph.yaml')
SIMULATOR = Profile('sim', 'sim/vsem_driver.yaml', 'sim/graph.yaml')
#: The simulated VSeM and the simulated person standing on it (human coupling), config/.
SIMULATED_DEVICE = 'sim/vsem_sim.yaml'
SIMULATED_PERSON = 'sim/person.yaml'
#: A second person, for the tests that load the actuator to max_torque in place: a stiff grip.
SIMULATED_PERSON_FIRM_GRIP = 'sim/person_firm_grip.yaml'
#: Shared by both profiles, config/: the CAN protocol, the model's defaults (Table I, not
#: calibrated) and the virtual subject's model parameters.
PROTOCOL = 'vsem_protocol.yaml'
MODEL_DEFAULTS = 'msk_params.yaml'
MODEL_SYNTHETIC_SUBJECT = 'msk_params_synthetic_subject.yaml'

#: EMG sources of the acquisition node that are not the person (a recording, the virtual
#: subject): refused on the device unless the user says it is a bench test.
RECORDED_SOURCES = ('synthetic', 'file')
#: Bus interfaces that are no device: the simulator's loopback server, python-can's virtual bus.
SIMULATED_BUSES = ('remote', 'virtual')
#: The driver's timeouts, s: on the device none may be longer than the device profile's.
TIMEOUTS = ('safety.command_timeout', 'safety.device_heartbeat_timeout', 'safety.state_timeout',
            'safety.motor_enable_timeout')
_SECTION = 'ros__parameters'


class ProfileError(ValueError):
    """A parameter file that cannot be read as ROS 2 parameters (one line: file and why)."""


def flatten(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameter groups as dotted names (``safety: {max_torque: ..}`` ->
    ``safety.max_torque``), as ROS 2 names them."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, f'{name}.'))
        else:
            flat[name] = value
    return flat


def _sections(path: Path) -> dict[str, dict[str, Any]]:
    try:
        document = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as error:
        raise ProfileError(f'{path}: cannot read it as a ROS 2 parameter file '
                           f'({str(error).splitlines()[0]})') from None
    if not isinstance(document, Mapping):
        raise ProfileError(f'{path}: not a ROS 2 parameter file (no node sections)')
    sections = {}
    for pattern, body in document.items():
        if not isinstance(body, Mapping) or not isinstance(body.get(_SECTION), Mapping):
            raise ProfileError(f'{path}: section {pattern!r} has no {_SECTION}')
        sections[str(pattern)] = flatten(body[_SECTION])
    return sections


def _matches(pattern: str, node: str) -> bool:
    """A parameter file's node key that applies to ``node`` in the root namespace."""
    return pattern in ('/**', '**', node, f'/{node}', f'/**/{node}')


def effective_parameters(node: str, files: Iterable[Path],
                         defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The parameters ``node`` starts with, given ``--params-file`` ``files`` in order.

    As rcl merges them: every node key (``/**``, the node's name) collects the values of all
    files, a later file overriding an earlier one; the keys then apply in the order they first
    appeared, so a node's own section beats a wildcard section whatever the file order (the
    reason ``start_graph.sh --set`` writes node sections). ``defaults``: the node's declared
    parameters and their defaults, under everything; given, only they are returned (a node
    declares nothing else: the acquisition node reads none of the model's ``/**`` section).
    """
    collected: dict[str, dict[str, Any]] = {}
    for path in files:
        for pattern, values in _sections(path).items():
            collected.setdefault(pattern, {}).update(values)
    merged = dict(defaults or {})
    for pattern, values in collected.items():
        if _matches(pattern, node):
            merged.update(values)
    if defaults is not None:
        return {name: merged[name] for name in defaults}
    return merged


def as_yaml(node: str, parameters: Mapping[str, Any]) -> str:
    """``parameters`` as a ROS 2 parameter file section of ``node`` (groups nested again)."""
    nested: dict[str, Any] = {}
    for name in sorted(parameters):
        *groups, leaf = name.split('.')
        section = nested
        for group in groups:
            section = section.setdefault(group, {})
        section[leaf] = parameters[name]
    return yaml.safe_dump({node: {_SECTION: nested}}, sort_keys=False)


def device_refusals(acquisition: Mapping[str, Any] | None, model: Mapping[str, Any],
                    driver: Mapping[str, Any], device_driver: Mapping[str, Any],
                    device_model: Mapping[str, Any], bench_emg: bool) -> list[str]:
    """Why the device path must not start with these effective parameters (empty: it may).

    Parameters
    ----------
    acquisition : mapping or None
        The acquisition node's parameters; None when the graph runs without it (its EMG then
        comes from a bag player: a recording).
    model, device_model : mapping
        The MSK node's effective parameters (its own and the model's, ``--params``), and the
        device profile's own.
    driver, device_driver : mapping
        The driver's effective parameters, and the device profile's own.
    bench_emg : bool
        The user said this is a bench test (``--bench-emg``): recorded EMG is allowed.
    """
    reasons = []
    if not bench_emg:
        source = 'a bag player (--no-acquisition)' if acquisition is None else None
        if acquisition is not None and acquisition.get('source') in RECORDED_SOURCES:
            source = f'emg_acquisition_node source = {acquisition["source"]}'
        if source:
            reasons.append(f'the EMG would come from {source}, not from the person: name the '
                           f'amplifier (--emg-source lsl), or add --bench-emg for a bench test '
                           f'on the device')
    if not model.get(MVC_SOURCE_PARAMETER):
        dorsiflexor, plantarflexor = (model.get(name) for name in MVC_PARAMETERS)
        reasons.append(f'the model parameters carry no measured MVC values '
                       f'({MVC_SOURCE_PARAMETER} is empty: {MVC_PARAMETERS[0]} = {dorsiflexor} V, '
                       f'{MVC_PARAMETERS[1]} = {plantarflexor} V are '
                       f'defaults or written by hand): calibrate the person (calibrate, or the '
                       f'console\'s m) and pass that file with --params')
    interface, channel = driver.get('can_interface'), str(driver.get('can_channel', ''))
    if interface in SIMULATED_BUSES or channel.startswith('ws://'):
        reasons.append(f'vsem_driver_node can_interface = {interface}, can_channel = {channel} '
                       f'is the simulator\'s bus, not the device\'s')
    if driver.get('autostart'):
        reasons.append('vsem_driver_node autostart = true would arm the motor without an '
                       'operator: the device profile has autostart = false')
    cutoff, device_cutoff = (m[PARAMETER_VELOCITY_CUTOFF] for m in (model, device_model))
    if cutoff == 0.0 or cutoff > device_cutoff:
        reasons.append(f'{MSK_NODE} {PARAMETER_VELOCITY_CUTOFF} = {cutoff:g} Hz is looser than the '
                       f'device profile\'s {device_cutoff:g} Hz (0: unfiltered): the muscles\' '
                       f'damping would ring the prosthesis (docs/closed_loop.md, "The muscles\' '
                       f'damping in the loop")')
    for name in TIMEOUTS:
        if name in driver and driver[name] > device_driver[name]:
            reasons.append(f'vsem_driver_node {name} = {driver[name]:g} s is looser than the '
                           f'device profile\'s {device_driver[name]:g} s (docs/safety.md, '
                           f'"Timeouts")')
    return reasons
