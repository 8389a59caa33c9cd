"""One expert episode under each gel compliance (penalty, foundation), step for step side by side.

    python bench/compare_gels.py PegInHole 1017       # outcome, phases, lateral error every 10 steps
    python bench/compare_gels.py PlateWiping 1004     # also the tool's tilt, pad force, gel force every 5 steps

Used to explain the experts' failures that appear with one gel and not the other (BENCHMARKS.md, "Gel
mechanics"): the same seed, the same expert, one env per gel (touch at quarter size, cameras off).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def episode(task: str, seed: int, compliance: str) -> list[dict]:
    from tasks.base import MAX_STEPS
    from tasks.held_part import compliance_env

    env = compliance_env(task, compliance)
    try:
        obs, info = env.reset(seed=seed)
        expert, rows = env.expert(), []
        for _ in range(MAX_STEPS[env.env_id]):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            rows.append(dict(info))
            if term or trunc:
                break
        return rows
    finally:
        env.close()


def _series(rows, key, every):
    return [None if r.get(key) is None else round(float(r[key]), 1) for r in rows[every - 1::every]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("task")
    ap.add_argument("seed", type=int)
    args = ap.parse_args()
    for mode in ("penalty", "foundation"):
        rows = episode(args.task, args.seed, mode)
        last = rows[-1]
        phases = [r["phase_index"] for r in rows]
        scalars = {k: v for k, v in last.items() if isinstance(v, (bool, int, float, np.floating))}
        print(f"{mode}: {len(rows)} steps, success {last.get('success')}, phase first steps "
              f"{ {p: phases.index(p) for p in sorted(set(phases))} }")
        print(f"  last step: {scalars}")
        for key, every in (("lateral_error_mm", 10), ("tool_tilt_deg", 5), ("ft_force_n", 5),
                           ("tactile_normal_force_n", 5)):
            if last.get(key) is not None:
                print(f"  {key} every {every} steps: {_series(rows, key, every)}")


if __name__ == "__main__":
    main()
