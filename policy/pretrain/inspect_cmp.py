"""`tacsim cmp inspect`: per-frame primitives, sigma and phase of a trained CMP, and its pictures.

Writes into OUT:
    frames.csv        one row per frame: episode, frame, task, phase, contact, sigma, code, rec_mse,
                      sensor_contact (contact: 1 = the held object touches the world, from the corpus's
                      contact.environment, or from the phase for old corpora (summary's contact_source);
                      sensor_contact: the sensor's own flag, 1 in almost every frame of a grasp)
    primitives.npz    the same plus h (event features) and q (quantised primitives) as arrays
    summary.json      policy.pretrain.metrics.summarize on these frames, plus the checkpoint's config
    tsne.png          t-SNE of the event features h (pre-quantisation primitives), by phase and by task
    sigma.png         predicted sigma over time for a few episodes, environment-contact frames shaded
    recon.png         normalised tactile frames (top) beside the CMP's reconstructions (bottom)
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from policy.pretrain.metrics import run_cmp, summarize
from tasks.base import PHASES


def _show(x: np.ndarray) -> np.ndarray:
    return np.clip((np.transpose(x, (1, 2, 0)) + 1) / 2, 0, 1)


# What inspect writes into its folder: a re-run may replace these, and only these.
OUTPUT_FILES = ("frames.csv", "primitives.npz", "summary.json", "tsne.png", "sigma.png", "recon.png")


def check_out_dir(out: Path) -> None:
    """Refuse a folder holding files inspect did not write: nothing else is ever overwritten."""
    from assets.outputs import check_out_dir as check
    check(out, OUTPUT_FILES, writer="cmp inspect did not write")


def inspect_cmp(ckpt: str | Path, data: str | Path, out: str | Path, tsne_points: int = 1500,
                plot_episodes: int = 4, recon_examples: int = 8, seed: int = 0) -> dict:
    """Run a CMP checkpoint over every frame of `data` and write the exports and figures; returns the summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from policy.pretrain.data import CMPFrames
    from policy.common.checkpoint import load_checkpoint
    from policy.pretrain.trainer import load_cmp
    from policy.pretrain.tsne import tsne

    out = Path(out)
    check_out_dir(out)
    ck = load_checkpoint(ckpt, "cmp")  # before the folder is made: a bad checkpoint leaves nothing behind
    model = load_cmp(ckpt)
    out.mkdir(parents=True, exist_ok=True)
    frames = CMPFrames(data, model.cfg, source_hw=ck["config"]["run"].get("tactile_source_hw"))
    idx = np.arange(len(frames))
    pf = run_cmp(model, frames, idx, var_weight=ck["config"]["train"]["var_weight"])
    summary = summarize(pf, model)
    summary["checkpoint"] = str(ckpt)
    summary["data"] = str(data)
    (out / "summary.json").write_text(json.dumps({"metrics": summary, "config": ck["config"]}, indent=2))
    np.savez_compressed(out / "primitives.npz", **{k: v for k, v in pf.items()})
    with open(out / "frames.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "frame", "task", "phase", "contact", "sigma", "code", "rec_mse", "sensor_contact"])
        for i in range(len(idx)):
            w.writerow([pf["episode"][i], pf["frame"][i], pf["task"][i], pf["phase"][i], pf["contact"][i],
                        f"{pf['sigma'][i]:.6g}", pf["code"][i], f"{pf['rec_mse'][i]:.6g}", pf["sensor_contact"][i]])

    # t-SNE on a seeded subset.
    rng = np.random.default_rng(seed)
    sub = np.sort(rng.choice(len(idx), size=min(tsne_points, len(idx)), replace=False))
    emb = tsne(pf["h"][sub], seed=seed)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    for ax, key, names in ((axes[0], "phase", PHASES), (axes[1], "task", None), (axes[2], "contact", ("free", "contact"))):
        vals = pf[key][sub]
        for v in np.unique(vals):
            m = vals == v
            if names is not None and 0 <= v < len(names):
                label = names[v]
            elif key == "task":
                label = frames.tasks.get(int(v), str(v))[:28]
            else:
                label = str(v)
            ax.scatter(emb[m, 0], emb[m, 1], s=6, label=label, alpha=0.7)
        ax.set_title(f"t-SNE of event features h, by {key}" + (f" ({summary['contact_source']})" if key == "contact" else ""))
        # Below the axes, not over them: five tasks' instructions are long (the legend used to be cut off).
        ax.legend(fontsize=7, markerscale=2, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=2, frameon=False)
        ax.set_xticks([]), ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(out / "tsne.png", dpi=110, bbox_inches="tight")
    plt.close(fig)

    # Sigma over time, a few episodes (preferring ones with contact).
    eps = [e for e in np.unique(pf["episode"]) if (pf["contact"][pf["episode"] == e] == 1).any()] or list(np.unique(pf["episode"]))
    eps = eps[:: max(1, len(eps) // plot_episodes)][:plot_episodes]
    fig, axes = plt.subplots(len(eps), 1, figsize=(10, 2.2 * len(eps)), squeeze=False)
    for ax, e in zip(axes[:, 0], eps):
        m = pf["episode"] == e
        t, s, c, ph = pf["frame"][m], pf["sigma"][m], pf["contact"][m], pf["phase"][m]
        ax.fill_between(t, 0, 1, where=c == 1, color="orange", alpha=0.25, transform=ax.get_xaxis_transform(),
                        label=f"contact ({summary['contact_source']})")
        ax.plot(t, s, color="k", lw=1.2, label="sigma")
        ax2 = ax.twinx()
        ax2.step(t, ph, where="post", color="tab:blue", lw=0.8, alpha=0.6)
        ax2.set_yticks(range(len(PHASES)))
        ax2.set_yticklabels(PHASES, fontsize=6)
        ax.set_ylabel("sigma")
        ax.set_title(f"episode {e} ({frames.tasks.get(int(pf['task'][m][0]), '')[:40]})", fontsize=8)
        ax.legend(fontsize=6, loc="upper left")
    axes[-1, 0].set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(out / "sigma.png", dpi=110)
    plt.close(fig)

    # Reconstructions: the frames with the highest contact signal plus a free-space one.
    touch = np.flatnonzero(pf["contact"] == 1)
    free = np.flatnonzero(pf["contact"] != 1)
    pick = list(touch[np.linspace(0, len(touch) - 1, min(len(touch), recon_examples - 1)).astype(int)]) if len(touch) else []
    pick = (pick + list(free[:1]))[:recon_examples] if len(free) else pick[:recon_examples]
    rec = run_cmp(model, frames, np.asarray(pick), keep_recon=True)
    orig = frames.batch(np.asarray(pick))["tactile"].numpy()
    fig, axes = plt.subplots(2, len(pick), figsize=(2 * len(pick), 3.6), squeeze=False)
    for j, i in enumerate(pick):
        axes[0, j].imshow(_show(orig[j]))
        axes[1, j].imshow(_show(rec["recon"][j]))
        axes[0, j].set_title(f"ep {pf['episode'][i]} f {pf['frame'][i]}\n{'contact' if pf['contact'][i] == 1 else 'free'} "
                             f"code {pf['code'][i]}", fontsize=7)
        for a in axes[:, j]:
            a.axis("off")
    axes[0, 0].text(-0.1, 0.5, "input", transform=axes[0, 0].transAxes, rotation=90, va="center", ha="right")
    axes[1, 0].text(-0.1, 0.5, "CMP recon", transform=axes[1, 0].transAxes, rotation=90, va="center", ha="right")
    fig.tight_layout()
    fig.savefig(out / "recon.png", dpi=110)
    plt.close(fig)
    return summary
