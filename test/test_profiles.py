"""The device and simulator profiles (emg_ankle_control.profiles, config/device, config/sim):
complete files, the differences the simulator's files declare, and the device path's refusals."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from emg_ankle_control import profiles
from emg_ankle_control.cli.graph_check import declared_defaults
from emg_ankle_control.names import MSK_NODE
from vsem_driver.ros.interface import DRIVER_NODE

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
PAIRS = [(profiles.SIMULATOR.driver, profiles.DEVICE.driver),
         (profiles.SIMULATOR.graph, profiles.DEVICE.graph)]


def flat_file(name: str) -> dict:
    document = yaml.safe_load((CONFIG / name).read_text())
    return {f'{node}.{key}' if node != DRIVER_NODE else key: value
            for node, body in document.items()
            for key, value in profiles.flatten(body['ros__parameters']).items()}


def declared_differences(name: str) -> set[str]:
    """The keys listed in the file's header as differing from the device profile's."""
    return set(re.findall(r'^#   (\S+): ', (CONFIG / name).read_text(), re.MULTILINE))


@pytest.mark.parametrize('sim, device', PAIRS)
def test_the_simulator_profile_says_exactly_which_settings_differ(sim, device):
    sim_values, device_values = flat_file(sim), flat_file(device)
    differing = {key for key in sim_values.keys() | device_values.keys()
                 if sim_values.get(key, None) != device_values.get(key, None)}
    assert differing == declared_differences(sim)


def test_the_device_driver_file_sets_every_parameter_the_driver_declares():
    declared = set(declared_defaults(DRIVER_NODE))
    assert set(flat_file(profiles.DEVICE.driver)) == declared


def test_start_graph_uses_the_files_of_the_profiles():
    script = (ROOT / 'scripts' / 'start_graph.sh').read_text()
    for variable, name in [('DEVICE_DRIVER', profiles.DEVICE.driver),
                           ('DEVICE_GRAPH', profiles.DEVICE.graph),
                           ('SIM_DRIVER', profiles.SIMULATOR.driver),
                           ('SIM_GRAPH', profiles.SIMULATOR.graph),
                           ('SIM_CONFIG', profiles.SIMULATED_DEVICE),
                           ('PERSON', profiles.SIMULATED_PERSON),
                           ('PROTOCOL', profiles.PROTOCOL),
                           ('MODEL_DEFAULTS', profiles.MODEL_DEFAULTS),
                           ('MODEL_SYNTHETIC_SUBJECT', profiles.MODEL_SYNTHETIC_SUBJECT)]:
        assert re.search(rf'\b{variable}=\$CONFIG/{re.escape(name)}\b', script), variable


# -- merging as rcl does -----------------------------------------------------------------------
def test_a_nodes_own_section_beats_a_wildcard_whatever_the_order(tmp_path):
    first, second = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    first.write_text('/**:\n  ros__parameters:\n    x: 1\n    y: 1\n'
                     'msk_node:\n  ros__parameters:\n    x: 2\n')
    second.write_text('/**:\n  ros__parameters:\n    x: 3\n    y: 3\n'
                      'other_node:\n  ros__parameters:\n    x: 9\n')
    assert profiles.effective_parameters('msk_node', [first, second]) == {'x': 2, 'y': 3}


def test_a_node_runs_with_its_declared_parameters_only(tmp_path):
    """The model's /** section reaches every node; a node that declares none of it has none."""
    path = tmp_path / 'a.yaml'
    path.write_text('/**:\n  ros__parameters:\n    x: 1\n    y: 1\n')
    assert profiles.effective_parameters('msk_node', [path], {'y': 0, 'z': 0}) == \
        {'y': 1, 'z': 0}


