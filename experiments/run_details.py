"""The figures RESULTS.md quotes beside an experiment's generated write-ups, read from its stored records.

Each function returns the lines `bench/cpu_run_details.py` prints (its command line names them):

- `episode_endings` reads the nominal evaluations of an exported (or run) experiment folder (Table I's six
  methods unless told otherwise, every seed the folder holds unless `only_seeds` names some): how the episodes
  of each task ended, and how many successes had no gel force left at the success step (let go before it), per
  method; the steps the evaluations ran per seed, and how many of them in contact (gel force); per PegInHole
  episode and seed its first interaction step, its length (the success step where it succeeded), its first step
  with no gel force (the part let go) and its median wrist force over the last 50 steps; and the unadjusted
  Fisher p-values, seeds pooled, of the PegInHole comparisons RESULTS.md names.
- `table1_per_seed` is Table I cell by cell per seed (the write-ups pool them).
- `stage_times` sums the finished stages' recorded seconds by kind, of one seed's plan where `seed` is given (an
  export keeps the first record of a stage that several seeds share, so a later seed's shared stages are timed
  in its own run folder).
- `lost_part_savings` says what ending lost episodes (`eval.end_lost_part`) would have saved in a run folder's
  evaluations made without it, and whether it would have cut a success.
- `compare_runs` sets two run folders' evaluations of the same cells side by side (successes and time), e.g. the
  same trainings evaluated without and with `eval.end_lost_part`.
- `gate_curve` runs a checkpoint's own gate (policy.family.tactile_tokens.ResTacToken.gate) on the log-variance
  at -3..+3 standard deviations of its training frames', the range its input spans.

The stages are found as the report finds them (experiments.plan.Planner).
"""

from __future__ import annotations

import collections
import re
from pathlib import Path

import numpy as np

from experiments import plan as P
from experiments.folder import folder_state, folder_versions, requested
from experiments.paper import TABLE1
from experiments.results_reading import table_data
from experiments.stages import StageStore, episode_records
from experiments.thinning import force_facts

# The PegInHole comparisons RESULTS.md names: each tactile method against vision only.
TOUCH_METHODS = ("vla-tunit", "vla-tresnet", "restacvla")


def _folder(path: str | Path):
    """(store, planner, Table I's seeds) of an experiment folder, read as `tacsim experiment report` reads it."""
    root, marker, cfg = folder_state(path)
    return StageStore(root), P.Planner(cfg, folder_versions(marker)), P.seed_list(requested(marker).get("table1", ()))


def nominal_evaluations(path: str | Path, methods, task: str | None = None, only_seeds=None):
    """Yield (method, training seed, records sorted by episode) per finished nominal evaluation of the methods
    (of only_seeds' training seeds where given; of `task` only where given)."""
    store, planner, seeds = _folder(path)
    for m in methods:
        for s in [s for s in seeds if only_seeds is None or s in only_seeds]:
            for t in ([task] if task else planner.cfg.tasks):
                recs = episode_records(store, planner.evaluation(m, s, t, "nominal"))
                if recs:
                    yield m, s, sorted(recs, key=lambda r: r["episode"])


