"""Fixtures of the fault suite: a fresh closed loop per case, or one shared by a module.

``EMG_ANKLE_FAULT_REPEAT=N`` runs every case that takes a ``repeat`` argument N times (the
fault table of docs/faults.md is the max over repeats: ``scripts/fault_table.sh``).
"""
from __future__ import annotations

import os

import pytest
from fault_loop import ClosedLoop
from rosgraph import RosGraph, next_domain_id
from vsem_harness import COUPLING, Vsem

SHARED_LOOP_LIFETIME = 1800.0   # s


def pytest_generate_tests(metafunc):
    if 'repeat' in metafunc.fixturenames:
        count = int(os.environ.get('EMG_ANKLE_FAULT_REPEAT', '1'))
        metafunc.parametrize('repeat', range(count), ids=[f'r{i}' for i in range(count)])


@pytest.fixture
def loop(ros_graph, vsem_factory):
    """A fresh closed loop (all six processes) for a case that kills or restarts one."""
    return ClosedLoop(ros_graph, vsem_factory(sim_args=COUPLING))


@pytest.fixture(scope='module')
def shared_loop(tmp_path_factory):
    """One closed loop for a module's recoverable faults; each case leaves it running again."""
    graph = RosGraph(domain_id=next_domain_id(), log_dir=tmp_path_factory.mktemp('logs'))
    vsem = None
    try:
        # the bus server stops by itself after its lifetime: here a bound on the whole module
        # (its cases, repeats and reruns), not on one case (pytest's timeout bounds each case)
        vsem = Vsem(graph, sim_args=COUPLING, server_lifetime=SHARED_LOOP_LIFETIME)
        vsem.wait_ready()
        yield ClosedLoop(graph, vsem)
    finally:
        if vsem is not None:
            vsem.close()
        graph.close()
