"""Policy benchmarks and checks: CMP training throughput and inference latency, time to a reconstruction
error, and the sim-to-real gain of pre-training. Readable top to bottom; one JSON line per result.

    python bench/bench_policy.py speed                       # samples/s and latency (cpu + paper presets)
    python bench/bench_policy.py time-to-error LOG.jsonl MSE  # from a trainer's metrics.jsonl
    python bench/bench_policy.py sim2real --pretrained CKPT --real DIR --steps 150 --ft-episodes 0,1,5,6
    python bench/bench_policy.py claims RUN...                # the claims table over seeds (inspect dirs or CKPT.metrics.json)
    python bench/bench_policy.py bounds CKPT --data DIR       # where the held-out reconstruction is lost
    python bench/bench_policy.py latency                      # every policy method at cpu: ms per chunk, params, step time
    python bench/bench_policy.py feature-cache                # frozen-feature cache: compute vs load, on a synthetic corpus
    python bench/bench_policy.py interface --draws 4          # delta vs absolute target actions under action error
    python bench/bench_policy.py oracle --draws 10            # the expert's own labels through the policy data path
    python bench/bench_policy.py curve OUT.pt --task PegInHole --episodes 20 --placement-scale 0.1
                                                              # held-out success against training steps (--keep-every)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import timeit  # noqa: E402
from policy.pretrain import config as C  # noqa: E402
from policy.pretrain.cmp import CrossModalPredictor  # noqa: E402
from tasks.step_facts import ENV_CONTACT_N  # noqa: E402


def speed(args) -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    for preset in args.presets.split(","):
        cfg = C.cmp_preset(preset)
        m = CrossModalPredictor(cfg)
        opt = torch.optim.AdamW(m.parameters(), lr=1e-4)
        h, w = cfg.tactile.norm.height, cfg.tactile.norm.width
        v, s = len(cfg.views), cfg.image_size
        for bs in (args.batch,):
            x = (torch.rand(bs, v, 3, s, s), torch.randn(bs, 7), torch.rand(bs, 3, h, w) * 2 - 1)

            def step():
                o = m(*x)
                loss = m.loss(o, x[2])["loss"]
                opt.zero_grad()
                loss.backward()
                opt.step()

            m.train()
            sec = timeit(step, min_seconds=args.seconds, warmup=2, min_iters=3)
            print(json.dumps({"name": f"cmp_train_{preset}", "batch": bs, "samples_per_s": round(bs / sec, 2),
                              "s_per_step": round(sec, 3), "params_M": round(sum(p.numel() for p in m.parameters()) / 1e6, 2),
                              "threads": 1}))
        m.eval()
        x1 = (torch.rand(1, v, 3, s, s), torch.randn(1, 7), torch.rand(1, 3, h, w) * 2 - 1)
        with torch.no_grad():
            sec = timeit(lambda: m(*x1), min_seconds=args.seconds, warmup=2, min_iters=3)
        print(json.dumps({"name": f"cmp_infer_{preset}", "batch": 1, "ms_per_frame": round(1000 * sec, 2), "threads": 1}))


def time_to_error(args) -> None:
    rows = [json.loads(x) for x in Path(args.log).read_text().splitlines()]
    sps = {r["step"]: r["samples_per_s"] for r in rows if r["event"] == "train"}
    ck_cfg = json.loads(Path(args.log.replace(".jsonl", ".json")).read_text())["config"]
    bs = ck_cfg["train"]["batch_size"]
    for r in rows:
        if r["event"] in ("eval", "final") and r["rec_mse"] <= args.mse:
            step = r["step"]
            rate = sps.get(step) or sps[max(k for k in sps if k <= step)]
            print(json.dumps({"name": "time_to_rec_mse", "target_mse": args.mse, "reached_mse": round(r["rec_mse"], 5),
                              "step": step, "seconds": round(step * bs / rate, 1), "batch": bs,
                              "train_frames": ck_cfg["run"]["train_frames"], "data": ck_cfg["run"]["data"]}))
            return
    print(json.dumps({"name": "time_to_rec_mse", "target_mse": args.mse, "reached": False}))


def sim2real(args) -> None:
    """Fine-tune the sim-pretrained CMP and a from-scratch CMP on the same few 'real' episodes for the
    same number of steps; evaluate both on the remaining (held-out) real episodes."""
    from policy.pretrain.data import CMPFrames
    from policy.pretrain.metrics import run_cmp, summarize
    from policy.common.checkpoint import load_checkpoint
    from policy.pretrain.trainer import load_cmp, train_cmp
    from randomization.dataset.reader import DatasetReader

    ft_eps = [int(e) for e in args.ft_episodes.split(",")]
    all_eps = sorted(DatasetReader(args.real).episodes)
    test_eps = [e for e in all_eps if e not in ft_eps]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pre_cfg = C.from_dict(C.CMPConfig, load_checkpoint(args.pretrained, "cmp")["config"]["model"])
    tcfg = C.replace(C.train_preset("cpu"), steps=args.steps, eval_every=10 ** 9, save_every=args.steps,
                     warmup_steps=min(20, args.steps // 5), lr=args.lr, seed=args.seed)
    results = {}
    for name, init in (("pretrained", args.pretrained), ("scratch", None)):
        ck = out / f"ft_{name}.pt"
        t0 = time.perf_counter()
        train_cmp(args.real, ck, pre_cfg, tcfg, init=init, fresh=True, progress=False, episodes=ft_eps,
                  val_fraction=0.0)
        model = load_cmp(ck)
        frames = CMPFrames(args.real, model.cfg, episodes=test_eps)
        s = summarize(run_cmp(model, frames, np.arange(len(frames))), model)
        results[name] = {k: s[k] for k in ("rec_mse", "rec_mse_blank", "nll", "pred_mse", "sigma_contact", "sigma_free",
                                           "codes_used_contact", "codes_used_free") if k in s}
        results[name]["train_seconds"] = round(time.perf_counter() - t0, 1)
    gain = 1 - results["pretrained"]["rec_mse"] / results["scratch"]["rec_mse"]
    rec = {"name": "sim2real_finetune", "steps": args.steps, "ft_episodes": ft_eps, "test_episodes": test_eps,
           "test_frames": len(frames), "real": args.real, "pretrained": args.pretrained, **results,
           "rec_mse_reduction_by_pretraining": round(gain, 3)}
    (out / "sim2real.json").write_text(json.dumps(rec, indent=2))
    print(json.dumps(rec))


CLAIM_KEYS = ("frames", "sigma", "codes_used", "perplexity")


def claims(args) -> None:
    """Mean and spread over seeds of sigma, codes used and perplexity in contact versus free space, one run per
    seed: a `tacsim cmp inspect` folder (its summary.json: every frame) or a trainer's CKPT.metrics.json (its
    final evaluation: the held-out episodes). Contact = the corpus's contact.environment."""
    runs = [json.loads((Path(d) / "summary.json" if Path(d).is_dir() else Path(d)).read_text())["metrics"]
            for d in args.dirs]
    sources = {r["contact_source"] for r in runs}
    table = {"name": "cmp_claims", "runs": list(args.dirs), "contact_source": "+".join(sorted(sources))}
    for split in ("contact", "free"):
        for k in CLAIM_KEYS:
            v = np.array([r[f"{k}_{split}"] for r in runs], dtype=float)
            table[f"{k}_{split}"] = {"per_run": v.round(4).tolist(), "mean": round(float(v.mean()), 4),
                                     "std": round(float(v.std(ddof=1)) if len(v) > 1 else 0.0, 4)}
    ratio = np.array([r["sigma_contact"] / r["sigma_free"] for r in runs])
    table["sigma_contact_over_free"] = {"per_run": ratio.round(3).tolist(), "mean": round(float(ratio.mean()), 3)}
    table["claim_sigma_higher_in_contact"] = [bool(x > 1) for x in ratio]
    table["claim_fewer_codes_in_free_space"] = [bool(r["codes_used_free"] < r["codes_used_contact"]
                                                     and r["perplexity_free"] < r["perplexity_contact"]) for r in runs]
    print(json.dumps(table))


