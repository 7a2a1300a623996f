"""Write a trial to `trial.mcap` (the channels: sim/record/__init__.py)."""

from __future__ import annotations

import functools
import json
import os
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import register_schema

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import _clean, atomic_open
from iiwa_wipe.sim.metrics import normal_force, normal_velocity
from iiwa_wipe.sim.record.mcap_bulk import BulkWriter
from iiwa_wipe.sim.record.poses import body_poses, body_tree, frame_id, relative_poses
from iiwa_wipe.sim.record.protobuf import (
    PackedBlocks,
    TickMessages,
    frame_transforms_messages,
    joint_states_messages,
)
from iiwa_wipe.sim.record.schemas import (
    BLOCK_TICKS,
    CONTACT_WINDOW_S,
    PACKAGES,
    SCHEMAS,
    TICK_FIELDS,
    packed_descriptor,
)
from iiwa_wipe.sim.record.seal import sealed
from iiwa_wipe.sim.viewer_meshes import scene_primitives


@functools.cache
def package_versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


# 256 kB chunks: a truncated file loses only its last chunk (about 0.3 s of a trial). LZ4: see
# docs/performance.md (the writer's comparison) for the codecs measured.
CHUNK_BYTES = 256 * 1024
COMPRESSION = "lz4"


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _scene_update(scene, cfg: TrialConfig) -> SceneUpdate:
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


def _register_channels(writer: BulkWriter) -> dict[str, int]:
    """Every channel of a trial's file, by topic: JSON for the tip, the contacts and the impacts;
    Foxglove's protobuf schemas (each registered once) for the scene, the frames and the joints; ours for
    the physics samples and the control ticks."""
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
    return ids


def _contact_messages(cfg, phys, surface) -> tuple[list[float], list[bytes]]:
    """The /contact messages' times and JSON payloads: the physics steps in and around contact
    (`contact_sample_indices`), each with the normal force, the contact force, the surface's normal and
    the contact point on it."""
    contact = phys.contact_count > 0
    idx = contact_sample_indices(contact, cfg.substeps, int(round(CONTACT_WINDOW_S / cfg.physics_dt_s)))
    normals = surface.gradient(phys.tip_pos_m[idx])
    force = np.where(contact[idx], normal_force(surface, phys.tip_pos_m[idx], phys.contact_force_n[idx]), 0.0)
    points = phys.tip_pos_m[idx] - surface.gamma(phys.tip_pos_m[idx])[:, None] * normals
    rows = _json_rows(
        _CONTACT_JSON,
        ("t", "count", "normal_force_n", "force_n", "normal", "point_m"),
        [phys.time_s[idx], phys.contact_count[idx], force, phys.contact_force_n[idx], normals, points],
    )
    return phys.time_s[idx].tolist(), rows


