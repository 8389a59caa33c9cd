"""Trainers of the tactile autoencoder and the CMP, around one checkpointed Workspace.

The Workspace (model, optimizer, step, RNG states, resolved config; atomic save) and the checkpoint file
are policy.common.training and policy.common.checkpoint, shared with the policy trainer. Training again
with the same --out resumes from the checkpoint there (same batches, same dropout masks: resuming gives
the uninterrupted run's weights on CPU); `fresh=True` starts over.

Next to a checkpoint CKPT the trainer writes CKPT.metrics.jsonl (one line per log / eval event)
and CKPT.metrics.json (the final evaluation).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from policy.common.augment import random_shift
from policy.common.checkpoint import CheckpointError, load_checkpoint, load_weights, own_checkpoint
from policy.common.training import MetricsLog, Workspace, eval_subset, seed_all
from policy.pretrain import config as C
from policy.pretrain.cmp import CrossModalPredictor
from policy.pretrain.data import CMPFrames, corpus_sensor_model, sensor_model_mismatch, split_episodes
from policy.pretrain.metrics import run_cmp, summarize
from policy.pretrain.primitives import code_usage
from policy.pretrain.tactile_ae import TactileAutoencoder


def load_tactile_ae(path: str | Path, ck: dict | None = None) -> TactileAutoencoder:
    """A trained tactile autoencoder (eval mode) from a `tacsim train tactile-ae` checkpoint (`ck`: that
    file's `load_checkpoint`, when the caller has already read it)."""
    ck = load_checkpoint(path, "tactile-ae") if ck is None else ck
    model = TactileAutoencoder(C.from_dict(C.TactileAEConfig, ck["config"]["model"]))
    load_weights(model, ck["model"], path)
    return model.eval()


def load_cmp(path: str | Path) -> CrossModalPredictor:
    """A trained CMP (eval mode) from a `tacsim train cmp` checkpoint; it carries its own tactile AE."""
    ck = load_checkpoint(path, "cmp")
    model = CrossModalPredictor(C.from_dict(C.CMPConfig, ck["config"]["model"]),
                                freeze_ae=ck["config"]["run"].get("freeze_ae", False))
    load_weights(model, ck["model"], path)
    return model.eval()


def _optimizer(model, t: C.TrainConfig):
    params = [p for p in model.parameters() if p.requires_grad]
    return torch.optim.AdamW(params, lr=t.lr, weight_decay=t.weight_decay, betas=(0.9, 0.95))


def _loop(ws: Workspace, out: Path, step_fn, eval_fn, n_train: int, progress: bool, log: MetricsLog) -> dict:
    t = ws.train_cfg
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=t.steps, initial=ws.step, desc=f"train {ws.kind}", unit="step", dynamic_ncols=True)
    t0, s0 = time.perf_counter(), ws.step
    last_eval = None
    while ws.step < t.steps:
        lr = ws.lr_at(ws.step)
        for g in ws.optimizer.param_groups:
            g["lr"] = lr
        idx = ws.sampler.choice(n_train, size=t.batch_size, replace=n_train < t.batch_size)
        ws.model.train()
        terms = step_fn(idx)
        ws.optimizer.zero_grad(set_to_none=True)
        terms["loss"].backward()
        if t.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_([p for p in ws.model.parameters() if p.requires_grad], t.grad_clip)
        ws.optimizer.step()
        ws.step += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{float(terms['loss'].detach()):.4f}")
        if ws.step % t.log_every == 0 or ws.step == t.steps:
            dt = time.perf_counter() - t0
            log.write({"event": "train", "step": ws.step, "lr": lr,
                       "samples_per_s": (ws.step - s0) * t.batch_size / max(dt, 1e-9),
                       **{k: float(v.detach()) for k, v in terms.items()}})
        if ws.step % t.eval_every == 0 and ws.step < t.steps:
            last_eval = eval_fn()
            log.write({"event": "eval", "step": ws.step, **last_eval})
        if ws.step % t.save_every == 0 or ws.step == t.steps:
            ws.save(out)
    if bar is not None:
        bar.close()
    final = eval_fn()
    final["step"] = ws.step
    final["train_seconds_this_run"] = time.perf_counter() - t0
    log.write({"event": "final", **final})
    ws.save(out)
    Path(str(out) + ".metrics.json").write_text(json.dumps({"config": ws.config(), "metrics": final}, indent=2))
    return final


