"""The data factory end to end: a small real dataset, crash safety under kill -9, worker count."""

import dataclasses
import json
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from randomization import factory
from randomization.dataset import layout
from randomization.dataset.manifest import verify_files
from randomization.dataset.reader import DatasetReader
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.validate import validate
from randomization.dataset.writer import list_manifests
from randomization.factory import GenerateConfig, generate
from randomization.specs import RandomizationSpec

TASK = "tacsim/PegInHole-v0"
ARGS = ["generate", "--task", "PegInHole", "--episodes", "2", "--shard-size", "1", "--camera-size", "32",
        "--tactile-scale", "0.25", "--dr", "tactile,physics", "--seed", "5"]


def _config(out, workers=1):
    return GenerateConfig(tasks=(TASK,), episodes=2, out=str(out), seed=5, shard_size=1, camera_size=32,
                          tactile_scale=0.25, workers=workers, spec=RandomizationSpec(dr=("tactile", "physics")))


def _content(root):
    """Everything an episode holds, decoded, keyed by episode index (files may differ in bytes)."""
    r = DatasetReader(root)
    out = {}
    for e in sorted(r.episodes):
        ep = r.episode(e)
        out[e] = {k: v for k, v in ep.items() if k != "index"}
        out[e]["meta"] = r.episode_meta(e)
    return out


def _same(a, b):
    """Decoded content is identical, stream by stream (camera frames too, pixel for pixel)."""
    assert a.keys() == b.keys()
    for e in a:
        assert a[e]["meta"] == b[e]["meta"]
        for k in a[e]:
            if k != "meta":
                assert np.array_equal(a[e][k], b[e][k]), (e, k)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ds"
    summary = generate(_config(out), progress=False)
    return out, summary


def test_small_dataset_validates_and_carries_its_draws(reference):
    out, summary = reference
    assert summary["episodes"] + summary["failed"] == 2 and summary["episodes"] >= 1
    assert validate(out) == []
    r = DatasetReader(out)
    assert r.info["codebase_version"] == "v3.0" and r.info["total_frames"] == summary["frames"] == len(r)
    # The LeRobot contract (issue 18) on the factory's own output: the markers declared flat, x and y
    # interleaved, as their rows are stored.
    assert contract_problems(out) == []
    markers = r.info["features"]["observation.tactile.markers"]
    assert len(markers["shape"]) == 1 and markers["names"][:4] == ["marker_0.x", "marker_0.y", "marker_1.x", "marker_1.y"]
    assert r.episode(sorted(r.episodes)[0])["observation.tactile.markers"].shape[1:] == tuple(markers["shape"])
    assert {"observation.images.base", "observation.images.side", "observation.images.wrist",
            "observation.tactile.image"} <= set(r.video_keys)
    for e in r.episodes:
        meta = r.episode_meta(e)
        assert meta["draw"]["values"]["tactile"]["marker_pitch_mm"] > 0
        # Physics DR reaches the scene, clearance included (peg-in-hole swaps its board).
        assert {"tactile", "physics.friction", "physics.clearance"} <= set(meta["applied"])
        assert 0.2 <= meta["draw"]["values"]["physics"]["clearance_mm"] <= 0.5
        ep = r.episode(e)
        assert ep["observation.tactile.image"].shape[1:] == (60, 80, 3)
        assert ep["phase"].min() >= 0 and ep["phase"].max() <= 4
        assert np.array_equal(ep["timestamp"], (np.arange(len(ep["timestamp"])) / r.fps).astype(np.float32))
    manifest = json.loads((out / "meta" / "manifests" / "shard-000000.json").read_text())
    assert manifest["versions"]["pybullet"] == "3.2.7" and manifest["config"]["seed"] == 5
    assert all(len(f["sha256"]) == 64 for f in manifest["files"])


