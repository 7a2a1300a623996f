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


def _write(w, batches, add_batch) -> None:
    """The same calls on either writer: `add_batch(channels, times, payloads)` adds a batch its way."""
    w.start(profile="", library="test")
    w.add_metadata("first", {"a": "1"})
    for k in range(2):
        w.register_schema(f"s{k}", "jsonschema", b"{}" * (k + 1))
    for k in range(3):
        w.register_channel(f"/c{k}", "json", 1 + k % 2)
    for b, batch in enumerate(batches):
        add_batch(*batch)
        w.add_metadata(f"after {b}", {"b": str(b)})
    w.finish()


def _library(batches, chunk_size, codec) -> bytes:
    out = io.BytesIO()
    w = Writer(out, chunk_size=chunk_size, compression=CODECS[codec],
               index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA)  # fmt: skip

    def one_at_a_time(channels, times, payloads):
        for c, t, p in zip(channels.tolist(), times.tolist(), payloads, strict=True):
            w.add_message(c, t, p, t)

    _write(w, batches, one_at_a_time)
    return out.getvalue()


def _bulk(batches, chunk_size, codec) -> bytes:
    out = io.BytesIO()
    w = BulkWriter(out, chunk_size=chunk_size, compression=codec)
    _write(w, batches, w.add_messages)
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


def _frame_transforms_by_field(times_ns, pos, quat, parents, children):
    """The writer before issue 31: one FrameTransforms refilled field by field, a row at a time."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    msg = FrameTransforms()
    slots = [msg.transforms.add(parent_frame_id=p, child_frame_id=c) for p, c in zip(parents, children, strict=True)]
    out = []
    for k, ns in enumerate(times_ns.tolist()):
        sec, nanos = divmod(ns, 1_000_000_000)
        for b, tf in enumerate(slots):
            tf.timestamp.seconds, tf.timestamp.nanos = sec, nanos
            tf.translation.x, tf.translation.y, tf.translation.z = pos[k, b].tolist()
            tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z = quat[k, b].tolist()
        out.append(msg.SerializeToString())
    return out


def _joint_states_by_field(times_ns, joints, position, velocity):
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates

    msg = JointStates()
    slots = [msg.joints.add(name=name) for name in joints]
    out = []
    for k, ns in enumerate(times_ns.tolist()):
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(ns, 1_000_000_000)
        for j, joint in enumerate(slots):
            joint.position = float(position[k, j])
            if velocity is not None:
                joint.velocity = float(velocity[k, j])
        out.append(msg.SerializeToString())
    return out


def _poses_with_edges(rng, k, b):
    """Random values with the cases a layout must not miss: +0.0 (left out), -0.0 (written), NaN,
    and times at 0, on whole seconds, below 128 ns past 2^28 ns (every nanos varint length) and at 300 s."""
    values = rng.normal(size=(k, b, 7))
    values[rng.random((k, b, 7)) < 0.02] = 0.0
    values[rng.random((k, b, 7)) < 0.02] = -0.0
    values[rng.random((k, b, 7)) < 0.01] = np.nan
    times = np.sort(rng.integers(0, 3 * 10**9, k))
    times[:5] = [0, 5, 10**9, 2 * 10**9 + 300_000_000, 300 * 10**9 + 1]  # 300 s: a 2-byte varint
    return np.sort(times), values


def test_frame_transforms_messages_are_protobufs():
    from iiwa_wipe.sim.record.protobuf import frame_transforms_messages

    rng = np.random.default_rng(7)
    times, values = _poses_with_edges(rng, 300, 5)
    parents, children = (
        ["world", "a", "a", "b/c", "x" * 200],
        ["a", "a/b", "b/c", "d", "e"],
    )  # a long id: 2-byte lengths
    pos, quat = values[..., :3], values[..., 3:]
    ours = frame_transforms_messages(times, pos, quat, parents, children)
    assert ours == _frame_transforms_by_field(times, pos, quat, parents, children)


@pytest.mark.parametrize("with_velocity", [False, True])
def test_joint_states_messages_are_protobufs(with_velocity):
    from iiwa_wipe.sim.record.protobuf import joint_states_messages

    rng = np.random.default_rng(8)
    times, values = _poses_with_edges(rng, 300, 7)
    joints = [f"iiwa/joint_{j}" for j in range(7)]
    velocity = values[..., 1] if with_velocity else None
    ours = joint_states_messages(times, joints, values[..., 0], velocity)
    assert ours == _joint_states_by_field(times, joints, values[..., 0], velocity)


def test_repeated_points_merge_as_the_points_filled_one_by_one():
    """/scene's triangle meshes: the points merged from repeated_points' bytes serialise as protobuf's
    fill point by point (the writer before), +0.0 left out and -0.0 and NaN kept."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    from iiwa_wipe.sim.record.protobuf import repeated_points

    rng = np.random.default_rng(9)
    _, values = _poses_with_edges(rng, 200, 3)
    points = values[..., :3].reshape(-1, 3)
    by_point, merged = SceneUpdate(), SceneUpdate()
    for update in (by_point, merged):
        tri = update.entities.add(id="mesh").triangles.add()
        tri.pose.position.x, tri.color.r = 1.5, 0.25  # fields before and after the points
    for p in points:
        q = by_point.entities[0].triangles[0].points.add()
        q.x, q.y, q.z = map(float, p)
    merged.entities[0].triangles[0].MergeFromString(repeated_points(2, points))
    assert merged.SerializeToString() == by_point.SerializeToString()
    assert len(merged.entities[0].triangles[0].points) == len(points)
    # a field number past 15 takes a 2-byte key: key, length, then the point's fields
    assert repeated_points(16, np.array([[1.0, 0.0, 2.0]])) == b"\x82\x01\x12\x09" + np.float64(1.0).tobytes() + (
        b"\x19" + np.float64(2.0).tobytes()
    )


def test_the_encoders_refuse_what_they_would_write_wrong():
    from iiwa_wipe.sim.record.protobuf import frame_transforms_messages, joint_states_messages

    pos, quat = np.ones((1, 1, 3)), np.ones((1, 1, 4))
    with pytest.raises(ValueError, match="a negative log time"):
        frame_transforms_messages(np.array([-1]), pos, quat, ["world"], ["a"])
    with pytest.raises(ValueError, match="an empty frame id"):
        frame_transforms_messages(np.array([0]), pos, quat, ["world"], [""])
    with pytest.raises(ValueError, match="frame ids this long are not written"):
        frame_transforms_messages(np.array([0]), pos, quat, ["world"], ["x" * 20_000])
    with pytest.raises(ValueError, match="an empty joint name"):
        joint_states_messages(np.array([0]), [""], np.ones((1, 1)))
