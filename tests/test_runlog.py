"""MCAP run logs and video: written by spacerobot_mj.output, read back by independent readers.

Readers: mcap's Python reader + mcap_protobuf's decoders (message classes rebuilt from the embedded
FileDescriptorSet, not ours), PyAV's H.264 decoder, and, when node is available, the Foxglove app's own
TypeScript libraries (check_mcap.mjs).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import av
import mujoco
import numpy as np
import pytest
from av.video.frame import PictureType
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from spacerobot_mj.output.layout import LAYOUT_FILES, PLOT_TOPIC, layouts, plot_paths
from spacerobot_mj.output.mcap_log import DEFAULT_T0_NS, TOPICS, RunLogger
from spacerobot_mj.output.scene import BodyFrames, body_transforms, scene_entities
from spacerobot_mj.output.state_message import POSE4_FIELDS, STATE_FIELDS, StateBlockEncoder, StateEncoder, StateField
from spacerobot_mj.output.video import VideoRecorder, annexb_nal_types
from spacerobot_mj.sim.mjcf import load_model, scene_xml
from tests.helpers import default_sigint

HERE = Path(__file__).resolve().parent
# check_mcap.mjs + node_modules and layout.json: beside tests/ (scratch) or in <repo>/foxglove/ (package).
NODE_DIR = next((d for d in (HERE.parent / "foxglove", HERE.parent) if (d / "check_mcap.mjs").exists()), HERE.parent)
LAYOUT = HERE.parent / "foxglove" / "layout.json"
N_STEPS = 300
DT_NS = 1_000_000  # physics step [ns] (scene.xml timestep 1 ms)
TF_EVERY = 10  # /tf at 100 Hz
VIDEO_EVERY = 33  # /camera at ~30 Hz
VIDEO_SIZE = (320, 240)  # small frames keep the run test fast; the video test uses 640x480
SCENE_PERIOD_NS = 100_000_000  # republish /scene every 0.1 s here, so a 0.3 s run has several
CHILD_TIMEOUT_S = 60.0  # generous: a child imports mujoco and compiles the model
SIGNAL_ATTEMPTS = 3  # signals land at random points of the write loop: try each a few times
EXPECTED_SCHEMAS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/state": "spacerobot.State",
    "/log": "foxglove.Log",
    "/camera": "foxglove.CompressedVideo",
}
ATTACHMENTS = [
    ("scene.xml", "application/xml", scene_xml().read_bytes()),
    ("scenario.toml", "application/toml", b"a=1\n"),
]
METADATA = {"scenario": "synthetic", "seed": 7, "controller": {"kind": "random", "gains": [1.0, 2.0]}}


def _fake_state(k: int, data: mujoco.MjData, tau: np.ndarray, idx) -> dict:
    t = k * DT_NS * 1e-9
    X = np.array([data.qpos[idx.qpos_theta[0]], 1.7 + t, 0.5 - t, np.sin(t)])
    X_d = X + np.array([1e-3, 2e-3, -3e-3, 4e-4])
    return {
        "t": t,
        "stage": ("approach", "insert", "hold")[k * 3 // N_STEPS],
        "stage_index": k * 3 // N_STEPS - 1,
        "X_d": X_d,
        "X_c": X_d * 0.5,
        "X": X,
        "e": X_d - X,
        "e_c": X_d * 0.5 - X,
        "F_yd": 10.0,
        "F_meas": 9.0 + np.sin(t),
        "F_virtual": -0.5 * k,
        "F_friction_target": 9.5,
        "F_contact": float(k % 7),
        "plug_depth": 1e-4 * k,
        "V": np.exp(-t),
        "W_norm": np.arange(4) * t,
        "tau": tau.copy(),
        "q": data.qpos[idx.qpos_theta].copy(),
        "qd": data.qvel[idx.dof_theta].copy(),
        "F_meas_sensed": 9.1 + np.sin(t),
        "q_sensed": data.qpos[idx.qpos_theta] + 1e-6,
        "qd_sensed": data.qvel[idx.dof_theta] - 1e-6,
        "wrist_force": np.array([0.1, 9.0 + np.sin(t)]),
        "wrist_force_sensed": np.array([0.12, 9.05 + np.sin(t)]),
        "tau_cmd": tau * 1.01,
        "contact_state": k % 4,
        "e_F": 0.5 + np.cos(t),
        "contact": ("free", "one-point", "two-point", "jammed")[k % 4],
        "contact_norm": float(k % 11),
        "force_limit": 50.0,
        "wrist_torque": 0.01 * np.sin(t),
        "X_c_reported": X_d * 0.25,
        "plug_lateral": 1e-5 * (k % 13),
        "plug_tilt": -1e-4 * t,
        "in_hole": int(k > N_STEPS // 2),
        "F_lock": 0.0 if k < N_STEPS // 2 else 3.0,
        "F_resist": float(k % 7) + (0.0 if k < N_STEPS // 2 else 3.0),
    }


def write_synthetic_run(path: Path, seed: int = 0, video: bool = True) -> dict:
    """A short run of the real model under random torques; returns what was written, per topic."""
    model, idx = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(seed)
    written: dict = {"state": [], "tf": [], "log": [], "camera": []}
    frames = BodyFrames(model)
    rec = VideoRecorder(model, path.with_suffix(".mp4"), *VIDEO_SIZE) if video else None
    try:
        with RunLogger(
            path, metadata=METADATA, attachments=ATTACHMENTS, model=model, scene_period_ns=SCENE_PERIOD_NS
        ) as log:
            log.log(DEFAULT_T0_NS, "info", "stage approach")
            tau = np.zeros(4)
            for k in range(N_STEPS):
                t_ns = DEFAULT_T0_NS + k * DT_NS
                if k % 20 == 0:
                    tau = rng.uniform(-2.0, 2.0, 4)
                    data.ctrl[idx.act_robot] = tau
                values = _fake_state(k, data, tau, idx)
                log.write_state(t_ns, values)
                written["state"].append((t_ns, values))
                if k % TF_EVERY == 0:
                    log.write_tf(t_ns, data)
                    pos, quat = frames.poses(data)
                    written["tf"].append((t_ns, pos.copy(), quat.copy()))
                if rec is not None and k % VIDEO_EVERY == 0:
                    packet = rec.frame(data)
                    log.write_video(t_ns, packet)
                    written["camera"].append((t_ns, packet))
                if k == N_STEPS // 2:
                    log.log(t_ns, "warning", "first contact")
                    written["log"].append((t_ns, "first contact"))
                mujoco.mj_step(model, data)
    finally:
        if rec is not None:
            rec.close()
    written["frames"] = frames.names
    return written


def read_run(path: Path) -> tuple[dict, object]:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        messages: dict[str, list] = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            messages.setdefault(channel.topic, []).append((schema, channel, message, decoded))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = [(a.name, a.media_type, bytes(a.data)) for a in reader.iter_attachments()]
    return {"messages": messages, "metadata": metadata, "attachments": attachments}, summary


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.mcap"
    written = write_synthetic_run(path)
    read, summary = read_run(path)
    return path, written, read, summary


def _stamp_ns(ts) -> int:
    return ts.seconds * 1_000_000_000 + ts.nanos


def test_closed_file_has_summary_and_no_part_file(run):
    path, _, _, summary = run
    assert summary is not None and summary.statistics is not None
    assert not path.with_name(path.name + ".part").exists()
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_every_topic_present_with_official_schema_names(run):
    _, written, read, _ = run
    msgs = read["messages"]
    assert set(msgs) == set(TOPICS.values())
    for topic, entries in msgs.items():
        names = {schema.name for schema, *_ in entries}
        encodings = {(schema.encoding, channel.message_encoding) for schema, channel, *_ in entries}
        assert names == {EXPECTED_SCHEMAS[topic]}, topic
        assert encodings == {("protobuf", "protobuf")}, topic
    assert len(msgs["/state"]) == N_STEPS
    assert len(msgs["/tf"]) == len(written["tf"])
    assert len(msgs["/camera"]) == len(written["camera"])
    assert len(msgs["/scene"]) == -(-N_STEPS * DT_NS // SCENE_PERIOD_NS)  # at t = 0, 0.1, 0.2 s


def test_times_monotonic_and_equal_to_message_stamps(run):
    _, _, read, _ = run
    for topic, entries in read["messages"].items():
        times = [m.log_time for _, _, m, _ in entries]
        assert times == sorted(times), topic
        for _, _, m, decoded in entries:
            assert m.publish_time == m.log_time
            if topic == "/tf":
                stamps = {_stamp_ns(tr.timestamp) for tr in decoded.transforms}
            elif topic == "/scene":
                stamps = {_stamp_ns(e.timestamp) for e in decoded.entities}
            else:
                stamps = {_stamp_ns(decoded.timestamp)}
            assert stamps == {m.log_time}, topic
    state_times = [m.log_time for _, _, m, _ in read["messages"]["/state"]]
    assert state_times == [DEFAULT_T0_NS + k * DT_NS for k in range(N_STEPS)]


def test_state_values_round_trip_exactly(run):
    _, written, read, _ = run
    for (t_ns, values), (_, _, m, decoded) in zip(written["state"], read["messages"]["/state"], strict=True):
        assert m.log_time == t_ns
        for f in STATE_FIELDS:
            got, want = getattr(decoded, f.name), values[f.name]
            if f.kind == "pose4":
                assert [getattr(got, c) for c in POSE4_FIELDS] == list(np.asarray(want, dtype=float)), f.name
            elif f.kind == "repeated":
                assert list(got) == list(np.asarray(want, dtype=float)), f.name
            else:
                assert got == want, f.name


#: the MJCF's body tree: what /tf's frame tree follows (a viewer draws the kinematic chain)
BODY_TREE = {"carrier": "world", "link1": "carrier", "link2": "link1", "link3": "link2", "plug": "link3",
             "hole": "carrier", "pad_left": "hole", "pad_right": "hole"}  # fmt: skip
TF_COMPOSE_TOL = 1e-12  # [m], [-]: the chain of parent -> child transforms composed back to MuJoCo's world poses


def _compose(transforms) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World poses (position, quaternion w x y z) of the frames of a FrameTransforms message, composed from the root
    with MuJoCo's own pose algebra (mju_mulPose)."""
    world = {"world": (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))}
    pending = list(transforms)
    while pending:
        tr = pending.pop(0)
        if tr.parent_frame_id not in world:
            pending.append(tr)
            continue
        p0, q0 = world[tr.parent_frame_id]
        pos, quat = np.zeros(3), np.zeros(4)
        local_p = np.array([tr.translation.x, tr.translation.y, tr.translation.z])
        local_q = np.array([tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z])
        mujoco.mju_mulPose(pos, quat, p0, q0, local_p, local_q)
        world[tr.child_frame_id] = (pos, quat)
    return world


