"""End to end: expert == rollout, resume after kill -9, workers 2 == 1, seeds, chunking, videos, bad input.

Kept small: PegInHole episodes capped at a few dozen control steps, cameras off except where a test
needs them. The module's first in-process env pays the renderer's start-up (a few seconds).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from policy.eval import EvalConfig, run_eval
from policy.eval.records import read_records

ROOT = Path(__file__).resolve().parents[3]
PEG = "tacsim/PegInHole-v0"
VOLATILE = ("wall_s",)  # the only fields that may differ between equal runs


def strip(records):
    return sorted(({k: v for k, v in r.items() if k not in VOLATILE} for r in records),
                  key=lambda r: (r["task"], r["episode"]))


BASE = dict(policy="expert", tasks=("PegInHole",), episodes=4, seed=1000, max_steps=30)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "base"
    summary = run_eval(EvalConfig(**BASE, out=str(out)), progress=False)
    return out, summary, read_records(out / "episodes.jsonl")


def test_records_and_summary(baseline):
    out, summary, recs = baseline
    assert [r["episode"] for r in recs] == [0, 1, 2, 3]
    r = recs[0]
    for k in ("task", "episode", "seed", "env_seed", "suite", "draw", "applied", "success", "aligned", "phases_reached",
              "phase_per_step", "steps", "failure", "wall_s", "chunks", "ft_force_per_step"):
        assert k in r, k
    assert r["task"] == PEG and r["seed"] == 1000 and r["suite"] == "nominal"
    assert len(r["phase_per_step"]) == len(r["ft_force_per_step"]) == r["steps"] + 1
    assert r["phases_reached"]["approach"] == 0
    # The expert is queried every step (n_action_steps 1); 30 steps do not finish a peg insertion.
    assert len(r["chunks"]) == r["steps"] == 30 and r["failure"] == "timeout"
    from randomization.sampling import draw_episode
    from randomization.specs import RandomizationSpec
    assert r["env_seed"] == draw_episode(RandomizationSpec(), 1000, PEG, 0).env_seed
    # Each episode's policy noise has its own seed, derived from (seed, task, episode) like the draw.
    from policy.eval.runner import POLICY_STREAM, derived_seed
    assert [x["policy_seed"] for x in recs] == [derived_seed(1000, PEG, e, POLICY_STREAM) for e in range(4)]
    assert len({x["policy_seed"] for x in recs}) == 4 and len({x["env_seed"] for x in recs}) == 4
    t = summary["tasks"][PEG]
    assert t["episodes"] == 4 and t["success"]["n"] == 4 and "alignment" in t
    assert set(summary["columns"]) == {"Peg-A", "Peg-I"}
    assert json.loads((out / "summary.json").read_text())["columns"] == summary["columns"]
    assert "| tacsim/PegInHole-v0 | 4 |" in (out / "summary.md").read_text()


def test_rerun_skips_finished_episodes(baseline):
    out, _, recs = baseline
    before = (out / "episodes.jsonl").read_bytes()
    s = run_eval(EvalConfig(**BASE, out=str(out), workers=3), progress=False)  # worker count is not identity
    assert s["new_episodes"] == 0 and (out / "episodes.jsonl").read_bytes() == before


def test_resume_after_kill(baseline, tmp_path):
    _, _, recs = baseline
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "tacsim.cli.main", "eval", "--policy", "expert", "--task", "PegInHole",
           "--episodes", "4", "--seed", "1000", "--max-steps", "30", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    path = out / "episodes.jsonl"
    deadline = time.monotonic() + 300  # the first record waits for the renderer's start-up (slow when loaded)
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.read_bytes().count(b"\n") >= 1:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = path.read_bytes().count(b"\n")
    assert n_before >= 1, "no record landed within 300 s"
    assert n_before < 4, "the run finished before the kill: nothing left to resume"
    with open(path, "ab") as f:
        f.write(b'{"task": "tacsim/PegInHole-v0", "epis')  # as if killed mid-append
    # The same command spelt differently (short task name resolved, path with a trailing slash).
    s = run_eval(EvalConfig(**{**BASE, "tasks": (PEG,)}, out=str(out) + "/"), progress=False)
    assert s["new_episodes"] == 4 - n_before
    assert strip(read_records(path)) == strip(recs)


def test_two_workers_equal_one(baseline, tmp_path):
    _, _, recs = baseline
    out = tmp_path / "w2"
    run_eval(EvalConfig(**BASE, out=str(out), workers=2), progress=False)
    assert strip(read_records(out / "episodes.jsonl")) == strip(recs)


def test_a_pool_kept_across_evaluations_gives_the_same_records(baseline, tmp_path):
    """The experiments keep one pair of workers for all their evaluations: what a worker ran before
    (another suite, other seeds) must not change an episode."""
    from policy.eval.runner import eval_pool
    _, _, recs = baseline
    pool = eval_pool(2)
    try:
        run_eval(EvalConfig(**{**BASE, "seed": 2000, "episodes": 2, "suite": "tactile-noise"},
                            out=str(tmp_path / "other"), workers=2), progress=False, pool=pool)
        warm = list(pool.slots)
        run_eval(EvalConfig(**BASE, out=str(tmp_path / "again"), workers=2), progress=False, pool=pool)
        assert len(warm) == 2 and pool.slots == warm, "the same worker processes serve the second evaluation"
    finally:
        pool.close()
    assert strip(read_records(tmp_path / "again" / "episodes.jsonl")) == strip(recs)


def test_different_command_refused_by_name(baseline):
    out, _, _ = baseline
    with pytest.raises(ValueError, match=r"differs in max_steps"):
        run_eval(EvalConfig(**{**BASE, "max_steps": 31}, out=str(out)), progress=False)


def test_expert_matches_rollout(tmp_path):
    """Same env seeds: the same per-episode success, steps and phase sequence as `tacsim rollout --expert`."""
    from tasks.rollout import RolloutConfig, run_rollouts
    out = tmp_path / "full"
    run_eval(EvalConfig(policy="expert", tasks=("PegInHole",), episodes=2, seed=1000, out=str(out)), progress=False)
    recs = read_records(out / "episodes.jsonl")
    for r in recs:
        ro = run_rollouts(RolloutConfig(task=PEG, episodes=1, seed=r["env_seed"], expert=True))
        d = ro["episodes_detail"][0]
        assert (r["success"], r["aligned"], r["steps"]) == (d["success"], d["aligned"], d["steps"])
    assert any(r["success"] for r in recs), "no expert success: the comparison would be vacuous"
    for r in recs:
        # The part's distance from the hole's axis, per step: the start is 40-110 mm away, a success ends
        # inside the 2 mm alignment tolerance.
        lat = r["lateral_error_mm_per_step"]
        assert len(lat) == r["steps"] + 1 and lat[0] > 2.0
        # The gripper command each step sent, run-length, in the env's action range.
        assert sum(n for _, n in r["gripper_runs"]) == r["steps"] and all(-1 <= v <= 1 for v, _ in r["gripper_runs"])
        if r["success"]:
            assert lat[-1] < 2.0


def test_chunks_executed_and_diagnostics_recorded(monkeypatch, tmp_path):
    """act once per executed chunk (K of H actions), observe in between, the chunk's info per act."""
    from policy.eval import policies
    from tests.policy.eval.doubles import FixedChunkPolicy
    made = []

    def fake_load(spec):
        made.append(FixedChunkPolicy(horizon=4, n_action_steps=3))
        return made[-1]
    monkeypatch.setattr(policies, "load_policy", fake_load)
    out = tmp_path / "chunks"
    run_eval(EvalConfig(policy="double", tasks=("PegInHole",), episodes=1, out=str(out), max_steps=10), progress=False)
    rec = read_records(out / "episodes.jsonl")[0]
    calls = made[-1].calls
    assert calls[0][0] == "reset" and calls[0][1] == rec["policy_seed"]
    assert [c for c in calls[1:]] == [("act" if i % 3 == 0 else "observe", i) for i in range(10)]
    assert [c["step"] for c in rec["chunks"]] == [0, 3, 6, 9]
    # The gripper command of every step sent, run-length: one entry per step.
    assert sum(n for _, n in rec["gripper_runs"]) == rec["steps"] == 10
    assert all(set(c) == {"step", "gate", "sigma", "code"} for c in rec["chunks"])
    # --execute overrides the policy's n_action_steps, up to the chunk's length (issue 33 item 7: 9 of a
    # 4-action chunk was clamped to 4 silently and recorded as 9).
    with pytest.raises(ValueError, match="--execute 9 is more than the 4 actions a chunk of double holds"):
        run_eval(EvalConfig(policy="double", tasks=("PegInHole",), episodes=1, out=str(tmp_path / "k9"), max_steps=10,
                            execute=9), progress=False)
    assert not (tmp_path / "k9").exists()
    run_eval(EvalConfig(policy="double", tasks=("PegInHole",), episodes=1, out=str(tmp_path / "k4"), max_steps=10,
                        execute=4), progress=False)
    assert [c["step"] for c in read_records(tmp_path / "k4" / "episodes.jsonl")[0]["chunks"]] == [0, 4, 8]


