"""The MCAP writer's cost, split, and two writers side by side (issue 31, item 3): one trial's trial.mcap
written by `write_trial_mcap` as it is (the `mcap` library's Writer), then the same messages, captured
once, written by the `mcap` library alone and by the Foxglove SDK's MCAP writer (`foxglove-sdk`, where
it is installed: it is not in the lock), each with the same chunk size, LZ4 and no message indexes. The
three files' messages are checked equal (topic, log time and bytes, in log-time order: what
tests/golden hashes), so a faster writer is known to log the same.

    .venv/bin/python bench/mcap_writers.py [--rounds 7]

Prints, per writer, the median and range over the rounds (ms a trial), and the share of
`write_trial_mcap`'s time that the library's per-message work is.
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from iiwa_wipe.experiments.campaign import load_campaign
from iiwa_wipe.sim.record import mcap_write
from iiwa_wipe.sim.trial.loop import run_trial

CHUNK = 256 * 1024


def digest(path: Path) -> str:
    """The hash tests/golden takes of a trial.mcap: every message's topic, log time and bytes, in order."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            h.update(channel.topic.encode() + message.log_time.to_bytes(8, "little") + message.data)
    return h.hexdigest()


class Recorder(Writer):
    """The mcap library's Writer, noting every schema, channel and message it is given."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.schemas, self.channels, self.messages = {}, {}, []

    def register_schema(self, name, encoding, data):
        sid = super().register_schema(name, encoding, data)
        self.schemas[sid] = (name, encoding, data)
        return sid

    def register_channel(self, topic, message_encoding, schema_id, metadata=None):
        cid = super().register_channel(topic, message_encoding, schema_id)
        self.channels[cid] = (topic, message_encoding, schema_id)
        return cid

    def add_message(self, channel_id, log_time, data, publish_time, sequence=0):
        self.messages.append((channel_id, log_time, data))
        super().add_message(channel_id, log_time, data, publish_time, sequence)


def with_mcap_library(path: Path, rec: Recorder) -> None:
    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.LZ4, chunk_size=CHUNK,
                   index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA)  # fmt: skip
        w.start(profile="", library="bench")
        sids = {sid: w.register_schema(*s) for sid, s in rec.schemas.items()}
        cids = {cid: w.register_channel(t, e, sids.get(s, 0)) for cid, (t, e, s) in rec.channels.items()}
        put = w.add_message
        for cid, t, data in rec.messages:
            put(cids[cid], t, data, t)
        w.finish()


def with_foxglove_sdk(path: Path, rec: Recorder) -> None:
    import foxglove
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    ctx = foxglove.Context()
    options = MCAPWriteOptions(compression=MCAPCompression.Lz4, chunk_size=CHUNK, emit_message_indexes=False)
    writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=ctx, writer_options=options)
    channels = {}
    for cid, (topic, encoding, sid) in rec.channels.items():
        name, schema_encoding, data = rec.schemas[sid]
        schema = foxglove.Schema(name=name, encoding=schema_encoding, data=data)
        channels[cid] = foxglove.Channel(topic, message_encoding=encoding, schema=schema, context=ctx).log
    for cid, t, data in rec.messages:
        channels[cid](data, log_time=t)
    writer.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    result = run_trial(load_campaign("table1").trial_config("metal_tool_on_plate", 0))
    tmp = Path(tempfile.mkdtemp())
    recorders = []
    real = mcap_write.Writer
    mcap_write.Writer = lambda *a, **k: recorders.append(Recorder(*a, **k)) or recorders[-1]
    try:
        mcap_write.write_trial_mcap(tmp / "ours.mcap", result)
    finally:
        mcap_write.Writer = real
    rec = recorders[0]
    writers = {"write_trial_mcap (as it is)": lambda p: mcap_write.write_trial_mcap(p, result),
               "mcap library, messages only": lambda p: with_mcap_library(p, rec)}  # fmt: skip
    try:
        import foxglove  # noqa: F401 - optional: not in the lock

        writers["foxglove-sdk, messages only"] = lambda p: with_foxglove_sdk(p, rec)
    except ImportError:
        print("foxglove-sdk is not installed: pip install foxglove-sdk to compare it")
    times = {name: [] for name in writers}
    for r in range(args.rounds):
        for i, (name, write) in enumerate(writers.items()):
            start = time.perf_counter()
            write(tmp / f"{i}-{r}.mcap")
            times[name].append(time.perf_counter() - start)
    hashes = {name: digest(tmp / f"{i}-0.mcap") for i, name in enumerate(writers)}
    print(f"one Table I trial: {result.control.time_s.size} ticks, {len(rec.messages)} messages, "
          f"loop {result.loop_s * 1e3:.0f} ms")  # fmt: skip
    for name, ts in times.items():
        same = "same messages" if hashes[name] == hashes["write_trial_mcap (as it is)"] else "MESSAGES DIFFER"
        print(f"  {name:30s} {statistics.median(ts) * 1e3:6.1f} ms (range {min(ts) * 1e3:.1f}-{max(ts) * 1e3:.1f}); "
              f"{same}")  # fmt: skip
    ours, library = (statistics.median(times[k]) for k in list(writers)[:2])
    print(f"library_share_of_writer: {library / ours:.2f}")
    if "foxglove-sdk, messages only" in times:
        print(f"foxglove_over_mcap_library: {statistics.median(times['foxglove-sdk, messages only']) / library:.2f}")


if __name__ == "__main__":
    main()
