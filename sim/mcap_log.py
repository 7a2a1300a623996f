"""MCAP trial logs: write a trial to `trial.mcap`, read it back (also when truncated).

Channels (log time = simulated time in ns; encoding, schema, rate: content):
- /scene (protobuf foxglove.SceneUpdate, once): link and tool geoms frame-locked to their bodies, the
  surface and the transition-region boundary Γ = ρ as meshes;
- /tf (protobuf foxglove.FrameTransforms, 50 Hz): world -> every moving body of the arm and the tool
  (all bodies in the first message), from the measured joints;
- /joints/measured, /joints/commanded (protobuf foxglove.JointStates, 50 Hz): positions; commanded
  also velocities;
- /tool/tip (json iiwa_wipe.ToolTip, 50 Hz): measured tip position, orientation (wxyz), velocity;
- /contact (json iiwa_wipe.Contact, physics rate within 10 ms of every contact change, control rate
  otherwise): contact count, normal force, force vector, surface normal, contact point;
- /events/impact (json iiwa_wipe.Impact, one per impact): onset time and normal velocity;
- /control/tick (protobuf iiwa_wipe.ControlTick, one message every control tick, scalars as plain
  doubles: a plot of `/control/tick.vn_ref` is a 200 Hz series): the whole control record of sim/loop.py
  (joints measured and commanded, DS state, Γ, v_n, N, region, phase, blend weight, ω, Λ's first row,
  press depth, wrist force), with δ and the tool's measured normal velocity (`delta_mps`, `vn_meas`)
  beside it; files written before it hold /control/ticks (4 ticks a packed message), still read;
- /physics/samples (protobuf iiwa_wipe.PhysicsSamples, every physics step, 4 ticks per message): the
  recorded sensors, from which `wipe replay` recomputes the metrics.
Metadata `trial`: the trial's config (JSON), set-up, trial index, seed and package versions, written
first so that a truncated file still says what it holds. JSON Schemas are in `SCHEMAS`, the packed
protobuf messages' fields in `PACKED`; Rerun's and Foxglove's MCAP loaders read the foxglove channels
as a 3-D scene and transforms.
"""

from __future__ import annotations

import functools
import io
import json
import os
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path

import mujoco
import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import atomic_open
from iiwa_wipe.sim.loop import JOINTS, SCALAR_SIGNALS, VEC_SIGNALS, signal_widths, trial_impact_onsets, trial_surfaces
from iiwa_wipe.sim.metrics import PhysicsRecord
from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer
from mcap_protobuf.schema import register_schema

CONTACT_WINDOW_S = 0.01  # /contact is at physics rate this long before and after every contact change
BLOCK_TICKS = 4  # /tf, /joints/*, /tool/tip every 4th control tick (50 Hz); 4 ticks per packed message
PACKAGES = ("iiwa-wipe", "mujoco", "pin", "numpy", "dm-control", "rerun-sdk", "mcap")


def _obj(props: dict, required: list[str] | None = None, title: str = "") -> dict:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
        "required": required or list(props),
    }


_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_NUM = {"type": "number"}
_ARR = {"type": "array", "items": {"type": "number"}}
SCHEMAS: dict[str, dict] = {
    "iiwa_wipe.ToolTip": _obj(
        {"t": _NUM, "position_m": _VEC3, "orientation_wxyz": _ARR, "velocity_mps": _VEC3},
        title="Measured tool tip (world frame)",
    ),
    "iiwa_wipe.Contact": _obj(
        {"t": _NUM, "count": _NUM, "normal_force_n": _NUM, "force_n": _VEC3, "normal": _VEC3, "point_m": _VEC3},
        title="Tool-surface contact (true surface)",
    ),
    "iiwa_wipe.Impact": _obj(
        {"t": _NUM, "onset": {"type": "integer"}, "normal_velocity_mps": _NUM},
        title="An impact: a contact onset after a loss of contact (sim/metrics.py)",
    ),
}

