"""The write-ups, rebuilt from the finished stages only (never typed by hand).

For each experiment asked for in a folder: `<name>.md` (the paper's layout, each cell our rate with
its 95 % Wilson interval and the paper's number, the significant differences, and how it was
produced: preset, seeds, episodes per cell, corpus sizes, wall time per stage, machine), `<name>.csv`
and `<name>.json` with the same numbers, and the figures as PNG. Cells whose evaluations are not done
yet read "-", so a partial run has a partial write-up.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from assets.files import write_json_atomic
from experiments import paper, stats
from experiments import plan as P
from experiments.folder import folder_state, folder_versions, requested
from experiments.provenance import provenance, provenance_markdown
from experiments.stages import StageStore, episode_records
from tacsim.plain import to_plain

N_BOOT = 2000
ALPHA = 0.05
MIN_BOOTSTRAP_EPISODES = 5  # pooled episodes a column needs before a bootstrap interval is given


# -- reading finished stages ---------------------------------------------------------------------
def _furthest_phase(rec: dict) -> int:
    """Index in tasks.base.PHASES of the furthest phase an episode reached (an aligned episode counts as
    having reached alignment even if its phase log moved on)."""
    from tasks.base import PHASES

    got = [PHASES.index(p) for p in rec.get("phases_reached", {}) if p in PHASES]
    if rec.get("success"):
        got.append(PHASES.index("success"))
    if rec.get("aligned"):
        got.append(PHASES.index("alignment"))
    return max(got, default=0)


def _outcome(rec: dict, outcome: str) -> int:
    return int(bool(rec.get(outcome)))


def success_test(rec: dict) -> int:
    """The success test an episode was judged by (tasks.outcome.SUCCESS_TEST_VERSION; records from before it
    was stored were judged by test 1)."""
    return int(rec.get("success_test", 1))


def table_success_test(store: StageStore, planner: P.Planner, table: paper.Table, seeds: int) -> int | None:
    """The success test a table reports: the newest among its stored evaluations (None: none done). Episodes
    judged by another test are left out of it, never pooled (issue 29: drops counted as successes before)."""
    found = set()
    for m in table.methods:
        for s in P.seed_list(seeds):
            for c in table.cells:
                if c.task in planner.cfg.tasks:
                    found |= {success_test(r) for r in episode_records(store, planner.evaluation(m, s, c.task, c.suite))
                              or []}
    return max(found, default=None)


def table_data(store: StageStore, planner: P.Planner, table: paper.Table, seeds: int) -> dict:
    """{method: {"cells": {column: [0/1 array per done seed]}, "stages": [Stage...], "other_test_episodes": n}}
    for one table; only episodes judged by the table's success test (``table_success_test``) are counted."""
    test = table_success_test(store, planner, table, seeds)
    out = {}
    for m in table.methods:
        cells = {c.name: [] for c in table.cells}
        used, failures, reached, closest = [], {}, {}, {}
        other = 0
        for s in P.seed_list(seeds):
            for c in table.cells:
                if c.task not in planner.cfg.tasks:
                    continue
                st = planner.evaluation(m, s, c.task, c.suite)
                used.append(st)
                recs = episode_records(store, st)
                if recs is not None:
                    kept = [r for r in recs if success_test(r) == test]
                    other += len(recs) - len(kept) if st.key not in {u.key for u in used[:-1]} else 0
                    recs = kept
                if recs:
                    cells[c.name].append(np.array([_outcome(r, c.outcome) for r in recs], int))
                    if st.key not in {u.key for u in used[:-1]}:  # A and I share an evaluation: count it once
                        where = reached.setdefault(f"{c.task}|{c.suite}", [])
                        for r in recs:
                            where.append(_furthest_phase(r))
                            if r.get("lateral_error_mm_per_step"):
                                closest.setdefault(f"{c.task}|{c.suite}", []).append(
                                    min(r["lateral_error_mm_per_step"]))
                            if not r.get("success"):
                                why = r.get("failure") or "unknown"
                                failures[why] = failures.get(why, 0) + 1
        out[m] = {"cells": cells, "stages": used, "failures": failures, "reached": reached, "closest": closest,
                  "success_test": test, "other_test_episodes": other}
    return out