def test_in_contact_a_chunk_is_cut_to_execute_contact_actions(monkeypatch, tmp_path):
    """--execute-contact K: once the held part presses on the world, the evaluator re-plans every K actions."""
    from policy.eval import policies
    from tests.policy.eval.doubles import PressingPolicy

    monkeypatch.setattr(policies, "load_policy", lambda spec: PressingPolicy(horizon=4, n_action_steps=4))
    recs = {}
    for k in (None, 1):
        out = tmp_path / f"k{k}"
        run_eval(EvalConfig(policy="double", tasks=("PegInHole",), episodes=1, out=str(out), max_steps=24,
                            execute_contact=k), progress=False)
        recs[k] = read_records(out / "episodes.jsonl")[0]
    plain, cut = recs[None], recs[1]
    assert plain["contact_replans"] == 0 and [c["step"] for c in plain["chunks"]] == list(range(0, plain["steps"], 4))
    ft = cut["ft_force_per_step"]  # ft[i + 1]: the reading after the action of step i (ft[0]: the reset's)
    steps = [c["step"] for c in cut["chunks"]]
    assert steps[:2] == [0, 4] and cut["contact_replans"] > 0, "the part never pressed on the board"
    for a, b in zip(steps, steps[1:]):
        assert b == a + 1 if ft[a + 1] > 0.05 else b > a + 1 or b == cut["steps"], (a, b, ft)


