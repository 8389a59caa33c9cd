"""Behaviour cloning of every method (`tacsim train policy`), on the trainers' shared checkpoint machinery.

`train_policy(data, out, method, ...)` builds the method's config (policy.family.config), loads the
frozen CMP / tactile AE a tactile method needs, holds the dataset in memory (policy.family.data), and
trains with AdamW (0.9, 0.95), linear warm-up + cosine decay (Workspace.lr_at), gradient
clipping and an EMA of the weights. Evaluation and the saved inference weights use the EMA.

Checkpoints are policy.common.training.Workspace files of kind "policy" (atomic save, RNG states, resolved config)
with the EMA weights added; the run config carries the dataset's identity (path, fingerprint, episode
count, seeds, every training draw), the normalisation stats (also buffers of the model), the frozen
checkpoints used and the camera / tactile sizes the env must render. Training again with the same
`out` resumes (same batches, same noise: the resumed run equals the uninterrupted one on CPU).

Validation: episodes held out by index (policy.pretrain.data.split_episodes). `val_action_mse` is the MSE of
the sampled chunk (EMA weights, fixed sampling seed) against the recorded chunk in normalised units;
`val_action_mse_mean_baseline` the same for the training frames' mean action at every step.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from assets.files import sha256_file
from policy.common.augment import random_shift
from policy.common.checkpoint import CheckpointError, load_checkpoint, own_checkpoint
from policy.common.training import MetricsLog, Workspace, eval_subset, seed_all
from policy.family import config as PC
from policy.family.data import PolicyData
from policy.family.model import KIND, PolicyModel, build_model, count_parameters
from policy.family.tactile_tokens import FrozenTactile
from policy.pretrain.data import corpus_sensor_model, sensor_model_mismatch, split_episodes
from tacsim.view_cameras import CAMERA_VIEWS



class MissingCheckpointError(ValueError):
    """A tactile method was asked for without the frozen checkpoint it reads."""


class PolicyWorkspace(Workspace):
    """Workspace plus EMA weights (trainable parameters only; the rest is constant or a buffer)."""

    ema: dict | None = None

    def state(self) -> dict:
        s = super().state()
        s["ema"] = self.ema
        s["inference_model"] = self.inference_state()
        return s

    def restore(self, ck: dict, path) -> None:
        super().restore(ck, path)
        self.ema = ck["ema"]

    def init_ema(self) -> None:
        self.ema = {n: p.detach().clone() for n, p in self.model.named_parameters() if p.requires_grad}

    @torch.no_grad()
    def update_ema(self) -> None:
        # The usual warm-up (1 + n) / (10 + n): early weights are not averaged in with the full decay.
        d = min(self.train_cfg.ema_decay, (1 + self.step) / (10 + self.step))
        for n, p in self.model.named_parameters():
            if p.requires_grad:
                self.ema[n].lerp_(p.detach(), 1 - d)

    def inference_state(self) -> dict:
        """The model's state dict with the EMA weights in place of the trained ones."""
        sd = {k: v.clone() for k, v in self.model.state_dict().items()}
        sd.update({k: v.clone() for k, v in (self.ema or {}).items()})
        return sd


def _color_jitter(images: torch.Tensor, amount: float) -> torch.Tensor:
    """Per-image brightness, contrast and saturation factors in [1 - amount, 1 + amount] (torch's global RNG)."""
    if amount <= 0:
        return images
    shape = images.shape
    x = images.reshape(-1, *shape[-3:])
    f = 1 + amount * (2 * torch.rand(len(x), 3, 1, 1, 1) - 1)
    x = x * f[:, 0]
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * f[:, 1] + mean
    gray = x.mean(dim=1, keepdim=True)
    x = (x - gray) * f[:, 2] + gray
    return x.clamp(0, 1).reshape(shape)


def make_augment(t: PC.PolicyTrainConfig):
    """Camera augmentation as openpi's (a random shift / crop and colour jitter); touch is never augmented."""

    def augment(images: torch.Tensor) -> torch.Tensor:
        shape = images.shape
        x = random_shift(images.reshape(shape[0], -1, *shape[-3:]), t.image_shift_px).reshape(shape)
        return _color_jitter(x, t.color_jitter)

    return augment