def success_test_markdown(test: int | None, other: int) -> list[str]:
    """What the reader must know about the success test behind a table (empty when it is today's)."""
    from tasks.outcome import SUCCESS_TEST_VERSION
    lines = []
    if test is not None and test != SUCCESS_TEST_VERSION:
        lines += [f"**Made under an older success test** (test {test}; today's is {SUCCESS_TEST_VERSION}, "
                  "tasks/outcome.py): a part let go that fell into place counted as a success, PegTransfer's "
                  "target post could not be seen, and a dropped ring read as released. These numbers are not "
                  "comparable with tables made since; re-run into a new --out.", ""]
    if other:
        lines += [f"{other} stored evaluation episodes were judged by another success test and are left out "
                  "(not pooled with these).", ""]
    return lines


# -- numbers of a table ----------------------------------------------------------------------------
def _replicates(table: paper.Table, cells: dict, rng: np.random.Generator) -> dict:
    """Bootstrap replicates of every column rate and of the average: seeds resampled, then episodes
    within a seed; the columns of one task (A and I) resampled together, as they are the same episodes.
    Only for columns with at least MIN_BOOTSTRAP_EPISODES pooled episodes: below that a bootstrap
    interval is degenerate (one episode resamples to itself) and none is given."""
    by_task: dict[str, list[str]] = {}
    for c in table.cells:
        by_task.setdefault(c.task + "|" + c.suite, []).append(c.name)
    reps: dict[str, np.ndarray] = {}
    for key, cols in by_task.items():
        if not all(cells[c] for c in cols) or sum(len(a) for a in cells[cols[0]]) < MIN_BOOTSTRAP_EPISODES:
            continue
        groups = [np.stack(arrs, 1) for arrs in zip(*(cells[c] for c in cols))]
        r = np.empty((N_BOOT, len(cols)))
        for b in range(N_BOOT):
            pick = rng.integers(0, len(groups), len(groups)) if len(groups) > 1 else [0]
            rows = [groups[i][rng.integers(0, len(groups[i]), len(groups[i]))] for i in pick]
            r[b] = np.concatenate(rows).mean(0)
        for j, c in enumerate(cols):
            reps[c] = r[:, j]
    if table.average and all(c in reps for c in table.average_of):
        reps[table.average] = np.mean([reps[c] for c in table.average_of], 0)
    return reps


def table_numbers(table: paper.Table, data: dict) -> dict:
    """Rates, intervals, the paper's numbers and the significant differences of a table."""
    rows, reps = {}, {}
    for mi, m in enumerate(table.methods):
        cells = data[m]["cells"]
        reps[m] = _replicates(table, cells, np.random.default_rng(1000 + mi))
        row = {}
        for c in table.cells:
            arr = np.concatenate(cells[c.name]) if cells[c.name] else np.zeros(0, int)
            k, n = int(arr.sum()), int(len(arr))
            rate, lo, hi = stats.wilson(k, n)
            row[c.name] = {"k": k, "n": n, "seeds": len(cells[c.name]), "rate": rate, "lo": lo, "hi": hi,
                           "paper": table.paper.get(m, {}).get(c.name)}
        if table.average:
            parts = [row[c] for c in table.average_of]
            if all(p["n"] for p in parts):
                rate = float(np.mean([p["rate"] for p in parts]))
                lo, hi = (np.percentile(reps[m][table.average], [2.5, 97.5]) if table.average in reps[m] else (math.nan,) * 2)
            else:
                rate, lo, hi = math.nan, math.nan, math.nan
            row[table.average] = {"k": None, "n": sum(p["n"] for p in parts), "rate": rate, "lo": float(lo),
                                  "hi": float(hi), "paper": table.paper.get(m, {}).get(table.average)}
        rows[m] = row
    return {"rows": rows, "comparisons": comparisons(table, rows, reps, data)}


def comparisons(table: paper.Table, rows: dict, reps: dict, data: dict) -> list[dict]:
    """The paper's method (restacvla, else the table's last row) against every other, per column and on
    the average: Fisher's exact test on the pooled episodes of a column; for the average a permutation
    test (method labels shuffled among the pooled episodes of each task, A and I of an episode kept
    together). Holm's correction over the whole table. The interval of a difference is from the
    bootstrap replicates of each method (independent)."""
    ref = paper.FIGURE_METHOD if paper.FIGURE_METHOD in table.methods else table.methods[-1]
    out = []
    for mi, m in enumerate(table.methods):
        if m == ref:
            continue
        for col in table.columns:
            a, b = rows[ref][col], rows[m][col]
            if not a["n"] or not b["n"] or math.isnan(a["rate"]) or math.isnan(b["rate"]):
                continue
            ra, rb = reps[ref].get(col), reps[m].get(col)
            lo, hi = (float(x) for x in np.percentile(ra - rb, [2.5, 97.5])) if ra is not None and rb is not None \
                else (math.nan, math.nan)
            if col == table.average:
                test = "permutation"
                p = stats.permutation_diff(_strata(table, data, ref, m), n_perm=N_BOOT, seed=mi)["p"]
            else:
                test, p = "Fisher exact", stats.fisher_exact(a["k"], a["n"], b["k"], b["n"])
            out.append({"a": ref, "b": m, "column": col, "diff": a["rate"] - b["rate"], "lo": lo, "hi": hi,
                        "test": test, "p": p,
                        "p_two_proportion_z": stats.two_proportion_test(a["k"] or 0, a["n"], b["k"] or 0, b["n"])[1]
                        if col != table.average else None})
    for c, sig in zip(out, stats.holm([c["p"] for c in out], ALPHA)):
        c["significant"] = sig
    return out