@pytest.mark.parametrize("history", [1, 2])
def test_cameras_render_only_where_the_policy_reads_them(monkeypatch, tmp_path, history):
    """A policy that reads the images of its last `history` observations before each act gets rendered
    cameras there and zeros elsewhere; the episode (physics, touch, record) is the one rendered every step."""
    from policy.eval import policies
    from tests.policy.eval.doubles import recording_wrist, recording_wrist_history
    made = []

    def fake_load(spec):
        made.append(recording_wrist_history(history) if spec == "skip" else recording_wrist())
        return made[-1]
    monkeypatch.setattr(policies, "load_policy", fake_load)
    recs = {}
    for spec in ("skip", "every"):
        out = tmp_path / spec
        run_eval(EvalConfig(policy=spec, tasks=("PegInHole",), episodes=1, out=str(out), max_steps=10), progress=False)
        recs[spec] = read_records(out / "episodes.jsonl")[0]
    skip, every = made
    wrist = "observation.images.wrist"
    # n_action_steps 3: acts at observations 0, 3, 6, 9; observation i is read if i is within `history` of one.
    read = [any(0 <= a - i < history for a in (0, 3, 6, 9)) for i in range(10)]
    assert [bool(o[wrist].any()) for o in skip.seen] == read
    assert all(o[wrist].any() for o in every.seen)
    for i, (a, b) in enumerate(zip(skip.seen, every.seen)):
        if read[i]:
            assert np.array_equal(a[wrist], b[wrist]), i
        for k in ("observation.tactile.image", "observation.state"):
            assert np.array_equal(a[k], b[k]), (i, k)
    drop = {"wall_s", "policy"}
    assert {k: v for k, v in recs["skip"].items() if k not in drop} == {k: v for k, v in recs["every"].items()
                                                                       if k not in drop}


def test_overlapping_seed_refused(tmp_path):
    out = tmp_path / "seed"
    with pytest.raises(ValueError, match=r"--seed 1000 reuses 2 training episode draw\(s\).*--seed 1002"):
        run_eval(EvalConfig(policy="tests.policy.eval.doubles:overlapping", tasks=("PegInHole",), episodes=2,
                            seed=1000, out=str(out)), progress=False)
    assert not out.exists()


def test_a_policy_trained_on_another_sensor_models_touch_is_refused(tmp_path):
    from tacsim.gelsight.config import sensor_model_id
    out = tmp_path / "sensor"
    with pytest.raises(ValueError, match=rf"trained on touch from sensor model 0123456789abcdef and this eval renders "
                                         rf"{sensor_model_id()} \(the shipped sensor.*retrain"):
        run_eval(EvalConfig(policy="tests.policy.eval.doubles:other_sensor", tasks=("PegInHole",), episodes=1,
                            out=str(out)), progress=False)
    assert not out.exists()


