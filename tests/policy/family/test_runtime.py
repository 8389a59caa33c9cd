"""Every method trained at `smoke` on a factory corpus made here, loaded with policy.load, run through the interface.

The corpus: PegInHole + PlugInsertion, one successful expert episode each, all three cameras at 32 px,
touch at 60x80 (tactile_scale 0.25); a smoke CMP and tactile AE trained on it for 4 steps.
"""

import json

import numpy as np
import pytest
import torch

import policy
from policy.interface import Policy
from tests.policy.family.corpora import factory, feature_cache, smoke_train  # noqa: F401

TACTILE = {"vla-tresnet", "vla-tunit", "restacvla", "restacvla-novq", "restacvla-nogate", "dp-restac"}
DIAG = {"restacvla": {"gate", "sigma", "code"}, "restacvla-nogate": {"gate", "sigma", "code"},
        "dp-restac": {"gate", "sigma", "code"}, "restacvla-novq": {"gate", "sigma"}}


@pytest.fixture(scope="module")
def trained(factory, tmp_path_factory):
    root, cmp, ae = factory
    d = tmp_path_factory.mktemp("policies")
    out = {}
    for m in policy.METHODS:
        path = d / f"{m}.pt"
        metrics = policy.train_policy(root, path, m, "smoke", cmp=cmp, tactile_ae=ae, train_cfg=smoke_train(8),
                                      progress=False)
        out[m] = (path, metrics)
    return out


def _frames(root, n=3):
    from randomization.dataset.reader import DatasetReader

    r = DatasetReader(root)
    rows = r.episode_frames(sorted(r.episodes)[0])
    inst = "insert the peg into the hole"
    return r, [dict(r.frame(int(i)), task=inst) for i in rows[:n]], rows


def _chunk(out) -> np.ndarray:
    """What a chunk asks for: controller targets (action space "target", the default) or env actions."""
    return out.actions if out.targets is None else out.targets


def _run(p, frames, seed=0):
    """act on the first frame, observe the others, act again: the chunks and infos of both."""
    p.reset(seed)
    o1 = p.act(frames[0])
    for f in frames[1:-1]:
        p.observe(f)
    o2 = p.act(frames[-1])
    return np.stack([_chunk(o1), _chunk(o2)]), [o1.info, o2.info]


@pytest.mark.parametrize("method", policy.METHODS)
def test_every_method_trains_loads_and_acts(trained, factory, method):
    root = factory[0]
    path, metrics = trained[method]
    assert metrics["step"] == 8 and np.isfinite(metrics["val_action_mse"])
    p = policy.load(path)
    assert isinstance(p, Policy) and p.name == method and p.n_action_steps == 2
    req = p.requirements
    assert req.views == ("base", "side", "wrist") and req.camera_size == 32
    assert req.tactile == (method in TACTILE) and req.tactile_scale == 0.25
    # The corpus's draws (global seed, task, draw index): PlugInsertion's draw 0 fails with the expert, so 1 is kept.
    assert p.training_draws == {(0, "tacsim/PegInHole-v0", 0), (0, "tacsim/PlugInsertion-v0", 1)}
    from tacsim.gelsight.config import sensor_model_id
    assert p.sensor_model == sensor_model_id(), "the checkpoint names the sensor model of its corpus"
    _, frames, _ = _frames(root)
    actions, infos = _run(p, frames)
    # Controller targets near the corpus's TCPs (base frame, metres) and snapped gripper bits.
    assert actions.shape == (2, 16, 7) and np.isfinite(actions).all()
    tcp = np.stack([f["observation.state"][:3] for f in frames])
    assert np.abs(actions[..., :3] - tcp.mean(0)).max() < 0.5
    assert set(np.unique(actions[..., 6])) <= {0.0, 1.0}
    assert set(infos[0]) == DIAG.get(method, set())
    for k, v in infos[0].items():
        assert isinstance(v, int if k == "code" else float)
    if method == "restacvla-nogate":
        assert infos[0]["gate"] == 1.0
    json.dumps(infos)


@pytest.mark.parametrize("method", ["restacvla", "dp", "vla-tunit"])
def test_save_load_gives_identical_actions_for_a_seed(trained, factory, method):
    _, frames, _ = _frames(factory[0])
    a1, _ = _run(policy.load(trained[method][0]), frames, seed=5)
    p = policy.load(trained[method][0])
    a2, _ = _run(p, frames, seed=5)
    a3, _ = _run(p, frames, seed=6)
    assert np.array_equal(a1, a2) and not np.array_equal(a1, a3)