def _start(kind: str, out: Path, model_cfg, train_cfg: C.TrainConfig, run: dict, model, fresh: bool) -> Workspace:
    ws = Workspace(kind, model_cfg, train_cfg, run, model, _optimizer(model, train_cfg),
                   np.random.default_rng(train_cfg.seed))
    # Even with --fresh: a file tacsim did not write is never overwritten.
    ck = own_checkpoint(out) if out.exists() else None
    if ck is not None and not fresh:
        if ck["kind"] != kind:
            raise CheckpointError(f"{out} holds a {ck['kind']} checkpoint, expected {kind}")
        if C.from_dict(type(model_cfg), ck["config"]["model"]) != model_cfg:  # fields added later take defaults
            raise CheckpointError(f"{out} was trained with a different model config; pass --fresh to start over "
                                  "or choose another --out")
        ws.restore(ck, out)
    return ws


def train_tactile_ae(data: str | Path, out: str | Path, model_cfg: C.TactileAEConfig, train_cfg: C.TrainConfig,
                     fresh: bool = False, progress: bool = True, val_fraction: float = 0.2) -> dict:
    """Train the tactile autoencoder on a dataset's tactile stream; returns the final metrics.

    Resumes from `out` if it holds a checkpoint of the same model config (unless `fresh`).
    """
    out = Path(out)
    if train_cfg.num_threads:
        torch.set_num_threads(train_cfg.num_threads)
    seed_all(train_cfg.seed)
    frames = CMPFrames(data, C.CMPConfig(tactile=model_cfg), with_images=False)
    tr, va = split_episodes(frames.episode, val_fraction, train_cfg.seed)
    va = va if len(va) else tr
    model = TactileAutoencoder(model_cfg)
    run = {"data": str(data), "train_frames": int(len(tr)), "val_frames": int(len(va)),
           "tactile_source_hw": list(frames.source_hw), "sensor_model": corpus_sensor_model(data)}
    ws = _start("tactile-ae", out, model_cfg, train_cfg, run, model, fresh)
    ev = eval_subset(va, train_cfg.eval_frames)

    def tactile(idx):
        idx = torch.as_tensor(idx)
        from policy.pretrain.data import normalize_tactile

        return normalize_tactile(frames.tactile[idx], frames.backgrounds[frames.background_index[idx]], model_cfg.norm)

    def step_fn(i):
        o = model(tactile(tr[i]))
        return {"loss": o["loss"], "rec": o["rec_loss"], "vq": o["vq_loss"]}

    @torch.no_grad()
    def eval_fn():
        model.eval()
        mse, blank, codes = [], [], []
        for k in range(0, len(ev), 64):
            x = tactile(ev[k:k + 64])
            o = model(x)
            mse.append((o["recon"] - x).pow(2).flatten(1).mean(1))
            blank.append(x.pow(2).flatten(1).mean(1))
            if o["indices"] is not None:
                codes.append(o["indices"].reshape(-1))
        # rec_mse_blank: the error of a blank (no-touch) frame, the baseline rec_mse is read against (as the CMP's).
        res = {"rec_mse": float(torch.cat(mse).mean()), "rec_mse_blank": float(torch.cat(blank).mean()),
               "frames": int(len(ev))}
        if codes:
            u = code_usage(torch.cat(codes), model_cfg.codebook_size)
            res.update(codes_used=u["used"], perplexity=u["perplexity"])
        return res

    return _loop(ws, out, step_fn, eval_fn, len(tr), progress, MetricsLog(out, fresh or ws.step == 0))


