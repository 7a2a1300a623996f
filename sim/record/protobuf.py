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


def _table_rows(table: np.ndarray) -> list[memoryview]:
    """The rows of a fresh (rows, width) byte table, one message each: views of the table's memory."""
    raw, size = memoryview(table.reshape(-1)), table.shape[1]
    return [raw[i : i + size] for i in range(0, len(raw), size)]


def encode_packed(arrays: list[np.ndarray]) -> bytes:
    parts = []
    for number, a in enumerate(arrays, start=1):
        raw = np.ascontiguousarray(a, dtype="<f8").tobytes()
        parts += [_varint((number << 3) | 2), _varint(len(raw)), raw]
    return b"".join(parts)


class PackedBlocks:
    """`encode_packed` of row ranges of the same arrays, one message per range: a message joins slices of
    the arrays' bytes (the same bytes as encode_packed of the slices). It reads the arrays themselves
    where they are contiguous float64: do not change them while it is in use."""

    def __init__(self, arrays: list[np.ndarray | None]) -> None:
        """`arrays` in field order, the same number of rows each; a None is a field this message leaves
        out (an optional signal: its number is kept, so that the fields after it keep theirs)."""
        self.fields = []
        self.rows = 0
        for number, a in enumerate(arrays, start=1):
            if a is None:
                continue
            a = np.ascontiguousarray(a, dtype="<f8")
            if self.fields and len(a) != self.rows:
                raise ValueError(f"field {number} has {len(a)} rows, the fields before it {self.rows}")
            self.rows = len(a)
            row_bytes = 8 * (a.shape[1] if a.ndim > 1 else 1)
            self.fields.append((_varint((number << 3) | 2), memoryview(a).cast("B"), row_bytes))

    def message(self, start: int, stop: int) -> bytes:
        parts = []
        for key, raw, row_bytes in self.fields:
            piece = raw[start * row_bytes : stop * row_bytes]
            parts += (key, _varint(len(piece)), piece)
        return b"".join(parts)

    def messages(self, rows: int) -> list:
        """`message` of rows [0, rows), [rows, 2 rows), ... to the end (the last range shorter where the
        rows run out): every full range's at once, as the rows of one byte table."""
        full = self.rows // rows
        columns = []
        for key, raw, row_bytes in self.fields:
            piece = rows * row_bytes
            values = np.frombuffer(raw, dtype=np.uint8)[: full * piece].reshape(full, piece)
            columns += [_constant(key + _varint(piece), full), values]
        out = _table_rows(np.concatenate(columns, axis=1)) if full and columns else []
        if full * rows < self.rows:
            out.append(self.message(full * rows, self.rows))
        return out


def row_messages(arrays: list[np.ndarray]) -> list[memoryview]:
    """One message a row of the same arrays (schemas.SCALAR_MESSAGES: iiwa_wipe.ControlTick, ToolTip,
    Contact): a width-1 field is a plain double (wire type 1, 8 bytes, written at 0.0 too, which every
    decoder reads as proto3's default), a wider one a packed repeated double. Every row has the same
    layout, so all the messages are made at once, as the rows of one byte table (a field's key and
    length, then its row's doubles, field after field)."""
    n = len(arrays[0])
    columns = []
    for number, a in enumerate(arrays, start=1):
        scalar = np.ndim(a) == 1
        a = np.ascontiguousarray(a, dtype="<f8").reshape(n, -1)
        prefix = _varint((number << 3) | (1 if scalar else 2)) + (b"" if scalar else _varint(8 * a.shape[1]))
        columns += [_constant(prefix, n), a.view(np.uint8)]
    return _table_rows(np.concatenate(columns, axis=1))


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


