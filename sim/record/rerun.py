"""Rerun recordings of a trial: live (spawn a viewer, or connect to one) or saved to an .rrd file.

Everything is on the `sim_time` timeline (seconds of simulated time) and sent as columns once the
trial's signals are known (the simulation runs about 10x faster than real time, so the viewer fills
in at once). Layout (`blueprint`): the 3-D scene on the left; normal velocity with δ, Γ with ρ, contact
normal force with its target, and the region and phase on the right; commanded against measured
joint positions below.

Entities:
- world/robot/BODY (Transform3D over time) with world/robot/BODY/GEOM (static shapes in body frames);
- world/surface and world/transition_boundary (Γ = ρ, translucent): static meshes;
- world/ds_target (Points3D over time), world/tip_path (the measured tip path);
- world/contact (Arrows3D: the contact normal force at the contact point, 2 mm/N), world/impacts;
- events (TextLog: one entry per impact);
- plots/normal_velocity/{measured, delta}, plots/gamma/{measured, rho}, plots/force/{normal, target},
  plots/state/{region, phase, mode (baselines: 1 in force control)}, plots/joints/jointN/{measured, commanded}.
"""

from __future__ import annotations

import os
import socket
import uuid
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from iiwa_wipe.rotations import wxyz_to_xyzw
from iiwa_wipe.sim.metrics import contact_signals, normal_velocity
from iiwa_wipe.sim.physics_record import PhysicsRecord
from iiwa_wipe.sim.record.poses import body_poses
from iiwa_wipe.sim.viewer_meshes import robot_primitives, surface_mesh

TIMELINE = "sim_time"
FORCE_ARROW_M_PER_N = 0.002


@dataclass(frozen=True)
class RerunTarget:
    """Where a recording goes: spawn a viewer, connect to one (gRPC URL), or save to an .rrd file."""

    kind: str  # "spawn" | "connect" | "save"
    arg: str | None = None

    @classmethod
    def parse(cls, text: str) -> RerunTarget:
        kind, _, arg = text.partition("=")
        if kind == "spawn" and not arg:
            return cls("spawn")
        if kind == "connect":
            return cls("connect", arg or None)
        if kind == "save" and arg:
            return cls("save", arg)
        raise ValueError(f"--rerun must be spawn, connect, connect=URL or save=FILE.rrd, got {text!r}")


def blueprint() -> rrb.Blueprint:
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin="plots/normal_velocity", name="normal velocity (m/s)"),
        rrb.TimeSeriesView(origin="plots/gamma", name="Γ (m)"),
        rrb.TimeSeriesView(origin="plots/force", name="contact normal force (N)"),
        rrb.TimeSeriesView(
            origin="plots/state", name="region (0 free, 1 transition, 2 contact), phase, baseline mode (1 force)"
        ),
    )
    top = rrb.Horizontal(rrb.Spatial3DView(origin="world", name="scene"), plots, column_shares=[3, 2])
    return rrb.Blueprint(
        rrb.Vertical(top, rrb.TimeSeriesView(origin="plots/joints", name="joints (rad)"), row_shares=[3, 1]),
        collapse_panels=True,
    )


def open_recording(target: RerunTarget, name: str) -> rr.RecordingStream:
    """A recording named `name` with an id of its own: two trials (or two replays of one) sent to one
    viewer stay two recordings."""
    rec = rr.RecordingStream("iiwa-wipe", recording_id=f"{name}-{uuid.uuid4().hex[:12]}")
    if target.kind == "spawn":
        rec.spawn()
    elif target.kind == "connect":
        rec.connect_grpc(target.arg) if target.arg else rec.connect_grpc()
    else:
        rec.save(target.arg)
    rec.send_recording_name(name)
    rec.send_blueprint(blueprint())
    return rec


def _series(rec, path: str, t: np.ndarray, values: np.ndarray) -> None:
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)], columns=rr.Scalars.columns(scalars=values))