# Two channels carry whole records as protobuf messages of packed repeated doubles (3-vectors and joint
# vectors row-major), several samples per message. They are encoded and decoded by hand (a packed
# repeated double is one length-delimited field of little-endian float64s), so the full-rate record
# costs a numpy tobytes per field instead of a Python float per value.
# /physics/samples, iiwa_wipe.PhysicsSamples: every physics step.
PHYSICS_FIELDS = (
    ("t", 1),
    ("tip_pos_m", 3),
    ("tip_vel_mps", 3),
    ("contact_count", 1),
    ("contact_force_n", 3),
    ("wrist_force_n", 3),
    ("wrist_torque_nm", 3),
    ("sensor_reading_n", 1),  # only where the trial had a faulted sensor (sim/faults.py): a field a file lacks
    ("surface_offset_m", 1),  # only where the surface was a compliant sheet (scenes/compliance.py)
)
# /control/ticks, iiwa_wipe.ControlTicks: every control tick (sim/loop.py's ControlRecord + Lambda's row).
# Field numbers are positions here: new fields go at the end, so files written before them still decode
# (a field a file lacks reads back as zeros: `mode` before the baselines).
APPENDED_CONTROL_FIELDS = (("mode", 1),)
CONTROL_FIELDS = (
    ("t", 1),
    *VEC_SIGNALS,
    *((name, 1) for name in SCALAR_SIGNALS if name not in dict(APPENDED_CONTROL_FIELDS)),
    ("lambda_row", 3),
    *APPENDED_CONTROL_FIELDS,
)
# /control/tick, iiwa_wipe.ControlTick: one message a control tick (so that a plot of a field is a 200 Hz
# series: `/control/tick.vn_ref`), its scalars plain doubles, its vectors repeated; CONTROL_FIELDS, then
# what a plot wants beside them: delta (the trial's admissible impact velocity) and the tool's measured
# normal velocity against the controller's surface model at the tick's end. Files before it hold
# /control/ticks (iiwa_wipe.ControlTicks, 4 ticks a packed message), which the reader still decodes.
TICK_FIELDS = (*CONTROL_FIELDS, ("delta_mps", 1), ("vn_meas", 1))
PACKED = {
    "iiwa_wipe.PhysicsSamples": PHYSICS_FIELDS,
    "iiwa_wipe.ControlTicks": CONTROL_FIELDS,
    "iiwa_wipe.ControlTick": TICK_FIELDS,
}
SCALAR_MESSAGES = {"iiwa_wipe.ControlTick"}  # one row a message: width-1 fields are plain doubles


def packed_descriptor(name: str) -> bytes:
    """FileDescriptorSet of one PACKED message, so Foxglove and Rerun can decode the channel."""
    from google.protobuf import descriptor_pb2

    package, message = name.split(".")
    fds = descriptor_pb2.FileDescriptorSet()
    f = fds.file.add(name=f"{package}/{message}.proto", package=package, syntax="proto3")
    msg = f.message_type.add(name=message)
    label = descriptor_pb2.FieldDescriptorProto
    for number, (field_name, width) in enumerate(PACKED[name], start=1):
        scalar = name in SCALAR_MESSAGES and width == 1
        msg.field.add(
            name=field_name,
            number=number,
            type=label.TYPE_DOUBLE,
            label=label.LABEL_OPTIONAL if scalar else label.LABEL_REPEATED,
        )
    return fds.SerializeToString()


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
    (wire type 1, 8 bytes), a wider one a packed repeated double; each array's bytes are made once."""

    def __init__(self, arrays: list[np.ndarray]) -> None:
        self.fields = []
        for number, a in enumerate(arrays, start=1):
            a = np.ascontiguousarray(a, dtype="<f8")
            width = a.shape[1] if a.ndim > 1 else 1
            scalar = a.ndim == 1
            key = _varint((number << 3) | (1 if scalar else 2))
            self.fields.append((key, memoryview(a.tobytes()), 8 * width, None if scalar else _varint(8 * width)))

    def message(self, row: int) -> bytes:
        parts = []
        for key, raw, row_bytes, length in self.fields:
            piece = raw[row * row_bytes : (row + 1) * row_bytes]
            parts += (key, piece) if length is None else (key, length, piece)
        return b"".join(parts)