# Replaces test_tf_is_the_body_poses (d6f697f): /tf went from world-parented poses to the body tree, so the check
# is now that the transforms compose from the root to MuJoCo's world poses.
def test_tf_follows_the_body_tree_and_composes_to_the_body_poses(run):
    _, written, read, _ = run
    assert set(written["frames"]) == set(BODY_TREE)
    for (t_ns, pos, quat), (_, _, m, decoded) in zip(written["tf"], read["messages"]["/tf"], strict=True):
        assert m.log_time == t_ns
        assert [tr.child_frame_id for tr in decoded.transforms] == list(written["frames"])
        assert {tr.child_frame_id: tr.parent_frame_id for tr in decoded.transforms} == BODY_TREE
        world = _compose(decoded.transforms)
        for name, p, q in zip(written["frames"], pos, quat, strict=True):
            np.testing.assert_allclose(world[name][0], p, atol=TF_COMPOSE_TOL)
            np.testing.assert_allclose(world[name][1], q, atol=TF_COMPOSE_TOL)


def test_scene_frames_are_tf_frames(run):
    _, written, read, _ = run
    for _, _, _, decoded in read["messages"]["/scene"]:
        assert all(e.frame_locked and e.id == e.frame_id for e in decoded.entities)
        assert {e.frame_id for e in decoded.entities} <= set(written["frames"]) | {"world"}


