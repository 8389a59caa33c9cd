"""`tacsim dataset info`: what a dataset holds, from its manifests."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from randomization.dataset.writer import list_manifests


def failures_by_task(manifests: list[dict]) -> dict[str, dict[str, int]]:
    """{task: {reason: count}} over every failed draw the manifests log (older ones carry no reason)."""
    out: dict[str, dict[str, int]] = {}
    for m in manifests:
        for f in m.get("failed", []):
            reasons = out.setdefault(f.get("task", m.get("task")), {})
            reason = f.get("failure") or "unknown"
            reasons[reason] = reasons.get(reason, 0) + 1
    return out


def dataset_info(root: str | Path) -> dict:
    """Episodes kept and failed per task (with the failures' reasons), frames, and the perturbations and
    randomization groups the shards were drawn with (read from every shard, so merged datasets report
    their sources'), and a quick check (`validate` without hashes): `problems` counts what it found,
    `notes` what the dataset lacks that today's factory records (validate.notes; both named in `lines`).

    A shard the factory did not draw (imported real recordings, `tacsim cmp import-real`) names no task
    and has no expert outcome: its episodes are counted under their instruction, with no success rate.

    Raises:
        FileNotFoundError: `root` is missing or not a finalized dataset.
    """
    from randomization.dataset.validate import notes, validate
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such dataset folder")
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise FileNotFoundError(f"{root} is not a finalized dataset (no meta/info.json)")
    info = json.loads(info_path.read_text())
    manifests = list_manifests(root)
    per_task: dict[str, Counter] = {}
    drawn: set[str] = set()  # tasks whose episodes were drawn by the factory, with an expert outcome
    perturb: dict[str, None] = {}
    dr: dict[str, None] = {}
    for m in manifests:
        if "task" in m:  # a factory shard: one task and its expert's outcomes
            c = per_task.setdefault(m["task"], Counter())
            drawn.add(m["task"])
            c["kept"] += sum(1 for e in m["episodes"] if e.get("success", True))
            c["kept_failed"] += sum(1 for e in m["episodes"] if not e.get("success", True))
            c["failed"] += len(m.get("failed", []))
            c["frames"] += m["frames"]
        else:  # imported or hand-made: counted by instruction
            for e in m["episodes"]:
                c = per_task.setdefault(e.get("instruction", "?"), Counter())
                c["kept"] += 1
                c["frames"] += e.get("length", 0)
        spec = m.get("config", {}).get("spec", {})
        perturb.update(dict.fromkeys(spec.get("perturb", [])))
        dr.update(dict.fromkeys(spec.get("dr", [])))
    failures = failures_by_task(manifests)
    lines = [f"{root}: {info['total_episodes']} episodes, {info['total_frames']} frames at {info['fps']} fps, "
             f"{info['total_shards']} shards",
             f"{'task':<32}{'kept':>6}{'failed':>8}{'success':>9}{'frames':>9}  failures by reason"]
    for task, c in per_task.items():
        n = c["kept"] + c["failed"]
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(failures.get(task, {}).items())) or "-"
        if c["kept_failed"]:
            reasons += f" ({c['kept_failed']} failed episodes stored, flagged)"
        rate = f"{c['kept'] / max(n, 1):>9.0%}" if task in drawn else f"{'-':>9}"
        if task not in drawn:
            reasons = "not drawn by the factory (imported): no expert outcome"
        lines.append(f"{task[:31]:<32}{c['kept']:>6}{c['failed']:>8}{rate}{c['frames']:>9}  {reasons}")
    lines.append(f"perturbations: {', '.join(perturb) or 'none'}; randomization: {', '.join(dr) or 'none'}")
    problems = validate(root, check_hash=False)
    found = notes(root)
    lines += [f"note: {n}" for n in found]
    if problems:
        lines.append(f"NOT VALID: {len(problems)} problem(s), e.g. {problems[0]}; run `tacsim dataset validate {root}`")
    return {"episodes": info["total_episodes"], "frames": info["total_frames"], "fps": info["fps"],
            "tasks": {t: {**dict(c), "failures": failures.get(t, {}), "drawn": t in drawn} for t, c in per_task.items()},
            "perturb": list(perturb), "dr": list(dr), "valid": not problems, "problems": len(problems),
            "notes": len(found), "lines": lines}