def train_cmp(data: str | Path, out: str | Path, model_cfg: C.CMPConfig, train_cfg: C.TrainConfig,
              tactile_ae: str | Path | None = None, init: str | Path | None = None, fresh: bool = False,
              progress: bool = True, val_fraction: float = 0.2, episodes: list[int] | None = None) -> dict:
    """Train (or fine-tune) the CMP; returns the final metrics (see policy.pretrain.metrics.summarize).

    Args:
        tactile_ae: a tactile-ae checkpoint; its encoder/decoder are frozen and its config replaces
            model_cfg.tactile. Without one the AE trains jointly (with its own loss, train_cfg.ae_weight).
        init: a CMP checkpoint to fine-tune from (sim-to-real): its model config and weights are used,
            the optimizer and step start fresh.
        episodes: restrict to these episode indices (e.g. a fine-tuning budget of N real episodes).
    Raises:
        StreamMismatchError: the dataset lacks a stream the model needs.
        CheckpointError: a checkpoint is missing or of the wrong kind.
    """
    out = Path(out)
    if train_cfg.num_threads:
        torch.set_num_threads(train_cfg.num_threads)
    seed_all(train_cfg.seed)
    freeze_ae, init_state, source_hw = False, None, None
    if init is not None:
        ck = load_checkpoint(init, "cmp")
        model_cfg = C.from_dict(C.CMPConfig, ck["config"]["model"])
        freeze_ae = ck["config"]["run"].get("freeze_ae", False)
        init_state = ck["model"]
        source_hw = ck["config"]["run"].get("tactile_source_hw")
    ae = None
    if tactile_ae is not None and init is None:
        ck = load_checkpoint(tactile_ae, "tactile-ae")
        clash = sensor_model_mismatch(tactile_ae, ck["config"]["run"].get("sensor_model"), data,
                                      corpus_sensor_model(data))
        if clash:
            raise CheckpointError(clash)
        ae = load_tactile_ae(tactile_ae, ck)
        model_cfg = C.replace(model_cfg, tactile=ae.cfg)
        freeze_ae = True
    frames = CMPFrames(data, model_cfg, episodes=episodes, source_hw=source_hw)
    tr, va = split_episodes(frames.episode, val_fraction, train_cfg.seed)
    # The held-out episodes, by index, so the primitives figure and sigma's contact/free ratio can be measured
    # on frames the CMP never trained on (experiments' primitives stage); none when there is one episode.
    held_out = sorted(int(e) for e in np.unique(frames.episode[va])) if len(va) else []
    va = va if len(va) else tr
    model = CrossModalPredictor(model_cfg, ae=ae, freeze_ae=freeze_ae)
    if init_state is not None:
        load_weights(model, init_state, init)
    run = {"data": str(data), "tactile_ae": None if tactile_ae is None else str(tactile_ae),
           "init": None if init is None else str(init), "freeze_ae": freeze_ae,
           "train_frames": int(len(tr)), "val_frames": int(len(va)), "episodes": episodes, "val_episodes": held_out,
           "tactile_source_hw": list(frames.source_hw), "contact_source": frames.contact_source,
           "sensor_model": corpus_sensor_model(data)}
    ws = _start("cmp", out, model_cfg, train_cfg, run, model, fresh)
    ev = eval_subset(va, train_cfg.eval_frames)

    def step_fn(i):
        b = frames.batch(tr[i])
        images = random_shift(b["images"], train_cfg.image_shift_px)
        o = model(images, b["prev_action"], b["tactile"])
        return model.loss(o, b["tactile"], train_cfg.lambda_pred, train_cfg.var_weight, train_cfg.ae_weight)

    def eval_fn():
        return summarize(run_cmp(model, frames, ev, var_weight=train_cfg.var_weight), model)

    return _loop(ws, out, step_fn, eval_fn, len(tr), progress, MetricsLog(out, fresh or ws.step == 0))