@pytest.mark.parametrize("method", policy.METHODS)
def test_touch_changes_the_actions_of_tactile_methods_only(trained, factory, method):
    root = factory[0]
    reader, frames, rows = _frames(root, n=1)
    p = policy.load(trained[method][0])
    # Other touches, same everything else: frames from the whole corpus (in contact and not), and the
    # gel image inverted (far from anything the CMP saw).
    key = "observation.tactile.image"
    cand = [reader.frame(int(i))[key] for i in np.linspace(0, len(reader) - 1, 12).astype(int)]
    cand.append(255 - frames[0][key])
    cand = [c for c in cand if not np.array_equal(c, frames[0][key])]

    def act(touch):
        p.reset(0)
        p.observe(frames[0])  # the first frame: the episode's no-contact background
        o = p.act(dict(frames[0], **{key: touch}))
        return _chunk(o), o.info

    base, base_info = act(frames[0][key])
    changed = []
    for t in cand:
        a, info = act(t)
        if method in ("restacvla", "restacvla-nogate", "dp-restac") and info["code"] == base_info["code"]:
            # Touch reaches these only through the contact primitive: one code, one token, same actions.
            assert np.array_equal(a, base)
            continue
        changed.append(np.abs(a - base).max())
    if method not in TACTILE:
        assert max(changed) == 0
    elif method in ("restacvla", "restacvla-nogate", "dp-restac") and not changed:
        # The smoke CMP quantises every touch of this corpus to one code (its event vector h moves with
        # touch, but by ~1 %: vision dominates it after 4 steps), so the two links are checked apart:
        # touch moves h, and another primitive (the code another frame's cameras give) moves the actions.
        _check_touch_moves_h_and_a_code_moves_actions(p, reader, frames[0], cand, base)
    else:
        assert changed and min(changed) > 0, "no touch moved the actions"


def _check_touch_moves_h_and_a_code_moves_actions(p, reader, frame, touches, base):
    key = "observation.tactile.image"
    frozen = p.model.frozen
    seen = {}
    orig = frozen.forward

    def spy(images, prev, tactile):
        out = orig(images, prev, tactile)
        seen["h"] = out["h"]
        return out

    frozen.forward = spy
    hs = []
    for t in touches[:3]:
        p.reset(0)
        p.observe(frame)
        p.act(dict(frame, **{key: t}))
        hs.append(seen["h"])
    assert not torch.allclose(hs[0], hs[1]) and not torch.allclose(hs[0], hs[2])
    frozen.forward = orig
    other = None
    p.reset(0)
    code0 = p.act(frame).info["code"]
    for i in range(0, len(reader), 7):
        p.reset(0)
        o = p.act(dict(reader.frame(i), task=frame["task"]))
        if o.info["code"] != code0:
            other = orig(*frozen_inputs(p, dict(reader.frame(i), task=frame["task"])))
            break
    assert other is not None, "the CMP gives one code for every frame of the corpus"

    def swapped(images, prev, tactile):
        out = orig(images, prev, tactile)
        return {**out, "q": other["q"], "code": other["code"]}

    frozen.forward = swapped
    try:
        p.reset(0)
        p.observe(frame)
        o = p.act(frame)
    finally:
        frozen.forward = orig
    assert o.info["code"] != code0 and np.abs(_chunk(o) - base).max() > 0


def frozen_inputs(p, obs):
    """The frozen CMP's inputs for one observation at an episode's start (what act would feed it)."""
    p.reset(0)
    cur = p._see(obs)
    seen = {}
    orig = p.model.frozen.forward
    p.model.frozen.forward = lambda *a: seen.setdefault("a", a) and orig(*a)
    try:
        p._batch(cur)
    finally:
        p.model.frozen.forward = orig
    return seen["a"]