def log_trial(rec: rr.RecordingStream, cfg, scene, physics: PhysicsRecord, control, onsets, surface) -> None:
    """Log one trial's scene and signals. `control` is the loop's ControlRecord (or one read back from
    an MCAP file): the same function draws a live trial and a replay. `onsets`: the impacts' physics
    steps, and `surface`: the true surface (a live trial's result's; a replay's caller finds them from
    the config: experiments/cli/inspect.py).

    Long because Rerun's logging is a sequence of entity paths, each logged with its archetype (the arm's
    primitives, the surfaces, the bodies' transforms, the time series, the joints, the impacts); the blocks
    share the trial's arrays and the recording stream."""
    # Static geometry: the arm's and tool's shapes in their body frames, the surface, the Γ = ρ shell.
    pre = scene.robot.prefix
    for p in robot_primitives(scene.model, pre, capsules=True):
        path = f"world/robot/{p.frame.removeprefix(pre)}/{p.name.split('/')[-1]}"
        color = [int(255 * c) for c in p.rgba]
        rec.log(path, rr.Transform3D(translation=p.pos, quaternion=wxyz_to_xyzw(p.quat)), static=True)
        if p.kind == "mesh":  # the arm's own meshes (the Panda's collision STLs), in the geom's frame
            rec.log(
                path,
                rr.Mesh3D(vertex_positions=p.vertices, triangle_indices=p.triangles, albedo_factor=color),
                static=True,
            )
        elif p.kind == "box":
            rec.log(path, rr.Boxes3D(half_sizes=[p.size / 2], colors=[color], fill_mode="solid"), static=True)
        elif p.kind == "sphere":
            rec.log(path, rr.Ellipsoids3D(half_sizes=[p.size / 2], colors=[color], fill_mode="solid"), static=True)
        elif p.kind == "capsule":  # Rerun's runs from its origin along +z: centre it as MuJoCo's
            length = float(p.size[2])
            rec.log(
                path,
                rr.Capsules3D(
                    lengths=[length], radii=[p.size[0] / 2], translations=[[0.0, 0.0, -length / 2]], colors=[color]
                ),
                static=True,
            )
        else:
            rec.log(
                path,
                rr.Cylinders3D(lengths=[p.size[2]], radii=[p.size[0] / 2], colors=[color], fill_mode="solid"),
                static=True,
            )
    for name, offset, rgba in (
        ("surface", 0.0, (158, 163, 173, 255)),
        ("transition_boundary", cfg.modulation.rho_m, (50, 150, 255, 40)),
    ):
        v, tri = surface_mesh(cfg, offset)
        rec.log(f"world/{name}", rr.Mesh3D(vertex_positions=v, triangle_indices=tri, albedo_factor=rgba), static=True)

    t_ctrl = control.time_s
    names, pos, quat, _ = body_poses(scene, control.q_meas)
    for b, name in enumerate(names):
        rec.send_columns(
            f"world/robot/{name.removeprefix(pre)}",
            indexes=[rr.TimeColumn(TIMELINE, duration=t_ctrl)],
            columns=rr.Transform3D.columns(translation=pos[:, b], quaternion=wxyz_to_xyzw(quat[:, b])),
        )
    rec.send_columns(
        "world/ds_target",
        indexes=[rr.TimeColumn(TIMELINE, duration=t_ctrl)],
        columns=rr.Points3D.columns(positions=control.target).partition(np.ones(t_ctrl.size, dtype=int)),
    )
    rec.log("world/ds_target", rr.Points3D.from_fields(radii=0.006, colors=[255, 200, 0]), static=True)
    rec.log("world/tip_path", rr.LineStrips3D([control.x_meas], colors=[[0, 200, 80]], radii=0.001), static=True)

    t = physics.time_s
    contact, gap, vn, force = contact_signals(surface, physics)
    _series(rec, "plots/normal_velocity/measured", t, vn)
    _series(rec, "plots/gamma/measured", t, gap)
    _series(rec, "plots/force/normal", t, force)
    ends = np.array([t[0], t[-1]])
    _series(rec, "plots/normal_velocity/delta", ends, np.full(2, cfg.modulation.delta_mps))
    _series(rec, "plots/gamma/rho", ends, np.full(2, cfg.modulation.rho_m))
    if cfg.contact.force_target_n is not None:
        _series(rec, "plots/force/target", ends, np.full(2, cfg.contact.force_target_n))
    for path, label, color in (
        ("plots/normal_velocity/delta", "δ", [0, 0, 0]),
        ("plots/gamma/rho", "ρ", [220, 0, 0]),
        ("plots/force/target", "target", [0, 0, 0]),
    ):
        rec.log(path, rr.SeriesLines(names=label, colors=[color]), static=True)
    _series(rec, "plots/state/region", t_ctrl, control.region.astype(float))
    _series(rec, "plots/state/phase", t_ctrl, control.phase.astype(float))
    if cfg.controller not in ("modulated", "nominal"):  # a baseline: its position/force mode
        _series(rec, "plots/state/mode", t_ctrl, control.mode.astype(float))
    for j in range(control.q_meas.shape[1]):
        _series(rec, f"plots/joints/joint{j + 1}/measured", t_ctrl, control.q_meas[:, j])
        _series(rec, f"plots/joints/joint{j + 1}/commanded", t_ctrl, control.q_cmd[:, j])

    # Contact arrows at the control rate (a zero arrow out of contact), impacts as events.
    idx = np.arange(0, t.size, cfg.substeps)
    normals = surface.gradient(physics.tip_pos_m[idx])
    points = physics.tip_pos_m[idx] - gap[idx, None] * normals
    rec.send_columns(
        "world/contact",
        indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
        columns=rr.Arrows3D.columns(
            origins=points, vectors=normals * (force[idx] * FORCE_ARROW_M_PER_N)[:, None]
        ).partition(np.ones(idx.size, dtype=int)),
    )
    for n, i in enumerate(onsets):
        rec.set_time(TIMELINE, duration=float(t[i]))
        rec.log(
            "events",
            rr.TextLog(
                f"impact {n + 1} at t = {t[i]:.4f} s, normal velocity {vn[i] * 1000:+.2f} mm/s",
                level="WARN" if n else "INFO",
            ),
        )
    if onsets:
        rec.log(
            "world/impacts", rr.Points3D(physics.tip_pos_m[onsets], radii=0.004, colors=[[255, 40, 40]]), static=True
        )


