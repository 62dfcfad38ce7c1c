"""Fixtures of the driver tests: ``vsem`` / ``vsem_factory`` run the real-process harness of
``vsem_harness.py`` (loopback bus server, simulated VSeM, driver, frame recorder)."""
from __future__ import annotations

import pytest
from vsem_harness import Vsem


@pytest.fixture
def vsem_factory(ros_graph):
    """``vsem_factory(driver_args=(), sim_args=())`` -> a ready :class:`Vsem` (closed after)."""
    made = []

    def factory(driver_args=(), sim_args=()):
        vsem = Vsem(ros_graph, driver_args, sim_args)
        made.append(vsem)
        vsem.wait_ready()
        return vsem
    yield factory
    for vsem in made:
        vsem.close()


@pytest.fixture
def vsem(vsem_factory):
    return vsem_factory()
