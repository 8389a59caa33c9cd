"""The pose record and `tacsim dataset rerender` (issue 32, requirements 1 and 3): generate stores, in both
modes and by default, every rendered entity's and view camera's pose per frame; from it alone the cameras
are rendered again without physics. With the source's own draws it reproduces the source's camera streams
exactly (raw renders and decoded lossless video alike); new visual draws, another size or other views
change the cameras and nothing else; it resumes, and refuses what it cannot serve."""

import json
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from randomization import factory
from randomization.dataset import layout
from randomization.dataset import pose_record as pr
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.manifest import file_entry
from randomization.dataset.merge import merge
from randomization.dataset.reader import DatasetReader
from randomization.dataset.validate import validate
from randomization.factory import GenerateConfig, generate
from randomization.rerender import RerenderConfig, RerenderError, rerender
from randomization.retouch import RetouchConfig, retouch
from randomization.specs import RandomizationSpec
from tacsim.cli.main import main

TASK = "tacsim/PegInHole-v0"
CAMERAS = tuple(f"observation.images.{v}" for v in ("base", "side", "wrist"))


def _config(out, **kw):
    # Short failed episodes, kept (as the touch record's tests): a few frames each, the arm moving.
    base = dict(tasks=(TASK,), episodes=2, out=str(out), seed=5, shard_size=1, camera_size=32, tactile_scale=0.25,
                max_steps=12, keep_failures=True)
    return GenerateConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def corpora(tmp_path_factory):
    """full: visual randomization drawn; cmp: the same episodes, nominal look, the wrist view only."""
    root = tmp_path_factory.mktemp("rerender")
    generate(_config(root / "full", spec=RandomizationSpec(dr=("visual",))), progress=False)
    generate(_config(root / "cmp", mode="cmp"), progress=False)
    return {"full": root / "full", "cmp": root / "cmp"}


def _episodes(root):
    r = DatasetReader(root)
    return r, [r.episode(e) for e in sorted(r.episodes)]


def _same(a, b, keys):
    for k in keys:
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize("mode", ["full", "cmp"])
def test_the_pose_record_is_stored_by_default_and_is_no_lerobot_feature(corpora, mode):
    out = corpora[mode]
    assert GenerateConfig(tasks=(TASK,), episodes=1, out=str(out)).pose_record  # on by default
    assert validate(out) == [] and contract_problems(out) == []
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["tacsim_pose_record"] == {"format": pr.RECORD_FORMAT, "path": layout.POSE_RECORD_PATH}
    assert not any(k.startswith("record") for k in info["features"])
    r = DatasetReader(out)
    assert r.has_pose_record
    for e in sorted(r.episodes):
        track = r.pose_track(e)
        assert len(track) == len(r.episode(e)["observation.state"])
        names = track.layout.entities
        assert {"robot/-1", "peg/-1", "camera/base", "camera/side", "camera/wrist"} <= set(names)
        wrist = track.states[:, names.index("camera/wrist") * 7:][:, :3]
        assert np.ptp(wrist, axis=0).max() > 1e-3  # the wrist moves with the arm, and the record with it


def test_a_rerendered_episode_is_the_raw_renders_of_generation():
    """Without a codec in between: the factory's own episode (raw frames, as the env returned them) and the
    same frames rendered from its pose record in a new env, never stepped."""
    from randomization.rerender import _build_env, render_episode
    from randomization.scene_dr import SceneRandomizer
    from tacsim.scene_record import SceneRecorder
    cfg = _config("/nonexistent-unused", episodes=1, max_steps=8, spec=RandomizationSpec(dr=("visual",)))
    plan = factory.plan_shards(cfg)[0]
    env = factory.make_env(cfg, TASK)
    try:
        rec, _ = factory.run_episode(env, cfg, plan, 0)
    finally:
        env.close()
    info = {"tacsim_generate": cfg.to_dict(), "tacsim_sensor": {"config": cfg.sensor_config().to_dict()}}
    env = _build_env(info, TASK, cfg.camera_size, ("base", "side", "wrist"))
    try:
        recorder = SceneRecorder(env.world, env.cameras)
        recorder.check(rec.poses.layout)
        visual = rec.meta["draw"]["values"]["visual"]
        frames = render_episode(env, recorder, SceneRandomizer(env), rec.poses.states, ("base", "side", "wrist"),
                                visual, visual)
    finally:
        env.close()
    for k in CAMERAS:
        assert frames[k].shape == rec.frames[k].shape and np.array_equal(frames[k], rec.frames[k]), k