def test_metadata_and_attachments(run):
    _, _, read, _ = run
    md = read["metadata"]["run"]
    assert md["scenario"] == "synthetic"
    assert json.loads(md["seed"]) == 7
    assert json.loads(md["controller"]) == METADATA["controller"]
    assert read["attachments"] == ATTACHMENTS


def test_log_messages(run):
    _, written, read, _ = run
    logs = [(m.log_time, d.message, d.level) for _, _, m, d in read["messages"]["/log"]]
    assert logs[0][1:] == ("stage approach", 2)
    assert logs[1:] == [(t, msg, 3) for t, msg in written["log"]]


def test_camera_messages_are_annexb_h264(run):
    _, written, read, _ = run
    for (t_ns, packet), (_, _, m, d) in zip(written["camera"], read["messages"]["/camera"], strict=True):
        assert (m.log_time, d.data, d.format, d.frame_id) == (t_ns, packet, "h264", "camera")
    first = annexb_nal_types(written["camera"][0][1])
    assert {7, 8, 5} <= set(first)  # SPS, PPS, IDR


def test_same_run_same_bytes(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write_synthetic_run(a, video=False)
    write_synthetic_run(b, video=False)
    assert a.read_bytes() == b.read_bytes()


def _child(tmp_path: Path, mode: str, n: int = 500) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / f"{mode}.mcap"
    how = "raise" if mode == "raise" else "wait"
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "_killed_writer.py"), str(out), how, str(n)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    return proc, out


def _wait_ready(proc: subprocess.Popen) -> None:
    line = proc.stdout.readline()
    assert line.strip() == "ready", proc.stderr.read()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["raise", "sigterm", "sigint"])
@pytest.mark.parametrize("attempt", range(SIGNAL_ATTEMPTS))
def test_file_of_interrupted_process_is_readable(tmp_path, mode, attempt):
    n = 500
    proc, out = _child(tmp_path, mode, n)
    if mode != "raise":
        _wait_ready(proc)
        proc.send_signal(signal.SIGTERM if mode == "sigterm" else signal.SIGINT)
    _, err = proc.communicate(timeout=CHILD_TIMEOUT_S)
    expected_rc = {"raise": 1, "sigterm": 143, "sigint": -signal.SIGINT}[mode]
    assert proc.returncode == expected_rc, err
    read, summary = read_run(out)
    assert summary is not None  # indexed: summary and footer were written
    assert len(read["messages"]["/state"]) >= n
    assert summary.statistics.message_count == sum(len(v) for v in read["messages"].values())
    assert not out.with_name(out.name + ".part").exists()


@pytest.mark.slow
def test_sigkill_leaves_a_part_file_readable_up_to_its_last_chunk(tmp_path):
    """SIGKILL of the writing process: the final name never holds an unfinished file, and the ``.part`` it leaves
    is readable by mcap's stream reader up to its last complete chunk (chunks are written as the run goes)."""
    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n = 20_000  # /state messages of ~350 B: several 1 MiB chunks written before the signal
    proc, out = _child(tmp_path, "sigkill", n)
    _wait_ready(proc)
    proc.kill()
    proc.communicate(timeout=CHILD_TIMEOUT_S)
    part = out.with_name(out.name + ".part")
    assert not out.exists() and part.exists()
    times = []
    with open(part, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Message):
                    times.append(record.log_time)
        except (McapError, EOFError, ValueError):  # the cut: a record or chunk half written
            pass
    assert len(times) >= n // 2, f"only {len(times)} messages read back of the {n}+ written"
    assert times == sorted(times)


