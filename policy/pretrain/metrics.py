"""Evaluation of a CMP on frames: per-frame outputs, and the summary the trainer writes to its metrics file."""

from __future__ import annotations

import numpy as np
import torch

from policy.pretrain.cmp import CrossModalPredictor, gaussian_nll
from policy.pretrain.data import CMPFrames
from policy.pretrain.primitives import code_usage
from tasks.base import PHASES


@torch.no_grad()
def run_cmp(model: CrossModalPredictor, frames: CMPFrames, idx: np.ndarray, batch_size: int = 64,
            var_weight: float = 1.0, keep_recon: bool = False) -> dict:
    """Per-frame outputs on frames `idx` (eval mode): sigma, logvar, nll, rec_mse, code, h, q (+ recon),
    and the frames' labels (phase, contact = environment contact, sensor_contact, task, episode, frame)."""
    was = model.training
    model.eval()
    out = {k: [] for k in ("sigma", "logvar", "nll", "rec_mse", "blank_mse", "code", "h", "q", "pred_mse")}
    recon = []
    for i in range(0, len(idx), batch_size):
        j = idx[i:i + batch_size]
        b = frames.batch(j)
        o = model(b["images"], b["prev_action"], b["tactile"])
        out["sigma"].append(o["sigma"])
        out["logvar"].append(o["logvar"])
        out["nll"].append(gaussian_nll(o["z"], o["mu"], o["logvar"], var_weight))
        out["pred_mse"].append((o["z"] - o["mu"]).pow(2).flatten(1).mean(1))
        out["rec_mse"].append((o["recon"] - b["tactile"]).pow(2).flatten(1).mean(1))
        out["blank_mse"].append(b["tactile"].pow(2).flatten(1).mean(1))  # a blank (no-touch) frame's error
        out["code"].append(o["code"])
        out["h"].append(o["h"])
        out["q"].append(o["q"])
        if keep_recon:
            recon.append(o["recon"])
    model.train(was)
    res = {k: torch.cat(v).numpy() for k, v in out.items()}
    res["index"] = np.asarray(idx)
    for k in ("phase", "contact", "sensor_contact", "task", "episode", "frame"):
        res[k] = getattr(frames, k)[idx]
    res["contact_source"] = np.asarray(frames.contact_source)
    if keep_recon:
        res["recon"] = torch.cat(recon).numpy()
    return res


def summarize(per_frame: dict, model: CrossModalPredictor) -> dict:
    """The metrics file's figures: reconstruction error, NLL, code usage/perplexity, dead codes, sigma by phase
    and in contact versus free space, and how many codes contact and free-space frames use.

    rec_mse_blank is the error of predicting a blank frame (normalised tactile 0 everywhere): the baseline
    a reconstruction error is to be read against. Contact versus free space is per_frame["contact"] (policy.pretrain.data.environment_contact); `contact_source`
    in the result says which label that was ("contact.environment", or "phase" for old corpora).
    """
    k = model.cfg.codebook_size
    s = {"rec_mse": float(per_frame["rec_mse"].mean()), "rec_mse_blank": float(per_frame["blank_mse"].mean()),
         "nll": float(per_frame["nll"].mean()),
         "pred_mse": float(per_frame["pred_mse"].mean()), "sigma_mean": float(per_frame["sigma"].mean()),
         "frames": int(len(per_frame["code"]))}
    u = code_usage(per_frame["code"], k)
    s.update(codes_used=u["used"], perplexity=u["perplexity"], codebook_size=k,
             dead_codes=model.quantizer.dead_codes())
    phase = per_frame["phase"]
    s["sigma_by_phase"] = {PHASES[p] if 0 <= p < len(PHASES) else str(p): float(per_frame["sigma"][phase == p].mean())
                           for p in np.unique(phase) if p >= 0}
    contact = per_frame["contact"]
    s["contact_source"] = str(per_frame.get("contact_source", "unknown"))
    for name, mask in (("contact", contact == 1), ("free", contact == 0)):
        if mask.any():
            uu = code_usage(per_frame["code"][mask], k)
            s[f"sigma_{name}"] = float(per_frame["sigma"][mask].mean())
            s[f"codes_used_{name}"] = uu["used"]
            s[f"perplexity_{name}"] = uu["perplexity"]
            s[f"frames_{name}"] = int(mask.sum())
    return s