@pytest.mark.parametrize("mode", ["full", "cmp"])
def test_same_draws_rerender_reproduces_the_source_exactly_and_resumes(corpora, mode, tmp_path):
    src, dst = corpora[mode], tmp_path / "same"
    summary = rerender(RerenderConfig(src=str(src), out=str(dst)), progress=False)
    assert validate(dst) == []
    rs, src_eps = _episodes(src)
    rd, dst_eps = _episodes(dst)
    assert summary["episodes"] == len(src_eps) == len(dst_eps) and summary["new_frames"] == len(rs)
    assert set(rd.video_keys) == set(rs.video_keys) and set(rd.numeric_keys) == set(rs.numeric_keys)
    info = json.loads((src / "meta" / "info.json").read_text())
    assert all(info["features"][k]["info"]["video.lossless"] for k in rs.video_keys)  # so decoded == rendered
    for e, (a, b) in enumerate(zip(src_eps, dst_eps)):
        _same(a, b, [k for k in a if k != "index"])  # decoded camera frames and every other stream, bit for bit
        assert np.array_equal(rd.pose_track(e).states, rs.pose_track(e).states)  # the records travel on
        assert rd.touch_records(e)[0].noise_index == rs.touch_records(e)[0].noise_index
        assert rd.episode_meta(e)["rerender"]["source_episode"] == e
    out_info = json.loads((dst / "meta" / "info.json").read_text())
    assert out_info["rerendered_from"] == str(src) and out_info["tacsim_pose_record"] and out_info["tacsim_touch_record"]
    before = {p: p.stat().st_mtime_ns for p in dst.rglob("*.mp4")}
    again = rerender(RerenderConfig(src=str(src), out=str(dst)), progress=False)
    assert again["new_frames"] == 0 and {p: p.stat().st_mtime_ns for p in dst.rglob("*.mp4")} == before
    with pytest.raises(RerenderError, match="another rerender \\(differs in camera_size, dr_visual\\)"):
        rerender(RerenderConfig(src=str(src), out=str(dst), dr_visual=True, camera_size=40), progress=False)


def test_an_interrupted_rerender_resumes_only_its_unfinished_shard(corpora, tmp_path):
    src, dst = corpora["full"], tmp_path / "killed"
    rerender(RerenderConfig(src=str(src), out=str(dst)), progress=False)
    kept = {p: p.stat().st_mtime_ns for p in dst.rglob("*") if p.is_file() and "file-000" in p.name}
    # As a kill leaves it while shard 1 is written: its manifest not landed, a file half-written.
    (dst / layout.manifest_path(1)).unlink()
    (dst / "meta" / "info.json").unlink()
    video = dst / layout.video_path(CAMERAS[0], 1)
    video.write_bytes(video.read_bytes()[:100])
    assert main(["dataset", "rerender", str(src), "--out", str(dst)]) == 0
    assert validate(dst) == []
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # shard 0 untouched
    _, src_eps = _episodes(src)
    _, dst_eps = _episodes(dst)
    for a, b in zip(src_eps, dst_eps):
        _same(a, b, list(CAMERAS))


def test_new_visual_draws_change_the_cameras_and_nothing_else(corpora, tmp_path):
    """A nominal cmp corpus re-rendered with --dr visual and every view is the visual-DR full corpus of the same
    seed: the fixed cameras bit for bit; the wrist, whose mount is jittered anew on its recorded (float32)
    pose, within 1 DN. Another seed changes the cameras and nothing else."""
    dst = tmp_path / "visual"
    assert main(["dataset", "rerender", str(corpora["cmp"]), "--out", str(dst), "--dr", "visual",
                 "--views", "wrist,base,side"]) == 0
    assert validate(dst) == []
    rf, full_eps = _episodes(corpora["full"])
    rd, dst_eps = _episodes(dst)
    for e, (a, b) in enumerate(zip(full_eps, dst_eps)):
        _same(a, b, ["observation.images.base", "observation.images.side", "observation.tactile.image", "action"])
        diff = np.abs(a["observation.images.wrist"].astype(int) - b["observation.images.wrist"].astype(int))
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3, (diff.max(), (diff > 0).mean())
        assert rd.episode_meta(e)["rerender"]["visual"] == rf.episode_meta(e)["draw"]["values"]["visual"]
    other = tmp_path / "other"
    rerender(RerenderConfig(src=str(corpora["full"]), out=str(other), dr_visual=True, seed=9), progress=False)
    _, other_eps = _episodes(other)
    for a, b in zip(full_eps, other_eps):
        _same(a, b, [k for k in a if k not in ("index", *CAMERAS)])
        assert all(not np.array_equal(a[k], b[k]) for k in CAMERAS)