RERUN_TIMEOUT_S = 10.0
DEFAULT_GRPC = ("127.0.0.1", 9876)


class RerunUnavailable(RuntimeError):
    """The viewer could not be reached, spawned or written to (named); the trial's own files are unaffected."""


def _grpc_address(url: str | None) -> tuple[str, int]:
    """host and port of a Rerun gRPC URL (rerun+http://HOST:PORT/proxy), Rerun's default when None."""
    if not url:
        return DEFAULT_GRPC

    parsed = urlparse(url.replace("rerun+", "", 1))
    if not parsed.hostname or not parsed.port:
        raise RerunUnavailable(f"--rerun connect={url}: not a Rerun gRPC URL (rerun+http://HOST:PORT/proxy)")
    return parsed.hostname, parsed.port


def record(
    target: RerunTarget,
    name: str,
    cfg,
    scene,
    physics: PhysicsRecord,
    control,
    onsets: list[int],
    surface,
    timeout_s: float = RERUN_TIMEOUT_S,
) -> None:
    """Log a trial to `target`; a saved .rrd is written as FILE.partial and renamed when complete. A
    viewer that cannot be reached within `timeout_s` (connect), cannot be started (spawn) or a file that
    cannot be written (save) raises RerunUnavailable, and nothing is left behind."""
    final = None
    if target.kind == "save":
        final = Path(target.arg)
        if final.is_dir():
            raise RerunUnavailable(f"--rerun save={final}: a directory, not a .rrd file")
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RerunUnavailable(f"--rerun save={final}: {exc.strerror or exc}") from None
        target = RerunTarget("save", str(final.with_name(final.name + ".partial")))
    _reachable(target, timeout_s)
    try:
        rec = open_recording(target, name)
        log_trial(rec, cfg, scene, physics, control, onsets, surface)
        rec.flush(timeout_sec=timeout_s)
        rec.disconnect()
    except Exception as exc:  # noqa: BLE001 - any viewer or file failure, named; the science is elsewhere
        if final is not None:
            Path(target.arg).unlink(missing_ok=True)
        raise RerunUnavailable(f"--rerun {target.kind}: {type(exc).__name__}: {exc}") from None
    if final is not None:
        os.replace(target.arg, final)


