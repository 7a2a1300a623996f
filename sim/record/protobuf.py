"""The packed protobuf messages (/physics/samples, /control/tick): a varint codec and the block
encoders, written by hand because the fields are numpy arrays, packed, many per message."""

from __future__ import annotations

import functools

import numpy as np

from iiwa_wipe.sim.result import JOINTS


@functools.cache
def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if not n:
            out.append(b)
            return bytes(out)
        out.append(b | 0x80)


def _read_varint(data: bytes, i: int) -> tuple[int, int]:
    shift = n = 0
    while True:
        if i >= len(data):
            raise ValueError("truncated varint in a packed message")
        b = data[i]
        i += 1
        n |= (b & 0x7F) << shift
        if not b & 0x80:
            return n, i
        shift += 7


def _constant(data: bytes, *rows: int) -> np.ndarray:
    """The same bytes in every row: `data` broadcast to (*rows, len(data)), a read-only view."""
    return np.broadcast_to(np.frombuffer(data, dtype=np.uint8), (*rows, len(data)))


def encode_packed(arrays: list[np.ndarray]) -> bytes:
    parts = []
    for number, a in enumerate(arrays, start=1):
        raw = np.ascontiguousarray(a, dtype="<f8").tobytes()
        parts += [_varint((number << 3) | 2), _varint(len(raw)), raw]
    return b"".join(parts)


class PackedBlocks:
    """`encode_packed` of row ranges of the same arrays, one message per range: each array's bytes are
    made once, and a message joins slices of them (the same bytes as encode_packed of the slices)."""

    def __init__(self, arrays: list[np.ndarray | None]) -> None:
        """`arrays` in field order; a None is a field this message leaves out (an optional signal: its
        number is kept, so that the fields after it keep theirs)."""
        self.fields = []
        for number, a in enumerate(arrays, start=1):
            if a is None:
                continue
            a = np.ascontiguousarray(a, dtype="<f8")
            row_bytes = 8 * (a.shape[1] if a.ndim > 1 else 1)
            self.fields.append((_varint((number << 3) | 2), memoryview(a.tobytes()), row_bytes))

    def message(self, start: int, stop: int) -> bytes:
        parts = []
        for key, raw, row_bytes in self.fields:
            piece = raw[start * row_bytes : stop * row_bytes]
            parts += (key, _varint(len(piece)), piece)
        return b"".join(parts)


class TickMessages:
    """One message a row of the same arrays (iiwa_wipe.ControlTick): a width-1 field is a plain double
    (wire type 1, 8 bytes), a wider one a packed repeated double. Every row has the same layout, so all
    the messages are made at once, as the rows of one byte table (a field's key and length, then its
    row's doubles, field after field)."""

    def __init__(self, arrays: list[np.ndarray]) -> None:
        n = len(arrays[0])
        columns = []
        for number, a in enumerate(arrays, start=1):
            scalar = np.ndim(a) == 1
            a = np.ascontiguousarray(a, dtype="<f8").reshape(n, -1)
            prefix = _varint((number << 3) | (1 if scalar else 2)) + (b"" if scalar else _varint(8 * a.shape[1]))
            columns += [_constant(prefix, n), a.view(np.uint8)]
        table = np.concatenate(columns, axis=1)
        self.row_bytes = table.shape[1]
        self.raw = memoryview(table.tobytes())

    def messages(self, start: int, stop: int) -> list[memoryview]:
        """Rows [start, stop)'s messages (the rows that exist)."""
        size, raw = self.row_bytes, self.raw
        return [raw[i : i + size] for i in range(start * size, min(stop * size, len(raw)), size)]


def decode_packed(data: bytes, fields: tuple) -> dict[str, np.ndarray]:
    """A packed message's fields; a JOINTS-wide field comes back flat (its width is the arm's, which the
    caller knows from the trial's config)."""
    out, i = {}, 0
    while i < len(data):
        key, i = _read_varint(data, i)
        number, wire = key >> 3, key & 7
        if wire == 1:  # a plain double (iiwa_wipe.ControlTick's scalars)
            length = 8
        elif wire == 2:
            length, i = _read_varint(data, i)
        else:
            length = -1
        if wire not in (1, 2) or not 1 <= number <= len(fields) or i + length > len(data) or length % 8:
            raise ValueError(f"malformed packed message (field {number}, wire type {wire}, {length} bytes)")
        name, width = fields[number - 1]
        values = np.frombuffer(data[i : i + length], dtype="<f8")
        out[name] = values.reshape(-1, width) if width != JOINTS and width > 1 else values
        i += length
    return out