def control_fields(n_joints: int) -> tuple[tuple[str, int], ...]:
    """CONTROL_FIELDS for an arm of n joints (the joint-wide fields are JOINTS wide)."""
    return signal_widths(CONTROL_FIELDS, n_joints)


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


@functools.cache
def package_versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def frame_id(body_name: str) -> str:
    """A body's frame name in /tf and /scene: dm_control names an attachment's root body with a trailing
    '/' ('<robot>/', '<robot>/tool/'); the frame drops it, and the world body is 'world'."""
    return body_name.rstrip("/") or "world"


def robot_bodies(scene) -> list[int]:
    """The ids of the robot's and tool's bodies (named with the robot's prefix), in model order."""
    m, pre = scene.model, scene.robot.prefix
    return [b for b in range(1, m.nbody) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b).startswith(pre)]


def body_tree(scene) -> tuple[list[str], list[str], np.ndarray]:
    """The robot's and tool's bodies (robot_bodies, same order) as a tree: their frame names, each one's
    parent frame ('world' for the root) and the parent's index among them (-1: the world)."""
    m = scene.model
    bodies = robot_bodies(scene)
    index = {b: i for i, b in enumerate(bodies)}
    names = [frame_id(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)) for b in bodies]
    parent_index = np.array([index.get(int(m.body_parentid[b]), -1) for b in bodies])
    parents = ["world" if p < 0 else names[p] for p in parent_index]
    return names, parents, parent_index


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of wxyz quaternions, (..., 4) x (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def relative_poses(pos: np.ndarray, quat: np.ndarray, parent_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses (K, B, 3) and unit wxyz (K, B, 4) to poses in each body's parent frame (a root's: the
    world's): p_rel = R_parent^T (p - p_parent), q_rel = q_parent^-1 q."""
    rel_pos, rel_quat = pos.copy(), quat.copy()
    child = np.flatnonzero(parent_index >= 0)
    if child.size:
        parent = parent_index[child]
        inv = quat[:, parent] * np.array([1.0, -1.0, -1.0, -1.0])
        d = pos[:, child] - pos[:, parent]
        pure = np.concatenate([np.zeros(d.shape[:-1] + (1,)), d], axis=-1)  # d as a quaternion (0, d)
        rel_pos[:, child] = _qmul(_qmul(inv, pure), quat[:, parent])[..., 1:]
        rel_quat[:, child] = _qmul(inv, quat[:, child])
    return rel_pos, rel_quat


def body_poses(scene, q: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """World poses (positions (K, B, 3), wxyz quaternions (K, B, 4)) of the robot's and tool's bodies,
    and the tool tip's quaternion (K, 4), at each row of joint positions q (K, n joints)."""
    from iiwa_wipe.scenes.builder import tool_prefix

    m = scene.model
    d = mujoco.MjData(m)
    bodies = robot_bodies(scene)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies]
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tool_prefix(scene.robot) + "tip")
    pos = np.empty((q.shape[0], len(bodies), 3))
    quat = np.empty((q.shape[0], len(bodies), 4))
    tip_quat = np.empty((q.shape[0], 4))
    for k in range(q.shape[0]):
        d.qpos[scene.joint_qpos_adr] = q[k]
        mujoco.mj_kinematics(m, d)
        pos[k] = d.xpos[bodies]
        quat[k] = d.xquat[bodies]
        mujoco.mju_mat2Quat(tip_quat[k], d.site_xmat[tip])
    return names, pos, quat, tip_quat


def _scene_update(scene, cfg: TrialConfig) -> SceneUpdate:
    from iiwa_wipe.sim.geometry import scene_primitives

    update = SceneUpdate()
    for item in scene_primitives(scene, cfg):
        entity = update.entities.add()
        entity.id, entity.frame_id, entity.frame_locked = item.name, frame_id(item.frame), True
        kind = {"box": entity.cubes, "sphere": entity.spheres, "cylinder": entity.cylinders}
        if item.kind == "mesh":  # a TriangleListPrimitive, posed in its frame (a robot mesh) or the world's
            tri = entity.triangles.add()
            tri.pose.position.x, tri.pose.position.y, tri.pose.position.z = map(float, item.pos)
            w, x, y, z = map(float, item.quat)
            tri.pose.orientation.w, tri.pose.orientation.x, tri.pose.orientation.y, tri.pose.orientation.z = w, x, y, z
            for v in item.vertices[item.triangles.reshape(-1)]:
                p = tri.points.add()
                p.x, p.y, p.z = map(float, v)
            tri.color.r, tri.color.g, tri.color.b, tri.color.a = item.rgba
            continue
        prim = kind[item.kind].add()
        prim.pose.position.x, prim.pose.position.y, prim.pose.position.z = map(float, item.pos)
        w, x, y, z = map(float, item.quat)
        prim.pose.orientation.w, prim.pose.orientation.x, prim.pose.orientation.y, prim.pose.orientation.z = w, x, y, z
        sx, sy, sz = map(float, item.size)
        prim.size.x, prim.size.y, prim.size.z = sx, sy, sz
        prim.color.r, prim.color.g, prim.color.b, prim.color.a = item.rgba
    return update


def contact_sample_indices(contact: np.ndarray, n_sub: int, window: int) -> np.ndarray:
    """Physics-step indices of the /contact channel: every step within `window` steps of a change of the
    contact state, and every n_sub-th step otherwise."""
    keep = np.zeros(contact.size, dtype=bool)
    keep[::n_sub] = True
    changes = np.flatnonzero(contact[1:] != contact[:-1]) + 1
    for c in changes:
        keep[max(0, c - window) : c + window] = True
    return np.flatnonzero(keep)


# The JSON messages, formatted as json.dumps writes them (floats by repr), without a dict per message.
_TIP_JSON = '{"t": %r, "position_m": [%r, %r, %r], "orientation_wxyz": [%r, %r, %r, %r], "velocity_mps": [%r, %r, %r]}'
_CONTACT_JSON = (
    '{"t": %r, "count": %r, "normal_force_n": %r, "force_n": [%r, %r, %r], "normal": [%r, %r, %r], '
    '"point_m": [%r, %r, %r]}'
)


def _json_rows(template: str, keys: tuple[str, ...], columns: list[np.ndarray]) -> list[bytes]:
    """One JSON object per row of the column-stacked `columns`: the template where every value is
    finite, json.dumps of the same object where one is not (NaN, Infinity)."""
    table = np.column_stack([np.asarray(c, dtype=float).reshape(len(c), -1) for c in columns])
    rows = table.tolist()
    if np.isfinite(table).all():
        return [(template % tuple(row)).encode() for row in rows]
    widths = [int(np.asarray(c).reshape(len(c), -1).shape[1]) for c in columns]
    out = []
    for row in rows:
        obj, i = {}, 0
        for key, w in zip(keys, widths, strict=True):
            obj[key] = row[i] if w == 1 else row[i : i + w]
            i += w
        out.append(json.dumps(obj).encode())
    return out


def _joint_states_template(joint_names) -> tuple[JointStates, list]:
    js = JointStates()
    joints = [js.joints.add(name=name) for name in joint_names]
    return js, joints


def write_trial_mcap(path: str | os.PathLike, result, scene, extra: dict | None = None) -> Path:
    """Write the trial to `path` atomically (`path.partial` until it is finished)."""
    from iiwa_wipe.sim.metrics import normal_force, normal_velocity

    cfg, phys, ctrl = result.config, result.physics, result.control
    path = Path(path)
    with atomic_open(path) as fh:
        # 256 kB chunks: a truncated file loses only its last chunk (about 0.3 s of a trial).
        # No per-message index records (chunk, attachment and metadata indexes are kept): readers seek by
        # chunk, and the message indexes cost about a tenth of the writing time.
        writer = Writer(
            fh,
            compression=CompressionType.LZ4,
            chunk_size=256 * 1024,
            index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA,
        )
        writer.start(profile="", library="iiwa-wipe")
        # Metadata first, so that a truncated file still says what trial it holds.
        writer.add_metadata(
            "trial",
            {
                "config": cfg.model_dump_json(),
                "seed": str(cfg.seed),
                "versions": json.dumps(package_versions()),
                **{k: str(v) for k, v in (extra or {}).items()},
            },
        )
        ids = {}
        for topic, schema in (
            ("/tool/tip", "iiwa_wipe.ToolTip"),
            ("/contact", "iiwa_wipe.Contact"),
            ("/events/impact", "iiwa_wipe.Impact"),
        ):
            sid = writer.register_schema(schema, "jsonschema", json.dumps(SCHEMAS[schema]).encode())
            ids[topic] = writer.register_channel(topic, "json", sid)
        schemas = {t: register_schema(writer, t) for t in (SceneUpdate, FrameTransforms, JointStates)}  # once each
        for topic, msg_type in (
            ("/scene", SceneUpdate),
            ("/tf", FrameTransforms),
            ("/joints/measured", JointStates),
            ("/joints/commanded", JointStates),
        ):
            ids[topic] = writer.register_channel(topic, "protobuf", schemas[msg_type])
        for topic, name in (
            ("/physics/samples", "iiwa_wipe.PhysicsSamples"),
            ("/control/tick", "iiwa_wipe.ControlTick"),
        ):
            sid = writer.register_schema(name, "protobuf", packed_descriptor(name))
            ids[topic] = writer.register_channel(topic, "protobuf", sid)
        put = writer.add_message

        t0 = _ns(float(ctrl.time_s[0]))
        put(ids["/scene"], t0, _scene_update(scene, cfg).SerializeToString(), t0)
        n_sub = cfg.substeps
        _, world_pos, world_quat, tip_quat = body_poses(scene, ctrl.q_meas[::BLOCK_TICKS])  # row k // BLOCK_TICKS
        # /tf is the kinematic tree, link to link: each body in its parent's frame, every block (a viewer
        # that joins late, or reads a file from the middle, finds every frame)
        names, parents, parent_index = body_tree(scene)
        pos, quat = relative_poses(world_pos, world_quat, parent_index)
        # One message of each protobuf kind, refilled block by block (a fresh message per block costs
        # twice as much); every field is set in every block, so each serialises as a fresh one would.
        tfs = FrameTransforms()
        slots = [
            (tfs.transforms.add(parent_frame_id=parents[b], child_frame_id=names[b]), b) for b in range(len(names))
        ]
        joints_measured, joints_meas = _joint_states_template(scene.robot.joints)
        joints_commanded, joints_cmd = _joint_states_template(scene.robot.joints)
        q_meas, q_cmd, qd_cmd = ctrl.q_meas.tolist(), ctrl.q_cmd.tolist(), ctrl.qd_cmd.tolist()
        pos_rows, quat_rows = pos.tolist(), quat.tolist()
        tip_rows = phys.time_s[:: n_sub * BLOCK_TICKS].size
        tips = _json_rows(
            _TIP_JSON,
            ("t", "position_m", "orientation_wxyz", "velocity_mps"),
            [
                ctrl.time_s[::BLOCK_TICKS][:tip_rows],
                phys.tip_pos_m[:: n_sub * BLOCK_TICKS],
                tip_quat[:tip_rows],
                phys.tip_vel_mps[:: n_sub * BLOCK_TICKS],
            ],
        )
        lam = ctrl.lam_rows()
        model_surface = trial_surfaces(cfg)[1]
        last = phys.time_s.size - 1
        ends = np.minimum((np.arange(ctrl.time_s.size) + 1) * n_sub - 1, last)  # each tick's last step
        vn_meas = normal_velocity(model_surface, phys.tip_pos_m[ends], phys.tip_vel_mps[ends])
        delta = np.full(ctrl.time_s.size, cfg.modulation.delta_mps)
        columns = {"t": ctrl.time_s, "lambda_row": lam, "delta_mps": delta, "vn_meas": vn_meas}
        control = TickMessages([columns[name] if name in columns else getattr(ctrl, name) for name, _ in TICK_FIELDS])
        physics = PackedBlocks(
            [
                phys.time_s,
                phys.tip_pos_m,
                phys.tip_vel_mps,
                phys.contact_count,
                phys.contact_force_n,
                phys.wrist_force_n,
                phys.wrist_torque_nm,
                phys.sensor_reading_n,  # the optional ones: None leaves the field out, keeping its number
                phys.surface_offset_m,
            ]
        )

        surface = cfg.surface_spec().distance_function()
        contact = phys.contact_count > 0
        idx = contact_sample_indices(contact, n_sub, int(round(CONTACT_WINDOW_S / cfg.physics_dt_s)))
        normals = surface.gradient(phys.tip_pos_m[idx])
        force = np.where(contact[idx], normal_force(surface, phys.tip_pos_m[idx], phys.contact_force_n[idx]), 0.0)
        points = phys.tip_pos_m[idx] - surface.gamma(phys.tip_pos_m[idx])[:, None] * normals
        contact_times = phys.time_s[idx].tolist()
        contacts = _json_rows(
            _CONTACT_JSON,
            ("t", "count", "normal_force_n", "force_n", "normal", "point_m"),
            [phys.time_s[idx], phys.contact_count[idx], force, phys.contact_force_n[idx], normals, points],
        )
        onsets = trial_impact_onsets(cfg, phys)
        next_contact = next_impact = 0

        # Block by block of BLOCK_TICKS control ticks, in time order, so that a truncated file keeps
        # every channel up to the damage.
        for row, k in enumerate(range(0, ctrl.time_s.size, BLOCK_TICKS)):
            t = float(ctrl.time_s[k])
            ns = _ns(t)
            sec, nanos = divmod(ns, 1_000_000_000)
            for tf, b in slots:
                stamp, tr, rot = tf.timestamp, tf.translation, tf.rotation
                stamp.seconds, stamp.nanos = sec, nanos
                tr.x, tr.y, tr.z = pos_rows[row][b]
                rot.w, rot.x, rot.y, rot.z = quat_rows[row][b]
            put(ids["/tf"], ns, tfs.SerializeToString(), ns)
            joints_measured.timestamp.seconds, joints_measured.timestamp.nanos = sec, nanos
            for joint, value in zip(joints_meas, q_meas[k], strict=True):
                joint.position = value
            put(ids["/joints/measured"], ns, joints_measured.SerializeToString(), ns)
            joints_commanded.timestamp.seconds, joints_commanded.timestamp.nanos = sec, nanos
            for joint, value, rate in zip(joints_cmd, q_cmd[k], qd_cmd[k], strict=True):
                joint.position, joint.velocity = value, rate
            put(ids["/joints/commanded"], ns, joints_commanded.SerializeToString(), ns)
            put(ids["/tool/tip"], ns, tips[row], ns)
            for j in range(k, min(k + BLOCK_TICKS, ctrl.time_s.size)):  # one message a tick, at its own time
                tj = _ns(float(ctrl.time_s[j]))
                put(ids["/control/tick"], tj, control.message(j), tj)
            s0, s1 = k * n_sub, (k + BLOCK_TICKS) * n_sub
            first = _ns(float(phys.time_s[s0]))
            put(ids["/physics/samples"], first, physics.message(s0, s1), first)
            end = float(phys.time_s[min(s1, phys.time_s.size) - 1])
            while next_contact < len(contacts) and contact_times[next_contact] <= end:
                tc = _ns(contact_times[next_contact])
                put(ids["/contact"], tc, contacts[next_contact], tc)
                next_contact += 1
            while next_impact < len(onsets) and phys.time_s[onsets[next_impact]] <= end:
                i = onsets[next_impact]
                ti = float(phys.time_s[i])
                vn = float(normal_velocity(surface, phys.tip_pos_m[i], phys.tip_vel_mps[i]))
                put(
                    ids["/events/impact"],
                    _ns(ti),
                    json.dumps({"t": ti, "onset": next_impact, "normal_velocity_mps": vn}).encode(),
                    _ns(ti),
                )
                next_impact += 1
        writer.finish()
    return path


class McapDamaged(RuntimeError):
    """The file is truncated or corrupt; `trial` holds what was read before the damage."""

    def __init__(self, message: str, trial: McapTrial) -> None:
        super().__init__(message)
        self.trial = trial


@dataclass
class McapTrial:
    path: Path
    meta: dict
    config: TrialConfig | None
    physics: PhysicsRecord | None
    control: dict[str, np.ndarray] | None = None
    joints: dict[str, list[np.ndarray]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    times: dict[str, list[float]] = field(default_factory=dict)
    damage: str | None = None


def read_trial_mcap(path: str | os.PathLike, topics: set[str] | None = None) -> McapTrial:
    """Read a trial log. A truncated or corrupt file raises McapDamaged naming the file and the damage,
    carrying every message read before it. `topics`: decode only these (None: all); every message is
    still read, counted and CRC-checked."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such MCAP file: {path}")
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates as _JS

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    meta: dict = {}
    samples: list[dict] = []
    ticks: list[dict] = []
    trial = McapTrial(path, meta, None, None)
    damage = None
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        reader = StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=False, validate_crcs=True)
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Metadata) and record.name == "trial":
                meta.update(record.metadata)
            elif isinstance(record, Message):
                topic = channels[record.channel_id].topic
                trial.counts[topic] = trial.counts.get(topic, 0) + 1
                trial.times.setdefault(topic, []).append(record.log_time / 1e9)
                if topics is not None and topic not in topics:
                    continue
                if topic == "/physics/samples":
                    samples.append(decode_packed(record.data, PHYSICS_FIELDS))
                elif topic == "/control/tick":
                    ticks.append(decode_packed(record.data, TICK_FIELDS))
                elif topic == "/control/ticks":  # files before /control/tick: 4 ticks a packed message
                    ticks.append(decode_packed(record.data, CONTROL_FIELDS))
                elif topic.startswith("/joints/"):
                    js = _JS()
                    js.ParseFromString(record.data)
                    trial.joints.setdefault(topic, []).append(np.array([j.position for j in js.joints]))
    except EndOfFile:
        damage = "truncated: the file ends inside a record"
    except InvalidMagic:
        damage = "not an MCAP file (bad magic bytes)"
    except Exception as exc:  # noqa: BLE001 - a CRC mismatch, LZ4, protobuf or JSON decode error: damage
        damage = f"corrupt: {type(exc).__name__}: {exc}" if str(exc) else f"corrupt: {type(exc).__name__}"
    if "config" in meta:
        try:
            trial.config = TrialConfig.model_validate_json(meta["config"])
        except ValueError as exc:  # pydantic's ValidationError, or JSON that does not parse
            first = str(exc).splitlines()[1:3] if "\n" in str(exc) else [str(exc)]
            trial.damage = f"its 'trial' metadata holds no valid trial config ({' '.join(first).strip()})"
            raise McapDamaged(f"{path}: {trial.damage}", trial) from None
    if samples:
        cat = {k: np.concatenate([s[k] for s in samples]) for k, _ in PHYSICS_FIELDS if all(k in s for s in samples)}
        trial.physics = PhysicsRecord(
            cat["t"],
            cat["tip_pos_m"],
            cat["tip_vel_mps"],
            cat["contact_count"],
            cat["contact_force_n"],
            cat["wrist_force_n"],
            cat["wrist_torque_nm"],
            cat.get("sensor_reading_n"),
            cat.get("surface_offset_m"),
        )
    if ticks:
        from iiwa_wipe.robots import get_robot

        n_ticks = [len(t["t"]) for t in ticks]
        fields = control_fields(get_robot(trial.config.robot).nq if trial.config else 0)
        joint_wide = {k for k, w in CONTROL_FIELDS if w == JOINTS}
        trial.control = {
            k: np.concatenate(
                [
                    (t[k].reshape(n, w) if k in joint_wide else t[k]) if k in t else np.zeros((n, w) if w > 1 else n)
                    for t, n in zip(ticks, n_ticks, strict=True)
                ]
            )
            for k, w in fields
        }
    if damage is not None:
        trial.damage = damage
        got = ", ".join(f"{k}: {v}" for k, v in sorted(trial.counts.items())) or "no messages"
        raise McapDamaged(f"{path}: {damage}; read before the damage: {got}", trial)
    if trial.config is None:
        raise McapDamaged(f"{path}: no 'trial' metadata (not an iiwa-wipe trial log?)", trial)
    return trial
