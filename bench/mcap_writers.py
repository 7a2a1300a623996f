"""The MCAP writer's cost, split, and the writers and codecs side by side (issue 31, item 3).

One Table I trial's trial.mcap is written by `write_trial_mcap` as it is (message preparation and
sim/record/mcap_bulk.py's BulkWriter). Its schemas, channels and messages, captured once, are then
written again by each writer alone, with the same 256 kB chunks and no message indexes:
- `mcap` library, per message: the `mcap` library's `Writer.add_message` a message (the writer before
  issue 31), LZ4;
- BulkWriter with each chunk codec: LZ4 (the default), zstd at levels 1 and 3, none;
- the Foxglove SDK's MCAP writer (`foxglove-sdk`, where it is installed: it is not in the lock), LZ4.
Every file's messages are checked equal to `write_trial_mcap`'s (topic, log time and bytes, in log-time
order: what tests/golden hashes), and the library's and BulkWriter's LZ4 files equal byte for byte.

    .venv/bin/python bench/mcap_writers.py [--rounds 7]

Prints, per writer, the median and range over the rounds (ms a trial) and the file's size, the trial's
loop time, and `preparation_share`: the share of write_trial_mcap's time spent making the messages.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import statistics
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.sim.record import mcap_write
from iiwa_wipe.sim.record.mcap_bulk import BulkWriter
from iiwa_wipe.sim.trial.loop import run_trial

CHUNK = mcap_write.CHUNK_BYTES


def digest(data: bytes) -> str:
    """The hash tests/golden takes of a trial.mcap: every message's topic, log time and bytes, in order."""
    h = hashlib.sha256()
    for _, channel, message in make_reader(io.BytesIO(data)).iter_messages(log_time_order=True):
        h.update(channel.topic.encode() + message.log_time.to_bytes(8, "little") + message.data)
    return h.hexdigest()