def _varints(n: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Non-negative integers below 2^(7 width) as (..., width) varint cells and the mask of the bytes a
    varint writes (the first always, a later one where the number needs it)."""
    shifted = n[..., None] >> (7 * np.arange(width + 1))
    more = shifted[..., 1:] != 0
    cells = ((shifted[..., :-1] & 0x7F) | np.where(more, 0x80, 0)).astype(np.uint8)
    keep = np.concatenate([np.ones((*n.shape, 1), dtype=bool), more[..., :-1]], axis=-1)
    return cells, keep


def _timestamps(times_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each time's google.protobuf.Timestamp message body as a (K, 17) row of byte cells and its mask:
    seconds (field 1, at most 10 varint bytes) and nanos (field 2, at most 5), each with its key, a zero
    left out (proto3). A trial's times are never negative (an int64 below zero is a 10-byte varint of its
    two's complement, which this does not write)."""
    if times_ns.size and times_ns.min() < 0:
        raise ValueError(f"a negative log time ({int(times_ns.min())} ns) in a trial's file")
    sec, nanos = np.divmod(times_ns, 1_000_000_000)
    parts = []
    for key, n, width in ((0x08, sec, 10), (0x10, nanos, 5)):
        cells, keep = _varints(n, width)
        written = (n != 0)[:, None]
        parts += [(np.full((n.size, 1), key, dtype=np.uint8), written), (cells, keep & written)]
    return np.concatenate([c for c, _ in parts], axis=1), np.concatenate([k for _, k in parts], axis=1)


def _masked_rows(table: np.ndarray, keep: np.ndarray) -> list[memoryview]:
    """One message a row of the (rows, width) byte table: the row's kept bytes."""
    raw = memoryview(table[keep])
    ends = np.cumsum(keep.sum(axis=1)).tolist()
    return [raw[start:end] for start, end in zip([0, *ends[:-1]], ends, strict=True)]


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


def repeated_points(number: int, points: np.ndarray) -> bytes:
    """A repeated foxglove.Point3 field `number` holding `points` (N, 3), serialised as protobuf does
    (a coordinate at +0.0 left out): bytes that `MergeFromString` adds to a message in one call."""
    values, keep = _doubles(np.asarray(points, dtype=float).reshape(-1, 3), b"\x09\x11\x19")
    n, key = values.shape[0], _varint((number << 3) | 2)
    length = keep.sum(axis=1)[:, None]  # at most 27: one byte
    table = np.concatenate([_constant(key, n), length.astype(np.uint8), values], axis=1)
    return table[np.concatenate([np.ones((n, len(key) + 1), dtype=bool), keep], axis=1)].tobytes()


def frame_transforms_messages(times_ns, pos, quat, parents: list[str], children: list[str]) -> list[memoryview]:
    """foxglove.FrameTransforms, serialised, one a row: row k holds a FrameTransform per body b (its
    timestamp times_ns[k], parent and child frame ids, translation pos[k, b], rotation quat[k, b] wxyz).
    The same bytes as protobuf's SerializeToString of the message filled field by field: its
    submessages are all set, so all written; a double at +0.0 and an integer at 0 are left out (proto3's
    implicit presence); a frame id is never empty (body_tree names the root's parent 'world')."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    stamp, stamp_keep = _timestamps(times_ns)  # (K, 17)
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
    n, bodies = times_ns.size, len(ids)
    length = stamp_keep.sum(axis=1)[:, None]  # (K, 1): a Timestamp's length, at most 17 (one byte)
    body = 2 + length + id_len + 2 + vec_len + 2 + rot_len  # (K, B): a FrameTransform's length
    if body.size and body.max() >= 1 << 14:
        raise ValueError(f"a /tf entry of {int(body.max())} bytes: frame ids this long are not written")
    head, head_keep = _varints(body, 2)

    def every(cells: np.ndarray, keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        cells = np.broadcast_to(cells, (n, bodies, cells.shape[-1]))
        return cells, np.ones(cells.shape, dtype=bool) if keep is None else np.broadcast_to(keep, cells.shape)

    parts = [  # a FrameTransform entry, (rows, bodies, bytes) each, with its mask
        every(_constant(b"\x0a", 1)), (head, head_keep),
        every(_constant(b"\x0a", 1)), every(length[..., None].astype(np.uint8)),
        every(stamp[:, None, :], stamp_keep[:, None, :]),
        every(id_cells, id_keep),
        every(_constant(b"\x22", 1)), every(vec_len[..., None].astype(np.uint8)), (vec, vec_keep),
        every(_constant(b"\x2a", 1)), every(rot_len[..., None].astype(np.uint8)), (rot, rot_keep),
    ]  # fmt: skip
    table = np.concatenate([cells for cells, _ in parts], axis=2).reshape(n, -1)
    keep = np.concatenate([keep for _, keep in parts], axis=2).reshape(n, -1)
    return _masked_rows(table, keep)


def joint_states_messages(times_ns, joints: list[str], position, velocity=None) -> list[memoryview]:
    """foxglove.JointStates, serialised, one a row: its timestamp, and a JointState per joint with its
    position (and velocity, where given) set. The same bytes as protobuf's SerializeToString of the
    message filled field by field: position and velocity are optional fields, written whenever set
    (0.0 included), so every row's layout is fixed but for its Timestamp's."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    stamp, stamp_keep = _timestamps(times_ns)
    values = np.asarray(position, dtype=float)[..., None]
    tags = b"\x11"
    if velocity is not None:
        values = np.concatenate([values, np.asarray(velocity, dtype=float)[..., None]], axis=-1)
        tags += b"\x19"
    numbers, _ = _doubles(values, tags)  # (K, joints, 9 or 18), every one written (explicit presence)
    n = times_ns.size
    length = stamp_keep.sum(axis=1)[:, None].astype(np.uint8)  # at most 17: one byte
    blocks = [_constant(b"\x0a", n), length, stamp]
    for j, name in enumerate(joints):
        if not name:
            raise ValueError("an empty joint name in /joints")
        field = b"\x0a" + _varint(len(name.encode())) + name.encode()
        blocks += [_constant(b"\x12" + _varint(len(field) + numbers.shape[2]) + field, n), numbers[:, j]]
    table = np.concatenate(blocks, axis=1)
    keep = np.ones(table.shape, dtype=bool)
    keep[:, 2 : 2 + stamp.shape[1]] = stamp_keep
    return _masked_rows(table, keep)
