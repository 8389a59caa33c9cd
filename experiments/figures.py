"""The two figures: the t-SNE of per-frame contact primitives and the gate g_t over lightbulb episodes.

Both are drawn from stored stage outputs (primitives.npz of the `primitives` stage; the `chunks`
and `phase_per_step` of the evaluation records), with the numbers behind each claim of the paper's
figure written beside them:
- primitives: free-space frames of all tasks share one cluster, contact frames split by task. Measured
  as the share of each frame's 10 nearest neighbours (in event-feature space h) from the same task,
  for contact and for free-space frames; and codes / perplexity in contact and free space;
- gate: g_t near 0 in approach and pre-contact, rising through alignment and screwing. Measured as
  the mean gate per phase over all episodes' chunks, with a bootstrap interval over episodes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from assets.files import write_json_atomic
from experiments import paper
from experiments import plan as P
from experiments import thinning
from experiments.provenance import provenance, provenance_markdown
from experiments.stages import StageStore, episode_records
from tacsim.plain import to_plain
from tasks.base import PHASES

KNN = 10


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def knn_task_purity(x: np.ndarray, task: np.ndarray, mask: np.ndarray, k: int = KNN) -> float:
    """Mean share of the k nearest neighbours (among all points, Euclidean) of the points in `mask` that
    have the point's task. nan if fewer than k + 1 points."""
    if mask.sum() == 0 or len(x) <= k:
        return math.nan
    x = np.asarray(x, float)
    sq = (x * x).sum(1)
    d = sq[:, None] + sq[None, :] - 2 * x @ x.T
    np.fill_diagonal(d, np.inf)
    nn = np.argsort(d[mask], 1)[:, :k]
    return float((task[nn] == task[mask][:, None]).mean())


def write_primitives(root: Path, store: StageStore, marker: dict, planner: P.Planner, seeds: int) -> list[str]:
    st = planner.primitives()
    prov = provenance(store, marker, P.plan("fig-primitives", planner.cfg, seeds, planner.versions), planner, seeds)
    md = ["# Figure: t-SNE of per-frame latent contact primitives", ""]
    out = {"figure": "fig-primitives", "provenance": prov}
    if not store.is_done(st):
        md += ["Not run yet (the `primitives` stage is not done)."]
    else:
        rec = store.record(st)
        z = np.load(store.output(st))
        emb, task, contact, phase = z["embedding"], z["task"], z["contact"], z["phase"]
        tasks = rec["inputs"]["tasks"]
        plt = _plt()
        fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
        colors = plt.get_cmap("tab10")
        for ti, t in enumerate(tasks):
            for c, marker_, label in ((1, "o", "contact"), (0, "x", "free space")):
                m = (task == ti) & (contact == c)
                if m.any():
                    axes[0].scatter(emb[m, 0], emb[m, 1], s=10 if c else 14, marker=marker_, color=colors(ti),
                                    alpha=0.7, linewidths=0.8, label=f"{t.split('/')[-1].replace('-v0', '')} ({label})")
        axes[0].set_title("by task; o = in contact with the world, x = free space")
        for pi, p in enumerate(PHASES):
            m = phase == pi
            if m.any():
                axes[1].scatter(emb[m, 0], emb[m, 1], s=8, color=colors(pi), alpha=0.7, label=p)
        axes[1].set_title("by task phase")
        for ax in axes:
            ax.set_xticks([]), ax.set_yticks([])
            ax.legend(fontsize=6, markerscale=1.5, loc="best")
        held_out = rec["result"].get("episodes") == "held-out"
        fig.suptitle(f"t-SNE of the CMP's event features h ({len(emb)} frames of the CMP corpus"
                     + (", held-out episodes)" if held_out else ")"))
        fig.tight_layout()
        fig.savefig(root / "fig-primitives.png", dpi=110)
        plt.close(fig)
        h = z["h"] if "h" in z.files else emb
        purity = {"contact": knn_task_purity(h, task, contact == 1), "free": knn_task_purity(h, task, contact == 0)}
        share = {int(t): float((task == t).mean()) for t in np.unique(task)}
        chance = float(sum(v * v for v in share.values()))
        r = rec["result"]
        out.update({"points": int(len(emb)), "knn_task_purity": purity, "knn_chance": chance,
                    "frames_contact": int((contact == 1).sum()), "frames_free": int((contact == 0).sum()),
                    "cmp_metrics": r})
        which = (f"a seeded subset of the frames of the {r.get('n_episodes', '?')} episodes the CMP held out, never "
                 "trained on" if held_out else "a seeded subset of the frames the CMP was trained on, not held-out ones")
        md += ["![t-SNE of primitives](fig-primitives.png)", "",
               f"{len(emb)} frames of the CMP corpus ({which}); contact = `contact.environment` of the corpus "
               f"(source: {r.get('contact_source', '?')}).", "",
               "| | contact | free space |", "|---|---|---|",
               f"| frames | {out['frames_contact']} | {out['frames_free']} |",
               f"| share of {KNN} nearest neighbours (in h) from the same task (chance {chance:.2f}) | "
               f"{_f(purity['contact'])} | {_f(purity['free'])} |",
               f"| codes used / perplexity | {r.get('codes_used_contact', '-')} / {_f(r.get('perplexity_contact'))} | "
               f"{r.get('codes_used_free', '-')} / {_f(r.get('perplexity_free'))} |",
               f"| mean sigma | {_f(r.get('sigma_contact'))} | {_f(r.get('sigma_free'))} |", "",
               "The paper's claim, in these terms: free-space frames of all tasks mix (purity near chance), contact "
               "frames separate by task (purity well above chance), and free space uses fewer codes."]
    md += [""] + provenance_markdown(prov)
    (root / "fig-primitives.md").write_text("\n".join(md) + "\n")
    write_json_atomic(root / "fig-primitives.json", to_plain(out))
    return ["fig-primitives.md", "fig-primitives.json"] + (["fig-primitives.png"] if store.is_done(st) else [])