def _timestamps(times_ns: np.ndarray) -> list[bytes]:
    """Each time's google.protobuf.Timestamp message body: seconds (field 1) and nanos (field 2) as
    varints, a zero left out (proto3). A trial's times are never negative (an int64 below zero is a
    10-byte varint, which this does not write)."""
    if times_ns.size and times_ns.min() < 0:
        raise ValueError(f"a negative log time ({int(times_ns.min())} ns) in a trial's file")
    out = []
    for ns in times_ns.tolist():
        sec, nanos = divmod(ns, 1_000_000_000)
        out.append((b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nanos) if nanos else b""))
    return out


def _rows_by_stamp(stamps: list[bytes], build) -> list[bytes]:
    """One message a row: `build(stamp_length, row_indices, stamp_bytes)` makes, for the rows whose
    Timestamp has the same length, a (rows, width) byte table and its (rows, width) mask of the bytes
    that are written (a proto3 field at its default is left out); a row's message is its kept bytes."""
    out: list = [None] * len(stamps)
    lengths = np.fromiter(map(len, stamps), dtype=np.int64, count=len(stamps))
    for length in np.unique(lengths).tolist():
        group = np.flatnonzero(lengths == length)
        ts = np.frombuffer(b"".join(stamps[i] for i in group.tolist()), dtype=np.uint8).reshape(group.size, length)
        table, keep = build(length, group, ts)
        raw = table[keep].tobytes()
        ends = np.cumsum(keep.sum(axis=1)).tolist()
        for i, start, end in zip(group.tolist(), [0, *ends[:-1]], ends, strict=True):
            out[i] = raw[start:end]
    return out