def test_state_key_errors_and_time_order(tmp_path):
    model, _ = load_model()
    with RunLogger(tmp_path / "e.mcap", model=model) as log:
        good = {
            f.name: {"double": 1.0, "int": 1, "string": "a", "pose4": [0, 0, 0, 0], "repeated": [1.0]}[f.kind]
            for f in STATE_FIELDS
        }
        log.write_state(DEFAULT_T0_NS + 10, good)
        with pytest.raises(KeyError, match="missing \\['V'\\]"):
            log.write_state(DEFAULT_T0_NS + 11, {k: v for k, v in good.items() if k != "V"})
        with pytest.raises(KeyError, match="unknown \\['bogus'\\]"):
            log.write_state(DEFAULT_T0_NS + 11, {**good, "bogus": 1.0})
        with pytest.raises(ValueError, match="before the previous"):
            log.write_state(DEFAULT_T0_NS + 5, good)
        with pytest.raises(ValueError, match="unknown log level"):
            log.log(DEFAULT_T0_NS, "loud", "x")
    assert log.closed
    with pytest.raises(ValueError, match="after the logger was closed"):
        log.write_state(DEFAULT_T0_NS + 20, good)


def test_adding_a_state_field_is_one_line(tmp_path):
    fields = (*STATE_FIELDS, StateField("F_extra", "double", "a new signal [N]"))
    values = {
        f.name: {"double": 2.5, "int": -3, "string": "x", "pose4": [1, 2, 3, 4], "repeated": [5.0, 6.0]}[f.kind]
        for f in fields
    }
    path = tmp_path / "extra.mcap"
    with RunLogger(path, state_fields=fields) as log:
        log.write_state(DEFAULT_T0_NS, values)
    read, _ = read_run(path)
    ((_, _, _, decoded),) = read["messages"]["/state"]
    assert decoded.F_extra == 2.5 and decoded.stage_index == -3 and list(decoded.tau) == [5.0, 6.0]


def test_bad_schema_is_rejected_before_a_file_exists(tmp_path):
    with pytest.raises(ValueError, match="unknown kind"):
        RunLogger(tmp_path / "bad.mcap", state_fields=(StateField("x", "float"),))
    assert not list(tmp_path.iterdir())


def test_encoder_matches_our_message_class():
    enc = StateEncoder()
    values = {
        f.name: {"double": 0.1, "int": 2, "string": "s", "pose4": np.arange(4.0), "repeated": np.ones(3)}[f.kind]
        for f in STATE_FIELDS
    }
    msg = enc.message_class.FromString(enc.encode(123_000_000_456, values))
    assert (msg.timestamp.seconds, msg.timestamp.nanos) == (123, 456)
    assert msg.X.theta_t == 3.0 and list(msg.qd) == [1.0, 1.0, 1.0]


def test_scene_entities_follow_the_mjcf():
    model, _ = load_model()
    entities = {e.id: e for e in scene_entities(model)}
    assert set(entities) == {"carrier", "link1", "link2", "link3", "plug", "hole", "pad_left", "pad_right"}
    carrier = entities["carrier"]
    assert len(carrier.cubes) == 3
    mat = model.mat_rgba[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, "carrier")]
    c = carrier.cubes[0].color
    np.testing.assert_array_equal([c.r, c.g, c.b, c.a], mat)  # material colour (geom rgba left default)
    pad = entities["pad_left"]
    c = pad.spheres[0].color
    np.testing.assert_allclose([c.r, c.g, c.b, c.a], [0.85, 0.35, 0.2, 1.0], rtol=1e-6)  # class rgba, no material
    # link1: a joint cylinder + a capsule (cylinder + 2 end spheres) from (0,0,0) to (0,1,0), radius 0.025.
    link1 = entities["link1"]
    assert (len(link1.cylinders), len(link1.spheres)) == (2, 2)
    ends = sorted((s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in link1.spheres)
    np.testing.assert_allclose(ends, [(0, 0, 0), (0, 1, 0)], atol=1e-12)
    assert link1.cylinders[1].size.z == pytest.approx(1.0) and link1.cylinders[1].size.x == pytest.approx(0.05)


# Replaces test_body_transforms_match_mujoco (d6f697f): each transform is now a body's pose in its parent's frame,
# checked against MuJoCo's mju_negPose/mju_mulPose of the two world poses.
def test_body_transforms_are_mujocos_parent_to_child_poses():
    """Each transform is the body's pose in its parent's frame: MuJoCo's own algebra (mju_negPose, mju_mulPose) on
    the world poses gives the same, at a random configuration."""
    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[:] += np.random.default_rng(2).normal(scale=0.3, size=model.nq)
    mujoco.mj_forward(model, data)
    trs = {tr.child_frame_id: tr for tr in body_transforms(model, data)}
    for name, parent in BODY_TREE.items():
        b, pb = model.body(name).id, model.body(parent).id
        inv_p, inv_q, pos, quat = np.zeros(3), np.zeros(4), np.zeros(3), np.zeros(4)
        mujoco.mju_negPose(inv_p, inv_q, data.xpos[pb], data.xquat[pb])
        mujoco.mju_mulPose(pos, quat, inv_p, inv_q, data.xpos[b], data.xquat[b])
        t = trs[name]
        assert t.parent_frame_id == parent
        np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], pos, atol=TF_COMPOSE_TOL)
        np.testing.assert_allclose([t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z], quat, atol=TF_COMPOSE_TOL)


