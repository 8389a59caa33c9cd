"""How a write-up was produced (preset, seeds, episodes per cell, corpora, wall time per stage, machines,
commit), as data and as the Markdown section every table and figure ends with.

Read by the report and the figures alike, so it sits below both.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

from experiments import plan as P
from experiments.stages import Stage, StageStore


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                              text=True, timeout=5).stdout.strip() or None
    except Exception:
        return None


def provenance(store: StageStore, marker: dict, stages: list[Stage], planner: P.Planner, seeds: int) -> dict:
    """How a write-up was produced: preset, seeds, episodes per cell, corpora, wall time per stage, machines."""
    cfg = planner.cfg
    recs = {st.key: store.record(st) for st in stages}
    corpora = {}
    for st in (planner.demos(), planner.cmp_corpus()):
        r = store.record(st)
        corpora[st.kind] = {"label": st.label, "done": r is not None, **((r or {}).get("result", {}))}
    machines = {json.dumps(r["machine"], sort_keys=True) for r in recs.values() if r}
    done_s = [r["seconds"] + r.get("seconds_earlier_attempts", 0.0) for r in recs.values() if r]
    return {"preset": marker["preset"], "seeds": list(P.seed_list(seeds)), "tasks": list(cfg.tasks),
            "episodes_per_cell": {t: cfg.eval.episodes_for(t) for t in cfg.tasks},
            "demos_per_task": cfg.demos.episodes_per_task, "placement_scale": cfg.placement_scale, "corpora": corpora,
            "stages": [{"kind": st.kind, "label": st.label, "key": st.key, "done": recs[st.key] is not None,
                        "seconds": None if not recs[st.key] else recs[st.key]["seconds"]
                        + recs[st.key].get("seconds_earlier_attempts", 0.0),
                        "resumed": bool(recs[st.key] and recs[st.key].get("resumed"))} for st in stages],
            "stages_done": sum(r is not None for r in recs.values()), "stages_total": len(stages),
            "stage_seconds_total": float(sum(done_s)), "machines": [json.loads(m) for m in sorted(machines)],
            # Only the commands that ran a seed shown here: a folder's later seed joins the write-up when it is whole.
            "commands": [c for c in marker.get("commands", [])
                         if not c.get("seeds") or set(c["seeds"]) & set(P.seed_list(seeds))],
            "generated": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "git_commit": _git_commit()}


def provenance_markdown(prov: dict) -> list[str]:
    ep = ", ".join(f"{t.split('/')[-1]} {n}" for t, n in prov["episodes_per_cell"].items())
    lines = ["## How this was produced", "",
             f"- preset `{prov['preset']}`, {len(prov['seeds'])} training seed(s) per method "
             f"({', '.join(map(str, prov['seeds']))}); evaluation episodes per cell and seed: {ep}", f"- demonstrations: {prov['demos_per_task']} per task (the factory's --episodes)"]
    if prov.get("placement_scale", 1.0) != 1.0:
        lines.append(f"- placement scale {prov['placement_scale']:g}: every corpus and evaluation drew the targets' and "
                     "the hand's start poses from the tasks' ranges narrowed about their centres by this factor "
                     "(tasks.base.Task.placement); the grasp offsets kept their full spread")
    for kind, c in prov["corpora"].items():
        if not c.get("done"):
            lines.append(f"- corpus `{c['label']}` ({kind}): not done yet")
            continue
        per = ", ".join(f"{t.split('/')[-1]} {v.get('stored', '?')}/{v.get('drawn', '?')} ({v.get('expert_failures', '?')} failed)"
                        for t, v in sorted(c.get("per_task", {}).items()))
        lines.append(f"- corpus `{c['label']}` ({kind}): {c['episodes']} episodes stored, {c['frames']} frames, "
                     f"{c['failed']} failed expert episodes (stored / drawn per task: {per})")
    lines.append(f"- stages done: {prov['stages_done']} of {prov['stages_total']}, "
                 f"{prov['stage_seconds_total'] / 3600:.2f} h of wall time in all")
    for m in prov["machines"]:
        lines.append(f"- machine: {m['host']}, {m['cpu']} x {m['cpus']}, GPU {m['gpu'] or 'none'}, Python {m['python']}")
    lines.append(f"- tacsim commit {prov['git_commit'] or 'unknown'}; generated {prov['generated']} by "
                 "`tacsim experiment report` from the stored stages")
    # A resumed run appends its command again: each distinct one once, how often it ran beside it.
    runs: dict = {}
    for c in prov["commands"]:
        runs[c["argv"]] = runs.get(c["argv"], 0) + 1
    for argv, n in list(runs.items())[-5:]:
        lines.append(f"- command: `{argv}`" + (f" ({n} runs)" if n > 1 else ""))
    lines += ["", "| stage | label | wall time | note |", "|---|---|---|---|"]
    for s in prov["stages"]:
        t = "-" if s["seconds"] is None else f"{s['seconds']:.0f} s"
        lines.append(f"| {s['kind']} | {s['label']} | {t} | {'not done' if not s['done'] else ('resumed' if s['resumed'] else '')} |")
    return lines