def episode_endings(path: str | Path, methods=TABLE1.methods, only_seeds=None) -> list[str]:
    """How the nominal evaluations' episodes ended, PegInHole episode by episode, and the Fisher p-values."""
    from experiments.stats import fisher_exact
    out = []
    ends = collections.defaultdict(collections.Counter)
    # A success whose gel reads no force at the success step was let go before it (the part fell the rest of the
    # way); the task's success test counts it, so this says how much of each count rests on such drops.
    held = collections.defaultdict(lambda: [0, 0])           # (task, method) -> [held at success, successes]
    work = collections.defaultdict(lambda: [0, 0])           # seed -> [steps, steps with gel force]
    for method, seed, recs in nominal_evaluations(path, methods, only_seeds=only_seeds):
        for r in recs:
            task = r["task"].split("/")[-1]
            ends[task][r["failure"] or "success"] += 1
            facts = force_facts(r)
            if r["success"]:
                held[task, method][0] += facts["gel_final_n"] > 0
                held[task, method][1] += 1
            work[seed][0] += r["steps"]
            work[seed][1] += facts["gel_steps"]
    for task, c in sorted(ends.items()):
        out.append(f"{task}: " + ", ".join(f"{k} {v}" for k, v in c.most_common()))
    for task in sorted({t for t, _ in held}):
        got = {m: held[task, m] for m in methods if (task, m) in held}
        out.append(f"{task} successes with no gel force at the success step: "
                   f"{sum(n - h for h, n in got.values())} of {sum(n for _, n in got.values())}; held per method: "
                   + ", ".join(f"{m} {h}/{n}" for m, (h, n) in got.items()))
    out.append("evaluation steps per seed (all, with gel force): "
               + ", ".join(f"seed {s} {a}, {c}" for s, (a, c) in sorted(work.items())))
    peg = collections.defaultdict(list)
    for method, seed, recs in nominal_evaluations(path, methods, "tacsim/PegInHole-v0", only_seeds):
        peg[method] += recs
        out.append(f"\nPegInHole, {method} seed {seed}: episode success aligned failure steps interaction-step "
                   "first-no-gel-force median-F/T-force-last-50-steps-N")
        for r in recs:
            facts = force_facts(r)
            out.append(f"  {r['episode']} {r['success']} {r['aligned']} {r['failure']} {r['steps']} "
                       f"{r['phases_reached'].get('interaction')} {facts['gel_first_zero']} "
                       f"{facts['ft_last50_median_n']:.1f}")
    done = {m: sum(r["success"] for r in recs) for m, recs in peg.items()}
    n = {m: len(recs) for m, recs in peg.items()}
    out.append("\nPeg-I, Fisher exact against vla (unadjusted; seeds pooled):")
    for m in TOUCH_METHODS:
        if m in done and "vla" in done:
            out.append(f"  {m} {done[m]}/{n[m]} vs vla {done['vla']}/{n['vla']}: p = "
                       f"{fisher_exact(done[m], n[m], done['vla'], n['vla']):.3f}")
    touch = [m for m in TOUCH_METHODS if m in done]
    if touch and "vla" in done:
        k, nn = sum(done[m] for m in touch), sum(n[m] for m in touch)
        out.append(f"  pooled {'+'.join(touch)} {k}/{nn} vs vla {done['vla']}/{n['vla']}: p = "
                   f"{fisher_exact(k, nn, done['vla'], n['vla']):.3f}")
    return out


def table1_per_seed(path: str | Path) -> list[str]:
    """Each Table I cell as its count per training seed (the write-ups pool the seeds), and the average per seed,
    as a Markdown table."""
    store, planner, all_seeds = _folder(path)
    per_seed = {s: table_data(store, planner, TABLE1, (s,)) for s in all_seeds}   # a cell: [] or [0/1 array]
    names = [c.name for c in TABLE1.cells]
    out = [f"Table I per seed ({', '.join(map(str, all_seeds))}): successes/episodes; Avg per seed in %",
           "| Method | " + " | ".join(names) + " | Avg per seed |",
           "|---" * (len(names) + 2) + "|"]
    for m in TABLE1.methods:
        got = {s: {c: per_seed[s][m]["cells"][c] for c in names} for s in all_seeds}
        cells = [", ".join(f"{got[s][c][0].sum()}/{got[s][c][0].size}" if got[s][c] else "-" for s in all_seeds)
                 for c in names]
        avg = [f"{100 * np.mean([got[s][c][0].mean() for c in names]):.1f}" if all(got[s].values()) else "-"
               for s in all_seeds]
        out.append(f"| `{m}` | " + " | ".join(cells) + " | " + ", ".join(avg) + " |")
    return out