@pytest.mark.parametrize("name", list(LAYOUT_FILES))
def test_layout_paths_exist_in_the_schema(name):
    layout = json.loads((LAYOUT.parent / name).read_text())
    assert layout == layouts()[name], "run: python -m spacerobot_mj.output.layout foxglove"
    kinds = {f.name: f.kind for f in STATE_FIELDS}
    ids_in_tree = set()

    def walk(node):
        if isinstance(node, str):
            ids_in_tree.add(node)
        else:
            walk(node["first"])
            walk(node["second"])

    walk(layout["layout"])
    assert ids_in_tree == set(layout["configById"])
    for value in plot_paths(layout):
        topic, _, rest = value.partition(".")
        assert topic == PLOT_TOPIC, value  # under the viewers' 60 Hz (/state is 1 kHz, /state_100hz 100 Hz)
        head = rest.split(".")[0].split("[")[0]
        assert head in kinds, value
        if kinds[head] == "pose4":
            assert rest.split(".")[1] in POSE4_FIELDS, value
    panels = layout["configById"]
    for panel_id, cfg in panels.items():
        if panel_id.startswith("Plot!"):
            assert cfg["legendDisplay"] != "floating" and cfg["yAxisLabel"], panel_id  # legends beside, units on y
        if panel_id.startswith(("3D!", "Image!")):
            assert cfg["scene"]["transforms"]["enablePreloading"] is True, panel_id
    assert panels["3D!robot"]["followTf"] == "hole"  # framed on the task
    assert ("Image!cam" in panels) == LAYOUT_FILES[name]
    if LAYOUT_FILES[name]:
        assert panels["Image!cam"]["imageMode"]["imageTopic"] == TOPICS["camera"]
    assert panels["RosOut!log"]["topicToRender"] == TOPICS["log"]
    contact = {p["value"] for p in panels["Plot!contact_force"]["paths"] + panels["StateTransitions!contact"]["paths"]}
    assert {f"{PLOT_TOPIC}.{f}" for f in ("contact", "contact_norm", "force_limit")} <= contact


VIDEO_FRAMES = 30


def test_video_frames_decode_back(tmp_path):
    model, idx = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    path = tmp_path / "v.mp4"
    packets = []
    with VideoRecorder(model, path, width=640, height=480, fps=30) as rec:
        for k in range(VIDEO_FRAMES):
            data.ctrl[idx.act_robot] = np.sin(k) * 5.0
            mujoco.mj_step(model, data, 33)
            packets.append(rec.frame(data))
    assert rec.frame_count == VIDEO_FRAMES
    with av.open(str(path)) as container:
        frames = list(container.decode(video=0))
    assert len(frames) == VIDEO_FRAMES
    assert {(f.width, f.height) for f in frames} == {(640, 480)}
    # The Annex B packets alone (what /camera carries) decode one frame each, with no B-frames.
    decoder = av.CodecContext.create("h264", "r")
    decoded = []
    for p in packets:
        assert p, "every frame() call returns its packet (no encoder delay)"
        decoded += decoder.decode(av.Packet(p))
    decoded += decoder.decode(None)
    assert len(decoded) == VIDEO_FRAMES
    assert {(f.width, f.height) for f in decoded} == {(640, 480)}
    assert all(f.pict_type != PictureType.B for f in decoded)
    for p in packets:
        types = annexb_nal_types(p)
        if 5 in types:
            assert {7, 8} <= set(types), "SPS and PPS with every keyframe"


HAVE_NODE_CHECK = shutil.which("node") is not None and (NODE_DIR / "node_modules").exists()


NO_NODE = "the Foxglove reader check needs node and its libraries: cd foxglove && npm ci"