def test_every_frame_records_the_controller_target_that_the_actions_move(reference):
    """Issue 30: the controller's target before each frame's action, so a policy can learn targets and see
    its preload (target - tcp): it starts on the tcp and moves by action x max_delta_pos_m per step."""
    from tacsim.robot import ControllerConfig
    from tasks.env import CONTROLLER_TARGET
    out, _ = reference
    r = DatasetReader(out)
    assert r.info["features"][CONTROLLER_TARGET] == {"dtype": "float32", "shape": [6],
                                                     "names": ["x", "y", "z", "rx", "ry", "rz"]}
    c = ControllerConfig()
    free_steps = 0
    for e in r.episodes:
        ep = r.episode(e)
        ctrl, state, action = ep[CONTROLLER_TARGET], ep["observation.state"], ep["action"]
        assert ctrl.dtype == np.float32 and ctrl.shape == (len(state), 6)
        np.testing.assert_allclose(ctrl[0], state[0, :6], atol=1e-6)  # at reset the target sits on the tcp
        # Where the clamp (the target at most max_pos_error_m from the tcp) did not bind, in free space,
        # the next frame's target is this one's moved by the action; the last pair reaches the stored
        # final ("hold") frame, the observation after the last step.
        wanted = ctrl[:-1, :3] + action[:-1, :3] * c.max_delta_pos_m
        unclamped = np.linalg.norm(wanted - state[:-1, :3], axis=1) < c.max_pos_error_m - 1e-4
        free = unclamped & (ep["contact.environment"][:-1].ravel() == 0)
        np.testing.assert_allclose(ctrl[1:, :3][free], wanted[free], atol=2e-6)
        free_steps += int(free.sum())
    assert free_steps > 10, free_steps


def test_a_recorded_frame_decodes_to_exactly_what_the_env_rendered(reference):
    """Issue 30: no train/eval skew. A policy is evaluated on the env's renders, so the frames it trains on,
    decoded by the dataset reader, must be those renders: the first kept episode is replayed with the env
    directly (its draw, the factory's own loop) and every camera and touch frame compared, pixel for pixel.
    With the cameras' old H.264 yuv420p crf 20 this failed (decoded 1.2-1.8 DN off on average)."""
    out, _ = reference
    r = DatasetReader(out)
    first = sorted(r.episodes)[0]
    draw = r.episodes[first]["draw_index"]
    cfg = _config(out)
    env = factory.make_env(cfg, TASK)
    try:
        rec, _ = factory.run_episode(env, cfg, factory.plan_round(cfg, 0, {TASK: range(draw, draw + 1)})[0], draw)
    finally:
        env.close()
    stored = r.episode(first)
    np.testing.assert_array_equal(stored["observation.state"], rec.frames["observation.state"])  # the same episode
    assert len(stored["observation.state"]) > 15  # past the first GOP: P-frames are compared, not only a key frame
    for key in r.video_keys:
        assert stored[key].shape == rec.frames[key].shape, key
        diff = np.abs(stored[key].astype(int) - rec.frames[key].astype(int))
        assert diff.max() == 0, f"{key}: decoded frames differ from the renders by up to {diff.max()} DN"


# `tacsim generate` that kills itself with SIGKILL in the middle of writing shard 1: shard 0 has
# landed (files and manifest), shard 1's frames parquet is already renamed into place, its next file
# is still under its temporary name and it has no manifest. (A shard of failed episodes has only
# its manifest: then the kill lands while that is written.) A kill from outside at a chosen moment
# would race the writer; this one lands at the same point every run.
KILLED_WHILE_WRITING_SHARD_1 = textwrap.dedent("""
    import os, signal, sys
    from assets import files
    from randomization.dataset import writer
    from tacsim.cli.main import main
    calls, replace = [], files.atomic_replace
    def replace_or_die(tmp, final):
        if "file-001" in str(final) or "shard-000001" in str(final):
            calls.append(final)
            if len(calls) == 2 or "shard-000001" in str(final):
                os.kill(os.getpid(), signal.SIGKILL)
        replace(tmp, final)
    files.atomic_replace = writer.atomic_replace = replace_or_die
    sys.exit(main(sys.argv[1:]))
""")


