"""MCAP and Rerun files read back: channels, schemas, counts, timestamps, replay, damage, atomicity."""

import json
from pathlib import Path

import mcap.reader
import numpy as np
import pytest
from rerun.chunk import McapReader, RrdReader
from typer.testing import CliRunner

from iiwa_wipe.experiments.cli import app
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.record.mcap_read import McapDamaged, read_trial_mcap
from iiwa_wipe.sim.record.mcap_write import contact_sample_indices, write_trial_mcap
from iiwa_wipe.sim.record.protobuf import PackedBlocks, decode_packed, encode_packed
from iiwa_wipe.sim.record.rerun import RerunTarget, record, record_trial
from iiwa_wipe.sim.record.schemas import BLOCK_TICKS, PACKED
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.geometry import trial_impact_onsets
from iiwa_wipe.sim.trial.loop import run_trial
from iiwa_wipe.sim.trial.replay import control_record, replay_file

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """(config, result, scene, mcap path) for a stable modulated trial and a bouncing nominal one."""
    out = {}
    for name, controller in (("modulated", "modulated"), ("nominal", "nominal")):
        cfg = TrialConfig(controller=controller, seed=0)
        scene = setup_trial(cfg).scene
        result = run_trial(cfg, scene)
        path = write_trial_mcap(tmp_path_factory.mktemp(name) / "trial.mcap", result, {"setup": name, "trial": 0})
        out[name] = (cfg, result, scene, path)
    assert out["nominal"][1].metrics["impacts"] >= 2  # the replay test covers a bounce
    return out


def _messages(path):
    with open(path, "rb") as fh:
        reader = mcap.reader.make_reader(fh)
        summary = reader.get_summary()
        msgs = [(ch.topic, sc, m.log_time, m.data) for sc, ch, m in reader.iter_messages(log_time_order=False)]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    return summary, msgs, meta


def test_channels_schemas_and_metadata(trials):
    cfg, result, _, path = trials["modulated"]
    summary, msgs, meta = _messages(path)
    by_topic = {ch.topic: (ch.message_encoding, summary.schemas[ch.schema_id]) for ch in summary.channels.values()}
    expected = {
        "/scene": "foxglove.SceneUpdate",
        "/tf": "foxglove.FrameTransforms",
        "/joints/measured": "foxglove.JointStates",
        "/joints/commanded": "foxglove.JointStates",
        "/tool/tip": "iiwa_wipe.ToolTip",
        "/contact": "iiwa_wipe.Contact",
        "/events/impact": "iiwa_wipe.Impact",
        "/control/tick": "iiwa_wipe.ControlTick",
        "/physics/samples": "iiwa_wipe.PhysicsSamples",
    }
    assert {t: s.name for t, (_, s) in by_topic.items()} == expected
    for topic, (encoding, schema) in by_topic.items():
        assert encoding == ("json" if schema.encoding == "jsonschema" else "protobuf"), topic
        if schema.encoding == "jsonschema":
            assert json.loads(schema.data)["type"] == "object"
    trial = meta["trial"]
    assert TrialConfig.model_validate_json(trial["config"]) == cfg
    assert trial["seed"] == "0" and "mujoco" in json.loads(trial["versions"])
    assert (trial["setup"], trial["trial"]) == ("modulated", "0")