def load_frozen(cfg: PC.PolicyConfig, cmp: str | Path | None, tactile_ae: str | Path | None):
    """(FrozenTactile or None, info dict) for the method; raises MissingCheckpointError / CheckpointError."""
    from policy.pretrain.trainer import load_cmp, load_tactile_ae

    kind = cfg.tactile.kind
    if kind == "restac":
        if cmp is None:
            raise MissingCheckpointError(f"method {cfg.method} reads a frozen Cross-Modal Predictor: pass --cmp CKPT "
                                         "(a `tacsim train cmp` checkpoint)")
        ck = load_checkpoint(cmp)
        if ck["kind"] != "cmp":
            raise CheckpointError(f"{cmp} holds a {ck['kind']} checkpoint; --cmp needs a `tacsim train cmp` checkpoint")
        net = load_cmp(cmp)
        info = {"path": str(cmp), "sha256": sha256_file(cmp), "kind": "cmp",
                "tactile_source_hw": ck["config"]["run"].get("tactile_source_hw"), "views": list(net.cfg.views),
                "image_size": net.cfg.image_size, "norm": PC.to_dict(net.cfg.tactile.norm),
                "primitive_dim": net.cfg.primitive_dim, "latent_shape": list(net.cfg.tactile.latent_shape),
                "model_config": PC.to_dict(net.cfg), "sensor_model": ck["config"]["run"].get("sensor_model")}
        return FrozenTactile("restac", net), info
    if kind == "tunit":
        if tactile_ae is None:
            raise MissingCheckpointError(f"method {cfg.method} reads a frozen tactile autoencoder: pass --tactile-ae "
                                         "CKPT (a `tacsim train tactile-ae` checkpoint)")
        ck = load_checkpoint(tactile_ae)
        if ck["kind"] != "tactile-ae":
            raise CheckpointError(f"{tactile_ae} holds a {ck['kind']} checkpoint; --tactile-ae needs a "
                                  "`tacsim train tactile-ae` checkpoint")
        net = load_tactile_ae(tactile_ae)
        info = {"path": str(tactile_ae), "sha256": sha256_file(tactile_ae), "kind": "tactile-ae",
                "tactile_source_hw": ck["config"]["run"].get("tactile_source_hw"), "views": [],
                "norm": PC.to_dict(net.cfg.norm), "latent_shape": list(net.cfg.latent_shape),
                "model_config": PC.to_dict(net.cfg), "sensor_model": ck["config"]["run"].get("sensor_model")}
        return FrozenTactile("tunit", net), info
    return None, None


def _check_tactile_size(info: dict | None, data_hw) -> None:
    if info is None or info.get("tactile_source_hw") is None or data_hw is None:
        return
    src = tuple(info["tactile_source_hw"])
    if tuple(data_hw) != src:
        raise CheckpointError(f"{info['path']} was trained on {src[0]}x{src[1]} tactile frames, the dataset has "
                              f"{data_hw[0]}x{data_hw[1]}: train the {info['kind']} on this corpus (or one of the "
                              "same --tactile-scale) first")


def _episodes_for_task(root, task: str | None) -> list[int] | None:
    if task is None:
        return None
    from randomization.dataset.reader import DatasetReader
    from tasks.base import resolve_task

    reader = DatasetReader(root)
    env_id = resolve_task(task)
    eps = [e for e in sorted(reader.episodes) if reader.episode_meta(e).get("task") == env_id]
    if not eps:
        raise ValueError(f"{root} holds no episode of task {env_id}; its tasks: "
                         f"{sorted({reader.episode_meta(e).get('task') for e in reader.episodes}, key=str)}")
    return eps


def kept_checkpoint(out: str | Path, step: int) -> Path:
    """Where PolicyTrainConfig.keep_every keeps the checkpoint of `step`: OUT.stepN.pt beside OUT."""
    out = Path(out)
    return out.with_name(f"{out.stem}.step{step}{out.suffix}")


def _saved_config(ck: dict):
    """The checkpoint's model config, or None where this version cannot read it (one from before issue 30)."""
    try:
        return PC.from_dict(PC.PolicyConfig, ck["config"]["model"])
    except PC.ConfigError:
        return None


