"""Read a trial back from `trial.mcap`, also when it is truncated or corrupt (McapDamaged carries what
was read before the damage); files written before /control/tick still read."""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from iiwa_wipe.robots import get_robot
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.io import read_regular
from iiwa_wipe.sim.physics_record import PhysicsRecord
from iiwa_wipe.sim.record.protobuf import decode_packed
from iiwa_wipe.sim.record.schemas import CONTROL_FIELDS, PHYSICS_FIELDS, TICK_FIELDS, control_fields
from iiwa_wipe.sim.record.seal import SEAL_KEY, seal_problem
from iiwa_wipe.sim.result import JOINTS


class McapDamaged(RuntimeError):
    """The file is truncated or corrupt; `trial` holds what was read before the damage."""

    def __init__(self, message: str, trial: McapTrial, seal: bool = False) -> None:
        super().__init__(message)
        self.trial = trial
        self.seal = seal  # the metadata's seal is broken: nothing in the file can be trusted


@dataclass(kw_only=True)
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
    sealed: bool = False  # its metadata carries seals, and they match (files before the seals have none)
    metrics: dict | None = None  # the metrics the trial computed, as its sealed 'metrics' metadata holds them


UNSEALED_KEYS = {"config", "seed", "versions", "setup", "trial"}  # the 'trial' metadata before the seals


def _check_seals(metadata: dict[str, dict]) -> str | None:
    """What is wrong with the file's metadata seals, or None. A file written before the seals (no seal
    and no 'metrics' record) reads, unsealed; one with a key of neither kind is damaged."""
    trial = metadata.get("trial", {})
    if SEAL_KEY not in trial and "metrics" not in metadata:
        unknown = sorted(set(trial) - UNSEALED_KEYS)
        return f"its 'trial' metadata has unknown keys {unknown}" if unknown else None
    for name in ("trial", "metrics"):
        if name in metadata:
            problem = seal_problem(name, metadata[name])
            if problem is not None:
                return problem
    return None


def read_trial_mcap(path: str | os.PathLike, topics: set[str] | None = None) -> McapTrial:
    """Read a trial log. A truncated or corrupt file raises McapDamaged naming the file and the damage,
    carrying every message read before it. `topics`: decode only these (None: all); every message is
    still read, counted and CRC-checked.

    Long because the file is read in one pass, message by message, each channel's decoder a short branch
    filling its arrays, so that a damaged file keeps everything read before the damage."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such MCAP file: {path}")
    # foxglove's generated protobuf classes, only when a file is read
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates as _JS

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    meta: dict = {}
    metadata: dict[str, dict] = {}
    samples: list[dict] = []
    ticks: list[dict] = []
    trial = McapTrial(path=path, meta=meta, config=None, physics=None)
    damage = None
    data = read_regular(path)  # never through a link, never blocking on a FIFO
    try:
        reader = StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=False, validate_crcs=True)
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Metadata) and record.name in ("trial", "metrics"):
                metadata[record.name] = dict(record.metadata)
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
    meta.update(metadata.get("trial", {}))
    meta.pop(SEAL_KEY, None)
    seal_damage = _check_seals(metadata)
    if seal_damage is not None:
        trial.damage = seal_damage
        raise McapDamaged(f"{path}: {seal_damage}; its config and metrics cannot be trusted", trial, seal=True)
    trial.sealed = SEAL_KEY in metadata.get("trial", {})
    if "metrics" in metadata:
        trial.metrics = json.loads(metadata["metrics"]["metrics"])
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
            time_s=cat["t"],
            tip_pos_m=cat["tip_pos_m"],
            tip_vel_mps=cat["tip_vel_mps"],
            contact_count=cat["contact_count"],
            contact_force_n=cat["contact_force_n"],
            wrist_force_n=cat["wrist_force_n"],
            wrist_torque_nm=cat["wrist_torque_nm"],
            sensor_reading_n=cat.get("sensor_reading_n"),
            surface_offset_m=cat.get("surface_offset_m"),
        )
    if ticks:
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
