"""The MCAP trial log's message layouts: the JSON Schema of the one JSON channel (the impacts) and the
fields of our protobuf messages (sim/record/__init__.py lists the channels)."""

from __future__ import annotations

import functools

from iiwa_wipe.sim.result import SCALAR_SIGNALS, VEC_SIGNALS, signal_widths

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


_NUM = {"type": "number"}
SCHEMAS: dict[str, dict] = {
    "iiwa_wipe.Impact": _obj(
        {"t": _NUM, "onset": {"type": "integer"}, "normal_velocity_mps": _NUM},
        title="An impact: a contact onset after a loss of contact (sim/metrics.py)",
    ),
}

# Our protobuf messages hold doubles only: a packed repeated double (3-vectors and joint vectors
# row-major) is one length-delimited field of little-endian float64s, a plain one 8 bytes after its key.
# They are encoded (sim/record/protobuf.py) and decoded by hand, so that a channel costs numpy's bytes of
# its arrays, not a Python float per value. /physics/samples holds several samples a message; the
# others (SCALAR_MESSAGES, below) one.
# /physics/samples, iiwa_wipe.PhysicsSamples: every physics step.
PHYSICS_FIELDS = (
    ("t", 1),
    ("tip_pos_m", 3),
    ("tip_vel_mps", 3),
    ("contact_count", 1),
    ("contact_force_n", 3),
    ("wrist_force_n", 3),
    ("wrist_torque_nm", 3),
    ("sensor_reading_n", 1),  # only where the trial had a faulted sensor (sim/stages/sensor.py): a field a file lacks
    ("surface_offset_m", 1),  # only where the surface was a compliant sheet (scenes/compliance.py)
)
# /control/ticks, iiwa_wipe.ControlTicks: every control tick (sim/result.py's ControlRecord + Lambda's row).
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
# /tool/tip, iiwa_wipe.ToolTip (50 Hz) and /contact, iiwa_wipe.Contact (`contact_sample_indices`): one
# sample a message, like /control/tick. JSON until issue 31 (the same fields; its floats' repr cost more
# than the rest of the writer's messages together: docs/performance.md).
TIP_FIELDS = (("t", 1), ("position_m", 3), ("orientation_wxyz", 4), ("velocity_mps", 3))
CONTACT_FIELDS = (("t", 1), ("count", 1), ("normal_force_n", 1), ("force_n", 3), ("normal", 3), ("point_m", 3))
PACKED = {
    "iiwa_wipe.PhysicsSamples": PHYSICS_FIELDS,
    "iiwa_wipe.ControlTicks": CONTROL_FIELDS,
    "iiwa_wipe.ControlTick": TICK_FIELDS,
    "iiwa_wipe.ToolTip": TIP_FIELDS,
    "iiwa_wipe.Contact": CONTACT_FIELDS,
}
# One row a message (protobuf.row_messages): width-1 fields are plain doubles, the wider ones repeated.
SCALAR_MESSAGES = {"iiwa_wipe.ControlTick", "iiwa_wipe.ToolTip", "iiwa_wipe.Contact"}


@functools.cache
def packed_descriptor(name: str) -> bytes:
    """FileDescriptorSet of one PACKED message, so Foxglove and Rerun can decode the channel."""
    # protobuf's descriptors, only when the packed schema is built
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


def control_fields(n_joints: int) -> tuple[tuple[str, int], ...]:
    """CONTROL_FIELDS for an arm of n joints (the joint-wide fields are JOINTS wide)."""
    return signal_widths(CONTROL_FIELDS, n_joints)