def bounds(args) -> None:
    """Where the CMP's reconstruction of unseen episodes is lost. On the trainer's own train / held-out
    split (its seed, val_fraction 0.2), the share of the blank frame's error explained by:
      ae          the tactile AE alone (z -> decoder): what the latent can carry at all;
      cmp         the CMP as trained (mu from vision, one primitive);
      cmp_mean_mu the CMP with mu replaced by its mean over the training frames (vision ignored);
      cmp_true_mu the CMP with mu = z (perfect vision): what the primitive + FiLM path can carry;
      nn_oracle   the nearest training frame of the same task, for every k-th contact frame: what any
                  decoder of prototypes could reach (a data bound, independent of the model).
    Also the prediction MSE of vision's mu against the mean mu's (vision generalises where it is lower)."""
    from policy.pretrain.data import CMPFrames, split_episodes
    from policy.common.checkpoint import load_checkpoint
    from policy.pretrain.trainer import load_cmp

    torch.set_num_threads(1)
    ck = load_checkpoint(args.ckpt, "cmp")
    model = load_cmp(args.ckpt).eval()
    frames = CMPFrames(args.data, model.cfg)
    tr, va = split_episodes(frames.episode, 0.2, ck["config"]["train"]["seed"])
    if len(va) != ck["config"]["run"].get("val_frames", len(va)):
        raise SystemExit(f"{args.data} does not split into the checkpoint's held-out frames "
                         f"({len(va)} vs {ck['config']['run']['val_frames']}): pass the corpus it was trained on")

    def batches(idx):
        for i in range(0, len(idx), 64):
            yield frames.batch(idx[i:i + 64])

    def mse(y, t):  # per frame
        return (y - t).pow(2).flatten(1).mean(1)

    with torch.no_grad():
        mu_mean = torch.cat([model.predictor(b["images"], b["prev_action"])[0] for b in batches(tr)]).mean(0)
        rec = {"name": "cmp_reconstruction_bounds", "ckpt": args.ckpt, "data": args.data}
        for split, idx in (("train", tr[::args.train_stride]), ("held_out", va)):
            err = {k: [] for k in ("blank", "ae", "cmp", "cmp_mean_mu", "cmp_true_mu", "pred_vision", "pred_mean")}
            for b in batches(idx):
                x = b["tactile"]
                mu, _ = model.predictor(b["images"], b["prev_action"])
                z = model.encode_tactile(x)
                err["blank"].append(mse(torch.zeros_like(x), x))
                err["ae"].append(mse(model.ae.decode(z), x))
                for key, m in (("cmp", mu), ("cmp_mean_mu", mu_mean.expand_as(mu)), ("cmp_true_mu", z)):
                    err[key].append(mse(model.reconstruct(m, z)["recon"], x))
                err["pred_vision"].append(mse(mu, z))
                err["pred_mean"].append(mse(mu_mean.expand_as(z), z))
            e = {k: float(torch.cat(v).mean()) for k, v in err.items()}
            out = {"frames": len(idx), "blank_mse": round(e["blank"], 5),
                   **{f"explained_{k}": round(1 - e[k] / e["blank"], 3)
                      for k in ("ae", "cmp", "cmp_mean_mu", "cmp_true_mu")},
                   "pred_mse_vision": round(e["pred_vision"], 5), "pred_mse_mean_mu": round(e["pred_mean"], 5)}
            if split == "held_out":
                x_tr = frames.batch(tr)["tactile"].flatten(1)
                task_tr = np.asarray(frames.task)[tr]
                best, blank = [], []
                for i in va[frames.contact[va] == 1][::args.nn_stride]:
                    x = frames.batch([i])["tactile"].flatten(1)
                    cand = x_tr[task_tr == frames.task[i]]
                    best.append(float((cand - x).pow(2).mean(1).min()))
                    blank.append(float(x.pow(2).mean()))
                out["contact_frames_nn"] = len(best)
                out["explained_nn_oracle_contact"] = round(1 - float(np.mean(best)) / float(np.mean(blank)), 3)
            rec[split] = out
    print(json.dumps(rec))


