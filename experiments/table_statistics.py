"""The numbers of a table: each cell's rate with its Wilson interval, bootstrap intervals of the average,
the significant differences from the paper's method (Fisher, permutation, Holm), the drops from alignment
to interaction (McNemar) and how far each method's episodes got."""

from __future__ import annotations

import math

import numpy as np

from experiments import paper, stats

N_BOOT = 2000
ALPHA = 0.05
MIN_BOOTSTRAP_EPISODES = 5  # pooled episodes a column needs before a bootstrap interval is given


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


def _row(table: paper.Table, m: str, cells: dict, reps: dict) -> dict:
    """One row: each column's pooled rate and Wilson interval, the average with its bootstrap interval."""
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
            lo, hi = (np.percentile(reps[table.average], [2.5, 97.5]) if table.average in reps else (math.nan,) * 2)
        else:
            rate, lo, hi = math.nan, math.nan, math.nan
        row[table.average] = {"k": None, "n": sum(p["n"] for p in parts), "rate": rate, "lo": float(lo),
                              "hi": float(hi), "paper": table.paper.get(m, {}).get(table.average)}
    return row


def table_numbers(table: paper.Table, data: dict) -> dict:
    """Rates, intervals, the paper's numbers and the significant differences of a table; `reference`: the
    scripted expert's row on the same draws (paper.REFERENCE; in no comparison), None where not read."""
    rows, reps = {}, {}
    for mi, m in enumerate(table.methods):
        reps[m] = _replicates(table, data[m]["cells"], np.random.default_rng(1000 + mi))
        rows[m] = _row(table, m, data[m]["cells"], reps[m])
    ref = data.get(paper.REFERENCE)
    reference = None
    if ref is not None:
        reference = _row(table, paper.REFERENCE, ref["cells"],
                         _replicates(table, ref["cells"], np.random.default_rng(999)))
    return {"rows": rows, "reference": reference, "comparisons": comparisons(table, rows, reps, data)}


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


def progress_rows(table: paper.Table, data: dict) -> list[dict]:
    """Per method and evaluated (task, suite): the share of episodes that reached each phase at least.
    Success rates near 0 still separate methods that get further (into contact, to alignment)."""
    from tasks.base import PHASES

    out = []
    for m in [m for m in table.methods + (paper.REFERENCE,) if m in data]:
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


def force_rows(table: paper.Table, data: dict) -> list[dict]:
    """Per evaluated (task, suite) and method: how hard its episodes pressed the held part on the world, the
    median over episodes of each episode's median in-contact force (N), its p90 over episodes, and its ratio to
    the scripted expert's on the same draws (paper.REFERENCE; None until the expert's evaluation is done). Issue
    30's yardstick: a policy that nudges a target it cannot see piles its errors up as force."""
    ref = data.get(paper.REFERENCE, {}).get("force", {})
    out = []
    for m in [m for m in table.methods + (paper.REFERENCE,) if m in data]:
        for where, f in data[m].get("force", {}).items():
            task, suite = where.split("|")
            med = float(np.median(f))
            expert = float(np.median(ref[where])) if ref.get(where) else None
            out.append({"method": m, "task": task, "suite": suite, "episodes": int(len(f)), "median_n": med,
                        "p90_n": float(np.percentile(f, 90)), "expert_median_n": expert,
                        "x_expert": None if not expert else med / expert})
    return out
