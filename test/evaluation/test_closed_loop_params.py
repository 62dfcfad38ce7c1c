"""closed_loop's default model parameters: each subject's own fit, chosen from the bags' metadata
(no graph is started)."""
from __future__ import annotations

import shutil

import pytest
import yaml

from emg_ankle_control.cli import closed_loop as cli
from emg_ankle_control.model.parameters import load_yaml
from rosgraph import ROOT

BAGS = ROOT / 'bags'


def test_synthetic_bags_get_the_virtual_subjects_fit():
    path = cli.default_params([BAGS / 'sit_to_stand', BAGS / 'standing_on_toes', BAGS / 'seated'])
    assert path.name == 'fitted_virtual_subject.yaml'
    params = load_yaml(path)   # its own MVC values, calibrated from bags/mvc_calibration
    assert params.emg.normalisation == 'mvc' and params.emg.mvc_dorsiflexor < 1e-2


def test_real_bags_and_bags_without_metadata_get_subject06s_fit(tmp_path):
    plain = tmp_path / 'plain'   # as `ros2 bag record` writes it: no custom_data
    shutil.copytree(BAGS / 'seated', plain)
    metadata = yaml.safe_load((plain / 'metadata.yaml').read_text())
    metadata['rosbag2_bagfile_information'].pop('custom_data')
    (plain / 'metadata.yaml').write_text(yaml.safe_dump(metadata))
    for bags in ([BAGS / 'walking_subject06'], [plain]):
        assert cli.default_params(bags).name == 'fitted_subject06.yaml'


def test_a_run_mixing_synthetic_and_real_bags_has_no_default():
    with pytest.raises(cli.ClosedLoopError, match=r'walking_subject06 \(real\).*different '
                       r'subjects: run them separately, or give --params'):
        cli.default_params([BAGS / 'sit_to_stand', BAGS / 'walking_subject06'])


def test_help_names_both_defaults():
    text = ' '.join(cli.build_parser().format_help().split())
    assert 'config/fitted_virtual_subject.yaml' in text and 'config/fitted_subject06.yaml' in text