def test_policy_info_and_the_cli(trained, factory, tmp_path, capsys):
    from tacsim.cli.main import main

    root, cmp, _ = factory
    assert main(["policy", "info", str(trained["restacvla"][0])]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["method"] == "restacvla" and info["frozen"]["kind"] == "cmp" and info["episodes"] == 2
    assert info["params_trainable"] > 0 and info["params_frozen"] > 0 and info["action_space"] == "target"
    # Per-task stats: one row per task of the corpus, in the order of stats_tasks.
    assert np.shape(info["stats"]["action_lo"]) == (3, 10) and len(info["stats_tasks"]) == 2  # + both pooled
    out = tmp_path / "cli.pt"
    assert main(["train", "policy", "--method", "vla", "--data", str(root), "--out", str(out), "--preset", "smoke",
                 "--steps", "2", "--quiet"]) == 0
    assert policy.load(out).name == "vla"
    assert main(["train", "policy", "--method", "restacvla", "--data", str(root), "--out", str(out),
                 "--preset", "smoke"]) != 0
    assert "--cmp" in capsys.readouterr().err


def test_a_loaded_policy_drives_the_env_its_requirements_describe(trained):
    """Closed loop for one chunk: the env is built from `requirements` alone and its observations are accepted."""
    from tasks.env import EnvConfig, TacsimEnv

    p = policy.load(trained["restacvla"][0])
    r = p.requirements
    env = TacsimEnv("tacsim/PegInHole-v0", EnvConfig(camera_height=r.camera_size, camera_width=r.camera_size,
                                                     tactile_scale=r.tactile_scale, camera_views=r.views))
    from policy.family.action_space import env_action

    key = "observation.controller_target"
    try:
        obs, _ = env.reset(seed=123)
        p.reset(0)
        out = p.act(obs)
        for i, target in enumerate(out.targets[:p.n_action_steps]):
            last, a = obs, env_action(target[:6], obs[key], target[6]).astype(np.float32)
            obs, *_ = env.step(a)
            if i < p.n_action_steps - 1:
                p.observe(obs)
        again = p.act(obs)
    finally:
        env.close()
    assert again.targets.shape == (16, 7) and np.isfinite(again.targets).all()
    # The CMP saw the executed action: the move of the observed controller target (the env's clamp included).
    np.testing.assert_allclose(p._prev_action, env_action(obs[key], last[key], out.targets[p.n_action_steps - 1, 6]),
                               atol=1e-5)


def test_frozen_touch_models_refuse_a_corpus_of_another_sensor_model(factory, tmp_path):
    # A CMP / tactile AE pre-trained on one sensor model's images, frozen under a policy (or a CMP) trained
    # on another's, would read out-of-distribution touch without anything saying so.
    import shutil

    from policy.common.checkpoint import CheckpointError, load_checkpoint
    from policy.pretrain.trainer import train_cmp
    from policy.pretrain import config as C
    from tacsim.gelsight.config import sensor_model_id
    root, cmp, ae = factory
    assert load_checkpoint(cmp)["config"]["run"]["sensor_model"] == sensor_model_id()
    assert load_checkpoint(ae)["config"]["run"]["sensor_model"] == sensor_model_id()
    other = tmp_path / "other-sensor"
    shutil.copytree(root, other)
    info = other / "meta" / "info.json"
    meta = json.loads(info.read_text())
    meta["tacsim_sensor"]["id"] = "another-model"
    info.write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match=r"cmp\.pt was trained on touch from sensor model .* was made with "
                                              r"another-model.*same sensor model"):
        policy.train_policy(other, tmp_path / "p.pt", "restacvla", "smoke", cmp=cmp, train_cfg=smoke_train(2),
                            progress=False)
    with pytest.raises(CheckpointError, match=r"ae\.pt was trained on touch from sensor model"):
        policy.train_policy(other, tmp_path / "q.pt", "vla-tunit", "smoke", tactile_ae=ae, train_cfg=smoke_train(2),
                            progress=False)
    with pytest.raises(CheckpointError, match=r"ae\.pt was trained on touch from sensor model"):
        train_cmp(other, tmp_path / "c.pt", C.cmp_preset("smoke"), C.replace(C.train_preset("smoke"), steps=2),
                  tactile_ae=ae, progress=False)
    assert not any(tmp_path.glob("*.pt")), "nothing is written before the refusal"


def test_dp_with_one_observation_step_reads_only_the_current_frame(trained, factory, tmp_path):
    """n_obs_steps 1 (the memory test of issue 30: does DP's lead come from seeing t-1?): it trains, loads and
    acts, renders only the frame it acts on, and what it saw before does not change its chunk."""
    from policy.family import config as PC
    root = factory[0]
    cfg = PC.method_config("dp", "smoke")
    cfg = PC.replace(cfg, dp=PC.replace(cfg.dp, n_obs_steps=1))
    path = tmp_path / "dp1.pt"
    policy.train_policy(root, path, "dp", "smoke", train_cfg=smoke_train(4), progress=False, model_cfg=cfg)
    p = policy.load(path)
    assert p.cfg.dp.n_obs_steps == 1 and p.image_history == 1
    _, frames, _ = _frames(root, n=4)
    a, _ = _run(p, frames, seed=3)
    b, _ = _run(p, [frames[0], frames[0], frames[0], frames[-1]], seed=3)  # another history, the same last frame
    assert np.array_equal(a[1], b[1]) and np.isfinite(a).all()
    two = policy.load(trained["dp"][0])  # the reference's two steps: the frame before is read
    assert two.image_history == 2
    a2, _ = _run(two, frames, seed=3)
    b2, _ = _run(two, [frames[0], frames[0], frames[0], frames[-1]], seed=3)
    assert not np.array_equal(a2[1], b2[1])
    with pytest.raises(PC.ConfigError, match="n_obs_steps must be 1"):
        PC.replace(cfg.dp, n_obs_steps=3)