class Capture(BulkWriter):
    """BulkWriter, noting every metadata record, schema, channel and message batch it is given, in order."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = []

    def add_metadata(self, name, data):
        self.calls.append(("metadata", name, data))
        super().add_metadata(name, data)

    def register_schema(self, name, encoding, data):
        self.calls.append(("schema", name, encoding, data))
        return super().register_schema(name, encoding, data)

    def register_channel(self, topic, message_encoding, schema_id):
        self.calls.append(("channel", topic, message_encoding, schema_id))
        return super().register_channel(topic, message_encoding, schema_id)

    def add_messages(self, channel_ids, log_times, payloads):
        self.calls.append(("messages", channel_ids.tolist(), log_times.tolist(), [bytes(p) for p in payloads]))
        super().add_messages(channel_ids, log_times, payloads)


def with_library(calls) -> bytes:
    out = io.BytesIO()
    w = Writer(out, compression=CompressionType.LZ4, chunk_size=CHUNK,
               index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA)  # fmt: skip
    w.start(profile="", library="iiwa-wipe")
    for kind, *args in calls:
        if kind == "messages":
            put = w.add_message
            for cid, t, data in zip(*args, strict=True):
                put(cid, t, data, t)
        else:
            {"metadata": w.add_metadata, "schema": w.register_schema, "channel": w.register_channel}[kind](*args)
    w.finish()
    return out.getvalue()


def with_bulk(calls, codec: str, level: int | None = None) -> bytes:
    import numpy as np

    out = io.BytesIO()
    w = BulkWriter(out, chunk_size=CHUNK, compression=codec, level=level)
    w.start(profile="", library="iiwa-wipe")
    for kind, *args in calls:
        if kind == "messages":
            w.add_messages(np.array(args[0]), np.array(args[1]), args[2])
        else:
            {"metadata": w.add_metadata, "schema": w.register_schema, "channel": w.register_channel}[kind](*args)
    w.finish()
    return out.getvalue()


def with_foxglove_sdk(calls, path: Path) -> bytes:
    import foxglove
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    ctx = foxglove.Context()
    options = MCAPWriteOptions(compression=MCAPCompression.Lz4, chunk_size=CHUNK, emit_message_indexes=False)
    writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=ctx, writer_options=options)
    schemas, channels = [], {}
    for kind, *args in calls:
        if kind == "schema":
            schemas.append(foxglove.Schema(name=args[0], encoding=args[1], data=args[2]))
        elif kind == "channel":
            topic, encoding, sid = args
            cid = len(channels) + 1
            channels[cid] = foxglove.Channel(topic, message_encoding=encoding, schema=schemas[sid - 1], context=ctx).log
        elif kind == "messages":
            for cid, t, data in zip(*args, strict=True):
                channels[cid](data, log_time=t)
    writer.close()
    return path.read_bytes()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    result = run_trial(load_campaign("table1").trial_config("metal_tool_on_plate", 0))
    tmp = Path(tempfile.mkdtemp())
    captured = []
    real = mcap_write.BulkWriter
    mcap_write.BulkWriter = lambda *a, **k: captured.append(Capture(*a, **k)) or captured[-1]
    try:
        mcap_write.write_trial_mcap(tmp / "ours.mcap", result)
    finally:
        mcap_write.BulkWriter = real
    calls = captured[0].calls
    writers = {
        "write_trial_mcap (as it is)": lambda: mcap_write.write_trial_mcap(tmp / "ours.mcap", result).read_bytes(),
        "mcap library, per message, lz4": lambda: with_library(calls),
        "BulkWriter, lz4": lambda: with_bulk(calls, "lz4"),
        "BulkWriter, zstd level 1": lambda: with_bulk(calls, "zstd", 1),
        "BulkWriter, zstd level 3": lambda: with_bulk(calls, "zstd", 3),
        "BulkWriter, no compression": lambda: with_bulk(calls, ""),
    }
    try:
        import foxglove  # noqa: F401 - optional: not in the lock

        writers["foxglove-sdk, lz4"] = lambda: with_foxglove_sdk(calls, tmp / "foxglove.mcap")
    except ImportError:
        print("foxglove-sdk is not installed: pip install foxglove-sdk to compare it")
    times = {name: [] for name in writers}
    files = {}
    for _ in range(args.rounds):
        for name, write in writers.items():
            start = time.perf_counter()
            files[name] = write()
            times[name].append(time.perf_counter() - start)
    messages = sum(len(c[1]) for c in calls if c[0] == "messages")
    print(f"one Table I trial: {result.control.time_s.size} ticks, {messages} messages, "
          f"loop {result.loop_s * 1e3:.0f} ms")  # fmt: skip
    reference = digest(files["write_trial_mcap (as it is)"])
    for name, ts in times.items():
        same = "same messages" if digest(files[name]) == reference else "MESSAGES DIFFER"
        print(f"  {name:32s} {statistics.median(ts) * 1e3:6.1f} ms (range {min(ts) * 1e3:.1f}-{max(ts) * 1e3:.1f}), "
              f"{len(files[name]) / 1e6:.2f} MB; {same}")  # fmt: skip
    identical = files["mcap library, per message, lz4"] == files["BulkWriter, lz4"]
    print(f"the library's file and BulkWriter's, byte for byte: {'identical' if identical else 'DIFFERENT'}")
    ours, bulk = (statistics.median(times[k]) for k in ("write_trial_mcap (as it is)", "BulkWriter, lz4"))
    library = statistics.median(times["mcap library, per message, lz4"])
    print(f"bulk_over_library: {bulk / library:.2f}")
    print(f"preparation_share: {1 - bulk / ours:.2f} (of write_trial_mcap's time, making the messages)")
    if "foxglove-sdk, lz4" in times:
        print(f"foxglove_over_mcap_library: {statistics.median(times['foxglove-sdk, lz4']) / library:.2f}")


if __name__ == "__main__":
    main()
