"""The two test tiers add up to the suite.

pytest itself collects (``--collect-only -q``) the whole suite (``scripts/test.sh``), the fast
tier (``scripts/test.sh --fast``), the ``integration`` tests and the ``smoke`` tests: the fast
tier and the integration tests together are the whole suite, the tests in both are exactly the
smoke tests, and there are some of those (process tests, so integration themselves). And a
test that is not integration fails when it starts a process or an rclpy context.
"""
from __future__ import annotations

import multiprocessing
import re
import subprocess
import sys

import pytest
import rclpy
from rclpy.context import Context

from rosgraph import ROOT
from tiers import ProcessOutsideIntegration, processes_refused

TEST_SH = ['bash', str(ROOT / 'scripts' / 'test.sh')]
COLLECTIONS = {'suite': [*TEST_SH],
               'fast': [*TEST_SH, '--fast'],
               'integration': [*TEST_SH, '-m', 'integration'],
               'smoke': [*TEST_SH, '-m', 'smoke']}


def _test_ids(out: str) -> set[str]:
    """The test ids ``--collect-only -q`` printed, checked against its count."""
    ids, _, summary = out.partition('\n\n')
    ids = ids.splitlines()
    total = re.search(r'^(\d+)(?:/\d+)? tests? collected', summary, re.M)
    assert total and int(total.group(1)) == len(ids) == len(set(ids)), out[-3000:]
    return set(ids)


@pytest.mark.timeout(300)
def test_the_fast_tier_and_the_integration_tests_are_the_suite(child_processes):
    # the two collections at once, each read from its pipes: a test of the tiers, not a tool
    running = {name: subprocess.Popen([*command, '--collect-only', '-q'], cwd=ROOT,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for name, command in COLLECTIONS.items()}
    collected = {}
    for name, process in running.items():
        out, err = process.communicate(timeout=240)
        assert process.returncode == 0, f'{name}:\n{out[-3000:]}{err[-2000:]}'
        collected[name] = _test_ids(out)
    suite, fast, integration, smoke = (collected[name] for name in COLLECTIONS)
    assert smoke and smoke <= integration
    assert fast | integration == suite, sorted(suite - (fast | integration))
    assert fast & integration == smoke, sorted((fast & integration) ^ smoke)


class _FastTest:
    """A test item without the integration marker."""
    nodeid = 'test_fast.py::test_it'

    def get_closest_marker(self, name):
        return None


@pytest.mark.parametrize('start', [
    lambda: subprocess.run([sys.executable, '-c', 'pass'], check=True),   # what is refused
    lambda: multiprocessing.get_context('spawn').Process(target=print).start(),
    lambda: rclpy.init(context=Context()),
], ids=['subprocess', 'multiprocessing', 'rclpy'])
def test_a_test_that_is_not_integration_fails_when_it_starts_a_process(child_processes, start):
    with pytest.raises(ProcessOutsideIntegration, match='test_fast.py::test_it starts '):
        with processes_refused(_FastTest()):
            start()
    # also when the test swallows the error
    with pytest.raises(ProcessOutsideIntegration, match='started .* outside integration'):
        with processes_refused(_FastTest()):
            try:
                start()
            except Exception:
                pass
