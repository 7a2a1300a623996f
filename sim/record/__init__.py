"""The trial's records: the MCAP log (`mcap_write`, `mcap_read`, with its layouts in `schemas`, its
packed and Foxglove protobuf messages encoded column-wise in `protobuf`, and its records written in bulk
by `mcap_bulk`), the Rerun recording (`rerun`) and the body poses both use (`poses`);
the sinks that write them for a trial (`sinks`), and `wipe replay`'s metrics from an MCAP file alone
(`replay`).

The MCAP file, `trial.mcap`:

Channels (log time = simulated time in ns; encoding, schema, rate: content):
- /scene (protobuf foxglove.SceneUpdate, once): link and tool geoms frame-locked to their bodies, the
  surface and the transition-region boundary Γ = ρ as meshes;
- /tf (protobuf foxglove.FrameTransforms, 50 Hz): world -> every moving body of the arm and the tool
  (all bodies in the first message), from the measured joints;
- /joints/measured, /joints/commanded (protobuf foxglove.JointStates, 50 Hz): positions; commanded
  also velocities;
- /tool/tip (protobuf iiwa_wipe.ToolTip, 50 Hz, one sample a message): measured tip position,
  orientation (wxyz), velocity;
- /contact (protobuf iiwa_wipe.Contact, one sample a message, physics rate within 10 ms of every contact
  change, control rate otherwise): contact count, normal force, force vector, surface normal, contact
  point; both were JSON before issue 31 (the same fields);
- /events/impact (json iiwa_wipe.Impact, one per impact): onset time and normal velocity;
- /control/tick (protobuf iiwa_wipe.ControlTick, one message every control tick, scalars as plain
  doubles: a plot of `/control/tick.vn_ref` is a 200 Hz series): the whole control record of sim/result.py
  (joints measured and commanded, DS state, Γ, v_n, N, region, phase, blend weight, ω, Λ's first row,
  press depth, wrist force), with δ and the tool's measured normal velocity (`delta_mps`, `vn_meas`)
  beside it; files written before it hold /control/ticks (4 ticks a packed message), still read;
- /physics/samples (protobuf iiwa_wipe.PhysicsSamples, every physics step, 4 ticks per message): the
  recorded sensors, from which `wipe replay` recomputes the metrics.
Metadata `trial`: the trial's config (JSON), set-up, trial index, seed and package versions, written
first so that a truncated file still says what it holds, and metadata `metrics` last, both sealed
(`seal`). The impacts' JSON Schema is in `schemas.SCHEMAS`, our protobuf messages' fields in
`schemas.PACKED`; Rerun's and Foxglove's MCAP loaders read the foxglove channels as a 3-D scene and
transforms, and ours field by field from the file's own protobuf schemas.
"""