def _reachable(target: RerunTarget, timeout_s: float) -> None:
    """Raise RerunUnavailable where a connect target has no viewer listening."""
    if target.kind != "connect":
        return
    host, port = _grpc_address(target.arg)
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise RerunUnavailable(
            f"no Rerun viewer at {host}:{port} ({exc.strerror or exc}); start one with `rerun`, or drop --rerun"
        ) from None


class LiveRecording:
    """A recording a trial streams to while it runs (a spawned or connected viewer): every control tick,
    the tip, its normal velocity on the true surface and the force the controller reads; when the
    trial ends, the whole trial at physics rate into the same recording (`log_trial`), so that the live
    plots fill in. A viewer that cannot be reached does not stop the trial: `finish` raises its
    RerunUnavailable after the trial, when the results are safe."""

    def __init__(self, target: RerunTarget, name: str, timeout_s: float = RERUN_TIMEOUT_S):
        if target.kind not in ("spawn", "connect"):
            raise ValueError(f"a live recording goes to a viewer (spawn or connect), not {target.kind!r}")
        self.target, self.name, self.timeout_s = target, name, timeout_s
        self.rec: rr.RecordingStream | None = None
        self.error: RerunUnavailable | None = None
        self.ticks = 0

    def start(self, trial, cfg) -> None:
        self.surface, self.slices = trial.true_surface, trial.scene.sensor_slices
        try:
            _reachable(self.target, self.timeout_s)
            self.rec = open_recording(self.target, self.name)
        except RerunUnavailable as exc:
            self.error = exc
        except Exception as exc:  # noqa: BLE001 - a viewer that cannot start, named after the trial
            self.error = RerunUnavailable(f"--rerun {self.target.kind}: {type(exc).__name__}: {exc}")

    def tick(self, view) -> None:
        if self.rec is None:
            return

        tip, vel = view.sensordata[self.slices["tip_pos"]], view.sensordata[self.slices["tip_linvel"]]
        rec = self.rec
        rec.set_time(TIMELINE, duration=view.t_s)
        rec.log("world/tip_live", rr.Points3D([tip], radii=0.004, colors=[[0, 200, 80]]))
        rec.log("plots/normal_velocity/measured", rr.Scalars(float(normal_velocity(self.surface, tip, vel))))
        rec.log("plots/force/read", rr.Scalars(float(view.force_n)))
        self.ticks += 1

    def finish(self, result) -> None:
        if self.error is not None:
            raise self.error
        try:
            log_trial(self.rec, result.config, result.scene, result.physics, result.control, **_from_result(result))
            self.rec.flush(timeout_sec=self.timeout_s)
            self.rec.disconnect()
        except Exception as exc:  # noqa: BLE001 - any viewer failure, named; the science is elsewhere
            raise RerunUnavailable(f"--rerun {self.target.kind}: {type(exc).__name__}: {exc}") from None


def _from_result(result) -> dict:
    """What a live trial's result gives `log_trial` beyond its records: the impact onsets and the true
    surface, on the trial's own surfaces."""
    return {"onsets": result.impact_onsets, "surface": result.surfaces[0]}


def record_trial(target: RerunTarget, result, name: str = "trial") -> None:
    record(target, name, result.config, result.scene, result.physics, result.control, **_from_result(result))