@torch.no_grad()
def evaluate(model: PolicyModel, data: PolicyData, rows: np.ndarray, mean_action: torch.Tensor,
             seed: int = 0, batch: int = 32) -> dict:
    """Held-out MSE of the sampled chunk and of the mean-action baseline (normalised units, padded steps included)."""
    was = model.training
    model.eval()
    g = torch.Generator().manual_seed(seed)  # its own generator: evaluation never moves the training RNG
    se, base, n = 0.0, 0.0, 0
    priv_se = []
    for i in range(0, len(rows), batch):
        b = data.batch(rows[i:i + batch], model)
        pred, _ = model.sample(b, g)
        se += float((pred - b["actions"]).pow(2).mean(dim=(1, 2)).sum())
        base += float((mean_action - b["actions"]).pow(2).mean(dim=(1, 2)).sum())
        n += len(pred)
        if model.privileged_head is not None:
            priv_se.append(_privileged_error_m(model, data, b, rows[i:i + batch]))
    model.train(was)
    out = {"val_action_mse": se / max(n, 1), "val_action_mse_mean_baseline": base / max(n, 1), "val_frames": n}
    if priv_se:
        # Held-out RMS error of the auxiliary head in millimetres: the fixture's position (xyz), then the part's.
        e = torch.cat(priv_se)
        out["val_privileged_rms_mm"] = {"fixture": float(e[:, :3].pow(2).sum(1).mean().sqrt() * 1000),
                                        "part": float(e[:, 3:].pow(2).sum(1).mean().sqrt() * 1000)}
    return out


@torch.no_grad()
def _privileged_error_m(model: PolicyModel, data: PolicyData, b: dict, rows) -> torch.Tensor:
    """(B, 6) the head's prediction minus the truth, de-normalised to metres, for a batch `b` of frames `rows`."""
    idx = torch.as_tensor(np.asarray(rows), dtype=torch.long)
    pred = model.privileged_head(model.privileged_features(b))
    lo, hi = (v[data.stats_row[idx]] for v in data.privileged_stats)
    return model._unnorm(pred, lo, hi) - data.privileged[idx]