def test_message_counts_match_duration_and_rates_and_times_are_monotonic(trials):
    cfg, result, _, path = trials["modulated"]
    _, msgs, _ = _messages(path)
    counts, times = {}, {}
    for topic, _, t, _ in msgs:
        counts[topic] = counts.get(topic, 0) + 1
        times.setdefault(topic, []).append(t)
    ticks, steps = result.control.time_s.size, result.physics.time_s.size
    blocks = -(-ticks // BLOCK_TICKS)
    assert steps == ticks * cfg.substeps
    for topic in ("/tf", "/joints/measured", "/joints/commanded", "/tool/tip", "/physics/samples"):
        assert counts[topic] == blocks, topic
    assert counts["/control/tick"] == ticks  # one message a tick: a 200 Hz series in a plot
    contact = result.physics.contact_count > 0
    assert counts["/contact"] == contact_sample_indices(contact, cfg.substeps, 40).size
    assert counts["/contact"] > ticks  # physics rate around the contact changes, control rate elsewhere
    assert counts["/events/impact"] == result.metrics["impacts"]
    assert counts["/scene"] == 1
    for topic, ts in times.items():
        assert np.all(np.diff(ts) > 0), topic
    duration = (max(max(ts) for ts in times.values()) - min(min(ts) for ts in times.values())) / 1e9
    assert duration == pytest.approx(result.physics.time_s[-1] - result.physics.time_s[0], abs=cfg.control_dt_s)
    back = read_trial_mcap(path)
    np.testing.assert_array_equal(back.physics.contact_force_n, result.physics.contact_force_n)
    np.testing.assert_array_equal(back.control["q_cmd"], result.control.q_cmd)
    np.testing.assert_allclose(back.control["lambda_row"], result.control.lam_rows())


def test_the_impact_markers_are_the_impacts_counted_on_a_compliant_sheet(tmp_path):
    """The markers come from the signals that the metrics count: on a compliant sheet the gap rule
    measures the gap to the sheet where it is at that step. Markers that measured it to the sheet at
    rest (before) showed 3 of this trial's 4 impacts."""
    cfg = TrialConfig(scene="fender", seed=1, sheet={"model": "panel"})
    scene = setup_trial(cfg).scene
    result = run_trial(cfg, scene)
    assert result.physics.surface_offset_m is not None and result.metrics["impacts"] >= 2
    path = write_trial_mcap(tmp_path / "trial.mcap", result)
    marked = [json.loads(data) for topic, _, _, data in _messages(path)[1] if topic == "/events/impact"]
    assert len(marked) == result.metrics["impacts"] == len(result.impact_onsets)
    times = [float(result.physics.time_s[i]) for i in result.impact_onsets]
    assert [m["t"] for m in marked] == times
    # a replay's markers (Rerun's, from the file alone) are the same steps
    assert trial_impact_onsets(cfg, read_trial_mcap(path).physics) == result.impact_onsets


def test_a_control_tick_is_a_plain_protobuf_message_of_scalars(trials):
    """What Foxglove does with /control/tick: decode it with a message class built from the file's own
    schema; `vn_ref` is then a double (plottable as a series), the vectors repeated, delta beside."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    cfg, result, _, path = trials["modulated"]
    summary, msgs, _ = _messages(path)
    schema = next(s for _, s, _, _ in msgs if s is not None and s.name == "iiwa_wipe.ControlTick")
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("iiwa_wipe.ControlTick"))
    ticks = [cls.FromString(data) for topic, _, _, data in msgs if topic == "/control/tick"]
    k = len(ticks) // 2
    assert ticks[k].vn_ref == result.control.vn_ref[k] and ticks[k].delta_mps == cfg.modulation.delta_mps
    assert list(ticks[k].q_cmd) == result.control.q_cmd[k].tolist()
    assert isinstance(ticks[k].gamma_ref, float)


def test_the_foxglove_layout_plots_fields_a_trial_file_has(trials):
    """docs/foxglove-layout.json's plot paths name channels of a trial.mcap and fields of their schemas."""
    _, _, _, path = trials["modulated"]
    summary, msgs, _ = _messages(path)
    fields = {}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        if schema.encoding == "jsonschema":
            fields[ch.topic] = set(json.loads(schema.data)["properties"])
        elif schema.name.startswith("iiwa_wipe."):
            fields[ch.topic] = {name for name, _ in PACKED[schema.name]}
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    assert len(paths) >= 4
    for value in paths:
        topic, field = value.split(".", 1)
        assert field in fields.get(topic, set()), value
    assert "/control/tick.delta_mps" in paths and any(p.startswith("/contact.") for p in paths)


def test_packed_blocks_are_encode_packed_of_the_slices():
    rng = np.random.default_rng(0)
    arrays = [rng.normal(size=10), rng.normal(size=(10, 3)), rng.normal(size=(10, 7))]
    blocks = PackedBlocks(arrays)
    for start, stop in ((0, 4), (4, 8), (8, 12), (10, 14)):  # the last two run past the end
        assert blocks.message(start, stop) == encode_packed([a[start:stop] for a in arrays])
    for rows in (1, 3, 4, 10, 11):  # every range at once: the full ones as a table, a short last one
        assert blocks.messages(rows) == [blocks.message(i, i + rows) for i in range(0, 10, rows)]
    with pytest.raises(ValueError, match="field 2 has 9 rows"):
        PackedBlocks([arrays[0], arrays[1][:9]])
    back = decode_packed(blocks.message(2, 5), (("a", 1), ("b", 3), ("c", 7)))
    np.testing.assert_array_equal(back["c"], arrays[2][2:5])


def test_the_tip_and_contact_channels_hold_the_recorded_values(trials):
    """/contact and /tool/tip as a stock decoder reads them (mcap_protobuf, from the file's own schema):
    every sample's values, bit for bit (JSON until issue 31: the same fields)."""
    from mcap_protobuf.decoder import DecoderFactory

    _, result, _, path = trials["modulated"]
    phys = result.physics
    decoded = {"/contact": [], "/tool/tip": []}
    with open(path, "rb") as fh:
        reader = mcap.reader.make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, proto in reader.iter_decoded_messages(topics=list(decoded)):
            decoded[channel.topic].append((message.log_time, proto))
    idx = contact_sample_indices(phys.contact_count > 0, 20, 40)
    contact = [proto for _, proto in decoded["/contact"]]
    assert [c.t for c in contact] == phys.time_s[idx].tolist()
    assert [t for t, _ in decoded["/contact"]] == np.rint(phys.time_s[idx] * 1e9).astype(int).tolist()
    assert [c.count for c in contact] == phys.contact_count[idx].tolist()
    assert [list(c.force_n) for c in contact] == phys.contact_force_n[idx].tolist()
    touching = [c for c in contact if c.count > 0]
    assert touching and all(c.normal_force_n >= 0 and list(c.normal) == [0.0, 0.0, 1.0] for c in touching)
    assert all(abs(c.point_m[2] - contact[0].point_m[2]) < 1e-12 for c in contact)  # on the plate's plane
    tips = [proto for _, proto in decoded["/tool/tip"]]
    assert [list(t.position_m) for t in tips] == phys.tip_pos_m[:: 20 * BLOCK_TICKS].tolist()
    assert [list(t.velocity_mps) for t in tips] == phys.tip_vel_mps[:: 20 * BLOCK_TICKS].tolist()
    assert [t.t for t in tips] == result.control.time_s[::BLOCK_TICKS].tolist()
    assert all(abs(np.linalg.norm(t.orientation_wxyz) - 1.0) < 1e-12 for t in tips)


def test_rerun_mcap_loader_finds_the_transforms(trials):
    _, _, _, path = trials["modulated"]
    frames, rows = set(), 0
    for chunk in McapReader(path, timeline_type="duration_ns").stream():
        if chunk.entity_path == "/tf":
            batch = chunk.to_record_batch()
            if "Transform3D:translation" in batch.schema.names:
                rows += chunk.num_rows
                for value in batch.column("Transform3D:child_frame").to_pylist():
                    frames.update(value if isinstance(value, list) else [value])
    assert rows > 0
    assert {"iiwa14/link1", "iiwa14/link7", "iiwa14/tool/tool"} <= frames


def test_rerun_mcap_loader_decodes_the_contact_and_tip_channels(trials):
    """Rerun reads /contact and /tool/tip field by field from the file's protobuf schemas (as JSON they
    were a column of raw bytes to it)."""
    _, result, _, path = trials["modulated"]
    rows = {"/contact": [], "/tool/tip": []}
    for chunk in McapReader(path, timeline_type="duration_ns").stream():
        if chunk.entity_path in rows:
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name.endswith(":message"):
                    rows[chunk.entity_path] += [row for cell in batch.column(name).to_pylist() for row in cell]
    idx = contact_sample_indices(result.physics.contact_count > 0, 20, 40)
    assert sorted(r["t"] for r in rows["/contact"]) == result.physics.time_s[idx].tolist()
    assert max(r["normal_force_n"] for r in rows["/contact"]) == pytest.approx(result.metrics["peak_contact_force"])
    assert len(rows["/tool/tip"]) == -(-result.control.time_s.size // BLOCK_TICKS)
    assert all(len(r["orientation_wxyz"]) == 4 for r in rows["/tool/tip"])


@pytest.mark.parametrize("name", ["modulated", "nominal"])
def test_replay_recomputes_the_live_metrics(trials, name):
    _, result, _, path = trials[name]
    metrics, damage, _ = replay_file(path)
    assert damage is None
    expected = {**result.metrics, "setup": name, "trial": 0, "status": "ok"}
    assert metrics == json.loads(json.dumps(expected))


def test_replay_cli_prints_the_metrics(trials):
    _, result, _, path = trials["modulated"]
    r = runner.invoke(app, ["replay", str(path)])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["pre_contact_normal_velocity"] == result.metrics["pre_contact_normal_velocity"]


def test_truncated_and_corrupt_files(trials, tmp_path):
    _, result, _, path = trials["modulated"]
    data = Path(path).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(McapDamaged, match=r"cut\.mcap: truncated") as err:
        read_trial_mcap(cut)
    partial = err.value.trial.physics
    assert 0 < partial.time_s.size < result.physics.time_s.size
    np.testing.assert_array_equal(partial.tip_pos_m, result.physics.tip_pos_m[: partial.time_s.size])
    metrics, damage, _ = replay_file(cut)
    assert metrics["partial"] is True and "truncated" in damage
    r = runner.invoke(app, ["replay", str(cut)])
    assert r.exit_code == 1 and "cut.mcap" in r.output and "truncated" in r.output
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    r = runner.invoke(app, ["replay", str(bad)])
    assert r.exit_code == 2 and "bad.mcap" in r.output and "not an MCAP file" in r.output
    r = runner.invoke(app, ["replay", str(tmp_path / "missing.mcap")])
    assert r.exit_code == 2 and "missing.mcap" in r.output


def test_a_crash_while_writing_leaves_no_file(trials, tmp_path, monkeypatch):
    """A crash after some chunks are in the partial file (the writer fails on its third chunk)."""
    from iiwa_wipe.sim.record.mcap_bulk import BulkWriter

    _, result, scene, _ = trials["modulated"]
    calls = {"n": 0}
    real = BulkWriter._close_chunk

    def failing(self):
        calls["n"] += 1
        if calls["n"] > 2:
            assert (tmp_path / "trial.mcap.partial").stat().st_size > 0  # two chunks written
            raise RuntimeError("simulated crash")
        return real(self)

    monkeypatch.setattr(BulkWriter, "_close_chunk", failing)
    target = tmp_path / "trial.mcap"
    with pytest.raises(RuntimeError, match="simulated crash"):
        write_trial_mcap(target, result)
    assert calls["n"] == 3
    assert not target.exists() and not (tmp_path / "trial.mcap.partial").exists()  # nothing torn, nothing left


EXPECTED_ENTITIES = {
    "/world/robot/link1",
    "/world/robot/link7",
    "/world/robot/tool/tool",
    "/world/surface",
    "/world/transition_boundary",
    "/world/ds_target",
    "/world/tip_path",
    "/world/contact",
    "/world/impacts",
    "/events",
    "/plots/normal_velocity/measured",
    "/plots/normal_velocity/delta",
    "/plots/gamma/measured",
    "/plots/gamma/rho",
    "/plots/force/normal",
    "/plots/state/region",
    "/plots/joints/joint1/measured",
    "/plots/joints/joint1/commanded",
}


def _rrd_entities(path):
    rows, times, entities = 0, [], set()
    reader = RrdReader(path)
    for chunk in reader.stream():
        entities.add(chunk.entity_path)
        if chunk.entity_path == "/plots/normal_velocity/measured":
            rows += chunk.num_rows
            column = chunk.to_record_batch().column("sim_time")
            times += column.cast("int64").to_pylist()  # durations in ns
    return entities, rows, times, reader


def test_rrd_holds_the_scene_the_plots_and_a_blueprint(trials, tmp_path):
    _, result, scene, _ = trials["modulated"]
    rrd = tmp_path / "trial.rrd"
    record_trial(RerunTarget.parse(f"save={rrd}"), result)
    assert not (tmp_path / "trial.rrd.partial").exists()
    entities, rows, times, reader = _rrd_entities(rrd)
    assert EXPECTED_ENTITIES <= entities and "/plots/state/mode" not in entities  # mode: baselines only
    assert any(e.startswith("/world/robot/link3/") for e in entities)  # the links' shapes
    assert rows == result.physics.time_s.size
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert reader.blueprints(), "the recording carries its layout"


def test_replay_into_rerun_has_the_live_layout(trials, tmp_path):
    cfg, result, scene, path = trials["modulated"]
    live, replayed = tmp_path / "live.rrd", tmp_path / "replay.rrd"
    record_trial(RerunTarget("save", str(live)), result)
    trial = read_trial_mcap(path)
    onsets = trial_impact_onsets(trial.config, trial.physics)
    replay = (trial.config, scene, trial.physics, control_record(trial), onsets, result.surfaces[0])
    record(RerunTarget("save", str(replayed)), "replay", *replay)
    a, b = _rrd_entities(live), _rrd_entities(replayed)
    assert a[0] == b[0] and a[1] == b[1] and a[2] == b[2]
    r = runner.invoke(app, ["replay", str(path), "--rerun", f"save={tmp_path / 'cli.rrd'}"])
    assert r.exit_code == 0 and (tmp_path / "cli.rrd").is_file()


def test_bad_rerun_targets_are_rejected():
    for bad in ("show", "save", "save="):
        with pytest.raises(ValueError, match="--rerun"):
            RerunTarget.parse(bad)
    r = runner.invoke(app, ["run", "--rerun", "tv"])
    assert r.exit_code == 2 and "--rerun" in r.output


def test_files_written_by_older_versions_still_read_and_replay(tmp_path):
    """tests/data holds trial.mcap files written by the code of commit 3851584 (/control/ticks, 4 ticks a
    packed message; the scene named "plane", the plate's old name), one of them without `mode` (as before
    the baselines): they decode, a missing control field as zeros, and replay to the metrics that code
    wrote beside them."""
    from iiwa_wipe.sim.trial.replay import replay_file

    data = ROOT / "tests" / "data"
    old = read_trial_mcap(data / "trial_3851584.mcap")
    assert old.config.scene == "plate" and "/control/ticks" in old.counts and old.control["mode"].max() == 1
    metrics, damage, _ = replay_file(data / "trial_3851584.mcap")
    stored = json.loads((data / "trial_3851584.metrics.json").read_text())
    assert damage is None and {k: v for k, v in metrics.items() if k in stored and k != "scene"} == {
        k: v for k, v in stored.items() if k != "scene"
    }
    before = read_trial_mcap(data / "trial_before_mode.mcap").control
    assert np.all(before["mode"] == 0) and before["mode"].shape == before["t"].shape
    np.testing.assert_array_equal(before["force_meas"], old.control["force_meas"])
    np.testing.assert_array_equal(before["lambda_row"], old.control["lambda_row"])
    cfg = TrialConfig(controller="reach", seed=0, wipe={"duration_s": 0.2})
    scene = setup_trial(cfg).scene
    result = run_trial(cfg, scene)
    rrd = tmp_path / "reach.rrd"
    record_trial(RerunTarget.parse(f"save={rrd}"), result)
    entities = _rrd_entities(rrd)[0]
    assert "/plots/state/mode" in entities  # a baseline's position/force mode is plotted


def test_the_mcap_scene_and_tf_form_one_tree(trials):
    """/scene decodes as a foxglove SceneUpdate whose frames all appear in /tf; /tf is the kinematic tree
    (link to link, every frame in every message, no name ending in '/'); each schema is registered once."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    _, _, _, path = trials["modulated"]
    with open(path, "rb") as fh:
        reader = mcap.reader.make_reader(fh)
        summary = reader.get_summary()
        schema_names = [s.name for s in summary.schemas.values()]
        fh.seek(0)
        scene, tf_messages = None, []
        for _, channel, message in reader.iter_messages(topics=["/scene", "/tf"]):
            if channel.topic == "/scene":
                scene = SceneUpdate.FromString(message.data)
            else:
                tf_messages.append(FrameTransforms.FromString(message.data))
    assert len(schema_names) == len(set(schema_names))
    children = [{t.child_frame_id for t in m.transforms} for m in tf_messages]
    assert len(tf_messages) > 10 and all(c == children[0] for c in children)  # every frame, every message
    edges = {t.child_frame_id: t.parent_frame_id for t in tf_messages[0].transforms}
    assert not any(name.endswith("/") for name in edges)
    assert sum(p == "world" for p in edges.values()) == 1  # one root
    assert edges["iiwa14/link2"] == "iiwa14/link1" and edges["iiwa14/tool/tool"].startswith("iiwa14/")
    for frame in edges:  # every frame reaches the world through its parents
        seen = set()
        while frame != "world":
            assert frame not in seen and frame in edges
            seen.add(frame)
            frame = edges[frame]
    frames = {e.frame_id for e in scene.entities}
    assert frames - {"world"} <= set(edges), frames - set(edges)


def test_two_recordings_of_one_trial_stay_two_and_capsules_are_capsules(trials, tmp_path):
    from iiwa_wipe.sim.record.rerun import open_recording

    ids = set()
    for i in range(2):
        rec = open_recording(RerunTarget.parse(f"save={tmp_path / f'r{i}.rrd'}"), "trial")
        ids.add(rec.get_recording_id())
        rec.disconnect()
    assert len(ids) == 2 and all(i.startswith("trial-") for i in ids)
    _, result, scene, _ = trials["modulated"]
    rrd = tmp_path / "caps.rrd"
    record_trial(RerunTarget.parse(f"save={rrd}"), result)
    columns = set()
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.startswith("/world/robot/link3/"):
            columns |= set(chunk.to_record_batch().schema.names)
    assert any(c.startswith("Capsules3D:") for c in columns), sorted(columns)
    assert not any(c.startswith("Ellipsoids3D:") for c in columns)  # no longer a cylinder and two caps
