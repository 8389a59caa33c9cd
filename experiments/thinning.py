"""Thin evaluation records for a results folder (issue 31, requirement 5: `results/cpu/` under 8 MB for three seeds).

An evaluation's episodes.jsonl holds per-step series (the phase, the part's distance from the target's axis, the
gel and part forces, every policy query's diagnostics): 96 % of an exported results folder. The write-ups read
less of them: the phase per step (the gate figure places each chunk in its phase), the smallest lateral error
(Table notes' "closest"), the chunks' gate values and steps (experiments.figures, the only reader of chunks). A
thinned record keeps exactly that, losslessly or as the summary the write-ups take, and says so:

    phase_per_step             -> phase_runs: [[phase, steps], ...]  (run-length; `phases(record)` expands it)
    lateral_error_mm_per_step  -> lateral_error_mm_min, lateral_error_mm_final
    ft_force_per_step,         -> ft_force_contact, gel_force_contact: {"steps", "median_n", "p90_n", "max_n"} over
    gel_force_per_step            the steps above 0.05 N (the median in-contact force RESULTS.md reports), and
                                  force_facts: what experiments.run_details reads (`force_facts(record)`)
    chunks                     -> chunk_columns: {"step_first": t0, "step_gaps": [[gap, count], ...], "gate": [...],
                                  ...} (the steps as the first and the run-length encoded gaps after it, a list per
                                  other key the chunks hold, None where one lacks it; floats to 4 significant digits;
                                  `chunks(record)` gives the list of dicts back): the repeated keys were 84 % of a
                                  format-1 record's bytes
    thinned: THIN_FORMAT (a record thinned by format 1, whose chunks stayed a list, is brought to format 2)

`export` thins what it copies; `thin_folder` thins a results folder exported before (in place, idempotent,
each file replaced atomically). The run folder keeps every series.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from policy.eval.records import run_lengths
from tasks.step_facts import ENV_CONTACT_N

THIN_FORMAT = 2
# A step "in contact": the part (or gel) force above the episode runners' threshold (as RESULTS.md's force figures).
CONTACT_N = ENV_CONTACT_N
_FORCES = (("ft_force_per_step", "ft_force_contact"), ("gel_force_per_step", "gel_force_contact"))


def phases(record: dict) -> list:
    """The record's phase per step, from the full series or a thinned record's runs."""
    if "phase_runs" in record:
        return [p for p, n in record["phase_runs"] for _ in range(int(n))]
    return list(record.get("phase_per_step", []))


def chunks(record: dict) -> list[dict]:
    """The record's policy queries (each a dict: step, and gate / sigma / code where the method has them), from the
    list or a thinned record's columns."""
    if "chunk_columns" in record:
        cols = dict(record["chunk_columns"])
        first, gaps = cols.pop("step_first", None), cols.pop("step_gaps", [])
        cols["step"] = [] if first is None else [int(t) for t in np.cumsum([first] + [d for d, n in gaps for _ in range(n)])]
        return [{k: v[i] for k, v in cols.items() if v[i] is not None} for i in range(len(cols["step"]))]
    return list(record.get("chunks", []))


def _columns(chunk_list: list[dict]) -> dict:
    """The queries as columns: the steps as the first and the run-length encoded gaps after it (a query every
    `execute` steps, more often in contact), a list per other key, None where a query lacks it."""
    steps = [int(c["step"]) for c in chunk_list]
    keys = sorted({k for c in chunk_list for k in c} - {"step"})
    return {"step_first": steps[0] if steps else None, "step_gaps": run_lengths(np.diff(steps).tolist()),
            **{k: [_round(c.get(k)) for c in chunk_list] for k in keys}}


def closest_lateral_mm(record: dict) -> float | None:
    """The smallest distance of the held part from the target's axis over the episode (mm), or None."""
    if "lateral_error_mm_min" in record:
        return record["lateral_error_mm_min"]
    series = record.get("lateral_error_mm_per_step")
    return min(series) if series else None