def stage_times(path: str | Path, seed: int | None = None) -> list[str]:
    """Stage count and wall time by stage kind over the folder's planned stages (`all`'s, of `seed` or of every
    seed it holds)."""
    root, marker, cfg = folder_state(path)
    store = StageStore(root)
    seeds = (seed,) if seed is not None else P.seed_list(requested(marker).get("table1", ()))
    stages = {st.key: st for st in P.plan("all", cfg, seeds, folder_versions(marker))}.values()
    count, seconds, probes, spans, earlier = collections.Counter(), collections.Counter(), [], [], 0.0
    for st in stages:
        rec = store.record(st)
        if rec is not None:
            count[st.kind] += 1
            # A stage killed and resumed counts its earlier attempts too (as the write-ups' provenance does).
            seconds[st.kind] += rec["seconds"] + rec.get("seconds_earlier_attempts", 0.0)
            spans.append((rec["started"], rec["finished"]))
            earlier += rec.get("seconds_earlier_attempts", 0.0)
            if rec.get("speed_at_start"):
                probes.append(rec["speed_at_start"]["probe_s"])
    out = [f"{kind}: {count[kind]} stages, {seconds[kind] / 60:.1f} min" for kind in count]
    total = sum(seconds.values())
    out.append(f"all: {sum(count.values())} stages, {total:.0f} s = {total / 3600:.2f} h")
    wall = merged_seconds(spans) + earlier
    if wall < total - 1.0:  # stages ran side by side (experiments.lanes): the seed took less than their sum
        out.append(f"wall: {wall:.0f} s = {wall / 3600:.2f} h (the stages' time spans merged where they ran side by "
                   f"side, plus {earlier:.0f} s of earlier attempts)")
    if probes:  # experiments.stages.speed_probe: the same work takes longer on a slower or busier machine
        out.append(f"speed probe at stage start: median {np.median(probes):.3f} s, range {min(probes):.3f}-"
                   f"{max(probes):.3f} s over {len(probes)} stages")
    return out


def lost_part_step(gel_force_per_step, lost_steps: int) -> int | None:
    """The step after which an evaluation with end_lost_part would have ended this recorded episode (the first
    step where tasks.outcome.part_lost holds, with "the gel touched" read as a gel force above 0), or None.
    The records keep the gel's force, not its contact flag, and not PegTransfer's ``released``."""
    from tasks.outcome import part_lost
    touching = [f > 0 for f in gel_force_per_step]  # observations 0..N: the reset's, then one after each step
    for n in range(lost_steps, len(touching)):
        if not touching[n] and part_lost(touching[:n + 1], lost_steps):
            return n
    return None


def longest_gap_before_last_touch(gel_force_per_step) -> int:
    """The longest run of steps with no gel force between an episode's first and last touch."""
    touch = [i for i, f in enumerate(gel_force_per_step) if f > 0]
    return max((b - a - 1 for a, b in zip(touch, touch[1:])), default=0)


def lost_part_savings(path: str | Path) -> list[str]:
    """What ending lost episodes (policy.eval.EvalConfig.end_lost_part, each task's lost_part_steps) would have
    saved in a folder's recorded evaluations, run without it: per training seed the episodes, the evaluation
    workers' time, the share of it after the lost point and the successes it would have cut (it must cut none);
    per task the longest gap off the gel before the last touch of any success, which lost_part_steps must
    exceed. Read from the run folder: an export thins the per-step series."""
    from tasks.base import TASKS
    root, marker, cfg = folder_state(path)
    store = StageStore(root)
    seeds = P.seed_list(requested(marker).get("table1", ()))
    stages = [st for st in P.plan("all", cfg, seeds, folder_versions(marker)) if st.kind == "eval"]
    n, wall, saved, cut = collections.Counter(), collections.Counter(), collections.Counter(), collections.Counter()
    gap: dict = {}
    for st in stages:
        seed = int(re.search(r"-s(\d+)-", st.label).group(1))  # experiments.plan.Planner.evaluation's label
        for r in episode_records(store, st) or ():  # None: not evaluated yet
            g = r["gel_force_per_step"]
            if len(g) != r["steps"] + 1:
                raise ValueError(f"{st.label}: its episodes' per-step series are thinned; read the run folder, not an "
                                 "export")
            task = r["task"]
            n[seed] += 1
            wall[seed] += r["wall_s"]
            end = lost_part_step(g, TASKS[task].lost_part_steps)
            if end is not None:
                saved[seed] += r["wall_s"] * (r["steps"] - end) / r["steps"]
                cut[seed] += bool(r["success"])
            if r["success"]:
                gap[task] = max(gap.get(task, 0), longest_gap_before_last_touch(g))
    out = [f"seed {s}: {n[s]} episodes, {wall[s] / 60:.1f} worker-min, {saved[s] / 60:.1f} of them after the lost point "
           f"({100 * saved[s] / max(wall[s], 1e-9):.0f} %); successes it would cut: {cut[s]}" for s in sorted(n)]
    out += [f"{t}: lost_part_steps {TASKS[t].lost_part_steps}; the longest gap off the gel before a success's last "
            f"touch {gap[t]} steps" for t in sorted(gap)]
    return out