def test_a_file_that_is_no_parameter_file_is_refused_naming_it(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('msk_node:\n  parameters: {}\n')
    with pytest.raises(profiles.ProfileError, match=r'p\.yaml: section .msk_node. has no'):
        profiles.effective_parameters('msk_node', [path])


# -- the device path's refusals ----------------------------------------------------------------
DEVICE_DRIVER = profiles.effective_parameters(DRIVER_NODE, [CONFIG / profiles.DEVICE.driver],
                                              declared_defaults(DRIVER_NODE))
DEVICE_MODEL = profiles.effective_parameters(MSK_NODE, [CONFIG / profiles.DEVICE.graph],
                                             declared_defaults(MSK_NODE))
CALIBRATED = declared_defaults(MSK_NODE) | {
    'emg.mvc_dorsiflexor': 4e-4, 'emg.mvc_plantarflexor': 3e-4,
    'emg.mvc_source': 'calibrate mvc.sto on 2026-12-24 (mvc)'}
LSL = {'source': 'lsl'}


def refusals(acquisition=LSL, model=CALIBRATED, driver=DEVICE_DRIVER, bench_emg=False):
    return profiles.device_refusals(acquisition, model, driver, DEVICE_DRIVER, DEVICE_MODEL,
                                    bench_emg)


def test_the_device_profile_with_the_persons_calibration_and_the_amplifier_passes():
    assert refusals() == []


@pytest.mark.parametrize('acquisition, says', [
    ({'source': 'synthetic'}, 'emg_acquisition_node source = synthetic'),
    ({'source': 'file'}, 'emg_acquisition_node source = file'),
    (None, 'a bag player (--no-acquisition)'),
])
def test_emg_that_is_not_the_persons_is_refused_unless_it_is_a_bench_test(acquisition, says):
    found = refusals(acquisition=acquisition)
    assert len(found) == 1 and says in found[0] and '--bench-emg' in found[0]
    assert refusals(acquisition=acquisition, bench_emg=True) == []


def test_model_parameters_without_measured_mvc_values_are_refused():
    for model in (declared_defaults(MSK_NODE), CALIBRATED | {'emg.mvc_source': ''}):
        found = refusals(model=model)
        assert len(found) == 1 and 'emg.mvc_source is empty' in found[0]


@pytest.mark.parametrize('change, says', [
    ({'can_interface': 'remote', 'can_channel': 'ws://127.0.0.1:5000/'}, "simulator's bus"),
    ({'can_interface': 'virtual'}, "simulator's bus"),
    ({'autostart': True}, 'autostart = true'),
    ({'safety.command_timeout': 0.2}, 'safety.command_timeout = 0.2 s is looser'),
    ({'safety.state_timeout': 0.1}, 'safety.state_timeout = 0.1 s is looser'),
])
def test_the_simulators_driver_settings_are_refused_on_the_device(change, says):
    found = refusals(driver=DEVICE_DRIVER | change)
    assert len(found) == 1 and says in found[0], found


def test_a_stricter_timeout_than_the_device_profiles_is_allowed():
    assert refusals(driver=DEVICE_DRIVER | {'safety.command_timeout': 0.05}) == []


@pytest.mark.parametrize('cutoff', [0.0, 2.0])
def test_a_looser_velocity_cutoff_than_the_device_profiles_is_refused(cutoff):
    found = refusals(model=CALIBRATED | {'velocity_cutoff': cutoff})
    assert len(found) == 1 and f'velocity_cutoff = {cutoff:g} Hz is looser' in found[0], found


def test_a_stricter_velocity_cutoff_than_the_device_profiles_is_allowed():
    stricter = DEVICE_MODEL['velocity_cutoff'] / 2
    assert refusals(model=CALIBRATED | {'velocity_cutoff': stricter}) == []


def test_the_simulator_profile_on_the_device_is_refused_for_each_of_its_settings():
    sim_driver = profiles.effective_parameters(DRIVER_NODE, [CONFIG / profiles.SIMULATOR.driver],
                                               declared_defaults(DRIVER_NODE))
    found = ' '.join(refusals(driver=sim_driver))
    for says in ("simulator's bus", 'autostart', *profiles.TIMEOUTS):
        assert says in found


def test_the_bundled_model_files_carry_no_measured_calibration_of_a_person():
    """None of config/'s model files may drive a person's prosthesis: the virtual subject's MVC
    values and Table I's are no calibration of whoever wears it."""
    for path in CONFIG.glob('*.yaml'):
        document = yaml.safe_load(path.read_text())
        if '/**' in document:
            model = profiles.effective_parameters(MSK_NODE, [path], declared_defaults(MSK_NODE))
            assert any('emg.mvc_source' in r for r in refusals(model=model)), path