def test_sensor_option_is_the_envs_sensor_and_part_of_the_identity(tmp_path):
    """`tacsim eval --sensor YAML`: the policy's sensor check is against that sensor, and the folder's identity
    holds it (path and content), so a resume with another sensor is refused; the shipped YAML named
    explicitly is the default command."""
    from policy.eval.records import check_folder
    from policy.eval.runner import plan_eval
    from tacsim.gelsight.config import DEFAULT_CONFIG_PATH, SensorConfig, sensor_model_id
    analytic = tmp_path / "analytic.yaml"
    SensorConfig().save_yaml(analytic)
    trained = dict(policy="tests.policy.eval.doubles:analytic_sensor", tasks=("PegInHole",), episodes=1)
    with pytest.raises(ValueError, match=r"this eval renders .*the shipped sensor"):
        plan_eval(EvalConfig(**trained, out="unused"))
    plan, _ = plan_eval(EvalConfig(**trained, out="unused", sensor=str(analytic)))
    assert plan["identity"]["sensor"] == str(analytic.resolve())
    assert plan["identity"]["sensor_model"] == plan["sensor"]["id"] == sensor_model_id(SensorConfig())
    assert SensorConfig.from_dict(plan["sensor"]["config"]) == SensorConfig()
    assert EvalConfig(**BASE, out="x", sensor=str(DEFAULT_CONFIG_PATH)).sensor is None
    default, _ = plan_eval(EvalConfig(**BASE, out="unused"))
    check_folder(tmp_path / "ev", default["identity"])
    other, _ = plan_eval(EvalConfig(**BASE, out="unused", sensor=str(analytic)))
    with pytest.raises(ValueError, match=r"differs in sensor, sensor_model"):
        check_folder(tmp_path / "ev", other["identity"])
    with pytest.raises(ValueError, match=r"--sensor: sensor config .* not found"):
        plan_eval(EvalConfig(**BASE, out="unused", sensor=str(tmp_path / "nope.yaml")))


@pytest.mark.parametrize("kw,match", [
    ({"suite": "no-such-suite"}, "unknown suite 'no-such-suite'; shipped: camera-occlusion"),
    ({"tasks": ("NoSuchTask",)}, "unknown task 'NoSuchTask'"),
    ({"policy": "missing/POLICY.pt"}, "no such checkpoint file"),
    ({"suite": "target", "tasks": ("LightbulbScrewing",)}, "perturbs target, which tacsim/LightbulbScrewing-v0 cannot apply"),
])
def test_bad_input_clear_errors(tmp_path, kw, match):
    with pytest.raises((ValueError, FileNotFoundError), match=match):
        run_eval(EvalConfig(**{**BASE, **kw}, out=str(tmp_path / "x")), progress=False)


def test_policy_file_that_is_not_a_checkpoint(tmp_path):
    bad = tmp_path / "POLICY.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"--policy .*POLICY.pt"):
        run_eval(EvalConfig(**{**BASE, "policy": str(bad)}, out=str(tmp_path / "x")), progress=False)


def test_cli_errors_are_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "tacsim.cli.main", "eval", "--policy", "expert", "--task", "PegInHole",
                        "--episodes", "1", "--suite", "nope", "--out", str(tmp_path / "x")],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "unknown suite 'nope'" in r.stderr


def test_a_task_named_twice_or_never_trained_on_is_said(monkeypatch, capsys):
    """Issue 33 items 3 and 7: both went unsaid."""
    from policy.eval import policies
    from policy.eval.runner import plan_eval
    from tests.policy.eval.doubles import FixedChunkPolicy
    monkeypatch.setattr(policies, "load_policy",
                        lambda spec: FixedChunkPolicy(training_draws=[(1, "tacsim/PlateWiping-v0", 0)]))
    plan, _ = plan_eval(EvalConfig(**{**BASE, "policy": "double", "tasks": ("PegInHole", "tacsim/PegInHole-v0"),
                                      "out": "x"}))
    err = capsys.readouterr().err.splitlines()
    assert plan["tasks"] == ["tacsim/PegInHole-v0"]
    assert err == ["tacsim eval: note: --task names tacsim/PegInHole-v0 more than once; it is evaluated once",
                   "tacsim eval: warning: double was trained on tacsim/PlateWiping-v0 only, not on tacsim/PegInHole-v0: "
                   "its episodes there measure transfer to an unseen task"]


