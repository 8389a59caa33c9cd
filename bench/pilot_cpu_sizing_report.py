"""The sizing pilots' evaluations as one Markdown table (bench/pilot_cpu_sizing.sh, bench/pilot_placement.sh):
per evaluation folder and task, success and alignment with 95 % Wilson intervals, the held part's closest
approach to the target's axis (insertion-type tasks), and the gate by phase.

    python bench/pilot_cpu_sizing_report.py RUN_DIR [RUN_DIR ...] [--png OUT.png]

With --png: the closest approach of every insertion-type evaluation found, as cumulative distributions
(one curve per evaluation folder and task), and success / alignment with their intervals.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from policy.eval.stats import wilson  # noqa: E402


def _pct(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} = {100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _gate_by_contact(recs: list[dict]) -> str:
    # Each chunk's gate against whether the part touched the board at the chunk's first step.
    free, touch = [], []
    for r in recs:
        phases = r["phase_per_step"]
        for c in r["chunks"]:
            if "gate" in c:
                (touch if phases[c["step"]] in ("alignment", "interaction", "success") else free).append(c["gate"])
    if not free and not touch:
        return "-"
    f = f"{np.mean(free):.3f}" if free else "-"
    t = f"{np.mean(touch):.3f}" if touch else "-"
    return f"{f} / {t}"


def _closest(recs: list[dict]) -> np.ndarray:
    return np.array([min(v for v in r["lateral_error_mm_per_step"] if v is not None) for r in recs
                     if any(v is not None for v in r.get("lateral_error_mm_per_step") or [])])


def _groups(roots: list[Path]):
    """(name, records) per evaluation folder and task under the roots."""
    for root in roots:
        for d in sorted(p.parent for p in root.glob("**/episodes.jsonl")):
            every = [json.loads(x) for x in (d / "episodes.jsonl").read_text().splitlines() if x.strip()]
            tasks = sorted({r["task"] for r in every})
            for task in tasks:
                name = f"{root.name}/{d.relative_to(root)}" + (f" {task.split('/')[-1]}" if len(tasks) > 1 else "")
                yield name, [r for r in every if r["task"] == task]


def plot(roots: list[Path], out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [(n, r) for n, r in _groups(roots) if len(_closest(r))]
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 6))
    for name, recs in groups:
        c = np.sort(_closest(recs))
        a.step(c, np.arange(1, len(c) + 1) / len(c), where="post", label=f"{name} (n={len(c)})")
    a.axvline(0.4, color="grey", ls=":", lw=1)
    a.text(0.42, 0.03, "clearance 0.4 mm", color="grey", fontsize=8)
    a.set_xscale("log")
    a.set_xlabel("closest approach of the held part to the target's axis (mm, log)")
    a.set_ylabel("share of episodes")
    a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    x = np.arange(len(groups))
    for off, key, label in ((-0.2, "aligned", "aligned (A)"), (0.2, "success", "success (I)")):
        k = np.array([sum(r[key] for r in recs) for _, recs in groups])
        n = np.array([len(recs) for _, recs in groups])
        lo, hi = zip(*(wilson(int(ki), int(ni)) for ki, ni in zip(k, n)))
        p = k / n
        b.bar(x + off, 100 * p, 0.4, label=label,
              yerr=[100 * (p - np.array(lo)), 100 * (np.array(hi) - p)], capsize=3)
    b.set_xticks(x, [n for n, _ in groups], rotation=20, ha="right", fontsize=7)
    b.set_ylabel("% of episodes (95 % Wilson interval)")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    args = sys.argv[1:]
    png = None
    if "--png" in args:
        i = args.index("--png")
        png, args = Path(args[i + 1]), args[:i] + args[i + 2:]
    if png is not None:
        plot([Path(a) for a in args], png)
    root = Path(args[0])
    print("| evaluation | episodes | success (I) | aligned (A) | closest to axis, mm: p25 / median / p75 | "
          "within 5 mm | gate free / contact |")
    print("|---|---|---|---|---|---|---|")
    for d in sorted(p.parent for p in root.glob("**/episodes.jsonl")):
        every = [json.loads(x) for x in (d / "episodes.jsonl").read_text().splitlines() if x.strip()]
        tasks = sorted({r["task"] for r in every})
        for task in tasks:
            recs = [r for r in every if r["task"] == task]
            n = len(recs)
            close = np.array([min(v for v in r["lateral_error_mm_per_step"] if v is not None) for r in recs
                              if any(v is not None for v in r.get("lateral_error_mm_per_step") or [])])
            q = np.percentile(close, [25, 50, 75]) if len(close) else [np.nan] * 3
            name = str(d.relative_to(root)) + (f" {task.split('/')[-1]}" if len(tasks) > 1 else "")
            near = f"{int((close < 5).sum())}/{len(close)}" if len(close) else "-"
            print(f"| {name} | {n} | {_pct(sum(r['success'] for r in recs), n)} | "
                  f"{_pct(sum(r['aligned'] for r in recs), n)} | {q[0]:.1f} / {q[1]:.1f} / {q[2]:.1f} | "
                  f"{near} | {_gate_by_contact(recs)} |")


if __name__ == "__main__":
    main()