def _median_seconds(fn, n: int, warmup: int = 2) -> float:
    """Median seconds per call (the machine is shared: a median is less moved by other processes than a mean)."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def _bench_policy(method: str, preset: str, camera: int, tactile_hw: tuple[int, int]):
    """A LoadedPolicy of `method` with random weights (a random CMP / AE at the same preset) and a fake observation."""
    from policy.family import config as PC
    from policy.family.runtime import LoadedPolicy
    from policy.family.tactile_tokens import FrozenTactile
    from policy.family.model import build_model
    from policy.pretrain.cmp import CrossModalPredictor
    from policy.pretrain.data import PREV_ACTION_KEY
    from policy.pretrain.tactile_ae import TactileAutoencoder

    cfg = PC.method_config(method, preset)
    frozen, info = None, None
    if cfg.tactile.kind == "restac":
        cc = C.cmp_preset(preset)
        frozen = FrozenTactile("restac", CrossModalPredictor(cc, freeze_ae=True))
        info = {"kind": "cmp", "views": list(cc.views), "image_size": cc.image_size, "norm": C.to_dict(cc.tactile.norm),
                "primitive_dim": cc.primitive_dim, "latent_shape": list(cc.tactile.latent_shape)}
    elif cfg.tactile.kind == "tunit":
        tc = C.tactile_preset(preset)
        frozen = FrozenTactile("tunit", TactileAutoencoder(tc))
        info = {"kind": "tactile-ae", "views": [], "norm": C.to_dict(tc.norm), "latent_shape": list(tc.latent_shape)}
    model = build_model(cfg, frozen, info)
    run = {"views": list(cfg.obs.views), "camera_size": camera, "tactile_hw": list(tactile_hw),
           "dataset": {"draws": []}, "frozen": info, "prev_action_source": PREV_ACTION_KEY}
    pol = LoadedPolicy(model, cfg, run, "bench")
    rng = np.random.default_rng(0)
    obs = {f"observation.images.{v}": rng.integers(0, 255, (camera, camera, 3), dtype=np.uint8)
           for v in ("base", "side", "wrist")}
    obs["observation.tactile.image"] = rng.integers(0, 255, (*tactile_hw, 3), dtype=np.uint8)
    obs["observation.state"] = rng.normal(size=7).astype(np.float32)
    obs["task"] = "screw the lightbulb into the socket"
    return pol, obs


def _train_step_seconds(pol, batch_size: int, n: int) -> float:
    """Seconds of one optimiser step (forward, backward, AdamW) on a random batch at the method's input sizes."""
    from policy.family.instruction import encode_instructions

    m, cfg = pol.model, pol.cfg
    s, v = cfg.obs.image_size, len(cfg.obs.views)
    t_obs = () if m.is_vla else (cfg.dp.n_obs_steps,)
    ids, valid = encode_instructions(["screw the lightbulb into the socket"] * batch_size, 48)
    tac = {}
    kind = cfg.tactile.kind
    if kind == "tresnet":
        tac = {"tactile": torch.rand(batch_size, 3, cfg.tactile.tresnet_height, cfg.tactile.tresnet_width_px) * 2 - 1}
    elif kind == "tunit":
        tac = {"z": torch.randn(batch_size, *m.frozen.net.cfg.latent_shape)}
    elif kind == "restac":
        d = m.frozen.net.cfg.primitive_dim
        tac = {"logvar": torch.randn(batch_size), "q": torch.randn(batch_size, d), "h": torch.randn(batch_size, d),
               "code": torch.zeros(batch_size, dtype=torch.long)}
    batch = {"images": torch.rand(batch_size, *t_obs, v, 3, s, s), "state": torch.rand(batch_size, *t_obs, 7),
             "instr_ids": ids, "instr_valid": valid, "tactile": tac, "actions": torch.rand(batch_size, cfg.horizon, 7)}
    opt = torch.optim.AdamW([p for p in m.parameters() if p.requires_grad], lr=1e-4, betas=(0.9, 0.95))
    m.train()

    def step():
        loss = m.loss(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()

    sec = _median_seconds(step, n, warmup=1)
    m.eval()
    return sec


def latency(args) -> None:
    """Per method at a preset on one core: ms per action chunk through policy.interface (resize, CMP / AE,
    10 Euler steps or 10 DDIM steps), trainable / frozen parameters, seconds per training step."""
    import os
    import platform

    from policy import METHODS
    from policy.family.model import count_parameters

    torch.set_num_threads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    load = os.getloadavg()[0]
    for method in (args.methods.split(",") if args.methods else METHODS):
        torch.manual_seed(0)
        pol, obs = _bench_policy(method, args.preset, args.camera, (240, 320))

        def chunk():
            pol.reset(0)
            pol.act(obs)

        ms = 1000 * _median_seconds(chunk, args.chunks)
        rec = {"name": method, "preset": args.preset, "ms_per_chunk": round(ms, 1),
               "params_M": round(count_parameters(pol.model) / 1e6, 3),
               "frozen_params_M": (round(count_parameters(pol.model.frozen, False) / 1e6, 3)
                                   if pol.model.frozen is not None else 0.0),
               "horizon": pol.cfg.horizon, "executed": pol.n_action_steps,
               "sampler_steps": pol.cfg.vla.euler_steps if pol.cfg.vla else pol.cfg.dp.num_inference_steps}
        if args.train_steps:
            rec["train_step_s"] = round(_train_step_seconds(pol, args.batch, args.train_steps), 3)
            rec["train_batch"] = args.batch
        rec.update(camera=args.camera, tactile="240x320", threads=1, load_1min=round(load, 2),
                   machine=f"{platform.machine()} {os.cpu_count()} cpu")
        print(json.dumps(rec), flush=True)


def feature_cache(args) -> None:
    """Frozen CMP features of a synthetic 3-view corpus: computed (cache miss) vs read back (hit), restacvla at cpu."""
    import os
    import tempfile

    from policy.family import config as PC
    from policy.family.data import PolicyData
    from policy.family.tactile_tokens import FrozenTactile
    from policy.pretrain.cmp import CrossModalPredictor
    from policy.pretrain.config import TactileNormConfig
    from policy.pretrain.synthetic import make_synthetic_corpus

    from assets.files import ENV_CACHE_DIR

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as d:
        # The cache root for this measurement (features only here; the synthetic corpus builds no asset).
        before = os.environ.get(ENV_CACHE_DIR)
        os.environ[ENV_CACHE_DIR] = d
        root = make_synthetic_corpus(Path(d) / "corpus", episodes=args.episodes, length=args.length, camera=96,
                                     tactile_hw=(240, 320), views=("base", "side", "wrist"))
        cfg = PC.method_config("restacvla", "cpu")
        cc = C.cmp_preset("cpu")
        frozen = FrozenTactile("restac", CrossModalPredictor(cc, freeze_ae=True))
        kw = dict(frozen=frozen, frozen_id="bench", frozen_images=(cc.views, cc.image_size),
                  frozen_norm=TactileNormConfig(**C.to_dict(cc.tactile.norm)))
        t0 = time.perf_counter()
        miss = PolicyData(root, cfg, **kw)
        t_miss = time.perf_counter() - t0
        t0 = time.perf_counter()
        hit = PolicyData(root, cfg, **kw)
        t_hit = time.perf_counter() - t0
        if before is None:
            os.environ.pop(ENV_CACHE_DIR)
        else:
            os.environ[ENV_CACHE_DIR] = before
        assert hit.cache_hit and not miss.cache_hit
        print(json.dumps({"name": "policy_feature_cache", "frames": len(miss),
                          "features_compute_s": round(miss.feature_seconds, 2),
                          "features_load_s": round(hit.feature_seconds, 4),
                          "speedup": round(miss.feature_seconds / max(hit.feature_seconds, 1e-9), 1),
                          "dataset_load_miss_s": round(t_miss, 2), "dataset_load_hit_s": round(t_hit, 2),
                          "ms_per_frame_compute": round(1000 * miss.feature_seconds / len(miss), 2),
                          "load_1min": round(os.getloadavg()[0], 2), "threads": 1}))


# -- interface: what an action error does through the old and the new action interface (issue 30) --------------
INTERFACE_TASKS = ("PegInHole", "PlugInsertion", "PlateWiping")


def _half_range(x: np.ndarray) -> np.ndarray:
    """Per-dimension (q99 - q01) / 2: one normalised unit of the policy model's quantile normalisation."""
    from policy.family.action_space import quantile_stats

    lo, hi = quantile_stats(x)
    return (hi - lo) / 2.0


def _med(rows: list, key: str):
    v = [r[key] for r in rows if r.get(key) is not None]
    return round(float(np.median(v)), 2) if v else None


def interface(args) -> None:
    """Success under i.i.d. action error through the two action interfaces, per task and error size.

    Per task: the scripted expert on --draws env seeds (the recordings). One normalised unit per dimension is
    (q99 - q01) / 2 over the recordings, as the policy model normalises: of the expert's env actions for the old
    interface (an error of e units adds e x unit x max_delta_pos_m to the hidden controller target, every step), of
    its frame "base" labels for the new (``frame_labels``: absolute targets over the task's draws, so one unit is
    centimetres; the `interface_units` line gives both in mm). Then per sigma the same N(0, sigma) draws in
    normalised units are added to what the closed-loop expert sends, through the old and the new interface
    (policy.family.oracle.expert_through_interface). With --oracle-frames, each recording is also replayed open loop
    through the new interface (policy.family.oracle.replay_through_interface: H = --chunk targets re-planned every
    --execute steps, normalised and back) in each frame."""
    import os

    import tasks
    from policy.family import action_space as A
    from policy.family import oracle as O
    from tasks.base import MAX_STEPS, resolve_task

    cfg = A.ActionSpaceConfig(frame=args.frame)
    env_cfg = tasks.EnvConfig.square(views=(), tactile_scale=args.tactile_scale)  # the episode seam's config
    seeds = [args.seed + i for i in range(args.draws)]
    print(json.dumps({"name": "interface_setup", "tasks": args.tasks, "sigmas": args.sigmas, "seeds": seeds,
                      "chunk": args.chunk, "execute": args.execute, "env": env_cfg.to_dict(),
                      "action_space": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
                      "expert_sees_target": args.expert_sees_target, "load_1min": round(os.getloadavg()[0], 2)}),
          flush=True)
    table, oracle, units = [], [], {}
    t_all = time.perf_counter()
    for task in args.tasks:
        env_id = resolve_task(task)
        env = tasks.make(env_id, env_cfg)
        try:
            recs = [O.record_expert(env, s) for s in seeds]
            if args.frame == "base":
                new_labels = np.concatenate([A.frame_labels(r.controller_target, r.action) for r in recs])
            else:  # a target-tcp policy's unit: its chunk labels (every entry, relative to the query's TCP) pooled
                chunks = [r.chunks(args.chunk, "tcp") for r in recs]
                new_labels = np.concatenate([c.reshape(-1, c.shape[-1]) for c in chunks])
            scale = {"old": _half_range(np.concatenate([r.action for r in recs])), "new": _half_range(new_labels)}
            units[env_id] = {"old_mm_per_step": 1000 * cfg.max_delta_pos_m * scale["old"][:3],
                             "new_mm": 1000 * scale["new"][:3], "new_mrad": 1000 * scale["new"][3:6]}
            print(json.dumps({"name": "interface_units", "task": env_id,
                              "expert_successes": sum(r.success for r in recs), "draws": len(recs),
                              "expert_steps": [len(r) for r in recs],
                              "old_unit": scale["old"].round(4).tolist(),
                              "old_unit_mm_per_step": units[env_id]["old_mm_per_step"].round(3).tolist(),
                              "new_unit": scale["new"].round(5).tolist(),
                              "new_unit_mm": units[env_id]["new_mm"].round(3).tolist(),
                              "new_unit_mrad": units[env_id]["new_mrad"].round(3).tolist()}), flush=True)
            for frame in args.oracle_frames:
                fc = A.ActionSpaceConfig(frame=frame)
                stats = A.quantile_stats(np.concatenate([r.chunks(args.chunk, frame) for r in recs]))
                for r in recs:
                    out = O.replay_through_interface(env, r, fc, args.chunk, args.execute, stats=stats)
                    out = {k: round(v, 4) if isinstance(v, float) else v for k, v in out.items()}
                    oracle.append({"task": env_id, "frame": frame, "seed": r.seed, **out})
                    print(json.dumps({"name": "interface_oracle", **oracle[-1]}), flush=True)
            for sigma in args.sigmas:
                rows = {"old": [], "new": []}
                for r in recs:
                    # One draw of width 10 (a frame-"base" label); the old interface's 7-d actions take its first 7.
                    z = np.random.default_rng([r.seed, round(sigma * 1000)]).standard_normal((MAX_STEPS[env_id], 10))
                    for kind in ("old", "new"):
                        e = sigma * z[:, :len(scale[kind])] * scale[kind]
                        out = O.expert_through_interface(env, r.seed, kind, e, cfg,
                                                         args.expert_sees_target)
                        rows[kind].append(out)
                        print(json.dumps({"name": "interface_episode", "task": env_id, "seed": r.seed, "sigma": sigma,
                                          "interface": kind, "expert_success": r.success, **out}), flush=True)
                for kind, rs in rows.items():
                    agg = {"task": env_id, "sigma": sigma, "interface": kind,
                           "successes": sum(x["success"] for x in rs),
                           "draws": len(rs), "expert_successes": sum(r.success for r in recs),
                           **{k: _med(rs, k) for k in ("median_gel_force_n", "median_part_force_n", "max_part_force_n",
                                                       "final_drift_mm", "final_hidden_error_mm", "steps")}}
                    table.append(agg)
                    print(json.dumps({"name": "interface", **agg}), flush=True)
        finally:
            env.close()
    print(json.dumps({"name": "interface_done", "seconds": round(time.perf_counter() - t_all, 1),
                      "load_1min": round(os.getloadavg()[0], 2)}), flush=True)
    _interface_markdown(table, oracle, units)


def _interface_markdown(table: list, oracle: list, units: dict) -> None:
    """The figures as Markdown: one row per task and sigma, old | new side by side (medians over the draws), with
    what sigma is in mm: per control step on the hidden target (old; it accumulates), on the absolute target (new)."""
    by = {(r["task"], r["sigma"], r["interface"]): r for r in table}
    print("\n| task | sigma | sigma old: mm a step x, y, z | sigma new: mm x, y, z | expert | success old "
          "| success new "
          "| gel force old / new (N) | part force old / new (N) | final drift old / new (mm) "
          "| hidden target error old / new (mm) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for task, sigma in dict.fromkeys((r["task"], r["sigma"]) for r in table):
        o, n = by[(task, sigma, "old")], by[(task, sigma, "new")]
        u = units[task]
        mm_old = ", ".join(f"{sigma * x:.2f}" for x in u["old_mm_per_step"])
        mm_new = ", ".join(f"{sigma * x:.2f}" for x in u["new_mm"])
        print(f"| {task.split('/')[-1]} | {sigma} | {mm_old} | {mm_new} | {o['expert_successes']}/{o['draws']} "
              f"| {o['successes']}/{o['draws']} "
              f"| {n['successes']}/{n['draws']} | {o['median_gel_force_n']} / {n['median_gel_force_n']} "
              f"| {o['median_part_force_n']} / {n['median_part_force_n']} "
              f"| {o['final_drift_mm']} / {n['final_drift_mm']} "
              f"| {o['final_hidden_error_mm']} / {n['final_hidden_error_mm']} |")
    if oracle:
        print("\n| task | frame | oracle replay success | expert success | diverged (> 1 um) / first step (median) "
              "| max target error (mm, median) | entries clipped by the normalisation |")
        print("|---|---|---|---|---|---|---|")
        for task, frame in dict.fromkeys((r["task"], r["frame"]) for r in oracle):
            rs = [r for r in oracle if (r["task"], r["frame"]) == (task, frame)]
            div = [r["first_divergence_step"] for r in rs if r["first_divergence_step"] is not None]
            print(f"| {task.split('/')[-1]} | {frame} | {sum(r['success'] for r in rs)}/{len(rs)} "
                  f"| {sum(r['expert_success'] for r in rs)}/{len(rs)} "
                  f"| {len(div)}/{len(rs)} / {int(np.median(div)) if div else '-'} "
                  f"| {_med(rs, 'max_target_error_mm')} | {sum(r['norm_clipped'] for r in rs)} |")


ORACLE_TASKS = ("PegInHole", "PlugInsertion", "LightbulbScrewing", "PegTransfer", "PlateWiping")


def oracle(args) -> None:
    """The closed-loop oracle test of the policy data path: per task, the scripted expert and the oracle policy
    (policy.family.oracle.OraclePolicy: the expert's own next --chunk frame labels from the current state, found in
    a shadow env, through the per-task q01 / q99 normalisation and back as float32, from_policy_pose and the gripper
    snap) on the same --draws evaluation draws, both through the evaluator's episode (policy.eval.runner.run_episode:
    the nominal suite, eval seed --seed, episodes 0..draws-1; the oracle's targets become env actions there, from
    the controller target observed at each step). The oracle's stats come from --stats-draws other expert episodes
    (env seeds --stats-seed onwards). One JSON line per episode, then a Markdown table."""
    import os

    from policy.eval import EvalConfig, runner
    from policy.eval.policies import ScriptedExpert
    from policy.family.oracle import OraclePolicy
    from randomization.suites import load_suite
    from tasks.base import resolve_task

    pol = OraclePolicy(horizon=args.chunk, n_action_steps=args.execute, tactile_scale=args.tactile_scale,
                       stats_draws=args.stats_draws, stats_seed=args.stats_seed)
    suite = load_suite("nominal")
    req = runner._req_dict(pol.requirements)
    print(json.dumps({"name": "oracle_setup", "tasks": args.tasks, "seed": args.seed, "draws": args.draws,
                      "chunk": args.chunk, "execute": args.execute, "requirements": req,
                      "stats_draws": args.stats_draws, "stats_seed": args.stats_seed,
                      "action_space": {k: getattr(pol.cfg, k) for k in pol.cfg.__dataclass_fields__},
                      "load_1min": round(os.getloadavg()[0], 2)}), flush=True)
    rows, t_all = [], time.perf_counter()
    try:
        for task in args.tasks:
            env_id = resolve_task(task)
            cfg = EvalConfig(policy="expert", tasks=(env_id,), episodes=args.draws, out="unused", seed=args.seed)
            plan = {"expert": runner.plan_eval(cfg)[0]}
            plan["expert"]["requirements"] = req  # the oracle's env: the same touch resolution for both
            plan["oracle"] = {**plan["expert"], "policy_name": pol.name, "execute": args.execute,
                              "n_action_steps": args.execute}
            env, rnd = runner._worker_env(env_id, req, False, suite)
            for e in range(args.draws):
                ex = runner.run_episode(env, rnd, ScriptedExpert(), plan["expert"], suite, env_id, e)
                t0 = time.perf_counter()
                orc = runner.run_episode(env, rnd, pol, plan["oracle"], suite, env_id, e)
                wall = time.perf_counter() - t0
                ch = orc["chunks"]
                row = {"task": env_id, "episode": e, "env_seed": orc["env_seed"], "expert_success": ex["success"],
                       "oracle_success": orc["success"], "expert_steps": ex["steps"], "oracle_steps": orc["steps"],
                       "oracle_failure": orc["failure"], "expert_s": ex["wall_s"], "oracle_s": round(wall, 2),
                       "shadow_steps": pol.shadow_steps, "shadow_s": round(pol.shadow_seconds, 2),
                       "queries": len(ch), "clipped": sum(c["clipped"] for c in ch),
                       "round_trip_um": max(c["round_trip_um"] for c in ch),
                       "round_trip_urad": max(c["round_trip_urad"] for c in ch),
                       "load_1min": round(os.getloadavg()[0], 2)}
                rows.append(row)
                print(json.dumps({"name": "oracle_episode", **row}), flush=True)
            lo, hi = pol.stats[env_id]
            print(json.dumps({"name": "oracle_stats", "task": env_id, "q01": lo.round(5).tolist(),
                              "q99": hi.round(5).tolist(),
                              "unit_mm": (500 * (hi - lo)[:3]).round(2).tolist(),
                              "unit_mrad": (500 * (hi - lo)[3:6]).round(3).tolist()}), flush=True)
    finally:
        pol.close()
        runner.close_worker_envs()
    print(json.dumps({"name": "oracle_done", "seconds": round(time.perf_counter() - t_all, 1),
                      "load_1min": round(os.getloadavg()[0], 2)}), flush=True)
    print("\n| task | oracle successes | expert successes | both / either | steps oracle / expert (median) "
          "| s an episode: oracle / expert (median) | shadow steps an episode (median) | entries clipped "
          "| round trip max (um, urad) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for task in dict.fromkeys(r["task"] for r in rows):
        rs = [r for r in rows if r["task"] == task]
        both = sum(r["oracle_success"] and r["expert_success"] for r in rs)
        either = sum(r["oracle_success"] or r["expert_success"] for r in rs)
        print(f"| {task.split('/')[-1]} | {sum(r['oracle_success'] for r in rs)}/{len(rs)} "
              f"| {sum(r['expert_success'] for r in rs)}/{len(rs)} | {both} / {either} "
              f"| {_med(rs, 'oracle_steps')} / {_med(rs, 'expert_steps')} "
              f"| {_med(rs, 'oracle_s')} / {_med(rs, 'expert_s')} "
              f"| {_med(rs, 'shadow_steps')} | {sum(r['clipped'] for r in rs)} "
              f"| {max(r['round_trip_um'] for r in rs)}, {max(r['round_trip_urad'] for r in rs)} |")


# -- curve: held-out closed-loop success against training steps, from one run's kept checkpoints (issue 30) -----
def curve(args) -> None:
    """Evaluate OUT.stepN.pt (train policy --keep-every) and OUT.pt on the same unseen draws, in step order.

    One JSON line per checkpoint (success with its 95 % Wilson interval, aligned, median part force in contact,
    held-out action MSE at that step where the training logged one), then a Markdown table. The evaluations go to
    --out/step-N (resumable: an evaluation already there is reused)."""
    import re
    import statistics

    from experiments.stats import wilson
    from policy.eval import EvalConfig, run_eval
    from policy.eval.records import read_records

    final = Path(args.policy)
    pat = re.compile(re.escape(final.stem) + r"\.step(\d+)" + re.escape(final.suffix) + "$")
    kept = sorted((int(m.group(1)), p) for p in final.parent.iterdir() if (m := pat.match(p.name)))
    import policy

    steps = dict(kept)
    if final.is_file():
        steps.setdefault(policy.load(final).step, final)
    if not steps:
        raise SystemExit(f"bench_policy.py curve: no checkpoint at {final} nor any {final.stem}.stepN{final.suffix} "
                         "beside it (train with --keep-every N)")
    log = Path(str(final) + ".metrics.jsonl")
    val = {}
    if log.is_file():
        for line in log.read_text().splitlines():
            r = json.loads(line)
            if r.get("event") in ("eval", "final") and "val_action_mse" in r:
                val[int(r["step"])] = (r["val_action_mse"], r["val_action_mse_mean_baseline"])
    out = Path(args.out or f"{final}.curve")
    rows = []
    for step, path in sorted(steps.items()):
        d = out / f"step-{step}"
        run_eval(EvalConfig(policy=str(path), tasks=(args.task,), episodes=args.episodes, out=str(d), seed=args.seed,
                            workers=args.workers, placement_scale=args.placement_scale), progress=False)
        recs = read_records(d / "episodes.jsonl")
        k = sum(r["success"] for r in recs)
        force = [f for r in recs for f in r["ft_force_per_step"] if f > ENV_CONTACT_N]
        _, lo, hi = wilson(k, len(recs))
        row = {"name": "curve", "step": step, "successes": k, "episodes": len(recs), "ci95": [round(lo, 3), round(hi, 3)],
               "aligned": sum(r["aligned"] for r in recs),
               "median_part_force_n": round(statistics.median(force), 2) if force else None,
               "val_action_mse": val.get(step, (None,))[0], "val_action_mse_mean_baseline": val.get(step, (None, None))[1]}
        rows.append(row)
        print(json.dumps(row), flush=True)
    print("\n| step | success [95 % CI] | aligned | median part force in contact (N) | held-out action MSE / mean action's |")
    print("|---|---|---|---|---|")
    for r in rows:
        mse = "-" if r["val_action_mse"] is None else f"{r['val_action_mse']:.3f} / {r['val_action_mse_mean_baseline']:.3f}"
        print(f"| {r['step']} | {r['successes']}/{r['episodes']} [{100 * r['ci95'][0]:.0f}, {100 * r['ci95'][1]:.0f}] "
              f"| {r['aligned']}/{r['episodes']} | {r['median_part_force_n']} | {mse} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    s = sub.add_parser("speed")
    s.add_argument("--presets", default="cpu,paper")
    s.add_argument("--batch", type=int, default=16)
    s.add_argument("--seconds", type=float, default=5.0)
    s.set_defaults(func=speed)
    t = sub.add_parser("time-to-error")
    t.add_argument("log")
    t.add_argument("mse", type=float)
    t.set_defaults(func=time_to_error)
    r = sub.add_parser("sim2real")
    r.add_argument("--pretrained", required=True)
    r.add_argument("--real", required=True)
    r.add_argument("--ft-episodes", required=True)
    r.add_argument("--steps", type=int, default=150)
    r.add_argument("--lr", type=float, default=3e-4)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default="out/policy/sim2real")
    r.set_defaults(func=sim2real)
    c = sub.add_parser("claims")
    c.add_argument("dirs", nargs="+", help="tacsim cmp inspect output folders or CKPT.metrics.json files, one per seed")
    c.set_defaults(func=claims)
    b = sub.add_parser("bounds")
    b.add_argument("ckpt")
    b.add_argument("--data", required=True, help="the corpus the checkpoint was trained on")
    b.add_argument("--train-stride", type=int, default=6, help="evaluate every k-th training frame")
    b.add_argument("--nn-stride", type=int, default=7, help="nearest-neighbour bound on every k-th held-out contact frame")
    b.set_defaults(func=bounds)
    la = sub.add_parser("latency")
    la.add_argument("--preset", default="cpu")
    la.add_argument("--methods", default=None, help="comma list (default: every method)")
    la.add_argument("--camera", type=int, default=96, help="env camera size the policy resizes from")
    la.add_argument("--chunks", type=int, default=15, help="timed chunks per method (median)")
    la.add_argument("--train-steps", type=int, default=5, help="timed training steps per method (0 = skip)")
    la.add_argument("--batch", type=int, default=32)
    la.set_defaults(func=latency)
    fc = sub.add_parser("feature-cache")
    fc.add_argument("--episodes", type=int, default=4)
    fc.add_argument("--length", type=int, default=100)
    fc.set_defaults(func=feature_cache)
    it = sub.add_parser("interface", help="success under action error: delta on the hidden target vs absolute target")
    it.add_argument("--tasks", nargs="+", default=list(INTERFACE_TASKS))
    it.add_argument("--sigmas", nargs="+", type=float, default=[0.05, 0.1, 0.2], help="error std in normalised units")
    it.add_argument("--draws", type=int, default=4, help="seeds per task (from --seed)")
    it.add_argument("--seed", type=int, default=6000)
    it.add_argument("--chunk", type=int, default=16, help="H: targets per chunk (oracle replay, normalisation units)")
    it.add_argument("--execute", type=int, default=8, help="chunk entries executed before re-planning (oracle replay)")
    it.add_argument("--oracle-frames", nargs="*", default=[], choices=["tcp", "base"],
                    help="also replay each recording open loop through the new interface in these frames")
    it.add_argument("--tactile-scale", type=float, default=0.25, help="the env's tactile image size (touch is physics)")
    it.add_argument("--frame", choices=["base", "tcp"], default="base",
                    help="the new interface's target frame: base (action space target) or tcp (target-tcp: the unit "
                         "is the pooled chunk labels relative to the query TCP)")
    it.add_argument("--expert-sees-target", action="store_true",
                    help="the expert plans against the real controller target (undoing each error itself)")
    it.set_defaults(func=interface)
    orc = sub.add_parser("oracle", help="closed-loop oracle: the expert's own labels through the policy data path and "
                                        "the evaluator, beside the expert on the same draws")
    orc.add_argument("--tasks", nargs="+", default=list(ORACLE_TASKS))
    orc.add_argument("--draws", type=int, default=10, help="evaluation episodes per task (draws of --seed)")
    orc.add_argument("--seed", type=int, default=7000, help="evaluation seed (tacsim eval --seed)")
    orc.add_argument("--chunk", type=int, default=16, help="H: labels per chunk")
    orc.add_argument("--execute", type=int, default=8, help="chunk entries executed before re-planning")
    orc.add_argument("--tactile-scale", type=float, default=0.25)
    orc.add_argument("--stats-draws", type=int, default=5, help="expert episodes per task for the q01 / q99 stats")
    orc.add_argument("--stats-seed", type=int, default=900_000, help="env seed of the first stats episode")
    orc.set_defaults(func=oracle)
    cu = sub.add_parser("curve", help="held-out closed-loop success against training steps (train policy --keep-every)")
    cu.add_argument("policy", help="the run's final checkpoint OUT.pt; its OUT.stepN.pt beside it are evaluated too")
    cu.add_argument("--task", default="PegInHole")
    cu.add_argument("--episodes", type=int, default=20)
    cu.add_argument("--seed", type=int, default=1000)
    cu.add_argument("--workers", type=int, default=2)
    cu.add_argument("--placement-scale", type=float, default=1.0)
    cu.add_argument("--out", default=None, help="evaluation folders (default OUT.pt.curve)")
    cu.set_defaults(func=curve)
    args = p.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