def test_another_camera_size_and_views(corpora, tmp_path):
    dst = tmp_path / "big"
    assert main(["dataset", "rerender", str(corpora["full"]), "--out", str(dst), "--camera-size", "48",
                 "--views", "wrist"]) == 0
    assert validate(dst) == [] and contract_problems(dst) == []
    rs, src_eps = _episodes(corpora["full"])
    rd, dst_eps = _episodes(dst)
    assert rd.video_keys == ["observation.images.wrist", "observation.tactile.image"]
    for a, b in zip(src_eps, dst_eps):
        assert b["observation.images.wrist"].shape[1:] == (48, 48, 3)
        _same(a, b, [k for k in a if k not in ("index", *CAMERAS)])
        # The same view, finer: the mean colour barely moves.
        assert abs(b["observation.images.wrist"].mean() - a["observation.images.wrist"].mean()) < 8


def test_retouch_and_merge_carry_the_pose_record_and_validate_checks_it(corpora, tmp_path):
    full = corpora["full"]
    touched = tmp_path / "touched"
    retouch(RetouchConfig(src=str(full), out=str(touched)), progress=False)
    assert DatasetReader(touched).has_pose_record
    again = tmp_path / "again"
    rerender(RerenderConfig(src=str(touched), out=str(again)), progress=False)  # a retouched corpus re-renders
    _, a_eps = _episodes(full)
    _, b_eps = _episodes(again)
    for a, b in zip(a_eps, b_eps):
        _same(a, b, list(CAMERAS))
    merged, copy = tmp_path / "merged", tmp_path / "copy"
    shutil.copytree(full, copy)
    merge(merged, [full, copy])
    assert validate(merged) == []
    m, src = DatasetReader(merged), DatasetReader(full)
    n = len(src.episodes)
    for e in sorted(src.episodes):
        assert np.array_equal(m.pose_track(e + n).states, src.pose_track(e).states)
    rel = layout.pose_record_path(0)
    t = pq.read_table(copy / rel)
    pr.write_record(t.slice(0, t.num_rows - 1), copy / rel)
    assert any(p.startswith(f"{rel}:") for p in validate(copy))  # size and hash
    mpath = copy / layout.manifest_path(0)
    man = json.loads(mpath.read_text())
    man["files"] = [file_entry(copy, f["path"]) if f["path"] == rel else f for f in man["files"]]
    mpath.write_text(json.dumps(man))  # as if written so: the rows themselves are checked
    assert any(p.startswith(f"{rel}: ") and "rows whose frame_index does not follow" in p for p in validate(copy))
    stray = tmp_path / "stray"
    shutil.copytree(full, stray)
    shutil.copyfile(stray / rel, stray / "record" / "poses" / "chunk-000" / "file-999.parquet")
    assert any("file-999.parquet: not listed" in p for p in validate(stray))


def test_rerender_refuses_what_it_cannot_serve(corpora, tmp_path, capsys):
    bare = tmp_path / "bare"
    generate(_config(bare, episodes=1, max_steps=3, pose_record=False), progress=False)
    assert validate(bare) == [] and not (bare / "record" / "poses").exists()
    assert "tacsim_pose_record" not in json.loads((bare / "meta" / "info.json").read_text())
    with pytest.raises(pr.PoseRecordError, match="no pose record.*tacsim generate"):
        DatasetReader(bare).pose_track(0)
    with pytest.raises(RerenderError, match="no pose record.*`tacsim generate`"):
        rerender(RerenderConfig(src=str(bare), out=str(tmp_path / "x")), progress=False)
    with pytest.raises(ValueError, match="differs in pose_record"):
        generate(_config(bare, episodes=1, max_steps=3), progress=False)
    with pytest.raises(RerenderError, match="unknown camera view\\(s\\) \\['top'\\]"):
        RerenderConfig(src=str(corpora["full"]), out=str(tmp_path / "y"), views=("wrist", "top"))
    assert main(["dataset", "rerender", str(corpora["full"]), "--out", str(tmp_path / "y"), "--views", "top"]) == 2
    assert "unknown camera view" in capsys.readouterr().err
    assert main(["dataset", "rerender", str(corpora["full"]), "--out", str(tmp_path / "y"), "--dr", "tactile"]) == 2
    assert "only visual" in capsys.readouterr().err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty"):
        rerender(RerenderConfig(src=str(corpora["full"]), out=str(foreign)), progress=False)
    assert (foreign / "notes.txt").read_text() == "mine" and len(list(foreign.iterdir())) == 1
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
