"""`tacsim dataset info`: what a dataset holds, from its manifests."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from randomization.dataset.writer import list_manifests


def dataset_info(root: str | Path) -> dict:
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise FileNotFoundError(f"{root} is not a finalized dataset (no meta/info.json)")
    info = json.loads(info_path.read_text())
    per_task: dict[str, Counter] = {}
    perturb: Counter = Counter()
    for m in list_manifests(root):
        task = m.get("task", "?")
        c = per_task.setdefault(task, Counter())
        c["kept"] += len(m["episodes"])
        c["failed"] += len(m.get("failed", []))
        c["frames"] += m["frames"]
        cfg = m.get("config", {})
        for g in cfg.get("spec", {}).get("perturb", []):
            perturb[g] += len(m["episodes"])
    lines = [f"{root}: {info['total_episodes']} episodes, {info['total_frames']} frames at {info['fps']} fps, "
             f"{info['total_shards']} shards", f"{'task':<32}{'kept':>6}{'failed':>8}{'success':>9}{'frames':>9}"]
    for task, c in per_task.items():
        n = c["kept"] + c["failed"]
        lines.append(f"{task:<32}{c['kept']:>6}{c['failed']:>8}{c['kept'] / max(n, 1):>9.0%}{c['frames']:>9}")
    spec = info.get("tacsim_generate", {}).get("spec", {})
    lines.append(f"perturbations: {', '.join(spec.get('perturb', [])) or 'none'}; "
                 f"randomization: {', '.join(spec.get('dr', [])) or 'none'}")
    return {"episodes": info["total_episodes"], "frames": info["total_frames"], "fps": info["fps"],
            "tasks": {t: dict(c) for t, c in per_task.items()}, "perturb": spec.get("perturb", []),
            "dr": spec.get("dr", []), "lines": lines}