def _doubles(values: np.ndarray, tags: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(K, ..., n) implicit-presence doubles as (K, ..., 9n) bytes, each one's key (`tags[i]`, wire type
    1) and its 8 bytes, and the (K, ..., 9n) mask that leaves out a +0.0 (proto3's default)."""
    shape = values.shape
    values = np.ascontiguousarray(values, dtype="<f8")
    out = np.empty((*shape, 9), dtype=np.uint8)
    out[..., 0] = np.frombuffer(tags, dtype=np.uint8)
    out[..., 1:] = values.view(np.uint8).reshape(*shape, 8)
    written = values.view(np.uint64) != 0  # +0.0 is the one double whose bits are all zero
    keep = np.broadcast_to(written[..., None], out.shape)
    return out.reshape(*shape[:-1], 9 * shape[-1]), keep.reshape(*shape[:-1], 9 * shape[-1])


def _length_varint(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths below 2^14 as 2-byte varint cells (K, B, 2) and the mask keeping the second byte only
    where the length needs it."""
    if n.size and n.max() >= 1 << 14:
        raise ValueError(f"a /tf entry of {int(n.max())} bytes: frame ids this long are not written")
    cells = np.stack([(n & 0x7F) | np.where(n >= 0x80, 0x80, 0), n >> 7], axis=-1).astype(np.uint8)
    keep = np.stack([np.ones_like(n, dtype=bool), n >= 0x80], axis=-1)
    return cells, keep


def frame_transforms_messages(times_ns, pos, quat, parents: list[str], children: list[str]) -> list[bytes]:
    """foxglove.FrameTransforms, serialised, one a row: row k holds a FrameTransform per body b (its
    timestamp times_ns[k], parent and child frame ids, translation pos[k, b], rotation quat[k, b] wxyz).
    The same bytes as protobuf's SerializeToString of the message filled field by field: its
    submessages are all set, so all written; a double at +0.0 and an integer at 0 are left out (proto3's
    implicit presence); a frame id is never empty (body_tree names the root's parent 'world')."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    stamps = _timestamps(times_ns)
    ids = []
    for parent, child in zip(parents, children, strict=True):
        if not parent or not child:
            raise ValueError(f"an empty frame id in /tf ({parent!r} -> {child!r})")
        p, c = parent.encode(), child.encode()
        ids.append(b"\x12" + _varint(len(p)) + p + b"\x1a" + _varint(len(c)) + c)
    # The frame ids, body by body, as one padded (B, longest) byte block and its mask.
    width = max(map(len, ids))
    id_cells = np.zeros((len(ids), width), dtype=np.uint8)
    id_keep = np.zeros((len(ids), width), dtype=bool)
    for b, data in enumerate(ids):
        id_cells[b, : len(data)], id_keep[b, : len(data)] = np.frombuffer(data, dtype=np.uint8), True
    id_len = np.array([len(data) for data in ids])
    vec, vec_keep = _doubles(pos, b"\x09\x11\x19")  # Vector3 x y z
    rot, rot_keep = _doubles(np.concatenate([quat[..., 1:], quat[..., :1]], axis=-1), b"\x09\x11\x19\x21")  # x y z w
    vec_len, rot_len = vec_keep.sum(axis=-1), rot_keep.sum(axis=-1)  # (K, B): at most 27 and 36, one byte each

    def build(length: int, group: np.ndarray, ts: np.ndarray):
        n, bodies = group.size, len(ids)
        v_len, r_len = vec_len[group], rot_len[group]
        body = 2 + length + id_len + 2 + v_len + 2 + r_len  # a FrameTransform's length
        head, head_keep = _length_varint(body)
        parts = [  # a FrameTransform entry, (rows, bodies, bytes) each, with its mask (None: every byte)
            (_constant(b"\x0a", n, bodies), None), (head, head_keep),
            (_constant(b"\x0a" + _varint(length), n, bodies), None),
            (np.broadcast_to(ts[:, None, :], (n, bodies, length)), None),
            (np.broadcast_to(id_cells, (n, bodies, width)), np.broadcast_to(id_keep, (n, bodies, width))),
            (_constant(b"\x22", n, bodies), None), (v_len[..., None].astype(np.uint8), None),
            (vec[group], vec_keep[group]),
            (_constant(b"\x2a", n, bodies), None), (r_len[..., None].astype(np.uint8), None),
            (rot[group], rot_keep[group]),
        ]  # fmt: skip
        table = np.concatenate([cells for cells, _ in parts], axis=2).reshape(n, -1)
        keep = np.concatenate([np.ones(c.shape, dtype=bool) if k is None else k for c, k in parts], axis=2)
        return table, keep.reshape(n, -1)

    return _rows_by_stamp(stamps, build)


def joint_states_messages(times_ns, joints: list[str], position, velocity=None) -> list[bytes]:
    """foxglove.JointStates, serialised, one a row: its timestamp, and a JointState per joint with its
    position (and velocity, where given) set. The same bytes as protobuf's SerializeToString of the
    message filled field by field: position and velocity are optional fields, written whenever set
    (0.0 included), so every row's layout is fixed but for its Timestamp's length."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    stamps = _timestamps(times_ns)
    values = np.asarray(position, dtype=float)[..., None]
    tags = b"\x11"
    if velocity is not None:
        values = np.concatenate([values, np.asarray(velocity, dtype=float)[..., None]], axis=-1)
        tags += b"\x19"
    numbers, _ = _doubles(values, tags)  # (K, joints, 9 or 18), every one written (explicit presence)
    heads = []
    for name in joints:
        if not name:
            raise ValueError("an empty joint name in /joints")
        field = b"\x0a" + _varint(len(name.encode())) + name.encode()
        heads.append(b"\x12" + _varint(len(field) + numbers.shape[2]) + field)

    def build(length: int, group: np.ndarray, ts: np.ndarray):
        n = group.size
        blocks = [_constant(b"\x0a" + _varint(length), n), ts]
        for j, head in enumerate(heads):
            blocks += [_constant(head, n), numbers[group, j]]
        table = np.concatenate(blocks, axis=1)
        return table, np.ones(table.shape, dtype=bool)

    return _rows_by_stamp(stamps, build)