def test_kill_9_then_resume_remakes_only_the_unfinished_shard(reference, tmp_path, monkeypatch):
    """kill -9 while shard 1 is being written, then the same command: the resumed run skips shard 0
    (its files are not rewritten: same mtime and inode), removes the killed run's temporary file,
    re-makes shard 1 alone and gives the uninterrupted run's dataset.

    Injected bugs: shard_is_complete always False (resume redoes every shard) passed the earlier
    version of this test, which checked only `new_episodes + ... <= 2` and killed while shard 1 was
    still simulating; here it fails (the resumed run made shards [0, 1]; scripts/mutants.py
    resume-rebuilds-every-shard). (clean_partial doing nothing is not caught: resume rewrites shard 1
    under the same temporary names, so the leftover is consumed anyway.)"""
    ref_out, _ = reference
    out = tmp_path / "ds"
    killed = subprocess.run([sys.executable, "-c", KILLED_WHILE_WRITING_SHARD_1, *ARGS, "--out", str(out)],
                            capture_output=True, text=True, timeout=900)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    shard0 = json.loads((out / layout.manifest_path(0)).read_text())
    assert verify_files(out, shard0["files"]) == []            # shard 0 landed whole
    assert not (out / layout.manifest_path(1)).exists()        # shard 1 did not
    assert list(out.rglob(".tmp-*")), "the kill left no half-written file"
    assert validate(out)                                       # not finalized: the validator says so
    landed = [out / layout.manifest_path(0)] + [out / f["path"] for f in shard0["files"]]
    stamps = {p: (p.stat().st_mtime_ns, p.stat().st_ino) for p in landed}

    ran = []
    run_shard = factory.run_shard
    monkeypatch.setattr(factory, "run_shard", lambda cfg, plan: ran.append(plan["shard"]) or run_shard(cfg, plan))
    summary = generate(_config(out), progress=False)           # the same command, resumed

    # Shard 1, and any later round the reference needed (a failed demonstration is redrawn).
    unfinished = [m for m in list_manifests(ref_out) if m["shard"] != 0]
    assert ran == [m["shard"] for m in unfinished], f"the resumed run made shards {ran}, not only the unfinished ones"
    assert (summary["new_episodes"], summary["new_frames"]) == (sum(len(m["episodes"]) for m in unfinished),
                                                                sum(m["frames"] for m in unfinished))
    assert {p: (p.stat().st_mtime_ns, p.stat().st_ino) for p in landed} == stamps, "shard 0 was rewritten"
    assert not list(out.rglob(".tmp-*")), "the killed run's temporary files are still there"
    assert validate(out) == []
    _same(_content(out), _content(ref_out))


def test_two_workers_give_the_same_episodes_as_one(reference, tmp_path):
    ref_out, _ = reference
    out = tmp_path / "w2"
    generate(_config(out, workers=2), progress=False)
    assert validate(out) == []
    _same(_content(out), _content(ref_out))


@pytest.mark.parametrize("change", [{"episodes": 3}, {"tactile_compression": "small"}])
def test_a_different_command_cannot_reuse_the_folder(reference, change):
    out, _ = reference
    cfg = dataclasses.replace(_config(out), **change)
    with pytest.raises(ValueError, match=f"different generate command.*differs in {next(iter(change))}"):
        generate(cfg, progress=False)


def test_bad_generate_arguments_are_refused(capsys):
    from tacsim.cli.main import main
    assert main(["generate", "--task", "PegInHole", "--episodes", "0", "--out", "/tmp/x"]) == 2
    assert "--episodes must be a positive integer" in capsys.readouterr().err
    assert main(["generate", "--task", "PegInHole", "--episodes", "1", "--perturb", "wind", "--out", "/tmp/x"]) == 2
    assert "unknown perturbation 'wind'" in capsys.readouterr().err
    assert main(["generate", "--task", "Juggling", "--episodes", "1", "--out", "/tmp/x"]) == 2
    assert "unknown task" in capsys.readouterr().err
    # The env's own bound (lossless camera video has none of lossy H.264's 32 px floor).
    assert main(["generate", "--task", "PegInHole", "--episodes", "1", "--camera-size", "4", "--out", "/tmp/x"]) == 2
    assert "--camera-size must be an integer in [8, 2048] pixels, got 4" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--tactile-compression must be one of fast, small"):
        GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out="/tmp/x", tactile_compression="zip")


def test_ray_backend_gives_the_same_episodes(reference, tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra; `make test` installs it")
    ref_out, _ = reference
    out = tmp_path / "ray"
    cfg = dataclasses.replace(_config(out, workers=2), backend="ray")
    generate(cfg, progress=False)
    assert validate(out) == []
    _same(_content(out), _content(ref_out))


def _die_once(marker: str, value: int) -> dict:
    """A task whose first attempt kills its worker process (as an OOM kill or segfault would)."""
    import os
    from pathlib import Path
    if not Path(marker).exists():
        Path(marker).write_text("died")
        os._exit(1)
    return {"value": value, "pid": os.getpid()}


def test_ray_retries_a_task_whose_worker_died(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra; `make test` installs it")
    import cloudpickle

    from randomization.ray_backend import run_with_ray
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    results = []
    run_with_ray([(str(tmp_path / "marker"), 7)], 1, results.append, fn=_die_once)
    assert (tmp_path / "marker").read_text() == "died" and results[0]["value"] == 7
