"""The paper's claims, checked point by point against the measured write-ups (`findings.md`).

Issue 15 asks five questions of a run: does vision only drop from alignment (A) to interaction (I);
does ResTacVLA beat T-UniT and T-ResNet; do the ablations hurt; does the gate stay low in free space
and rise in contact; is the grasp-perturbation gap as in Table III. Each answer here is read from the
tables' JSON (rates, Wilson intervals, the Holm-corrected tests) and the gate figure's JSON, beside the
paper's number, with a verdict in a fixed vocabulary, so a reader sees at once where sim agrees and
where it does not. Nothing here is typed by hand: the explanation of a disagreement belongs in the
prose around it (RESULTS.md), citing these numbers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from assets.files import write_json_atomic
from experiments import paper

# What a table needs before it can say anything: the best method above this, the worst below 1 - it.
SEPARATION_FLOOR = 0.05


def _load(root: Path, name: str) -> dict | None:
    p = root / f"{name}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def _pct(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f} %"


def _cell(row: dict) -> str:
    if not row or not row.get("n") or row.get("rate") is None:
        return "not run"
    iv = "" if row.get("lo") is None else f" [{100 * row['lo']:.1f}, {100 * row['hi']:.1f}]"
    k = f", {row['k']}/{row['n']}" if row.get("k") is not None else ""
    return f"{_pct(row['rate'])}{iv}{k}"


def _verdict(diff: float | None, paper_diff: float | None, significant: bool | None) -> str:
    """How a measured difference (a - b, rates) stands to the paper's (points)."""
    if diff is None or (isinstance(diff, float) and math.isnan(diff)):
        return "not run yet"
    sign_paper = 0 if not paper_diff else (1 if paper_diff > 0 else -1)
    sign = 0 if abs(diff) < 1e-12 else (1 if diff > 0 else -1)
    if sign == 0:
        return "no difference measured"
    same = sign == sign_paper or sign_paper == 0
    if significant:
        return "agrees (significant)" if same else "disagrees (significant, opposite direction)"
    return "same direction, not significant" if same else "opposite direction, not significant"


def _comparison(t: dict, a: str, b: str, col: str) -> dict | None:
    for c in t.get("comparisons", []):
        if c["a"] == a and c["b"] == b and c["column"] == col:
            return c
    return None


def _method_vs(t: dict | None, name: str, a: str, others: tuple[str, ...], col: str, claim: str) -> list[dict]:
    out = []
    for b in others:
        if t is None or a not in t["rows"] or b not in t["rows"]:
            out.append({"claim": claim, "what": f"{a} vs {b}, {name} {col}", "verdict": "not run yet"})
            continue
        ra, rb = t["rows"][a][col], t["rows"][b][col]
        pa, pb = ra.get("paper"), rb.get("paper")
        pdiff = None if pa is None or pb is None else pa - pb
        c = _comparison(t, a, b, col)
        diff = None if c is None else c["diff"]
        out.append({"claim": claim, "what": f"`{a}` vs `{b}`, {name} {col}",
                    "paper": "-" if pdiff is None else f"{pa:.1f} vs {pb:.1f} ({pdiff:+.1f} points)",
                    "measured": f"{_cell(ra)} vs {_cell(rb)}" + (
                        "" if c is None else f"; difference {100 * c['diff']:+.1f} points, p = {c['p']:.3g} "
                        f"({c['test']}, Holm {'significant' if c['significant'] else 'not significant'})"),
                    "verdict": _verdict(diff, pdiff, None if c is None else c["significant"])})
    return out


def _alignment(t1: dict | None) -> list[dict]:
    claim = "Vision only drops from alignment (A) to interaction (I)"
    out = []
    drops = {d["task"]: d for d in (t1 or {}).get("alignment_drops", []) if d["method"] == "vla"}
    for task, short in ((paper.LIGHTBULB, "Lightbulb"), (paper.PLUG, "Plug"), (paper.PEG, "Peg")):
        pa, pi = paper.TABLE1.paper["vla"][f"{short}-A"], paper.TABLE1.paper["vla"][f"{short}-I"]
        d = drops.get(task)
        if d is None:
            out.append({"claim": claim, "what": f"`vla` {short}", "verdict": "not run yet"})
            continue
        out.append({"claim": claim, "what": f"`vla` {short}: A vs I",
                    "paper": f"{pa:.1f} vs {pi:.1f} ({pa - pi:+.1f} points)",
                    "measured": f"{_pct(d['A'])} vs {_pct(d['I'])} over {d['n']} episodes ({d['aligned_not_done']} "
                                f"aligned but not completed); McNemar p = {d['p']:.3g}, Holm "
                                f"{'significant' if d['significant'] else 'not significant'}",
                    "verdict": _verdict(d["A"] - d["I"], pa - pi, d["significant"])})
    return out


