"""Reading the finished stages of an experiment folder: which success test a table reports, every
method's per-cell outcomes (0/1 per episode, one array per done seed) with how far its episodes got and
how they failed, and each trained policy's held-out fit."""

from __future__ import annotations

import numpy as np

from experiments import paper
from experiments import plan as P
from experiments.stages import StageStore, episode_records
from experiments.thinning import closest_lateral_mm, contact_force_median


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
    for m in table.methods + (paper.REFERENCE,):
        for s in P.seed_list(seeds):
            for c in table.cells:
                if c.task in planner.cfg.tasks:
                    found |= {success_test(r) for r in episode_records(store, planner.evaluation(m, s, c.task, c.suite))
                              or []}
    return max(found, default=None)


def table_data(store: StageStore, planner: P.Planner, table: paper.Table, seeds: int) -> dict:
    """{method: {"cells": {column: [0/1 array per done seed]}, "stages": [Stage...], "other_test_episodes": n,
    ...}} for one table's methods and its reference row (paper.REFERENCE, the scripted expert on the same draws);
    only episodes judged by the table's success test (``table_success_test``) are counted. Per evaluated
    "task|suite": the furthest phase (`reached`), the closest approach (`closest`) and the median part force in
    contact (`force`, N, episodes with contact) of each episode."""
    test = table_success_test(store, planner, table, seeds)
    out = {}
    for m in table.methods + (paper.REFERENCE,):
        cells = {c.name: [] for c in table.cells}
        used, failures, reached, closest, force = [], {}, {}, {}, {}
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
                            near = closest_lateral_mm(r)
                            if near is not None:
                                closest.setdefault(f"{c.task}|{c.suite}", []).append(near)
                            pressed = contact_force_median(r)
                            if pressed is not None:
                                force.setdefault(f"{c.task}|{c.suite}", []).append(pressed)
                            if not r.get("success"):
                                why = r.get("failure") or "unknown"
                                failures[why] = failures.get(why, 0) + 1
        out[m] = {"cells": cells, "stages": used, "failures": failures, "reached": reached, "closest": closest,
                  "force": force, "success_test": test, "other_test_episodes": other}
    return out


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
