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
from mcap_protobuf.schema import build_file_descriptor_set

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import _clean, atomic_open
from iiwa_wipe.sim.metrics import normal_force, normal_velocity
from iiwa_wipe.sim.record.mcap_bulk import BulkWriter
from iiwa_wipe.sim.record.poses import body_poses, body_tree, frame_id, relative_poses
from iiwa_wipe.sim.record.protobuf import (
    PackedBlocks,
    frame_transforms_messages,
    joint_states_messages,
    repeated_points,
    row_messages,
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


# 256 kB chunks: a truncated file loses only its last chunk (about 0.3 s of a trial). LZ4 at its
# acceleration 8 (level -8): the knee of its time against its size on a trial's chunks, which are mostly
# float64 samples: 0.84 of their size in 0.55 of the default level's time (0.80), where -16 saves
# little more and costs 2 % more bytes (docs/performance.md, the codecs and levels measured).
CHUNK_BYTES = 256 * 1024
COMPRESSION, COMPRESSION_LEVEL = "lz4", -8


_SCENE_PAYLOADS: dict[tuple, bytes] = {}  # `_scene_payload`'s, by what they are made from


def _scene_payload(scene, cfg: TrialConfig) -> bytes:
    """The /scene message's bytes (`_scene_update`), made once for each scene model, surface and
    transition-region depth that a process writes (0.6-1 ms a trial's file), the last 8 kept. What it
    is made of is the key: the scene's MJCF and the robot's prefix (its meshes), the surface's spec and
    rho."""
    key = (scene.xml, scene.robot.prefix, cfg.surface_spec(), cfg.modulation.rho_m)
    payload = _SCENE_PAYLOADS.get(key)
    if payload is None:
        if len(_SCENE_PAYLOADS) >= 8:
            _SCENE_PAYLOADS.pop(next(iter(_SCENE_PAYLOADS)))
        payload = _SCENE_PAYLOADS[key] = _scene_update(scene, cfg).SerializeToString()
    return payload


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
            tri.MergeFromString(repeated_points(2, item.vertices[item.triangles.reshape(-1)]))  # its points, field 2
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


@functools.cache
def _foxglove_schema(message_class) -> tuple[str, bytes]:
    """A Foxglove message's schema name and FileDescriptorSet, as mcap_protobuf registers it."""
    return message_class.DESCRIPTOR.full_name, build_file_descriptor_set(message_class).SerializeToString()


@functools.cache
def _impact_schema() -> bytes:
    return json.dumps(SCHEMAS["iiwa_wipe.Impact"]).encode()


def _register_channels(writer: BulkWriter) -> dict[str, int]:
    """Every channel of a trial's file, by topic: JSON for the impacts; Foxglove's protobuf schemas (each
    registered once) for the scene, the frames and the joints; ours for the tip, the contacts, the physics
    samples and the control ticks."""
    ids = {}
    sid = writer.register_schema("iiwa_wipe.Impact", "jsonschema", _impact_schema())
    ids["/events/impact"] = writer.register_channel("/events/impact", "json", sid)
    schemas = {}
    for msg_type in (SceneUpdate, FrameTransforms, JointStates):  # each schema once
        name, data = _foxglove_schema(msg_type)
        schemas[msg_type] = writer.register_schema(name, "protobuf", data)
    for topic, msg_type in (
        ("/scene", SceneUpdate),
        ("/tf", FrameTransforms),
        ("/joints/measured", JointStates),
        ("/joints/commanded", JointStates),
    ):
        ids[topic] = writer.register_channel(topic, "protobuf", schemas[msg_type])
    for topic, name in (
        ("/tool/tip", "iiwa_wipe.ToolTip"),
        ("/contact", "iiwa_wipe.Contact"),
        ("/physics/samples", "iiwa_wipe.PhysicsSamples"),
        ("/control/tick", "iiwa_wipe.ControlTick"),
    ):
        sid = writer.register_schema(name, "protobuf", packed_descriptor(name))
        ids[topic] = writer.register_channel(topic, "protobuf", sid)
    return ids


def _contact_messages(cfg, phys, surface) -> tuple[np.ndarray, list[memoryview]]:
    """The /contact messages' physics-step indices and payloads: the steps in and around contact
    (`contact_sample_indices`), each with the normal force, the contact force, the surface's normal and
    the contact point on it."""
    contact = phys.contact_count > 0
    idx = contact_sample_indices(contact, cfg.substeps, int(round(CONTACT_WINDOW_S / cfg.physics_dt_s)))
    normals = surface.gradient(phys.tip_pos_m[idx])
    force = np.where(contact[idx], normal_force(surface, phys.tip_pos_m[idx], phys.contact_force_n[idx]), 0.0)
    points = phys.tip_pos_m[idx] - surface.gamma(phys.tip_pos_m[idx])[:, None] * normals
    columns = [phys.time_s[idx], phys.contact_count[idx], force, phys.contact_force_n[idx], normals, points]
    return idx, row_messages(columns)


def write_trial_mcap(path: str | os.PathLike, result, extra: dict | None = None) -> Path:
    """Write the trial to `path` atomically (`path.partial` until it is finished).

    Long because every channel's messages are made at once, from the record's arrays, and then put in
    file order in one place (`order`): block by block of BLOCK_TICKS ticks in time order, so that a
    truncated file keeps every channel up to the damage, and within a block channel by channel."""
    cfg, phys, ctrl, scene = result.config, result.physics, result.control, result.scene
    path = Path(path)
    with atomic_open(path) as fh:
        writer = BulkWriter(fh, chunk_size=CHUNK_BYTES, compression=COMPRESSION, level=COMPRESSION_LEVEL)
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
        tick_ns = np.rint(ctrl.time_s * 1e9).astype(np.int64)  # every tick's log time
        n_sub, n_ticks, last = cfg.substeps, ctrl.time_s.size, phys.time_s.size - 1
        step_ns = np.rint(phys.time_s * 1e9).astype(np.int64)  # every physics step's
        _, world_pos, world_quat, tip_quat = body_poses(scene, ctrl.q_meas[::BLOCK_TICKS])  # row k // BLOCK_TICKS
        # /tf is the kinematic tree, link to link: each body in its parent's frame, every block (a viewer
        # that joins late, or reads a file from the middle, finds every frame)
        names, parents, parent_index = body_tree(scene)
        pos, quat = relative_poses(world_pos, world_quat, parent_index)
        block_ns = tick_ns[::BLOCK_TICKS]
        blocks = block_ns.size
        joints = scene.robot.joints
        true_surface, model_surface = result.surfaces  # as the trial set them up
        # /control/tick: the control record, Lambda's first row, delta and the measured normal velocity
        # against the controller's surface model at each tick's last physics step
        ends = np.minimum((np.arange(n_ticks) + 1) * n_sub - 1, last)
        vn_meas = normal_velocity(model_surface, phys.tip_pos_m[ends], phys.tip_vel_mps[ends])
        delta = np.full(n_ticks, cfg.modulation.delta_mps)
        columns = {"t": ctrl.time_s, "lambda_row": ctrl.lam_rows(), "delta_mps": delta, "vn_meas": vn_meas}
        ticks = row_messages([columns[name] if name in columns else getattr(ctrl, name) for name, _ in TICK_FIELDS])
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
        block_steps = np.arange(blocks) * BLOCK_TICKS * n_sub  # each block's first physics step
        block_last = np.minimum(block_steps + BLOCK_TICKS * n_sub, last + 1) - 1  # and its last
        contact_steps, contacts = _contact_messages(cfg, phys, true_surface)
        onsets = np.asarray(result.impact_onsets, dtype=np.int64)
        impact_vn = normal_velocity(true_surface, phys.tip_pos_m[onsets], phys.tip_vel_mps[onsets]).tolist()
        impacts = [
            json.dumps({"t": float(phys.time_s[i]), "onset": n, "normal_velocity_mps": vn}).encode()
            for n, (i, vn) in enumerate(zip(onsets.tolist(), impact_vn, strict=True))
        ]
        # Every channel's messages: (topic, block, log times, payloads). Block by block of BLOCK_TICKS
        # control ticks, in time order (a truncated file keeps every channel up to the damage), and
        # within a block in this order; a contact sample or an impact goes to the block that holds its
        # physics step.
        streams = [
            ("/tf", frame_transforms_messages(block_ns, pos, quat, parents, names)),
            ("/joints/measured", joint_states_messages(block_ns, joints, ctrl.q_meas[::BLOCK_TICKS])),
            (
                "/joints/commanded",
                joint_states_messages(block_ns, joints, ctrl.q_cmd[::BLOCK_TICKS], ctrl.qd_cmd[::BLOCK_TICKS]),
            ),
            (
                "/tool/tip",
                row_messages(
                    [ctrl.time_s[::BLOCK_TICKS], phys.tip_pos_m[block_steps], tip_quat, phys.tip_vel_mps[block_steps]]
                ),
            ),
        ]
        # (channel, each message's block, log times, payloads), in their order within a block
        order = [(ids[topic], np.arange(blocks), block_ns, data) for topic, data in streams]
        order.append((ids["/control/tick"], np.arange(n_ticks) // BLOCK_TICKS, tick_ns, ticks))
        physics_messages = physics.messages(BLOCK_TICKS * n_sub)
        order.append((ids["/physics/samples"], np.arange(blocks), step_ns[block_steps], physics_messages))
        for topic, steps, data in (("/contact", contact_steps, contacts), ("/events/impact", onsets, impacts)):
            order.append((ids[topic], np.searchsorted(block_last, steps), step_ns[steps], data))
        # One stable sort by block (each channel is in time order), /scene first, then one write.
        channels = np.concatenate([np.full(len(data), cid) for cid, _, _, data in order])
        block = np.concatenate([b for _, b, _, _ in order])
        times = np.concatenate([t for _, _, t, _ in order])
        payloads = [p for *_, data in order for p in data]
        first = np.argsort(block, kind="stable")
        scene_payload = _scene_payload(scene, cfg)
        writer.add_messages(
            np.concatenate([[ids["/scene"]], channels[first]]),
            np.concatenate([tick_ns[:1], times[first]]),  # /scene at the first tick's time
            [scene_payload, *map(payloads.__getitem__, first.tolist())],
        )
        # The trial's metrics as it computed them, last and sealed: `wipe replay` recomputes them from
        # the signals above and names any difference.
        metrics = getattr(result, "metrics", None)
        if metrics is not None:
            writer.add_metadata("metrics", sealed({"metrics": json.dumps(_clean(metrics), sort_keys=True)}))
        writer.finish()
    return path