@pytest.mark.skipif(not HAVE_NODE_CHECK, reason=NO_NODE)
def test_foxglove_libraries_accept_the_file(run, tmp_path):
    path = run[0]
    cmd = ["node", str(NODE_DIR / "check_mcap.mjs"), str(path), "--require", "/log", "--require", "/camera"]
    ok = subprocess.run(cmd, capture_output=True, text=True, cwd=NODE_DIR, timeout=120)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(path.read_bytes()[: os.path.getsize(path) // 2])
    bad = subprocess.run(
        ["node", str(NODE_DIR / "check_mcap.mjs"), str(truncated)],
        capture_output=True,
        text=True,
        cwd=NODE_DIR,
        timeout=120,
    )
    assert bad.returncode != 0


def test_forgotten_logger_is_closed_when_collected(tmp_path):
    path = tmp_path / "forgotten.mcap"
    log = RunLogger(path)
    log.log(DEFAULT_T0_NS, "info", "never closed by the caller")
    del log  # CPython frees it here; the finalizer writes the summary and renames the file
    read, summary = read_run(path)
    assert summary is not None and len(read["messages"]["/log"]) == 1


GEOM_POSE_TOL = 1e-12  # [m], [-]: body pose composed with the primitive pose reproduces MuJoCo's geom pose


def test_scene_primitives_land_on_mujoco_geoms():
    """tf(body) * primitive pose == data.geom_xpos / geom_xmat for every drawn geom (capsules: the cylinder)."""
    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    entities = {e.frame_id: e for e in scene_entities(model)}
    counters: dict[tuple[str, str], int] = {}
    T = mujoco.mjtGeom
    kind = {int(T.mjGEOM_BOX): "cubes", int(T.mjGEOM_CYLINDER): "cylinders", int(T.mjGEOM_CAPSULE): "cylinders"}
    checked = 0
    for g in range(model.ngeom):
        if int(model.geom_group[g]) not in (2, 3) or int(model.geom_type[g]) not in kind:
            continue
        body = int(model.geom_bodyid[g])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        key = (name, kind[int(model.geom_type[g])])
        i = counters.get(key, 0)
        counters[key] = i + 1
        prim = getattr(entities[name], key[1])[i]
        p, o = prim.pose.position, prim.pose.orientation
        R_body = data.xmat[body].reshape(3, 3)
        pos_world = data.xpos[body] + R_body @ np.array([p.x, p.y, p.z])
        R_prim = np.zeros(9)
        mujoco.mju_quat2Mat(R_prim, np.array([o.w, o.x, o.y, o.z]))
        np.testing.assert_allclose(pos_world, data.geom_xpos[g], atol=GEOM_POSE_TOL)
        np.testing.assert_allclose(R_body @ R_prim.reshape(3, 3), data.geom_xmat[g].reshape(3, 3), atol=GEOM_POSE_TOL)
        checked += 1
    assert checked == 16  # carrier 3 boxes; links 3 cylinders + 3 capsules + 1 box; plug; hole 3 boxes; 2 pads


def test_the_clearance_holes_chamfered_walls_are_drawn_where_the_hole_spec_puts_them():
    """Mesh geoms (the chamfered walls are convex prism meshes) become triangle lists: in the hole's frame they span
    the walls the ClearanceHole describes, inner faces at +-D/2 with D = d / (1 - c), from the mouth to the floor;
    every geom of the bundled clearance scenarios is drawn (no "geoms not drawn" UserWarning)."""
    import warnings

    from spacerobot_mj.core.scenario import load_scenario
    from spacerobot_mj.sim.mjcf import plant_mjspec

    for name in ("insertion_clearance", "insertion_clearance_misaligned"):
        sc = load_scenario(name)
        assert sc.plant.hole.chamfer_m > 0
        model = plant_mjspec(sc.plant).compile()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            walls = scene_entities(model)
        (hole,) = [e for e in walls if e.id == "hole"]
        assert len(hole.triangles) == 2
        D = 2 * model.geom("plug").size[0] / (1 - sc.plant.hole.clearance)
        spans = []
        for t in hole.triangles:
            R = np.zeros(9)
            q = t.pose.orientation
            mujoco.mju_quat2Mat(R, np.array([q.w, q.x, q.y, q.z]))
            pts = np.array([[p.x, p.y, p.z] for p in t.points]) @ R.reshape(3, 3).T
            pts += [t.pose.position.x, t.pose.position.y, t.pose.position.z]
            assert len(pts) % 3 == 0
            spans.append((pts.min(axis=0), pts.max(axis=0)))
        inner = sorted([spans[0][1][0], spans[1][0][0]], key=abs)  # the faces towards the axis
        np.testing.assert_allclose(np.abs(inner), D / 2, atol=GEOM_POSE_TOL * 1e3)
        for lo, hi in spans:
            np.testing.assert_allclose([lo[1], hi[1]], [-0.1, 0.0], atol=1e-8)  # depth of the hole, mouth at 0


def _assert_writer_finished(out: Path, n: int) -> None:
    """The writer child, left alone by its parent, finished ``out`` with all ``n`` /state messages."""
    deadline = time.time() + CHILD_TIMEOUT_S
    while not out.exists() and time.time() < deadline:
        time.sleep(0.05)
    read, summary = read_run(out)
    assert summary is not None and not out.with_name(out.name + ".part").exists()
    states = read["messages"]["/state"]
    assert len(states) == n and states[-1][3].t == n - 1


def _block_columns(rng: np.random.Generator, n: int) -> dict:
    cols: dict = {}
    for f in STATE_FIELDS:
        if f.kind == "double":
            cols[f.name] = rng.normal(size=n)
        elif f.kind in ("pose4", "repeated"):
            cols[f.name] = rng.normal(size=(n, 4))
        elif f.kind == "int":
            cols[f.name] = rng.integers(0, 3, n).tolist()
        else:
            cols[f.name] = [("prepare", "key", "")[i % 3] for i in range(n)]  # "key": once a memo collision
    for f in STATE_FIELDS:  # zeros are what proto3 leaves out: the block encoder writes them
        if f.kind in ("double", "pose4", "repeated"):
            cols[f.name][:7] = 0.0
    return cols


def test_block_encoder_decodes_to_the_official_messages():
    enc, blk = StateEncoder(), StateBlockEncoder(lengths={f.name: 4 for f in STATE_FIELDS if f.kind == "repeated"})
    n = 300
    cols = _block_columns(np.random.default_rng(3), n)
    t_ns = [0, 1_000_000_000, *(DEFAULT_T0_NS + k * 1_000_000 for k in range(2, n))]
    payloads = blk.encode(t_ns, cols)
    for i, (t, payload) in enumerate(zip(t_ns, payloads, strict=True)):
        official = enc.encode(t, {k: v[i] for k, v in cols.items()})
        assert enc.message_class.FromString(payload) == enc.message_class.FromString(official), i


def _logger_calls(log, model) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    frames = BodyFrames(model)
    rng = np.random.default_rng(5)
    log.log(DEFAULT_T0_NS, "info", "stage approach")
    for b in range(4):
        ks = range(b * 50, (b + 1) * 50)
        log.write_states([DEFAULT_T0_NS + k * DT_NS for k in ks], _block_columns(rng, 50))
        for k in ks[::10]:
            mujoco.mj_step(model, data, 10)
            log.write_tf_poses(DEFAULT_T0_NS + k * DT_NS, *frames.local_poses(data))
        log.flush()
    log.log(DEFAULT_T0_NS + 200 * DT_NS, "warning", "first contact")
    log.attach("status.json", "application/json", b"{}")
    log.close()


@pytest.mark.slow
def test_sinks_get_every_row_once_in_order_and_the_mcap_holds_them(tmp_path):
    """Blocks handed to the sinks tile the run: contiguous, in order, each row once; the MCAP has every row."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import parse_scenario
    from spacerobot_mj.output import RunSink
    from tests.helpers import hold_scenario

    class Blocks:
        def start(self, info):
            self.ranges = []

        def block(self, traj, k0, k1):
            self.ranges.append((k0, k1))
            assert traj.length >= k1 and np.isfinite(traj.buffer("X")[k0:k1]).all()

        def close(self, traj, status):
            self.final = traj.length

    sc = parse_scenario(hold_scenario("pd", duration=2.5), "hold.toml")
    blocks = Blocks()
    r = run(sc, sinks=[blocks, RunSink(tmp_path, sc)])
    assert r.status == "ok"
    ends = [k0 for k0, _ in blocks.ranges[1:]]
    assert blocks.ranges[0][0] == 0 and ends == [k1 for _, k1 in blocks.ranges[:-1]]
    assert blocks.ranges[-1][1] == blocks.final == r.trajectory.length
    states = read_run(tmp_path / "run.mcap")[0]["messages"]["/state"]
    assert [m[3].t for m in states] == r.trajectory["t"].tolist()


class _Stateless:
    """A controller with compute() only: the /state fields it does not report (X_c_reported, V, W_norm) are
    zeros; /state X_c is the testbed's (X_d: it declares no gains)."""

    def compute(self, obs, ref):
        return np.zeros(4)


@pytest.mark.parametrize("controller", ["rbf", "stateless"])
def test_the_runs_mcap_holds_its_trajectory_and_equals_its_replay(controller, tmp_path):
    """/state, its companions (/state_100hz, /state_50hz: the same payloads every 10 and 20 ms) and /tf of a run are
    built from the rows the sink hands the log (output/blocks.py): each field equals its trajectory channel (or the
    error derived from them), X_c the testbed's, the controller's own channels or zeros, the contact and hole
    fields the truth's, /tf the kinematics of the recorded qpos along the body tree; and the file is byte for byte
    the one replayed in process from the finished trajectory."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import parse_scenario
    from spacerobot_mj.output import RunSink, replay_to_sinks
    from spacerobot_mj.sim.mjcf import plant_mjspec
    from tests.helpers import hold_scenario

    sc = parse_scenario(hold_scenario("rbf", duration=2.6), "hold.toml")
    live, again = tmp_path / "live", tmp_path / "replay"
    live.mkdir(), again.mkdir()
    r = run(sc, controller=_Stateless() if controller == "stateless" else None, sinks=[RunSink(live, sc)])
    assert r.status == "ok", r.message
    replay_to_sinks(r, again)
    assert (live / "run.mcap").read_bytes() == (again / "run.mcap").read_bytes()
    T = r.trajectory
    msgs = read_run(live / "run.mcap")[0]["messages"]
    states = [m[3] for m in msgs["/state"]]
    assert len(states) == T.length
    assert [m[2].log_time for m in msgs["/state"]] == [round(t * 1e9) for t in T["t"]]  # log time = simulation time

    def pose(rows):
        return np.array([[getattr(p, f) for f in POSE4_FIELDS] for p in rows])

    X = pose(s.X for s in states)
    np.testing.assert_array_equal(X, T["X"])
    np.testing.assert_array_equal(pose(s.e for s in states), T["X_d"] - T["X"])
    np.testing.assert_array_equal([s.e_F for s in states], T["F_yd"] - T["F_meas"])
    np.testing.assert_array_equal([list(s.qd) for s in states], T["true.q_theta_dot"])
    names = T.meta["stage_names"]
    assert [s.stage for s in states] == [names[int(i)] for i in T["stage"]]
    np.testing.assert_array_equal(pose(s.X_c for s in states), T["X_c"])  # the testbed's, what the spec judges
    np.testing.assert_array_equal(pose(s.e_c for s in states), T["X_c"] - T["X"])
    reported = {"X_c": pose(s.X_c_reported for s in states), "W_norm": np.array([list(s.W_norm) for s in states])}
    for key, got in reported.items():
        want = T.controller(key)
        np.testing.assert_array_equal(got, np.zeros((T.length, 4)) if want is None else want)
    assert (T.controller("W_norm") is None) == (controller == "stateless")
    np.testing.assert_array_equal([s.contact_norm for s in states], T["contact_norm"])
    np.testing.assert_array_equal([s.wrist_torque for s in states], T["true.wrist_torque"])
    for key in ("plug_lateral", "plug_tilt", "F_lock", "F_resist"):
        np.testing.assert_array_equal([getattr(s, key) for s in states], T[key], err_msg=key)
    np.testing.assert_array_equal([s.in_hole for s in states], T["in_hole"])
    assert {s.force_limit for s in states} == {sc.force_limit_n} and {s.contact for s in states} == {"n/a"}
    for topic, every in (("/state_100hz", 10), ("/state_50hz", 20)):
        assert [m[3].t for m in msgs[topic]] == T["t"][::every].tolist(), topic
        assert [m[2].data for m in msgs[topic]] == [m[2].data for m in msgs["/state"][::every]], topic
    tf = msgs["/tf"]
    assert len(tf) == len(range(0, T.length, 20))  # 50 Hz
    model = plant_mjspec(sc.plant).compile()
    data = mujoco.MjData(model)
    frames = BodyFrames(model)
    k = 20 * (len(tf) - 1)
    data.qpos[:] = T.qpos[k]
    mujoco.mj_kinematics(model, data)
    last = tf[-1][3].transforms
    pos, _ = frames.local_poses(data)
    np.testing.assert_array_equal([[p.translation.x, p.translation.y] for p in last], pos[:, :2])


class _RaisingSink:
    """A sink whose second block() raises ``exc``."""

    def __init__(self, exc: BaseException):
        self.exc, self.calls, self.status = exc, 0, None

    def start(self, info):
        pass

    def block(self, traj, k0, k1):
        self.calls += 1
        if self.calls == 2:
            raise self.exc

    def close(self, traj, status):
        self.status = status


def test_a_sink_that_cannot_write_is_dropped_and_the_run_goes_on(tmp_path):
    """A sink's block() that raises an OSError (a full disk, say) is an output fault, not the run's: the sink is
    closed and not fed again, the error is on the result, and the run and the other sinks go on to the end."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import parse_scenario
    from spacerobot_mj.output import RunSink
    from tests.helpers import hold_scenario

    sc = parse_scenario(hold_scenario("pd", duration=2.5), "hold.toml")
    full = _RaisingSink(OSError(28, "No space left on device"))
    result = run(sc, sinks=[RunSink(tmp_path, sc), full])
    assert result.status == "ok" and full.status == "interrupted" and full.calls == 2
    assert [str(e) for e in result.output_errors] == ["cannot write an output file: [Errno 28] No space left on device"]
    read, summary = read_run(tmp_path / "run.mcap")
    assert summary is not None
    t = [m[3].t for m in read["messages"]["/state"]]
    assert t == sorted(set(t)) and len(t) == result.trajectory.length  # every row, each once


def test_a_sink_that_raises_otherwise_is_the_error_and_the_mcap_is_finished(tmp_path):
    """A sink's block() that raises anything else (a bug) ends the run with that error; the rows it was handed are
    not handed out again at the end (the MCAP writer would refuse rows that go back in time and hide the error), and
    the other sinks' files are finished."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import parse_scenario
    from spacerobot_mj.output import RunSink
    from tests.helpers import hold_scenario

    sc = parse_scenario(hold_scenario("pd", duration=2.5), "hold.toml")
    buggy = _RaisingSink(ValueError("a bug in the sink"))
    with pytest.raises(ValueError, match="a bug in the sink"):
        run(sc, sinks=[RunSink(tmp_path, sc), buggy])
    assert buggy.status == "error"
    read, summary = read_run(tmp_path / "run.mcap")
    assert summary is not None
    t = [m[3].t for m in read["messages"]["/state"]]
    assert t == sorted(set(t)) and len(t) == 500  # the two blocks handed out, each once


UNSTARTED_SINK = """
import sys, tempfile
from pathlib import Path
import spacerobot_mj as sr
from spacerobot_mj.output import make_sinks
sc = sr.load_scenario("insertion_constant_friction")
SINKS = make_sinks(Path(tempfile.mkdtemp()), sc)  # a module global: still referenced at exit
if sys.argv[1] == "raise":
    sr.run(sc, seed="one", sinks=SINKS)  # fails before the sinks start
"""


@pytest.mark.slow
@pytest.mark.parametrize("how", ["raise"])
def test_a_sink_that_never_started_does_not_hold_the_interpreter(how, tmp_path):
    """RunSink forks its MCAP writer when it is made; a run that never starts it must still let Python exit
    (the writer waits for "open": the pipe is closed before multiprocessing joins its children)."""
    script = tmp_path / "unstarted.py"
    script.write_text(UNSTARTED_SINK)
    p = subprocess.run([sys.executable, str(script), how], capture_output=True, text=True, timeout=60)
    assert p.returncode == (1 if how == "raise" else 0), p.stderr[-500:]


def _records(path: Path) -> tuple[list, dict, list]:
    """(messages as (topic, schema, log time, publish time, data), the "run" metadata, attachments) of a file."""
    with open(path, "rb") as f:
        r = make_reader(f)
        msgs = [(c.topic, s.name, m.log_time, m.publish_time, bytes(m.data)) for s, c, m in r.iter_messages(
            log_time_order=False)]  # fmt: skip
        meta = {x.name: dict(x.metadata) for x in r.iter_metadata()}
        att = [(a.name, a.media_type, bytes(a.data)) for a in r.iter_attachments()]
    return msgs, meta, att


def test_the_runs_messages_are_those_of_the_reference_file(tmp_path):
    """tests/data/reference_hold.mcap was written by foxglove-sdk's writer when the [live] branch changed the
    messages on purpose (log times from 0, /tf along the body tree at 50 Hz, the contact and hole fields, X_c the
    testbed's, /state_50hz): the same run writes the same messages, in the same order, with the same metadata (but
    the provenance: another commit) and attachments."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import load_scenario

    data = HERE / "data"
    result = run(load_scenario(data / "reference_hold.toml"))
    result.save(tmp_path, mcap=True, plots=False)
    got, want = _records(tmp_path / "run.mcap"), _records(data / "reference_hold.mcap")
    assert len(got[0]) == len(want[0]) > 2000
    assert got[0] == want[0]
    for meta in (got[1], want[1]):
        meta["run"].pop("provenance")
    assert got[1] == want[1]
    assert [a[:2] for a in got[2]] == [a[:2] for a in want[2]]
    assert [a[2] for a in got[2] if a[0] != "scenario.toml"] == [a[2] for a in want[2] if a[0] != "scenario.toml"]
