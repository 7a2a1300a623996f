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
            columns += [np.broadcast_to(np.frombuffer(prefix, dtype=np.uint8), (n, len(prefix))), a.view(np.uint8)]
        table = np.concatenate(columns, axis=1)
        self.row_bytes = table.shape[1]
        self.raw = memoryview(table.tobytes())

    def message(self, row: int) -> memoryview:
        return self.raw[row * self.row_bytes : (row + 1) * self.row_bytes]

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
