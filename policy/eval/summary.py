"""DIR/summary.json and DIR/summary.md from the episode records."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from assets.files import write_text_atomic
from policy.eval.columns import COLUMNS
from policy.eval.stats import rate
from tasks.base import TWO_PHASE


def summarize(records: list[dict], plan: dict, seconds: float | None = None, new_episodes: int | None = None) -> dict:
    """Per-task success (and alignment for the two-phase tasks) with 95 % Wilson intervals, the paper's
    eight columns for the tasks present, their average, and the config."""
    per_task: dict[str, dict] = {}
    for task in plan["tasks"]:
        rs = sorted((r for r in records if r["task"] == task), key=lambda r: r["episode"])
        n = len(rs)
        entry = {"episodes": n, "success": rate(sum(r["success"] for r in rs), n)}
        if task in TWO_PHASE:
            entry["alignment"] = rate(sum(r["aligned"] for r in rs), n)
        entry["failures"] = dict(sorted(Counter(r["failure"] for r in rs if r["failure"]).items()))
        entry["mean_steps"] = round(sum(r["steps"] for r in rs) / n, 2) if n else None
        entry["mean_wall_s"] = round(sum(r["wall_s"] for r in rs) / n, 3) if n else None
        per_task[task] = entry
    columns = {}
    for col, task, metric in COLUMNS:
        if task in per_task and per_task[task]["episodes"]:
            columns[col] = per_task[task][metric]
    rates = [c["rate"] for c in columns.values()]
    return {
        "tasks": per_task, "columns": columns,
        "average": (sum(rates) / len(rates)) if rates else None,
        "policy": plan["policy_name"], "suite": plan["suite"]["name"], "seed": plan["config"]["seed"],
        "execute": plan["execute"], "episodes": sum(e["episodes"] for e in per_task.values()),
        "new_episodes": new_episodes, "seconds": None if seconds is None else round(seconds, 2),
        "config": plan["config"], "identity": plan["identity"],
    }


def _cell(r: dict) -> str:
    if not r["n"]:
        return "-"
    return f"{100 * r['rate']:.1f} ({r['k']}/{r['n']}) [{100 * r['lo']:.0f}, {100 * r['hi']:.0f}]"


def format_markdown(summary: dict) -> str:
    """The summary as Markdown: per-task table, then the paper's columns and their average."""
    suite = summary["identity"]["suite"]
    lines = [f"# tacsim eval: policy `{summary['policy']}`, suite `{summary['suite']}`, seed {summary['seed']}", "",
             f"Suite: {suite.get('description') or '-'} (severity: {suite.get('severity') or '-'}). "
             f"Actions executed per chunk: {summary['execute']}. Policy: {_policy_line(summary)}.", "",
             "Success rate in % (k/n) [95 % Wilson interval]. A = aligned at some step, I = interaction "
             "completed (the task's success).", "",
             "| task | episodes | success (I) | alignment (A) | failures | mean steps |",
             "|---|---|---|---|---|---|"]
    for task, e in summary["tasks"].items():
        al = _cell(e["alignment"]) if "alignment" in e else ""
        fails = ", ".join(f"{k} {v}" for k, v in e["failures"].items()) or "-"
        lines.append(f"| {task} | {e['episodes']} | {_cell(e['success'])} | {al} | {fails} | {e['mean_steps']} |")
    if summary["columns"]:
        cols = list(summary["columns"])
        lines += ["", "| " + " | ".join(cols) + " | average |", "|" + "---|" * (len(cols) + 1),
                  "| " + " | ".join(f"{100 * summary['columns'][c]['rate']:.1f}" for c in cols)
                  + f" | {100 * summary['average']:.1f} |"]
    return "\n".join(lines) + "\n"


def _policy_line(summary: dict) -> str:
    p = summary["identity"]["policy"]
    if p["kind"] == "file":
        return f"{summary['config']['policy']} (sha256 {p['sha256'][:12]})"
    return p.get("name") or p["kind"]


def write_summary(out: Path, summary: dict) -> None:
    """Write DIR/summary.json and DIR/summary.md (each atomically)."""
    write_text_atomic(Path(out) / "summary.json", json.dumps(summary, indent=1, sort_keys=False))
    write_text_atomic(Path(out) / "summary.md", format_markdown(summary))
