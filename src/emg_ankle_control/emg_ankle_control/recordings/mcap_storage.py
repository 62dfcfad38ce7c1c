"""rosbags' rosbag2 MCAP writer plus what a recorder needs: chunk CRCs, durable checkpoints.

rosbags (pinned in requirements.txt) writes MCAP chunks with ``uncompressed_crc = 0`` ("no CRC"),
so a reader cannot tell altered message bytes from good ones, and it keeps up to 1 MiB of
messages in memory before a chunk reaches the file. :class:`DurableWriter` is a
``rosbags.rosbag2.Writer`` whose MCAP storage

- writes the CRC-32 of every chunk (the MCAP specification's ``uncompressed_crc``; rosbags'
  reader, rosbag2's and the ``mcap`` tools all check it), so a damaged chunk is refused;
- ends the pending chunk and puts everything written so far on disk (flush + fsync) on
  :meth:`DurableWriter.checkpoint`, and remembers that state;
- after a write error (a full disk), :meth:`DurableWriter.close` rolls the bag back to the last
  checkpoint: the file is cut where the last durable chunk ended (which also frees the space of
  the half-written one), and the MCAP summary and ``metadata.yaml`` are written for exactly the
  messages of the durable chunks.

The state restored on rollback is rosbags' own bookkeeping (``Writer.counts``, its time range and
the MCAP writer's chunk index, statistics and time range), read from the pinned version.
"""
from __future__ import annotations

import os
from binascii import crc32
from collections import defaultdict
from dataclasses import dataclass
from io import BytesIO

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk

# offset of uncompressed_crc in a chunk record: opcode (1) + record length (8) + message start
# time, end time and uncompressed size (3 x 8)
CHUNK_CRC_OFFSET = 1 + 8 + 3 * 8


class ChunkCrcMcapWriter(McapWriter):
    """rosbags' MCAP storage writer, with the CRC-32 of every chunk filled in."""

    def close_chunk(self) -> None:
        crc = crc32(self.chunk.bio.getbuffer())
        start = self.bio.tell()
        super().close_chunk()
        end = self.bio.tell()
        self.bio.seek(start + CHUNK_CRC_OFFSET)
        self.bio.write(crc.to_bytes(4, byteorder='little'))
        self.bio.seek(end)


@dataclass(frozen=True)
class _Checkpoint:
    """What was on disk at a checkpoint: file size, chunk index entries, counts, time ranges."""

    file_size: int
    chunks: int
    channel_stats: dict[int, int]
    storage_times: tuple[int, int]
    counts: dict[int, int]
    times: tuple[int, int]


class DurableWriter(Writer):
    """A rosbag2 MCAP ``Writer`` with chunk CRCs, :meth:`checkpoint` and rollback on failure."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: ChunkCrcMcapWriter}

    def __init__(self, path, *, version: int):
        super().__init__(path, version=version, storage_plugin=StoragePlugin.MCAP)
        self._durable: _Checkpoint | None = None
        self.failed = False

    def open(self) -> None:
        super().open()
        self.checkpoint()

    def checkpoint(self) -> None:
        """End the pending chunk and make everything written so far durable (flush, fsync).

        ``OSError`` (a full disk) marks the writer failed: :meth:`close` then rolls back to the
        previous checkpoint."""
        storage = self.storage
        try:
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
            os.fsync(storage.bio.fileno())
        except OSError:
            self.failed = True
            raise
        self._durable = _Checkpoint(
            storage.bio.tell(), len(storage.chunks), dict(storage.channel_stats),
            (storage.message_start_time, storage.message_end_time), dict(self.counts),
            (self.min_timestamp, self.max_timestamp))

    def write(self, connection, timestamp: int, data) -> None:
        try:
            super().write(connection, timestamp, data)
        except OSError:
            self.failed = True
            raise

    @property
    def durable_counts(self) -> dict[int, int]:
        """Messages per connection id in the durable chunks (all of them once closed)."""
        if self._durable is None:
            return dict(self.counts)
        return {cid: self._durable.counts.get(cid, 0) for cid in self.counts}

    def close(self) -> None:
        """Write the summary and ``metadata.yaml``; after a failure, of the last checkpoint."""
        if self.failed:
            self._roll_back()
        super().close()
        self._durable = None

    def _roll_back(self) -> None:
        storage, durable = self.storage, self._durable
        try:
            storage.bio.close()     # drops what the failed writes left in the buffer
        except OSError:
            pass
        storage.bio = open(storage.path, 'r+b')
        storage.bio.truncate(durable.file_size)
        storage.bio.seek(durable.file_size)
        del storage.chunks[durable.chunks:]
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        storage.channel_stats = {cid: durable.channel_stats.get(cid, 0)
                                 for cid in storage.channel_stats}
        storage.message_start_time, storage.message_end_time = durable.storage_times
        self.counts = {cid: durable.counts.get(cid, 0) for cid in self.counts}
        self.min_timestamp, self.max_timestamp = durable.times
        self.failed = False
