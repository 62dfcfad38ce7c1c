"""Faults of the recording tools: a damaged bag given to ``bag_play``, a full disk under
``bag_record``.

- A damaged bag (cut short, emptied, its metadata.yaml lost) is refused before anything is
  published: exit 2, one ``error:`` line naming the bag and the damage, no traceback.
- Bytes overwritten inside a chunk (zstd without a frame checksum does not notice) are refused
  the same way: the project's bags carry the MCAP chunk CRCs, which the reader checks.
- A full disk while recording (``RLIMIT_FSIZE`` on the recorder: writes fail with EFBIG, as with
  ENOSPC): the recorder stops with one ``error:`` line naming the failure and the messages lost
  after its last checkpoint, and the bag is readable with exactly the messages it reported.
"""
from __future__ import annotations

import os
import re
import resource
import shutil
import signal
import subprocess
import time

import pytest
from rosgraph import ROOT, executable
from std_msgs.msg import String

from emg_ankle_control.processes import Child
from emg_ankle_control.recordings import bag_messages
from emg_ankle_control.recordings import bagio

pytestmark = pytest.mark.timeout(120)
BAG = ROOT / 'bags' / 'seated'
FILE_SIZE_LIMIT = 600_000   # bytes, RLIMIT_FSIZE of the recorder ("the disk is full")


def _damage(bag, kind: str) -> None:
    mcap = next(bag.glob('*.mcap'))
    size = mcap.stat().st_size
    if kind == 'truncated':
        with open(mcap, 'r+b') as file:
            file.truncate(size // 2)
    elif kind == 'empty':
        mcap.write_bytes(b'')
    elif kind == 'no_metadata':
        (bag / 'metadata.yaml').unlink()
    else:   # overwritten: 4 KiB of a pattern in the middle of the data
        data = bytearray(mcap.read_bytes())
        data[size // 3:size // 3 + 4096] = bytes(range(256)) * 16
        mcap.write_bytes(bytes(data))


def _play(ros_graph, bag) -> subprocess.CompletedProcess:
    return ros_graph.run('emg_ankle_control', 'bag_play', str(bag), '--duration', '0.5',
                         '--wait-for-subscribers', '0', timeout=60)


@pytest.mark.parametrize('kind, words', [
    ('truncated', 'it may be truncated or damaged'),
    ('empty', 'seems to be empty'),
    ('no_metadata', 'metadata.yaml is missing'),
    ('overwritten', 'Chunk checksum mismatch'),
])
def test_damaged_bag_is_refused_by_bag_play(ros_graph, tmp_path, kind, words):
    bag = tmp_path / 'bag'
    shutil.copytree(BAG, bag)
    _damage(bag, kind)
    done = _play(ros_graph, bag)
    assert done.returncode == 2, done.stdout + done.stderr
    errors = done.stderr.strip().splitlines()
    assert len(errors) == 1 and errors[0].startswith(f'error: {bag}') and words in errors[0], \
        done.stderr
    assert 'bag_play:' not in done.stdout      # nothing was played


def _limit_file_size() -> None:
    """In the recorder's process: writes beyond the limit fail with EFBIG (no SIGXFSZ kill).

    The limit also keeps Fast DDS from making its shared-memory segments (it says so and falls
    back to UDP on loopback)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_SIZE_LIMIT, FILE_SIZE_LIMIT))


def test_full_disk_while_recording(ros_graph, tmp_path):
    bag = tmp_path / 'recording'
    log = tmp_path / 'bag_record.log'
    # preexec_fn sets the file size limit of the full disk under test
    child = Child.start('bag_record', [str(executable('emg_ankle_control', 'bag_record')),
                                       str(bag), '--topics', '/fill=std_msgs/msg/String',
                                       '--duration', '15'],
                        log, ros_graph.env, preexec_fn=_limit_file_size)
    recorder = child.process
    try:
        node = ros_graph.node('disk_filler')
        publisher = node.create_publisher(String, '/fill', 1000)
        deadline = time.monotonic() + 25
        # incompressible text (zstd halves hex): ~750 bytes on disk per message, a few seconds
        # of messages fill the "disk"; the recorder stops by itself
        payloads = [os.urandom(750).hex() for _ in range(4096)]
        published = 0
        while recorder.poll() is None and time.monotonic() < deadline:
            for _ in range(5 if publisher.get_subscription_count() else 0):
                publisher.publish(String(data=payloads[published % len(payloads)]))
                published += 1
            ros_graph.spin_for(0.002)
        status = recorder.wait(timeout=10)
    finally:
        child.stop()
    output = log.read_text()
    assert status == 2 and 'Traceback' not in output, output[-3000:]
    errors = [line for line in output.splitlines() if line.startswith('error:')]
    assert len(errors) == 1 and 'File too large' in errors[0], output[-2000:]
    reported = re.search(r'bag_record: /fill: (\d+) messages', output)
    lost = re.search(r'; (\d+) received after it were lost', errors[0])
    assert reported and lost, output[-2000:]
    saved = int(reported.group(1))
    assert 0 < saved and saved + int(lost.group(1)) <= published
    # the bag reads, with exactly the reported messages, in publication order, unchanged
    messages = list(bagio.iter_messages(bag))
    assert len(messages) == saved
    assert bagio.bag_info(bag).topics['/fill'] == ('std_msgs/msg/String', saved)
    texts = [bag_messages.typestore().deserialize_cdr(m.data, m.msgtype).data for m in messages]
    assert texts == [payloads[i % len(payloads)] for i in range(saved)]