def gate_traces(records: list[dict]) -> list[dict]:
    """Per episode: chunk steps, gate values and each chunk's phase index (chunks without a gate dropped)."""
    out = []
    for r in records:
        phases = [PHASES.index(p) if isinstance(p, str) else int(p) for p in thinning.phases(r)]
        steps, gates, ph = [], [], []
        for c in thinning.chunks(r):
            g = c.get("gate")
            if g is None or (isinstance(g, float) and math.isnan(g)):
                continue
            t = int(c["step"])
            steps.append(t)
            gates.append(float(g))
            ph.append(phases[min(t, len(phases) - 1)] if phases else -1)
        out.append({"episode": r.get("episode"), "success": bool(r.get("success")), "steps": np.array(steps),
                    "gate": np.array(gates), "phase": np.array(ph, int), "phase_per_step": np.array(phases, int)})
    return out


def gate_by_phase(traces: list[dict], n_boot: int = 2000, seed: int = 0) -> dict:
    """Mean gate per phase over episodes (each episode's mean in the phase, then their mean) with a
    bootstrap interval over episodes."""
    rng = np.random.default_rng(seed)
    res = {}
    for pi, p in enumerate(PHASES):
        per_ep = [float(t["gate"][t["phase"] == pi].mean()) for t in traces if (t["phase"] == pi).any()]
        if not per_ep:
            continue
        a = np.array(per_ep)
        boots = a[rng.integers(0, len(a), (n_boot, len(a)))].mean(1)
        lo, hi = np.percentile(boots, [2.5, 97.5])
        res[p] = {"mean": float(a.mean()), "lo": float(lo), "hi": float(hi), "episodes": len(a)}
    return res


def gate_contact_ratio(traces: list[dict], n_boot: int = 2000, seed: int = 0) -> dict | None:
    """The gate in contact over the gate in free space, from the episodes that reached both: each episode's mean
    gate over its free-space chunks and over its contact chunks, the ratio of their means over episodes, and a
    bootstrap interval over episodes (issue 31 asks for >= 1.5x if the mechanism works)."""
    free_i = [PHASES.index(p) for p in paper.GATE_FREE_PHASES]
    contact_i = [PHASES.index(p) for p in paper.GATE_CONTACT_PHASES]
    pairs = []
    for t in traces:
        f, c = np.isin(t["phase"], free_i), np.isin(t["phase"], contact_i)
        if f.any() and c.any():
            pairs.append((float(t["gate"][f].mean()), float(t["gate"][c].mean())))
    if not pairs:
        return None
    a = np.array(pairs)
    idx = np.random.default_rng(seed).integers(0, len(a), (n_boot, len(a)))
    boots = a[idx, 1].mean(1) / a[idx, 0].mean(1)
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return {"free": float(a[:, 0].mean()), "contact": float(a[:, 1].mean()),
            "ratio": float(a[:, 1].mean() / a[:, 0].mean()), "lo": float(lo), "hi": float(hi), "episodes": len(a)}


def _phase_time(t: dict) -> np.ndarray:
    """Each chunk's position on a phase-normalised axis: phase index + fraction of the way through that
    phase's steps in its episode, so episodes of different lengths line up phase by phase."""
    pps = t["phase_per_step"]
    x = np.empty(len(t["steps"]))
    for j, (s, p) in enumerate(zip(t["steps"], t["phase"])):
        idx = np.flatnonzero(pps == p)
        lo, hi = (idx.min(), idx.max() + 1) if len(idx) else (s, s + 1)
        x[j] = p + (s - lo) / max(1, hi - lo)
    return x


