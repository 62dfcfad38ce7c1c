"""The repository stands alone: a clone with nothing beside it has every file its tests read.

``test_a_bare_clone_collects_and_reads_its_data`` clones the repository's committed HEAD
(``git clone --no-hardlinks file://ROOT``) into an empty temporary directory, so no folder is
beside it (the data once lay in a ``shared`` one there), and runs pytest in the clone: the whole
suite must collect with 0 errors and the tests of the real walking trial must pass on the
clone's own ``data/``.
It runs with this process's Python and the already-built install of this checkout
(``EMG_ANKLE_INSTALL``, the packages on ``PYTHONPATH`` / ``AMENT_PREFIX_PATH``): it tests the
clone's files, not a build of the clone. Uncommitted changes are not in the clone, by design:
commit first, then this test judges what a user would get.

The other tests: no tracked file names a path of this machine or a folder beside the repository,
and the installed share directory holds ``config/``, ``bags/`` and ``data/`` as tracked, where
``emg_ankle_control.resources`` finds them without ``$EMG_ANKLE_ROOT``.
"""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

from emg_ankle_control import processes
from emg_ankle_control import resources
from rosgraph import INSTALL, ROOT

#: Paths that must not appear in a tracked file (written split, so this file does not match).
FORBIDDEN = (b'../' b'shared', b'/' b'work/')
#: History may name where things used to be.
EXEMPT = ('CHANGELOG.md',)
INSTALLED_DIRECTORIES = ('config', 'bags', 'data')


def _git(*args: str, cwd: Path = ROOT) -> str:
    # runs to completion: nothing to stop
    return processes.run(['git', *args], cwd=cwd, check=True, capture_output=True, text=True,
                         timeout=60).stdout


def _tracked(*paths: str) -> list[str]:
    return _git('ls-files', '-z', '--', *paths).split('\0')[:-1]


@pytest.mark.timeout(120)
def test_a_bare_clone_collects_and_reads_its_data(tmp_path, child_processes):
    clone = tmp_path / 'alone' / 'emg-ankle'
    _git('clone', '--quiet', '--no-hardlinks', ROOT.as_uri(), str(clone), cwd=tmp_path)
    assert sorted(p.name for p in clone.parent.iterdir()) == ['emg-ankle']
    env = {**os.environ, 'EMG_ANKLE_ROOT': str(clone), 'EMG_ANKLE_INSTALL': str(INSTALL)}
    pytest_command = [sys.executable, '-m', 'pytest', '-q']

    # runs to completion: nothing to stop
    collected = processes.run([*pytest_command, '--collect-only', 'test'], cwd=clone, env=env,
                              capture_output=True, text=True, timeout=90)
    summary = collected.stdout.strip().splitlines()[-1]
    assert collected.returncode == 0 and 'error' not in summary, \
        collected.stdout[-3000:] + collected.stderr[-2000:]
    count = int(re.fullmatch(r'(\d+) tests collected in .*', summary).group(1))
    assert count > 0
    for module in ('test/fuzz/test_fuzz_trial_io.py', 'test/fuzz/test_fuzz_bagio.py',
                   'test/model/test_trial_io.py', 'test/fitting/test_bundled_params.py'):
        assert f'{module}::' in collected.stdout, module

    # the real walking trial, read from the clone's data/ (rosgraph.REAL_WALKING of the clone)
    # runs to completion: nothing to stop
    run = processes.run([*pytest_command, 'test/model/test_trial_io.py'], cwd=clone, env=env,
                        capture_output=True, text=True, timeout=90)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert re.search(r'\b\d+ passed\b', run.stdout) and 'skipped' not in run.stdout


def test_no_tracked_file_names_a_path_outside_the_repository(child_processes):
    offenders = []
    for name in _tracked():
        path = ROOT / name
        if name in EXEMPT or not path.exists():   # deleted in the working tree, not committed
            continue
        if path.is_symlink():
            target = path.resolve()
            if not target.is_relative_to(ROOT.resolve()):
                offenders.append(f'{name} -> {os.readlink(path)}')
            continue
        content = path.read_bytes()
        offenders += [f'{name}: {pattern.decode()}' for pattern in FORBIDDEN if pattern in content]
    assert not offenders, offenders


def test_the_install_holds_config_bags_and_data(child_processes, monkeypatch):
    """Without $EMG_ANKLE_ROOT, resources finds the package's share directory, and it holds every
    tracked file of config/, bags/ and data/ with the same bytes (setup.py's data_files)."""
    monkeypatch.delenv(resources.ROOT_ENV, raising=False)
    share = resources.share_dir()
    assert share == INSTALL / resources.PACKAGE / 'share' / resources.PACKAGE
    assert resources.config_dir() == share / 'config'
    tracked = _tracked(*INSTALLED_DIRECTORIES)
    assert any(name.startswith('data/') for name in tracked)
    missing = [name for name in tracked if not (share / name).is_file()]
    assert not missing, f'not installed (rebuild: scripts/setup.sh): {missing}'
    differing = [name for name in tracked
                 if (share / name).read_bytes() != (ROOT / name).read_bytes()]
    assert not differing, differing


def test_a_missing_directory_is_one_line_naming_it_and_the_remedy(tmp_path, monkeypatch):
    monkeypatch.setenv(resources.ROOT_ENV, str(tmp_path))
    with pytest.raises(resources.ResourceError) as raised:
        resources.data_dir()
    message = str(raised.value)
    assert '\n' not in message
    assert message.startswith(f'data/ is missing in {resources.ROOT_ENV}={tmp_path}')
    with pytest.raises(resources.ResourceError, match=r'scripts/start_graph\.sh is missing'):
        resources.workspace_dir()
    monkeypatch.delenv(resources.ROOT_ENV)
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    with pytest.raises(resources.ResourceError, match=f'{resources.ROOT_ENV} is not set and '
                       f'{resources.PACKAGE} is not on AMENT_PREFIX_PATH'):
        resources.config_dir()