def force_facts(record: dict) -> dict:
    """What experiments.run_details reads of the force series, from the series or a thinned record:
    {"gel_final_n": the gel force at the last recorded step, "gel_steps": steps with any gel force,
    "gel_first_zero": the first step without gel force (None: never), "ft_last50_median_n": the median part force
    over the last 50 steps}."""
    if "force_facts" in record:
        return dict(record["force_facts"])
    g, f = record.get("gel_force_per_step", []), record.get("ft_force_per_step", [])
    return {"gel_final_n": g[-1] if g else None, "gel_steps": int(sum(x > 0 for x in g)),
            "gel_first_zero": next((i for i, x in enumerate(g) if x == 0), None),
            "ft_last50_median_n": float(np.median(f[-50:])) if f else None}


def contact_force_median(record: dict, which: str = "ft") -> float | None:
    """The episode's median force over its steps in contact (above CONTACT_N), N, from the series or a thinned
    record: `which` "ft" is the held part's force on the world, "gel" the gel's normal force. None: no contact."""
    summary = f"{which}_force_contact"
    if summary in record:
        return record[summary]["median_n"]
    return _contact(record.get(f"{which}_force_per_step", []))["median_n"]


def _contact(series: list) -> dict:
    f = np.asarray([x for x in series if x is not None and x > CONTACT_N], float)
    if not len(f):
        return {"steps": 0, "median_n": None, "p90_n": None, "max_n": None}
    return {"steps": int(len(f)), "median_n": round(float(np.median(f)), 3),
            "p90_n": round(float(np.percentile(f, 90)), 3), "max_n": round(float(f.max()), 3)}


def _round(v):
    if isinstance(v, float):
        return v if not np.isfinite(v) else float(f"{v:.4g}")
    if isinstance(v, dict):
        return {k: _round(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_round(x) for x in v]
    return v


def thin_record(record: dict) -> dict:
    """A thinned copy of one episode record (a thinned one comes back unchanged)."""
    if record.get("thinned") == THIN_FORMAT:
        return dict(record)
    r = dict(record)
    if "phase_per_step" in r:
        r["phase_runs"] = run_lengths(r.pop("phase_per_step"))
    if "lateral_error_mm_per_step" in r:
        s = r.pop("lateral_error_mm_per_step")
        r["lateral_error_mm_min"] = min(s) if s else None
        r["lateral_error_mm_final"] = s[-1] if s else None
    if any(key in r for key, _ in _FORCES):
        r["force_facts"] = force_facts(record)
    for key, summary in _FORCES:
        if key in r:
            r[summary] = _contact(r.pop(key))
    if "chunks" in r:
        r["chunk_columns"] = _columns(r.pop("chunks"))
    r["thinned"] = THIN_FORMAT
    return r


def thin_file(src: Path, dst: Path) -> None:
    """Write the thinned records of episodes.jsonl `src` to `dst` (atomically; `dst` may be `src`)."""
    lines = [json.loads(x) for x in Path(src).read_text().splitlines() if x.strip()]
    tmp = Path(dst).with_name(f".tmp-{os.getpid()}-{Path(dst).name}")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text("".join(json.dumps(thin_record(r)) + "\n" for r in lines))
    os.replace(tmp, dst)


def thin_folder(root: str | Path) -> dict:
    """Thin every evaluation record file of a results folder in place; returns {"files", "bytes_before", "bytes_after"}."""
    files = sorted(Path(root).glob("stages/eval/*/eval/episodes.jsonl"))
    before = sum(p.stat().st_size for p in files)
    for p in files:
        thin_file(p, p)
    return {"files": len(files), "bytes_before": before, "bytes_after": sum(p.stat().st_size for p in files)}


if __name__ == "__main__":  # python -m experiments.thinning RESULTS_DIR: thin a folder exported before thinning
    import sys

    print(json.dumps(thin_folder(sys.argv[1])))