def write_trial_mcap(path: str | os.PathLike, result, extra: dict | None = None) -> Path:
    """Write the trial to `path` atomically (`path.partial` until it is finished).

    Long because the file is written in one pass, block by block of BLOCK_TICKS ticks in time order (a
    truncated file keeps every channel up to the damage), from arrays prepared once above the loop;
    the loop body is the one place that knows every channel's order within a block."""
    cfg, phys, ctrl, scene = result.config, result.physics, result.control, result.scene
    path = Path(path)
    with atomic_open(path) as fh:
        writer = BulkWriter(fh, chunk_size=CHUNK_BYTES, compression=COMPRESSION)
        writer.start(profile="", library="iiwa-wipe")
        # Metadata first, so that a truncated file still says what trial it holds.
        # Sealed (sim/record/seal.py): no CRC covers a metadata record.
        writer.add_metadata(
            "trial",
            sealed(
                {
                    "config": cfg.model_dump_json(),
                    "seed": str(cfg.seed),
                    "versions": json.dumps(package_versions()),
                    **{k: str(v) for k, v in (extra or {}).items()},
                }
            ),
        )
        ids = _register_channels(writer)
        # Every message, in file order: its channel, log time (ns) and payload; written in one call.
        channels: list[int] = []
        times: list[int] = []
        payloads: list = []

        def put(topic: str, ns: int, data) -> None:
            channels.append(ids[topic])
            times.append(ns)
            payloads.append(data)

        tick_ns = np.rint(ctrl.time_s * 1e9).astype(np.int64)  # _ns of every tick's time
        put("/scene", int(tick_ns[0]), _scene_update(scene, cfg).SerializeToString())
        n_sub = cfg.substeps
        _, world_pos, world_quat, tip_quat = body_poses(scene, ctrl.q_meas[::BLOCK_TICKS])  # row k // BLOCK_TICKS
        # /tf is the kinematic tree, link to link: each body in its parent's frame, every block (a viewer
        # that joins late, or reads a file from the middle, finds every frame)
        names, parents, parent_index = body_tree(scene)
        pos, quat = relative_poses(world_pos, world_quat, parent_index)
        block_ns = tick_ns[::BLOCK_TICKS]
        # Every block's /tf and /joints/* message at once (sim/record/protobuf.py: protobuf's bytes).
        tfs = frame_transforms_messages(block_ns, pos, quat, parents, names)
        joints = scene.robot.joints
        joints_measured = joint_states_messages(block_ns, joints, ctrl.q_meas[::BLOCK_TICKS])
        joints_commanded = joint_states_messages(
            block_ns, joints, ctrl.q_cmd[::BLOCK_TICKS], ctrl.qd_cmd[::BLOCK_TICKS]
        )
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
        true_surface, model_surface = result.surfaces  # as the trial set them up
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

        surface = true_surface
        contact_times, contacts = _contact_messages(cfg, phys, surface)
        onsets = result.impact_onsets
        next_contact = next_impact = 0
        tick_times = tick_ns.tolist()

        # Block by block of BLOCK_TICKS control ticks, in time order, so that a truncated file keeps
        # every channel up to the damage.
        for row, k in enumerate(range(0, ctrl.time_s.size, BLOCK_TICKS)):
            ns = tick_times[k]
            put("/tf", ns, tfs[row])
            put("/joints/measured", ns, joints_measured[row])
            put("/joints/commanded", ns, joints_commanded[row])
            put("/tool/tip", ns, tips[row])
            ticks = control.messages(k, k + BLOCK_TICKS)  # one message a tick, at its own time
            channels += [ids["/control/tick"]] * len(ticks)
            times += tick_times[k : k + BLOCK_TICKS]
            payloads += ticks
            s0, s1 = k * n_sub, (k + BLOCK_TICKS) * n_sub
            put("/physics/samples", _ns(float(phys.time_s[s0])), physics.message(s0, s1))
            end = float(phys.time_s[min(s1, phys.time_s.size) - 1])
            while next_contact < len(contacts) and contact_times[next_contact] <= end:
                put("/contact", _ns(contact_times[next_contact]), contacts[next_contact])
                next_contact += 1
            while next_impact < len(onsets) and phys.time_s[onsets[next_impact]] <= end:
                i = onsets[next_impact]
                ti = float(phys.time_s[i])
                vn = float(normal_velocity(surface, phys.tip_pos_m[i], phys.tip_vel_mps[i]))
                put(
                    "/events/impact",
                    _ns(ti),
                    json.dumps({"t": ti, "onset": next_impact, "normal_velocity_mps": vn}).encode(),
                )
                next_impact += 1
        writer.add_messages(np.array(channels), np.array(times), payloads)
        # The trial's metrics as it computed them, last and sealed: `wipe replay` recomputes them from
        # the signals above and names any difference.
        metrics = getattr(result, "metrics", None)
        if metrics is not None:
            writer.add_metadata("metrics", sealed({"metrics": json.dumps(_clean(metrics), sort_keys=True)}))
        writer.finish()
    return path