def write_gate(root: Path, store: StageStore, marker: dict, planner: P.Planner, seeds: int) -> list[str]:
    stages = [planner.evaluation(paper.FIGURE_METHOD, s, paper.GATE_TASK, "nominal") for s in P.seed_list(seeds)]
    prov = provenance(store, marker, P.plan("fig-gate", planner.cfg, seeds, planner.versions), planner, seeds)
    records = [r for st in stages for r in (episode_records(store, st) or [])]
    traces = [t for t in gate_traces(records) if len(t["gate"])]
    md = [f"# Figure: the surprise-aware gate g_t over {paper.GATE_TASK.split('/')[-1]} episodes "
          f"(`{paper.FIGURE_METHOD}`)", ""]
    out = {"figure": "fig-gate", "provenance": prov, "episodes": len(records), "episodes_with_gate": len(traces)}
    if not traces:
        md += ["Not run yet (no finished evaluation with gate values)." if not records else
               "The evaluation records hold no gate values (the policy's PolicyOutput.info has no `gate`)."]
    else:
        by_phase = gate_by_phase(traces)
        out["gate_by_phase"] = by_phase
        ratio = out["contact_free_ratio"] = gate_contact_ratio(traces)
        shown = next((t for t in traces if t["success"]), max(traces, key=lambda t: len(t["gate"])))
        plt = _plt()
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.2))
        ax = axes[0]
        pps = shown["phase_per_step"]
        colors = plt.get_cmap("Pastel1")
        for pi in range(len(PHASES)):
            idx = np.flatnonzero(pps == pi)
            if len(idx):
                ax.axvspan(idx.min(), idx.max() + 1, color=colors(pi), alpha=0.6,
                           label=paper.GATE_PHASE_LABELS[PHASES[pi]])
        ax.plot(shown["steps"], shown["gate"], "k.-", lw=1)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("control step")
        ax.set_ylabel("g_t")
        ax.set_title(f"episode {shown['episode']} ({'success' if shown['success'] else 'failure'})")
        ax.legend(fontsize=7, loc="upper left")
        ax = axes[1]
        xs = np.concatenate([_phase_time(t) for t in traces])
        gs = np.concatenate([t["gate"] for t in traces])
        bins = np.linspace(0, len(PHASES), 4 * len(PHASES) + 1)
        which = np.clip(np.digitize(xs, bins) - 1, 0, len(bins) - 2)
        centers, mean, lo, hi = [], [], [], []
        for b in range(len(bins) - 1):
            v = gs[which == b]
            if len(v):
                centers.append((bins[b] + bins[b + 1]) / 2)
                mean.append(v.mean())
                lo.append(np.percentile(v, 25))
                hi.append(np.percentile(v, 75))
        ax.fill_between(centers, lo, hi, color="tab:blue", alpha=0.25, label="25-75 % of chunks")
        ax.plot(centers, mean, "o-", color="tab:blue", lw=2, ms=3, label="mean")
        ax.set_xticks(np.arange(len(PHASES)) + 0.5)
        ax.set_xticklabels([paper.GATE_PHASE_LABELS[p] for p in PHASES], fontsize=8)
        for k in range(1, len(PHASES)):
            ax.axvline(k, color="grey", lw=0.5)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"g_t over {len(traces)} episodes, time normalised within each phase")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(root / "fig-gate.png", dpi=110)
        plt.close(fig)
        md += ["![gate over an episode and its mean](fig-gate.png)", "",
               f"{len(traces)} episodes ({sum(t['success'] for t in traces)} successful) of `{paper.FIGURE_METHOD}` "
               f"on {paper.GATE_TASK}, nominal suite, {len(P.seed_list(seeds))} seed(s); the gate is logged once per action chunk.", "",
               "| phase | mean g_t | 95 % interval (episodes) | episodes reaching it |", "|---|---|---|---|"]
        md += [f"| {paper.GATE_PHASE_LABELS[p]} | {v['mean']:.3f} | [{v['lo']:.3f}, {v['hi']:.3f}] | {v['episodes']} |"
               for p, v in by_phase.items()]
        if ratio:
            md += ["", f"Contact over free space: {ratio['contact']:.3f} / {ratio['free']:.3f} = **{ratio['ratio']:.2f}x** "
                       f"[{ratio['lo']:.2f}, {ratio['hi']:.2f}] ({ratio['episodes']} episodes that reached both; each "
                       "episode's mean g_t over its approach and pre-contact chunks and over its alignment and screwing "
                       "chunks; 95 % bootstrap interval over episodes)."]
        md += ["", "The paper's claim: g_t near 0 in approach and pre-contact, rising through alignment and screwing."]
    md += [""] + provenance_markdown(prov)
    (root / "fig-gate.md").write_text("\n".join(md) + "\n")
    write_json_atomic(root / "fig-gate.json", to_plain(out))
    return ["fig-gate.md", "fig-gate.json"] + (["fig-gate.png"] if traces else [])


def _f(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"