def resolve_train_config(preset: str, steps: int | None, seed: int) -> PC.PolicyTrainConfig:
    t = PC.replace(PC.train_preset(preset), seed=seed)
    if steps is not None:
        t = PC.replace(t, steps=steps, eval_every=max(1, steps // 4), save_every=max(1, min(t.save_every, steps)),
                       warmup_steps=min(t.warmup_steps, max(1, steps // 10)))
    return t


def train_policy(data: str | Path, out: str | Path, method: str, preset: str = "cpu", *, cmp=None, tactile_ae=None,
                 encoder=None, steps: int | None = None, seed: int = 0, task: str | None = None, fresh: bool = False,
                 progress: bool = True, train_cfg: PC.PolicyTrainConfig | None = None,
                 model_cfg: PC.PolicyConfig | None = None) -> dict:
    """Train one method by behaviour cloning on a dataset; returns the final metrics.

    Args:
        data: dataset root (a factory corpus: actions, state, the method's camera views, touch).
        out: checkpoint file; an existing one of the same method and config is resumed (unless `fresh`).
        method: one of policy.METHODS.
        preset: smoke | cpu | paper (model and training sizes).
        cmp, tactile_ae: the frozen checkpoints restac* / dp-restac and vla-tunit read.
        encoder: a `vla` checkpoint trained end to end whose observation side becomes this method's frozen
            prefix (policy.family.frozen_prefix; sets PolicyConfig.prefix to "frozen").
        steps, seed: override the preset's.
        task: train on this task's episodes only (default: one multi-task policy over all of them).
        train_cfg, model_cfg: full overrides of the resolved configs (tests, benchmarks).
    Returns:
        {"val_action_mse", "val_action_mse_mean_baseline", "val_frames", "step", "train_seconds_this_run",
        "params", ...}; also written to OUT.metrics.json (and every log / eval event to OUT.metrics.jsonl).
    Raises:
        UnknownMethodError, MissingCheckpointError, StreamMismatchError, CheckpointError (all ValueError).
    """
    PC.check_method(method)
    cfg = model_cfg or PC.method_config(method, preset)
    if encoder is not None and cfg.prefix != "frozen":
        cfg = PC.replace(cfg, prefix="frozen")
    if cfg.prefix == "frozen" and encoder is None:
        raise MissingCheckpointError(f"a frozen prefix needs the encoder it is taken from: pass --encoder CKPT (a `vla` "
                                     "trained end to end on the corpus)")
    t = train_cfg or resolve_train_config(preset, steps, seed)
    out = Path(out)
    if t.num_threads:
        torch.set_num_threads(t.num_threads)
    seed_all(t.seed)
    frozen, finfo = load_frozen(cfg, cmp, tactile_ae)
    clash = finfo and sensor_model_mismatch(finfo["path"], finfo.get("sensor_model"), data, corpus_sensor_model(data))
    if clash:
        raise CheckpointError(clash)
    episodes = _episodes_for_task(data, task)
    fimg = (tuple(finfo["views"]), finfo["image_size"]) if finfo and finfo["kind"] == "cmp" else None
    from policy.pretrain.config import TactileNormConfig

    fnorm = PC.from_dict(TactileNormConfig, finfo["norm"]) if finfo else None
    pdata = PolicyData(data, cfg, frozen=frozen, frozen_id=finfo["sha256"] if finfo else None, frozen_images=fimg,
                       frozen_norm=fnorm, episodes=episodes)
    _check_tactile_size(finfo, pdata.tactile_hw)
    tr, va = split_episodes(pdata.episode, t.val_fraction, t.seed)
    va = va if len(va) else tr
    einfo = None
    if encoder is not None:
        from policy.family.encoder import load_encoder
        from policy.family.frozen_prefix import adopt_prefix

        enc_model, einfo = load_encoder(encoder, cfg)
        # The prefix was trained on the encoder's normalisation: its stats (and task order) are this method's.
        pdata.use_stats_tasks(einfo["stats_tasks"])
        stats = {k: np.asarray(v, np.float32) for k, v in einfo["stats"].items()}
        model = build_model(cfg, frozen, finfo, len(pdata.stats_tasks) + 1)
        model.set_stats(stats)
        einfo["frozen_params"] = adopt_prefix(model, enc_model)
        del enc_model
    else:
        model = build_model(cfg, frozen, finfo, len(pdata.stats_tasks) + 1)
        stats = pdata.stats(tr)
        model.set_stats(stats)
    if cfg.tactile.kind == "restac":
        model.tactile.set_logvar_stats(pdata.tactile["logvar"][torch.as_tensor(tr)])
    views = [v for v in CAMERA_VIEWS if v in set(cfg.obs.views) | set(finfo["views"] if finfo else [])]
    draws = sorted(set(pdata.draws))
    run = {"method": method, "preset": preset, "data": str(data), "task": task,
           "dataset": {"path": str(Path(data).resolve()), "episodes": len(pdata.episode_list),
                       "episode_indices": pdata.episode_list, "frames": len(pdata),
                       "global_seeds": sorted({d[0] for d in draws}), "draws": [list(d) for d in draws],
                       "sensor_model": corpus_sensor_model(data)},
           "frozen": finfo, "encoder": einfo, "camera_size": pdata.camera_size, "views": views,
           "tactile_hw": list(pdata.tactile_hw) if pdata.tactile_hw else None,
           "prev_action_source": pdata.prev_action_source, "instructions": pdata.instructions,
           "train_frames": int(len(tr)), "val_frames": int(len(va)),
           "val_episodes": sorted(set(pdata.episode[va].tolist())),
           # Per-task normalisation: row i of each array is task stats_tasks[i] (the instruction the env gives),
           # the last row every task pooled (for one it never trained on).
           "stats_tasks": pdata.stats_tasks, "stats": {k: v.tolist() for k, v in stats.items()}}
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=t.lr, weight_decay=t.weight_decay,
                            betas=(0.9, 0.95))
    ws = PolicyWorkspace(KIND, cfg, t, run, model, opt, np.random.default_rng(t.seed))
    # Even with --fresh: a file tacsim did not write is never overwritten. Read once, also to resume.
    ck = own_checkpoint(out) if out.exists() else None
    for step in range(t.keep_every, t.steps + 1, t.keep_every) if t.keep_every else ():
        if kept_checkpoint(out, step).exists():
            own_checkpoint(kept_checkpoint(out, step))  # a file tacsim did not write is refused before any step
    if ck is not None and not fresh:
        if ck["kind"] != KIND:
            raise CheckpointError(f"{out} holds a {ck['kind']} checkpoint, not a policy: use another --out")
        old = ck["config"]["run"].get("method")
        if old != method:
            raise CheckpointError(f"{out} holds a {old} policy, not {method}: pass --fresh to overwrite it or "
                                  "another --out")
        if _saved_config(ck) != cfg:
            raise CheckpointError(f"{out} was trained with a different {method} config (another --preset?); pass "
                                  "--fresh to start over or another --out")
        ws.restore(ck, out)
    else:
        ws.init_ema()
    log = MetricsLog(out, fresh or ws.step == 0)
    n_copies = 0
    if encoder is not None:
        from policy.family.frozen_prefix import build_cache, cache_bytes

        pdata.frozen_cache = build_cache(pdata, model, t.feature_copies, make_augment(t), t.seed)
        n_copies = t.feature_copies + 1
        log.write({"event": "prefix_cache", "seconds": pdata.frozen_cache["seconds"], "copies": n_copies,
                   "bytes": cache_bytes(pdata.frozen_cache)})
    ev = eval_subset(va, t.val_frames)
    rows_tr = torch.as_tensor(tr)
    mean_action = model.normalize_actions(pdata.action[rows_tr] if pdata.chunk_labels is None
                                          else pdata.chunk_labels[rows_tr], pdata.stats_row[rows_tr]).mean(0)
    augment = make_augment(t)
    n_train = len(tr)

    def eval_ema():
        live = {k: v.clone() for k, v in model.state_dict().items()}
        model.load_state_dict(ws.inference_state())
        try:
            return evaluate(model, pdata, ev, mean_action)
        finally:
            model.load_state_dict(live)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=t.steps, initial=ws.step, desc=f"train {method}", unit="step", dynamic_ncols=True)
    t0, s0 = time.perf_counter(), ws.step
    while ws.step < t.steps:
        lr = ws.lr_at(ws.step)
        for g in opt.param_groups:
            g["lr"] = lr
        idx = tr[ws.sampler.choice(n_train, size=t.batch_size, replace=n_train < t.batch_size)]
        model.train()
        if n_copies:  # cached features: each sample reads one of its frame's copies (the augmentation drawn once)
            b = pdata.batch(idx, model, copies=ws.sampler.integers(0, n_copies, len(idx)))
        else:
            b = pdata.batch(idx, model, augment)
        terms = model.loss(b)
        opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        if t.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_([p for p in model.parameters() if p.requires_grad], t.grad_clip)
        opt.step()
        ws.step += 1
        ws.update_ema()
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{float(terms['loss'].detach()):.4f}")
        if ws.step % t.log_every == 0 or ws.step == t.steps:
            dt = time.perf_counter() - t0
            log.write({"event": "train", "step": ws.step, "lr": lr, "loss": float(terms["loss"].detach()),
                       **{k: float(v) for k, v in terms.items() if k != "loss"},
                       "seconds_per_step": dt / max(1, ws.step - s0)})
        if ws.step % t.eval_every == 0 and ws.step < t.steps:
            log.write({"event": "eval", "step": ws.step, **eval_ema()})
        if ws.step % t.save_every == 0 or ws.step == t.steps:
            ws.save(out)
        if t.keep_every and ws.step % t.keep_every == 0:
            ws.save(kept_checkpoint(out, ws.step))
    if bar is not None:
        bar.close()
    final = eval_ema()
    final.update(step=ws.step, train_seconds_this_run=time.perf_counter() - t0, method=method,
                 params=count_parameters(model), feature_seconds=pdata.feature_seconds,
                 feature_cache_hit=pdata.cache_hit,
                 prefix_cache_seconds=pdata.frozen_cache["seconds"] if n_copies else None)
    log.write({"event": "final", **final})
    ws.save(out)
    Path(str(out) + ".metrics.json").write_text(json.dumps({"config": ws.config(), "metrics": final}, indent=2))
    return final
