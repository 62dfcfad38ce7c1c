"""Tests of vsem_driver.ros.command_auth: key files, signatures, replay and freshness, publishers.
"""
from __future__ import annotations

import math
import os
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st

from emg_ankle_control import processes
from vsem_driver.ros import command_auth as auth
from vsem_driver.ros.command_auth import (CommandAuthError, CommandKeyError, CommandPublisherCheck,
                                          CommandVerifier, sign_command)

KEY = bytes(range(32))
NOW = 1_700_000_000_000_000_000   # ns


def test_new_key_file_is_0600_and_loads(tmp_path):
    path = auth.new_key_file(tmp_path / 'command.key')
    assert os.stat(path).st_mode & 0o777 == 0o600
    assert len(auth.load_key(path)) == auth.KEY_BYTES
    assert auth.load_key(path) != auth.load_key(auth.new_key_file(tmp_path / 'other.key'))
    with pytest.raises(CommandKeyError, match='exists: not overwritten'):
        auth.new_key_file(path)


def test_cli_creates_a_key_and_refuses_to_overwrite(tmp_path, child_processes):
    path = tmp_path / 'command.key'
    run = [sys.executable, '-m', 'vsem_driver.ros.command_auth', '--new-key', str(path)]
    # runs to completion: nothing to stop
    done = processes.run(run, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert auth.load_key(path)
    # runs to completion: nothing to stop
    again = processes.run(run, capture_output=True, text=True, timeout=30)
    assert again.returncode == 2
    assert again.stderr.startswith('error: command_key_file') and 'Traceback' not in again.stderr


@pytest.mark.parametrize('mode, content, match', [
    (0o644, KEY.hex(), 'mode 0644: allowed is 0600'),
    (0o640, KEY.hex(), 'mode 0640'),
    (0o600, 'not hex at all', 'does not hold a hex key'),
    (0o600, KEY[:8].hex(), '8-byte key: allowed is at least 16'),
])
def test_key_file_refused_with_a_named_reason(tmp_path, mode, content, match):
    path = tmp_path / 'command.key'
    path.write_text(content)
    path.chmod(mode)
    with pytest.raises(CommandKeyError, match=match):
        auth.load_key(path)


def test_missing_key_file(tmp_path):
    with pytest.raises(CommandKeyError, match=r"command_key_file = '.*nope': No such file"):
        auth.load_key(tmp_path / 'nope')


@given(st.integers(0, 2**64 - 1), st.integers(0, 2**62), st.floats(allow_nan=False))
def test_signature_covers_sequence_stamp_and_torque(sequence, stamp, torque):
    digest = sign_command(KEY, sequence, stamp, torque)
    assert len(digest) == 64
    assert digest == sign_command(KEY, sequence, stamp, torque)
    assert digest != sign_command(KEY, (sequence + 1) % 2**64, stamp, torque)
    assert digest != sign_command(KEY, sequence, stamp + 1, torque)
    assert digest != sign_command(KEY, sequence, stamp, math.nextafter(torque, math.inf)) \
        or math.isinf(torque)
    assert digest != sign_command(bytes(32), sequence, stamp, torque)


def verifier() -> CommandVerifier:
    return CommandVerifier(KEY, max_age=0.5)


def test_verifier_accepts_a_signed_fresh_increasing_stream():
    check = verifier()
    for sequence in range(5):
        stamp = NOW + sequence * 1_000_000
        check.verify(sequence, stamp, 1.5, sign_command(KEY, sequence, stamp, 1.5), NOW)


@pytest.mark.parametrize('digest, match', [
    ('', 'is not signed'),
    ('subject06', 'is not signed'),
    (sign_command(bytes(32), 3, NOW, 2.0), 'wrong signature'),      # another key
    (sign_command(KEY, 3, NOW, 20.0), 'wrong signature'),           # the torque was altered
    (sign_command(KEY, 3, NOW, 2.0).upper(), 'is not signed'),
])
def test_verifier_refuses_unsigned_and_forged(digest, match):
    with pytest.raises(CommandAuthError, match=match):
        verifier().verify(3, NOW, 2.0, digest, NOW)


def test_verifier_refuses_replays_until_reset():
    check = verifier()
    digest = sign_command(KEY, 10, NOW, 2.0)
    check.verify(10, NOW, 2.0, digest, NOW)
    with pytest.raises(CommandAuthError, match='replayed: sequence is not above the last '
                                               'accepted #10'):
        check.verify(10, NOW, 2.0, digest, NOW)
    with pytest.raises(CommandAuthError, match='replayed'):
        check.verify(9, NOW, 2.0, sign_command(KEY, 9, NOW, 2.0), NOW)
    check.reset()
    check.verify(9, NOW, 2.0, sign_command(KEY, 9, NOW, 2.0), NOW)


@pytest.mark.parametrize('age', [0.51, -0.51, 3600.0])
def test_verifier_refuses_stale_and_future_stamps(age):
    stamp = NOW - round(age * 1e9)
    with pytest.raises(auth.StaleCommandError,
                       match=r'stamp is [+-]\d+\.\d{3} s old: allowed is \[-0.5, 0.5\] s'):
        verifier().verify(1, stamp, 2.0, sign_command(KEY, 1, stamp, 2.0), NOW)


def test_refused_command_does_not_advance_the_sequence():
    check = verifier()
    with pytest.raises(CommandAuthError):
        check.verify(100, NOW, 2.0, sign_command(bytes(32), 100, NOW, 2.0), NOW)
    check.verify(1, NOW, 2.0, sign_command(KEY, 1, NOW, 2.0), NOW)


@pytest.mark.parametrize('max_age', [0.0, -1.0, math.nan, 11.0])
def test_verifier_max_age_range(max_age):
    with pytest.raises(CommandAuthError, match='command_max_age = .* s is outside'):
        CommandVerifier(KEY, max_age)


def test_allowed_names_are_normalised_and_validated():
    assert CommandPublisherCheck(['msk_node', '/lab/msk_node'], 0.5).allowed == \
        ('/msk_node', '/lab/msk_node')
    for bad in ([], [''], ['msk node'], ['/'], ['9lives']):
        with pytest.raises(CommandAuthError, match='allowed_command_publishers'):
            CommandPublisherCheck(bad, 0.5)
    with pytest.raises(CommandAuthError, match=r'command_publisher_grace = -1 s is outside'):
        CommandPublisherCheck(['msk_node'], -1)


def test_publisher_check_names_intruders_and_waits_for_unknown_names():
    check = CommandPublisherCheck(['msk_node'], grace=0.5)
    unknown = ('_NODE_NAMESPACE_UNKNOWN_', auth.UNKNOWN_NODE_NAME, 'ab' * 12)
    assert check.update(0.0, [('/', 'msk_node', '01' * 12)]) == auth.PublisherVerdict((), ())
    verdict = check.update(0.1, [('/', 'msk_node', '01' * 12), ('/lab', 'teleop', '02' * 12)])
    assert verdict.intruders == ('/lab/teleop',)
    verdict = check.update(0.2, [unknown])
    assert verdict.intruders == () and verdict.unidentified == ('ab' * 8,)
    assert check.update(0.7, [unknown]).unidentified                  # within the grace
    assert check.update(0.71, [unknown]).intruders == (f'unidentified publisher {"ab" * 8}',)
    assert check.update(0.8, []) == auth.PublisherVerdict((), ())     # gone: forgotten
    assert check.update(0.9, [unknown]).unidentified                  # a new grace
    # a publisher in another namespace with the allowed name is not the allowed node
    assert check.update(1.0, [('/other', 'msk_node', '03' * 12)]).intruders == \
        ('/other/msk_node',)
