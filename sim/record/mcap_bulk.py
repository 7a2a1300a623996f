"""An MCAP writer for messages given in bulk, column-wise (issue 31, item 3).

The `mcap` library's `Writer.add_message` costs about 5 µs of Python a message (a `Message` object, six
`struct.pack` calls, its statistics and its chunk's index); a trial's file holds about 2 000 messages.
`BulkWriter.add_messages` takes the channel ids and log times as arrays and the payloads as a list:
every Message record's 31-byte header (opcode, length, channel, sequence, log and publish times) is one
row of a packed numpy array, and a chunk's records are one `bytes.join` of those rows and the payloads.
Every other record (Header, Schema, Channel, Metadata, Chunk, ChunkIndex, Statistics, MetadataIndex,
SummaryOffset, Footer) is the library's own `mcap.records` class, written by its `RecordBuilder`.

The file is byte for byte what `mcap.writer.Writer(stream, chunk_size=..., compression=...,
index_types=CHUNK | ATTACHMENT | METADATA)` writes for the same calls in the same order
(tests/test_mcap_bulk.py compares them): schemas and channels go into the chunk under way, a chunk is
closed after the first message that takes it past `chunk_size`, metadata goes straight to the file, and
the summary repeats the schemas and channels and holds the statistics, the chunk, attachment and metadata
indexes and their offsets. No per-message index records are written (readers seek by chunk).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import BinaryIO

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

# A Message record's fixed part: opcode, record length, channel id, sequence, log time, publish time.
_HEADER = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                    ("log_time", "<u8"), ("publish_time", "<u8")])  # fmt: skip
_HEADER_BYTES = _HEADER.itemsize  # 31: 9 of the record's own header, 22 of the message's fixed fields
COMPRESSIONS = ("lz4", "zstd", "")


def _compress(codec: str, data: bytes, level: int | None) -> bytes:
    if codec == "lz4":
        return lz4.frame.compress(data) if level is None else lz4.frame.compress(data, compression_level=level)
    if codec == "zstd":
        return zstandard.compress(data) if level is None else zstandard.compress(data, level)
    return data


def _encode(*records) -> bytes:
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class BulkWriter:
    """Writes one MCAP file to a binary stream: `start`, then schemas, channels, metadata and messages in
    file order, then `finish` (which does not close the stream)."""

    def __init__(self, stream: BinaryIO, *, chunk_size: int, compression: str = "lz4", level: int | None = None):
        if compression not in COMPRESSIONS:
            raise ValueError(f"unknown MCAP chunk compression {compression!r}: one of {COMPRESSIONS}")
        self._stream, self._chunk_size, self._compression, self._level = stream, chunk_size, compression, level
        self._offset = 0  # bytes written to the stream so far
        self._pending: list[bytes] = []  # the chunk under way: its records, in order
        self._pending_size = 0
        self._pending_messages = 0
        self._chunk_start = self._chunk_end = 0  # its messages' earliest and latest log times
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}  # in the order each channel's first message came
        self._message_count = self._metadata_count = self._chunk_count = 0
        self._start_time = self._end_time = 0

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def _add_to_chunk(self, data: bytes) -> None:
        self._pending.append(data)
        self._pending_size += len(data)

    def start(self, profile: str = "", library: str = "") -> None:
        self._write(MCAP0_MAGIC + _encode(Header(profile, library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._add_to_chunk(_encode(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata={}
        )
        self._channels.append(channel)
        self._add_to_chunk(_encode(channel))
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _encode(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(record), name=name))
        self._metadata_count += 1
        self._write(record)

    def add_messages(
        self,
        channel_ids: np.ndarray,
        log_times: np.ndarray,
        payloads: Sequence[bytes | memoryview],
    ) -> None:
        """Messages in file order: `channel_ids[i]`, `log_times[i]` (ns) and `payloads[i]` are the i-th's;
        each one's publish time is its log time and its sequence number 0 (as a trial's file has them)."""
        n = len(payloads)
        if n == 0:
            return
        channel_ids = np.asarray(channel_ids, dtype=np.int64)
        log_times = np.asarray(log_times, dtype=np.int64)
        if channel_ids.shape != (n,) or log_times.shape != (n,):
            raise ValueError(f"{n} payloads need {n} channel ids and {n} log times")
        sizes = np.fromiter(map(len, payloads), dtype=np.int64, count=n)
        header = np.zeros(n, dtype=_HEADER)
        header["op"] = Opcode.MESSAGE
        header["length"] = 22 + sizes
        header["channel"] = channel_ids
        header["log_time"] = log_times
        header["publish_time"] = log_times
        rows = memoryview(header.tobytes())
        parts: list = [None] * (2 * n)
        parts[0::2] = [rows[i : i + _HEADER_BYTES] for i in range(0, n * _HEADER_BYTES, _HEADER_BYTES)]
        parts[1::2] = payloads

        ids, first = np.unique(channel_ids, return_index=True)
        counts = np.bincount(channel_ids, minlength=int(ids.max()) + 1)
        for cid in ids[np.argsort(first)].tolist():
            self._channel_counts[cid] = self._channel_counts.get(cid, 0) + int(counts[cid])
        low, high = int(log_times.min()), int(log_times.max())
        self._start_time = low if self._message_count == 0 else min(self._start_time, low)
        self._end_time = max(self._end_time, high)
        self._message_count += n

        # The chunk closes after the first message that takes it past chunk_size (as the library's does).
        ends = np.cumsum(sizes + _HEADER_BYTES)  # bytes of messages [0, i] together
        i = 0
        while i < n:
            done = int(ends[i - 1]) if i else 0
            last = max(i, int(np.searchsorted(ends, self._chunk_size - self._pending_size + done, side="right")))
            stop = min(last + 1, n)  # messages [i, stop) join the chunk; it is full when last < n
            times = log_times[i:stop]
            low, high = int(times.min()), int(times.max())
            self._chunk_start = low if self._pending_messages == 0 else min(self._chunk_start, low)
            self._chunk_end = max(self._chunk_end, high)
            self._pending_messages += stop - i
            self._add_to_chunk(b"".join(parts[2 * i : 2 * stop]))
            if last < n:
                self._close_chunk()
            i = stop

    def _close_chunk(self) -> None:
        if self._pending_messages == 0:
            return
        data = b"".join(self._pending)
        compressed = _compress(self._compression, data, self._level)
        chunk = Chunk(
            compression=self._compression,
            data=compressed,
            message_start_time=self._chunk_start,
            message_end_time=self._chunk_end,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        record = _encode(chunk)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=self._offset,
                chunk_length=len(record),
                message_index_offsets={},
                message_index_length=0,
                compression=chunk.compression,
                compressed_size=len(compressed),
                uncompressed_size=chunk.uncompressed_size,
            )
        )
        self._chunk_count += 1
        self._write(record)
        self._pending, self._pending_size, self._pending_messages = [], 0, 0
        self._chunk_start = self._chunk_end = 0

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer."""
        self._close_chunk()
        self._write(_encode(DataEnd(0)))
        summary_start = self._offset
        statistics = Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=self._metadata_count,
            chunk_count=self._chunk_count,
            message_start_time=self._start_time,
            message_end_time=self._end_time,
            channel_message_counts=self._channel_counts,
        )
        groups = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        summary, offsets = b"", []
        for opcode, records in groups:
            data = _encode(*records)
            start = summary_start + len(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=start, group_length=len(data)))
            summary += data
        offset_start = summary_start + len(summary)
        summary += _encode(*offsets)
        footer = Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=0)
        crc = zlib.crc32(summary)
        footer.summary_crc = zlib.crc32(_encode(footer)[: 1 + 8 + 8 + 8], crc)  # the footer up to its CRC
        self._write(summary + _encode(footer) + MCAP0_MAGIC)