def _strata(table: paper.Table, data: dict, a: str, b: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per task x suite of the average: (episodes x columns) outcomes of methods a and b, seeds pooled."""
    out = []
    groups: dict[tuple, list[str]] = {}
    for c in table.cells:
        if c.name in table.average_of:
            groups.setdefault((c.task, c.suite), []).append(c.name)
    for cols in groups.values():
        mats = []
        for m in (a, b):
            cells = data[m]["cells"]
            mats.append(np.stack([np.concatenate(cells[c]) for c in cols], 1) if all(cells[c] for c in cols)
                        else np.zeros((0, len(cols))))
        out.append(tuple(mats))
    return out


def alignment_drops(table: paper.Table, data: dict) -> list[dict]:
    """Per method and two-phase task: aligned (A) against succeeded (I) on the same episodes, with the
    exact McNemar test on the episodes that count for one and not the other; Holm over the table."""
    pairs = [(a, i) for a in table.cells for i in table.cells
             if a.outcome == "aligned" and i.outcome == "success" and (a.task, a.suite) == (i.task, i.suite)]
    out = []
    for m in table.methods:
        cells = data[m]["cells"]
        for a, i in pairs:
            if not cells[a.name]:
                continue
            A, I = np.concatenate(cells[a.name]), np.concatenate(cells[i.name])
            b, c = int(((A == 1) & (I == 0)).sum()), int(((A == 0) & (I == 1)).sum())
            out.append({"method": m, "task": a.task, "A": float(A.mean()), "I": float(I.mean()), "n": int(len(A)),
                        "aligned_not_done": b, "done_not_aligned": c, "p": stats.mcnemar_exact(b, c)})
    for d, sig in zip(out, stats.holm([d["p"] for d in out], ALPHA)):
        d["significant"] = sig
    return out


def drops_markdown(drops: list[dict]) -> list[str]:
    if not drops:
        return []
    lines = ["## From alignment (A) to interaction (I)", "",
             "The same episodes scored twice; p: exact McNemar test on the episodes aligned but not completed "
             "against completed but not aligned, Holm-corrected over the table.", "",
             "| Method | task | A | I | A - I | episodes | p | significant |", "|---|---|---|---|---|---|---|---|"]
    for d in drops:
        lines.append(f"| `{d['method']}` | {d['task'].split('/')[-1]} | {_pct(d['A'])} | {_pct(d['I'])} | "
                     f"{100 * (d['A'] - d['I']):+.1f} | {d['n']} | {d['p']:.3g} | {'yes' if d['significant'] else 'no'} |")
    return lines


def progress_rows(table: paper.Table, data: dict) -> list[dict]:
    """Per method and evaluated (task, suite): the share of episodes that reached each phase at least.
    Success rates near 0 still separate methods that get further (into contact, to alignment)."""
    from tasks.base import PHASES

    out = []
    for m in table.methods:
        for where, furthest in data[m]["reached"].items():
            task, suite = where.split("|")
            f = np.asarray(furthest)
            near = data[m].get("closest", {}).get(where)
            out.append({"method": m, "task": task, "suite": suite, "episodes": int(len(f)),
                        "reached": {p: float((f >= i).mean()) for i, p in enumerate(PHASES) if i > 0},
                        # The median over episodes of the part's closest approach to the target's axis (mm);
                        # None where the task reports no lateral error or the records predate it.
                        "closest_mm": None if not near else float(np.median(near))})
    return out


def progress_markdown(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    from tasks.base import PHASES

    shown = PHASES[1:]
    lines = ["## How far the episodes got", "",
             "Share of episodes (%) that reached each phase at least once (tasks.base phases; seeds pooled), from "
             "episodes.jsonl `phases_reached`. Closest: the median over episodes of the held part's smallest "
             "distance from the target's axis (mm, `lateral_error_mm_per_step`; - where the task has none).", "",
             "| Method | task | suite | episodes | " + " | ".join(shown) + " | closest (mm) |",
             "|---|---|---|---|" + "---|" * len(shown) + "---|"]
    for r in rows:
        near = r.get("closest_mm")
        lines.append(f"| `{r['method']}` | {r['task'].split('/')[-1]} | {r['suite']} | {r['episodes']} | "
                     + " | ".join(_pct(r["reached"][p]) for p in shown) + f" | {'-' if near is None else f'{near:.1f}'} |")
    return lines


def fit_rows(store: StageStore, table: paper.Table, data: dict) -> list[dict]:
    """Per method and seed: the trained policy's action error on its held-out demonstration frames against
    predicting the mean action (policy stage results). A ratio near 1 is a policy that learned little
    beyond the average motion, whatever the closed loop then shows."""
    out, seen = [], set()
    for m in table.methods:
        for st in data[m]["stages"]:
            pol = st.dep("policy")
            if pol.key in seen:
                continue
            seen.add(pol.key)
            rec = store.record(pol)
            if rec is None:
                continue
            r = rec.get("result", {})
            mse, base = r.get("val_action_mse"), r.get("val_action_mse_mean_baseline")
            out.append({"method": m, "seed": pol.inputs["seed"], "steps": pol.inputs["steps"], "val_action_mse": mse,
                        "mean_action_mse": base, "ratio": None if not mse or not base else mse / base,
                        "val_frames": r.get("val_frames"), "train_seconds": rec["seconds"]})
    return out


def fit_markdown(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["## How well each policy fits held-out demonstrations", "",
             "Action MSE (normalised actions) on the demonstration frames held out of training, against always "
             "predicting the mean action; ratio = policy / mean (1 = learned nothing beyond the average motion).", "",
             "| Method | seed | steps | held-out MSE | mean-action MSE | ratio | frames | training time |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(f"| `{r['method']}` | {r['seed']} | {r['steps']} | {_f4(r['val_action_mse'])} | "
                     f"{_f4(r['mean_action_mse'])} | {ratio} | {r['val_frames'] or '-'} | "
                     f"{r['train_seconds'] / 60:.1f} min |")
    return lines


def _f4(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def failures_markdown(failures: dict, evaluated: set | None = None) -> list[str]:
    """How the failed episodes of each method ended (policy.eval's `failure`: timeout, force_limit, ...)."""
    reasons = sorted({r for f in failures.values() for r in f})
    if not reasons:
        return []
    lines = ["## How the failed episodes ended", "",
             "Counts over this table's evaluations (episodes.jsonl `failure`; an episode is counted once even "
             "where it fills an A and an I column).", "",
             "| Method | " + " | ".join(reasons) + " |", "|---|" + "---|" * len(reasons)]
    for m, f in failures.items():
        if evaluated is not None and m not in evaluated:  # not run yet: no row of zeros that reads as data
            continue
        lines.append(f"| `{m}` | " + " | ".join(str(f.get(r, 0)) for r in reasons) + " |")
    return lines


# -- text ----------------------------------------------------------------------------------------
def _pct(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}"


def _cell_text(c: dict) -> str:
    paper_v = "-" if c["paper"] is None else f"{c['paper']:.1f}"
    if not c["n"] or math.isnan(c["rate"]):
        return f"- ({paper_v})"
    if math.isnan(c["lo"]):
        return f"{_pct(c['rate'])} ({paper_v})"
    return f"{_pct(c['rate'])} [{_pct(c['lo'])}, {_pct(c['hi'])}] ({paper_v})"


def table_markdown(table: paper.Table, nums: dict) -> list[str]:
    cols = table.columns
    lines = ["| Method | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for m in table.methods:
        lines.append(f"| {paper.METHOD_LABELS[m]} (`{m}`) | " + " | ".join(_cell_text(nums["rows"][m][c]) for c in cols) + " |")
    return lines


def comparison_markdown(nums: dict) -> list[str]:
    comps = nums["comparisons"]
    if not comps:
        return ["No comparison yet (cells missing)."]
    sig = [c for c in comps if c["significant"]]
    head = (f"{len(comps)} comparisons of `{comps[0]['a']}` with the other methods (columns: Fisher's exact test on "
            f"the pooled episodes of all seeds; average: a permutation test, {N_BOOT} shuffles of the method labels "
            f"among each task's pooled episodes), Holm-corrected at a family-wise {ALPHA:.0%}. Intervals of a "
            "difference: 95 %, bootstrap over seeds and episodes.")
    lines = [head, ""]
    if not sig:
        lines.append("**No difference is significant** at this sample size: the table's ordering of methods is "
                     "within noise.")
    else:
        lines.append("Significant differences (points, 95 % bootstrap interval of the difference):")
        lines += [f"- `{c['a']}` - `{c['b']}` on {c['column']}: {100 * c['diff']:+.1f}"
                  + ("" if math.isnan(c["lo"]) else f" [{100 * c['lo']:+.1f}, {100 * c['hi']:+.1f}]")
                  + f", p = {c['p']:.3g} ({c['test']})" for c in sig]
        lines.append(f"\nThe other {len(comps) - len(sig)} differences are not significant.")
    return lines


# -- the writers ---------------------------------------------------------------------------------
def write_table(root: Path, store: StageStore, marker: dict, planner: P.Planner, name: str, seeds: int) -> list[str]:
    table = paper.TABLES[name]
    data = table_data(store, planner, table, seeds)
    nums = table_numbers(table, data)
    stages = P.plan(name, planner.cfg, seeds, planner.versions)
    prov = provenance(store, marker, stages, planner, seeds)
    md = [f"# {table.title}", "",
          "Each cell: our success rate in sim (%), its 95 % Wilson interval over the pooled evaluation episodes of "
          "all seeds, and the paper's number in parentheses. \"-\": not run yet (or no paper value). The average's "
          f"interval is a bootstrap over seeds, then episodes (given from {MIN_BOOTSTRAP_EPISODES} episodes a cell).", ""]
    first = next(iter(data.values()), {})
    md += success_test_markdown(first.get("success_test"), sum(d["other_test_episodes"] for d in data.values()))
    nums["success_test"] = first.get("success_test")
    md += table_markdown(table, nums)
    md += ["", table.note, "", "## Which differences are significant", ""] + comparison_markdown(nums)
    drops = alignment_drops(table, data)
    nums["alignment_drops"] = drops
    md += ([""] + drops_markdown(drops) if drops else [])
    nums["failures"] = {m: data[m]["failures"] for m in table.methods}
    md += [""] + failures_markdown(nums["failures"], {m for m in table.methods if data[m]["reached"]})
    nums["progress"] = progress_rows(table, data)
    md += [""] + progress_markdown(nums["progress"])
    nums["fit"] = fit_rows(store, table, data)
    md += [""] + fit_markdown(nums["fit"])
    md += [""] + provenance_markdown(prov)
    (root / f"{name}.md").write_text("\n".join(md) + "\n")
    with open(root / f"{name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["table", "method", "column", "k", "n", "seeds", "rate", "lo", "hi", "paper"])
        for m in table.methods:
            for col in table.columns:
                c = nums["rows"][m][col]
                w.writerow([name, m, col, c["k"], c["n"], c.get("seeds", ""), _num(c["rate"]), _num(c["lo"]),
                            _num(c["hi"]), "" if c["paper"] is None else c["paper"]])
    write_json_atomic(root / f"{name}.json", to_plain({"table": name, "columns": list(table.columns),
                                                 "methods": list(table.methods), **nums, "provenance": prov}))
    return [f"{name}.md", f"{name}.csv", f"{name}.json"]


def _num(x):
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4f}"


def write_reports(root: str | Path) -> list[str]:
    """Every write-up of the folder's experiments, from what is done."""
    from experiments import figures

    root, marker, cfg = folder_state(root)
    store = StageStore(root)
    planner = P.Planner(cfg, folder_versions(marker))
    written = []
    req = requested(marker)
    for name, seeds in req.items():
        if name in paper.TABLES:
            written += write_table(root, store, marker, planner, name, seeds)
        elif name == "fig-primitives":
            written += figures.write_primitives(root, store, marker, planner, seeds)
        elif name == "fig-gate":
            written += figures.write_gate(root, store, marker, planner, seeds)
    if "all" in marker["experiments"]:
        lines = ["# All experiments", "", f"Preset `{marker['preset']}`. Rebuilt by `tacsim experiment report` "
                 "from the stored stages.", ""]
        lines += [f"- [{n}]({n}.md)" for n in P.EXPERIMENTS if n in req]
        from experiments.findings import write_findings

        written += write_findings(root)
        lines += ["- [findings](findings.md): the paper's claims, point by point"]
        (root / "all.md").write_text("\n".join(lines) + "\n")
        written.append("all.md")
    return written
