"""sim/record/mcap_bulk.py: its files are byte for byte the mcap library's Writer's for the same calls."""

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from iiwa_wipe.sim.record.mcap_bulk import BulkWriter

CODECS = {"lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD, "": CompressionType.NONE}


def _calls(seed: int, n: int):
    """A random file's calls: schemas, channels, metadata between message batches, payloads of 0-3000
    bytes (so chunks close mid-batch and at a batch's end), times out of order within a channel."""
    rng = np.random.default_rng(seed)
    batches = []
    for _ in range(4):
        m = int(rng.integers(0, n))
        channels = rng.integers(1, 4, m)
        times = rng.integers(0, 10**10, m)
        payloads = [rng.bytes(int(k)) for k in rng.integers(0, 3000, m)]
        batches.append((channels, times, payloads))
    return batches


def _library(batches, chunk_size, codec) -> bytes:
    out = io.BytesIO()
    w = Writer(out, chunk_size=chunk_size, compression=CODECS[codec],
               index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA)  # fmt: skip
    w.start(profile="", library="test")
    w.add_metadata("first", {"a": "1"})
    for k in range(2):
        w.register_schema(f"s{k}", "jsonschema", b"{}" * (k + 1))
    for k in range(3):
        w.register_channel(f"/c{k}", "json", 1 + k % 2)
    for b, (channels, times, payloads) in enumerate(batches):
        for c, t, p in zip(channels.tolist(), times.tolist(), payloads, strict=True):
            w.add_message(c, t, p, t)
        w.add_metadata(f"after {b}", {"b": str(b)})
    w.finish()
    return out.getvalue()


def _bulk(batches, chunk_size, codec) -> bytes:
    out = io.BytesIO()
    w = BulkWriter(out, chunk_size=chunk_size, compression=codec)
    w.start(profile="", library="test")
    w.add_metadata("first", {"a": "1"})
    for k in range(2):
        w.register_schema(f"s{k}", "jsonschema", b"{}" * (k + 1))
    for k in range(3):
        w.register_channel(f"/c{k}", "json", 1 + k % 2)
    for b, (channels, times, payloads) in enumerate(batches):
        w.add_messages(channels, times, payloads)
        w.add_metadata(f"after {b}", {"b": str(b)})
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("codec", list(CODECS))
@pytest.mark.parametrize(("seed", "n", "chunk_size"), [(0, 200, 4096), (1, 50, 100), (2, 300, 10**6), (3, 3, 1)])
def test_bulk_writer_is_the_library_writer(seed, n, chunk_size, codec):
    batches = _calls(seed, n)
    ours = _bulk(batches, chunk_size, codec)
    assert ours == _library(batches, chunk_size, codec)
    reader = make_reader(io.BytesIO(ours), validate_crcs=True)
    summary = reader.get_summary()
    assert summary.statistics.message_count == sum(len(b[2]) for b in batches)
    assert [m.data for _, _, m in reader.iter_messages(log_time_order=False)] == [p for b in batches for p in b[2]]


def test_bulk_writer_rejects_what_it_cannot_write():
    with pytest.raises(ValueError, match="unknown MCAP chunk compression 'bz2'"):
        BulkWriter(io.BytesIO(), chunk_size=1, compression="bz2")
    w = BulkWriter(io.BytesIO(), chunk_size=1)
    with pytest.raises(ValueError, match="2 payloads need 2 channel ids and 2 log times"):
        w.add_messages(np.array([1]), np.array([0, 1]), [b"a", b"b"])
