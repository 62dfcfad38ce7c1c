"""The MSK model in the closed loop, on the pure rig of ``wall_rig.py``: eq. 10 makes the muscles
a damper that rings the worn prosthesis unless the velocity the model sees is low-passed
(``msk_node``'s ``velocity_cutoff``; docs/closed_loop.md, "The muscles' damping in the loop").

The model is the consistent virtual subject's walking fit, the person stands on the toes (-20
deg) and loads the prosthesis with the model's own torque there, so a stable loop is at rest.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest

import wall_rig
from emg_ankle_control import profiles
from emg_ankle_control.cli.graph_check import declared_defaults
from emg_ankle_control.model.parameters import load_yaml
from emg_ankle_control.names import MSK_NODE, PARAMETER_VELOCITY_CUTOFF

CONFIG = Path(__file__).resolve().parents[2] / 'config'
CONSISTENT_FIT = load_yaml(CONFIG / 'fitted_consistent_subject.yaml')


def shipped_cutoff(profile: str) -> float:
    """The cutoff ``msk_node`` runs with in ``profile`` (its file over the node's defaults)."""
    return profiles.effective_parameters(MSK_NODE, [CONFIG / profile],
                                         declared_defaults(MSK_NODE))[PARAMETER_VELOCITY_CUTOFF]


def test_unfiltered_the_muscles_damping_rings_the_worn_ankle():
    """The mechanism: on the measured velocity (eq. 10's damping: 34 and 11 N*m*s/rad at GAS
    0.5, docs/closed_loop.md) the ankle does not come to rest."""
    approach = wall_rig.model_at_rest(CONSISTENT_FIT, 0.4, velocity_cutoff=0.0)
    assert math.degrees(approach.final_swing) > 2.0


@pytest.mark.parametrize('profile', [profiles.SIMULATOR.graph, profiles.DEVICE.graph])
@pytest.mark.parametrize('round_trip', [0.006, 0.020])
@pytest.mark.parametrize('plantarflexor', [0.2, 0.4, 0.6, 0.8])
def test_at_the_shipped_cutoff_the_worn_ankle_comes_to_rest(profile, plantarflexor, round_trip):
    approach = wall_rig.model_at_rest(CONSISTENT_FIT, plantarflexor, shipped_cutoff(profile),
                                      round_trip=round_trip)
    assert approach.faults == 0
    assert math.degrees(approach.final_swing) < 0.05, \
        f'swing {math.degrees(approach.final_swing):.3f} deg in the last 0.5 s'