def compare_runs(a: str | Path, b: str | Path, seed: int | None = None) -> list[str]:
    """Two run folders' finished evaluations of the same cells (the same stage label: method, seed, task, suite),
    e.g. one made without eval.end_lost_part and one with it: per cell the successes in each, and in all the
    control steps and the evaluation seconds each took (seconds from different hours compare machines as much as
    runs: read the steps, or the stages' speed probes). A cell whose successes differ is listed; deterministic episodes that only end
    earlier must leave every count as it was."""
    def finished(path):
        root, marker, cfg = folder_state(path)
        store = StageStore(root)
        seeds = (seed,) if seed is not None else P.seed_list(requested(marker).get("table1", ()))
        out = {}
        for st in P.plan("all", cfg, seeds, folder_versions(marker)):
            rec = store.record(st) if st.kind == "eval" else None
            if rec is not None:
                recs = episode_records(store, st) or []
                out[st.label] = (sum(bool(r["success"]) for r in recs), len(recs),
                                 rec["seconds"] + rec.get("seconds_earlier_attempts", 0.0),
                                 sum(int(r["steps"]) for r in recs))
        return out
    ra, rb = finished(a), finished(b)
    both = sorted(ra.keys() & rb.keys())
    differ = [f"- {k}: {ra[k][0]}/{ra[k][1]} against {rb[k][0]}/{rb[k][1]}" for k in both if ra[k][:2] != rb[k][:2]]
    sa, sb = sum(ra[k][2] for k in both), sum(rb[k][2] for k in both)
    na, nb = sum(ra[k][3] for k in both), sum(rb[k][3] for k in both)
    # Steps do not depend on the machine; seconds do (experiments.stages.speed_probe: the VM's speed drifts).
    return [f"{len(both)} evaluations finished in both; successes {sum(ra[k][0] for k in both)} against "
            f"{sum(rb[k][0] for k in both)}; {len(differ)} cells differ",
            f"control steps {na} against {nb} ({100 * (nb - na) / max(na, 1):+.1f} %); evaluation time {sa / 60:.1f} "
            f"min against {sb / 60:.1f} min ({sb - sa:+.0f} s)", *differ]


def merged_seconds(spans) -> float:
    """Length of the union of (start, end) intervals: a seed's wall time when its stages overlapped."""
    total, end = 0.0, None
    for a, b in sorted(spans):
        if end is None or a > end:
            total += b - a
            end = b
        elif b > end:
            total += b - end
            end = b
    return total


def gate_curve(ckpt: str | Path) -> dict:
    """A gated policy's g_t at -3..+3 standard deviations of its training frames' log-variance.

    Raises:
        ValueError: the checkpoint's method has no surprise-aware gate (none, or gate = 1).
    """
    import torch

    from policy.eval.policies import load_policy
    token = load_policy(ckpt).model.tactile
    if not getattr(token, "gated", False):
        raise ValueError(f"{ckpt} has no surprise-aware gate (method without one, or gate = 1)")
    s = torch.arange(-3.0, 3.5, 1.0)
    with torch.no_grad():
        g = token.gate(token.logvar_mean + s * token.logvar_std)
    return {"ckpt": str(ckpt), "std_from_mean": s.tolist(), "gate": [round(float(x), 3) for x in g]}
