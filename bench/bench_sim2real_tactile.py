"""Sim-to-real of touch on real GelSight Mini frames (issue 17, requirement 5).

Two cmp-mode corpora from identical `generate` commands except the sensor YAML:

- analytic: the shipped YAML with its `optics.calibration` line removed (the LED model), written
  as `analytic_sensor.yaml` beside the corpora;
- calibrated: the shipped YAML (`taxim:gelsight_mini`, the default since issue 17);

both with tactile randomization on (`RandomizationSpec(dr=("tactile",))`). The same tactile AE
(preset, steps, seed) is trained on each, then both reconstruct, zero-shot, the 24 real ball
presses of the PyPI package `taxim` normalised as a real sensor's frames are in the policy stack
(`policy/pretrain/realdata.py`: frames are stored as recorded and normalised by `policy.pretrain.data` like sim
frames): resized (bilinear, antialiased) from 480 x 640 to the AE's input size, the episode's
no-contact frame (here the real no-contact frame, resized the same way) subtracted, / 255 x gain,
clipped to [-1, 1]. Per-frame MSE in that space (the AE's reconstruction error, its frames
through the VQ and decoder, as the trainer's `rec_mse`), beside the blank-frame baseline
(predicting the no-contact frame: normalised 0, so its MSE is the frame's mean square), over
all 24 presses, presses 0-15 (those the calibration was fitted on) and 16-23 (held out of the
fit), and on each corpus's held-out sim episodes (the trainer's split) for reference.

    nice -n 19 .venv/bin/python bench/bench_sim2real_tactile.py [--work DIR] [--episodes 5] [--steps 800] [--ae-seed S]

Re-running with the same arguments reuses the corpora and checkpoints in --work (both resume).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402
import yaml  # noqa: E402

SENSORS = ("analytic", "calibrated")
SPLITS = {"real_0_15": slice(0, 16), "real_16_23": slice(16, 24), "real_all": slice(0, 24)}


def analytic_yaml(work: Path) -> Path:
    """The shipped sensor YAML without its calibration: the analytic LED optics, everything else equal."""
    from tacsim.gelsight.config import DEFAULT_CONFIG_PATH
    data = yaml.safe_load(DEFAULT_CONFIG_PATH.read_text())
    data["optics"].pop("calibration", None)
    path = work / "analytic_sensor.yaml"
    text = yaml.safe_dump(data, sort_keys=False)
    if not path.is_file() or path.read_text() != text:  # rewritten only when changed: keeps a resume valid
        path.write_text(text)
    return path


def make_corpus(args, work: Path, sensor: str) -> tuple[Path, dict]:
    from randomization.factory import GenerateConfig, generate
    from randomization.specs import RandomizationSpec
    from tasks.base import resolve_task
    out = work / f"corpus-{sensor}"
    cfg = GenerateConfig(tasks=tuple(resolve_task(t) for t in args.tasks.split(",")), episodes=args.episodes,
                         out=str(out), seed=args.seed, spec=RandomizationSpec(dr=("tactile",)), mode="cmp",
                         workers=args.workers, shard_size=args.shard_size, camera_size=args.camera_size,
                         tactile_scale=args.tactile_scale, max_steps=args.max_steps,
                         # Every draw kept: both corpora hold the same episodes whatever the expert does.
                         keep_failures=True,
                         sensor=str(analytic_yaml(work)) if sensor == "analytic" else None)
    t0 = time.perf_counter()
    s = generate(cfg, progress=False)
    return out, {"episodes": s["episodes"], "frames": s["frames"], "new_frames": s["new_frames"],
                 "seconds": round(time.perf_counter() - t0, 1)}


def real_inputs(norm) -> torch.Tensor:
    """The 24 real presses as the AE sees a real recording: resized, the no-contact frame subtracted."""
    from policy.pretrain.data import normalize_tactile, resize_frames
    from tacsim.gelsight.real_frames import load_real_presses
    real = load_real_presses()
    presses = resize_frames(real.presses, norm.height, norm.width)
    # A real episode's background is the median of its first frames showing the untouched gel
    # (policy.pretrain.data.tactile_background); the set has one such frame.
    background = resize_frames(real.background[None], norm.height, norm.width).float()
    return normalize_tactile(presses, background, norm)


@torch.no_grad()
def per_frame_mse(model, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """(reconstruction MSE, blank-frame MSE) per frame, in the normalised space the AE is trained in."""
    model.eval()
    rec, blank = [], []
    for k in range(0, len(x), 64):
        xb = x[k:k + 64]
        o = model(xb)
        rec.append((o["recon"] - xb).pow(2).flatten(1).mean(1))
        blank.append(xb.pow(2).flatten(1).mean(1))
    return torch.cat(rec).numpy(), torch.cat(blank).numpy()


def held_out_inputs(data: Path, model_cfg, seed: int) -> torch.Tensor:
    """The frames of the episodes the trainer held out (its split and normalisation)."""
    from policy.pretrain.config import CMPConfig
    from policy.pretrain.data import CMPFrames, normalize_tactile, split_episodes
    frames = CMPFrames(data, CMPConfig(tactile=model_cfg), with_images=False)
    tr, va = split_episodes(frames.episode, 0.2, seed)
    va = torch.as_tensor(va if len(va) else tr)  # as the trainer: a corpus too small to split is its own
    return normalize_tactile(frames.tactile[va], frames.backgrounds[frames.background_index[va]], model_cfg.norm)


def figures(rec: np.ndarray, blank: np.ndarray) -> dict:
    return {"mse": round(float(rec.mean()), 5), "blank_mse": round(float(blank.mean()), 5),
            "vs_blank": round(float(rec.mean() / blank.mean()), 3), "frames": int(len(rec))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--work", default="/tmp/tacsim-sim2real-tactile", help="corpora and checkpoints (resumable)")
    p.add_argument("--tasks", default="PegInHole,PlugInsertion")
    p.add_argument("--episodes", type=int, default=5, help="episodes per task and corpus")
    p.add_argument("--camera-size", type=int, default=32)
    p.add_argument("--tactile-scale", type=float, default=0.5)
    p.add_argument("--max-steps", type=int, default=None)
    p.add_argument("--shard-size", type=int, default=2)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--preset", default="cpu")
    p.add_argument("--steps", type=int, default=800)
    p.add_argument("--seed", type=int, default=0, help="the corpora's seed")
    p.add_argument("--ae-seed", type=int, default=None, help="the AEs' seed (and held-out split); default --seed")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the AE training")
    args = p.parse_args()
    args.ae_seed = args.seed if args.ae_seed is None else args.ae_seed

    from policy.pretrain.config import replace, tactile_preset, train_preset
    from policy.pretrain.trainer import load_tactile_ae, train_tactile_ae
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.ae_seed)
    model_cfg = tactile_preset(args.preset)
    train_cfg = replace(train_preset(args.preset), steps=args.steps, seed=args.ae_seed, num_threads=args.threads)
    t_start = time.perf_counter()
    rows = {}
    real_x = real_inputs(model_cfg.norm)
    held = {}
    for sensor in SENSORS:
        data, corpus = make_corpus(args, work, sensor)
        print(json.dumps({"name": "corpus", "sensor": sensor, **corpus}), flush=True)
        ck = work / f"ae-{sensor}-seed{args.ae_seed}.pt"
        t0 = time.perf_counter()
        metrics = train_tactile_ae(data, ck, model_cfg, train_cfg, progress=False)
        train_s = round(time.perf_counter() - t0, 1)
        model = load_tactile_ae(ck)
        held[sensor] = held_out_inputs(data, model_cfg, args.ae_seed)
        rec, blank = per_frame_mse(model, real_x)
        row = {"name": "sim2real_tactile", "sensor": sensor, "train_seconds": train_s, "steps": args.steps,
               "ae_seed": args.ae_seed, "trainer_rec_mse": metrics.get("rec_mse"),
               "trainer_rec_mse_blank": metrics.get("rec_mse_blank"),
               "per_press_mse": [round(float(v), 5) for v in rec],
               "per_press_blank": [round(float(v), 5) for v in blank]}
        for split, sl in SPLITS.items():
            row[split] = figures(rec[sl], blank[sl])
        row["model"] = model
        rows[sensor] = row
    for sensor in SENSORS:  # each AE on both corpora's held-out episodes (its own first)
        row = rows[sensor]
        model = row.pop("model")
        for other in SENSORS:
            row[f"sim_{other}"] = figures(*per_frame_mse(model, held[other]))
        print(json.dumps(row), flush=True)
    total = round(time.perf_counter() - t_start, 1)
    print(json.dumps({"name": "sim2real_tactile_run", "seconds": total, "args": vars(args),
                      "machine": f"{platform.machine()} {os.cpu_count()} cpu", "torch": torch.__version__}))

    print("\n| AE trained on | real 0-15 | real 16-23 | real all 24 | blank (0-15 / 16-23 / 24) | "
          "held-out sim, own corpus (blank) | held-out sim, other corpus (blank) |")
    print("|---|---|---|---|---|---|---|")
    for sensor in SENSORS:
        r = rows[sensor]
        other = SENSORS[1 - SENSORS.index(sensor)]
        print(f"| {sensor} | {r['real_0_15']['mse']:.4f} | {r['real_16_23']['mse']:.4f} | {r['real_all']['mse']:.4f} | "
              f"{r['real_0_15']['blank_mse']:.4f} / {r['real_16_23']['blank_mse']:.4f} / {r['real_all']['blank_mse']:.4f} | "
              f"{r[f'sim_{sensor}']['mse']:.4f} ({r[f'sim_{sensor}']['blank_mse']:.4f}) | "
              f"{r[f'sim_{other}']['mse']:.4f} ({r[f'sim_{other}']['blank_mse']:.4f}) |")


if __name__ == "__main__":
    main()