def _gate(g: dict | None) -> list[dict]:
    claim = "The gate stays low in free space and rises in contact"
    by = (g or {}).get("gate_by_phase")
    if not by:
        return [{"claim": claim, "what": "g_t by phase", "verdict": "not run yet"}]
    free = [by[p] for p in paper.GATE_FREE_PHASES if p in by]
    contact = [by[p] for p in paper.GATE_CONTACT_PHASES if p in by]
    if not free or not contact:
        return [{"claim": claim, "what": "g_t by phase", "measured": "phases reached: " + ", ".join(by),
                 "verdict": "not measurable (no episode reached both free space and contact)"}]
    measured = "; ".join(f"{p} {v['mean']:.3f} [{v['lo']:.3f}, {v['hi']:.3f}] ({v['episodes']} episodes)"
                         for p, v in by.items())
    r = g.get("contact_free_ratio")
    if r:  # the episodes that reached both, paired; "disagrees" only where the interval lies below 1 (the legend)
        head = (f"free space {r['free']:.3f}, contact {r['contact']:.3f}: {r['ratio']:.2f}x [{r['lo']:.2f}, "
                f"{r['hi']:.2f}] over {r['episodes']} episodes")
        verdict = ("agrees (the ratio's interval lies above 1)" if r["lo"] > 1.0 else
                   "disagrees (lower in contact: the ratio's interval lies below 1)" if r["hi"] < 1.0 else
                   "same direction, the ratio's interval reaches 1" if r["contact"] > r["free"] else
                   "no rise measured (the ratio's interval reaches 1)")
    else:  # a write-up from before the ratio: the phases' means and intervals
        fm, cm = (sum(v["mean"] for v in vs) / len(vs) for vs in (free, contact))
        head = f"free space {fm:.3f}, contact {cm:.3f}"
        if cm > fm:
            above = min(v["lo"] for v in contact) > max(v["hi"] for v in free)
            verdict = ("agrees (the contact phases' intervals lie above free space's)" if above else
                       "same direction, intervals overlap")
        else:
            verdict = "disagrees (not higher in contact)"
    return [{"claim": claim, "what": f"`{paper.FIGURE_METHOD}` g_t by phase on {paper.GATE_TASK.split('/')[-1]}",
             "paper": "near 0 in approach and pre-contact, rising through alignment and screwing",
             "measured": f"{head}; " + measured, "verdict": verdict}]


def _primitives(f: dict | None) -> list[dict]:
    claim = "Free space mixes across tasks; contact separates them onto more codes"
    if not f or "knn_task_purity" not in f:
        return [{"claim": claim, "what": "t-SNE of h", "verdict": "not run yet"}]
    pur, chance, m = f["knn_task_purity"], f["knn_chance"], f.get("cmp_metrics", {})
    rows = [{"claim": claim, "what": "same-task share of 10 nearest neighbours in h",
             "paper": "free-space frames of all tasks in one cluster, contact frames by task",
             "measured": f"contact {pur['contact']:.3f}, free space {pur['free']:.3f} (chance {chance:.3f})",
             "verdict": "agrees" if pur["contact"] > chance + 0.2 and pur["free"] < chance + 0.1 else
             ("partly: contact separates by task, free space does not mix" if pur["contact"] > chance + 0.2
              else "disagrees: contact does not separate by task")}]
    if "perplexity_contact" in m:
        rows.append({"claim": claim, "what": "codes used / perplexity, contact vs free space",
                     "paper": "free space collapses onto few codes",
                     "measured": f"{m['codes_used_contact']} / {m['perplexity_contact']:.2f} vs "
                                 f"{m['codes_used_free']} / {m['perplexity_free']:.2f}",
                     "verdict": "agrees" if m["perplexity_free"] * 1.3 < m["perplexity_contact"] else
                     ("same direction, weak (under 1.3x)" if m["perplexity_free"] < m["perplexity_contact"]
                      else "disagrees")})
    return rows


def _separation(t: dict | None, name: str, col: str) -> list[dict]:
    if t is None:
        return []
    rates = {m: r[col]["rate"] for m, r in t["rows"].items() if r.get(col, {}).get("rate") is not None}
    if len(rates) < len(t["rows"]):
        return []
    best, worst = max(rates, key=rates.get), min(rates, key=rates.get)
    if rates[best] < SEPARATION_FLOOR:
        verdict = f"separates nothing: every method is below {SEPARATION_FLOOR:.0%}"
    elif rates[worst] > 1 - SEPARATION_FLOOR:
        verdict = f"separates nothing: every method is above {1 - SEPARATION_FLOOR:.0%}"
    else:
        verdict = "can separate methods (best above the floor, worst below the ceiling)"
    return [{"claim": f"{name} separates the methods", "what": f"{name} {col}: best and worst",
             "measured": f"best `{best}` {_pct(rates[best])}, worst `{worst}` {_pct(rates[worst])}",
             "verdict": verdict}]