def test_no_progress_is_the_deprecated_spelling_of_quiet(tmp_path, capsys):
    from tacsim.cli.main import main
    assert main(["eval", "--policy", "expert", "--task", "PegInHole", "--episodes", "1", "--suite", "nope",
                 "--no-progress", "--out", str(tmp_path / "x")]) == 2  # refused after the note: a bad suite
    assert "--no-progress is deprecated; use --quiet" in capsys.readouterr().err


def test_config_validation():
    for kw, match in [({"episodes": 0}, "--episodes"), ({"workers": 0}, "--workers"), ({"backend": "slurm"}, "--backend"),
                      ({"execute": 0}, "--execute"), ({"tasks": ()}, "at least one task")]:
        with pytest.raises(ValueError, match=match):
            EvalConfig(**{**BASE, "out": "x", **kw})


def test_videos_of_the_first_episodes(monkeypatch, tmp_path):
    """MP4s of the first V episodes (cameras, touch, overlay with the gate); filming changes no record."""
    from policy.eval import policies
    from randomization.dataset.video import read_video
    from tests.policy.eval.doubles import FixedChunkPolicy
    monkeypatch.setattr(policies, "load_policy", lambda spec: FixedChunkPolicy(views=("wrist",), camera_size=32))
    runs = {}
    for v in (0, 1):
        out = tmp_path / f"v{v}"
        run_eval(EvalConfig(policy="double", tasks=("PegInHole",), episodes=2, out=str(out), max_steps=5,
                            video_episodes=v), progress=False)
        runs[v] = read_records(out / "episodes.jsonl")
    assert sorted(p.name for p in (tmp_path / "v1" / "videos").iterdir()) == ["PegInHole-v0_ep0000.mp4"]
    frames = read_video(tmp_path / "v1" / "videos" / "PegInHole-v0_ep0000.mp4")
    assert len(frames) == 5 + 1  # every step's observation and the state the episode ended in, as rollout films
    # Three 240 px camera tiles and the 240 x 320 touch image, under the text bar.
    assert frames.shape[1:] == (240 + 40, 3 * 240 + 320, 3)
    assert frames[:, 40:, :240].mean() > 10  # the base view is rendered although the policy does not read it
    assert runs[1][0]["video"] == "PegInHole-v0_ep0000.mp4" and runs[1][1]["video"] is None
    drop = ("wall_s", "video")
    assert [{k: v for k, v in r.items() if k not in drop} for r in runs[1]] == \
        [{k: v for k, v in r.items() if k not in drop} for r in runs[0]]


def test_all_tasks_through_the_cli(tmp_path):
    """`--task all`: every task in the loop for a few steps; the table, the eight columns, the JSON last line."""
    out = tmp_path / "all"
    r = subprocess.run([sys.executable, "-m", "tacsim.cli.main", "eval", "--policy", "expert", "--task", "all",
                        "--episodes", "1", "--max-steps", "3", "--quiet", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    last = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(last["columns"]) == {"Lightbulb-A", "Lightbulb-I", "Plug-A", "Plug-I", "Peg-A", "Peg-I", "Transfer", "Wiping"}
    assert last["episodes"] == 5 and last["average"] == 0.0
    assert "| tacsim/LightbulbScrewing-v0 | 1 |" in r.stdout
    assert {x["task"] for x in read_records(out / "episodes.jsonl")} == set(last["tasks"])


def test_cli_sensor_option_reaches_the_config(monkeypatch, tmp_path):
    import policy.eval
    from tacsim.cli.main import build_parser

    class Planned(Exception):
        pass

    seen = []

    def fake_run_eval(cfg, progress=True):
        seen.append(cfg)
        raise Planned

    monkeypatch.setattr(policy.eval, "run_eval", fake_run_eval)
    yaml_path = tmp_path / "s.yaml"
    common = ["eval", "--policy", "expert", "--task", "PegInHole", "--episodes", "1", "--out", str(tmp_path / "x")]
    for argv, want in ((common, None), (common + ["--sensor", str(yaml_path)], str(yaml_path.resolve()))):
        args = build_parser().parse_args(argv)
        with pytest.raises(Planned):
            args.func(args)
        assert seen[-1].sensor == want