def _flat_columns(t: dict | None, name: str, table=None) -> list[dict]:
    """Issue 31, requirement 4: a column where every method scores 0 % (or 100 %) separates nothing. One row
    per such column, with the scripted expert's rate on the same draws (the task is doable where it succeeds)
    and, for `table`'s (experiments.paper.Table) cells, how close the methods' parts came to the target's axis
    (the table's progress rows: the median over episodes of each one's closest approach), which is what bounds
    a 0 % column of an alignment task."""
    if t is None:
        return []
    out = []
    ref = (t.get("reference") or {})
    cells_by_name = {c.name: c for c in table.cells} if table is not None else {}
    for col in [c for c in t["columns"] if c != "Avg"]:
        cells = [r.get(col, {}) for r in t["rows"].values()]
        if not cells or any(c.get("rate") is None for c in cells):
            continue
        if all(c["k"] == 0 for c in cells):
            flat = "0 %"
        elif all(c["k"] == c["n"] for c in cells):
            flat = "100 %"
        else:
            continue
        e = ref.get(col, {})
        expert = f"; the scripted expert {_pct(e['rate'])}" if e.get("rate") is not None else ""
        counts = ", ".join(f"{c['k']}/{c['n']}" for c in cells)
        cell = cells_by_name.get(col)
        near = sorted(p["closest_mm"] for p in t.get("progress", []) if cell is not None and p.get("closest_mm")
                      is not None and p["task"] == cell.task and p["suite"] == cell.suite and p["method"] in t["rows"])
        closest = (f"; the methods' closest approach to the target's axis {near[0]:.1f}-{near[-1]:.1f} mm (median of "
                   "each method's episodes)") if near and flat == "0 %" else ""
        out.append({"claim": f"{name}: columns that separate nothing", "what": f"{name} {col}",
                    "measured": f"every method {flat} ({counts}){expert}{closest}",
                    "verdict": f"separates nothing: every method at {flat}"})
    return out


def findings(root: str | Path) -> list[dict]:
    """Every claim's rows from the write-ups present in `root` (missing ones read "not run yet")."""
    root = Path(root)
    t1, t2, t3, g, f = (_load(root, n) for n in ("table1", "table2", "table3", "fig-gate", "fig-primitives"))
    rows = _separation(t1, "Table I", "Avg") + _separation(t2, "Table II", "Avg")
    rows += (_flat_columns(t1, "Table I", paper.TABLE1) + _flat_columns(t2, "Table II", paper.TABLE2)
             + _flat_columns(t3, "Table III", paper.TABLE3))
    rows += _alignment(t1)
    rows += _method_vs(t1, "Table I", "restacvla", ("vla-tunit", "vla-tresnet", "vla"), "Avg",
                       "ResTacVLA beats T-UniT, T-ResNet (and vision only)")
    rows += _method_vs(t2, "Table II", "restacvla", ("restacvla-novq", "restacvla-nogate", "vla"), "Avg",
                       "Each ablation hurts")
    rows += _gate(g)
    rows += _primitives(f)
    rows += _method_vs(t3, "Table III", "restacvla", ("vla-tunit", "vla"), "Grasp",
                       "Under grasp perturbation ResTacVLA keeps its lead")
    return rows


def write_findings(root: str | Path) -> list[str]:
    root = Path(root)
    rows = findings(root)
    md = ["# The paper's claims, point by point", "",
          "Read from this folder's write-ups (table1-3.json, fig-gate.json) by `tacsim experiment report`. Verdicts: "
          "*agrees (significant)* = same direction as the paper and significant after the table's Holm correction; "
          "*same direction, not significant* = the sample cannot tell; *disagrees* = significant the other way. "
          "Rates: ours with the 95 % Wilson interval and counts.", ""]
    claim = None
    for r in rows:
        if r["claim"] != claim:
            claim = r["claim"]
            md += ["", f"## {claim}", "", "| what | paper | measured | verdict |", "|---|---|---|---|"]
        md.append(f"| {r['what']} | {r.get('paper', '-')} | {r.get('measured', '-')} | **{r['verdict']}** |")
    (root / "findings.md").write_text("\n".join(md) + "\n")
    write_json_atomic(root / "findings.json", {"findings": rows})
    return ["findings.md", "findings.json"]
