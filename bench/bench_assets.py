"""Asset benchmarks: cold and cached build time, hull count, PyBullet step cost in contact.

Prints one JSON line per asset:
  name, cold_s (build into an empty cache), cached_s (second build), hulls,
  step_us_on_ground (the asset, dynamic, resting on a ground plane), contacts_on_ground,
  step_us_in_counterpart / contacts_in_counterpart (insertion pairs: the part resting in its fixed
  counterpart after an aligned drop; the wiping tool resting on the plate),
and a first line with the cost of an empty world and of one box resting on the ground, for scale.

Run: .venv/bin/python bench/bench_assets.py [--steps 1000] [--names NAME ...]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time

import numpy as np
import pybullet as pb

import assets
from assets.pairs import PAIRS

MM = 1e-3


def world() -> int:
    cid = pb.connect(pb.DIRECT)
    pb.setPhysicsEngineParameter(fixedTimeStep=1 / 240, deterministicOverlappingPairs=1, physicsClientId=cid)
    pb.setGravity(0, 0, -9.81, physicsClientId=cid)
    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
    pb.createMultiBody(0, plane, physicsClientId=cid)
    return cid


def step_cost(cid: int, steps: int, settle: int = 240) -> tuple[float, int]:
    """Settle, then time ``steps`` steps: microseconds per step and the contact count at the end."""
    for _ in range(settle):
        pb.stepSimulation(physicsClientId=cid)
    t = time.perf_counter()
    for _ in range(steps):
        pb.stepSimulation(physicsClientId=cid)
    us = (time.perf_counter() - t) / steps * 1e6
    return us, len(pb.getContactPoints(physicsClientId=cid))


def on_ground(asset, steps: int) -> tuple[float, int]:
    cid = world()
    lo = min(float(np.min(v[:, 2])) + float(asset.link_in_asset(link)[0][2])
             for link in asset.links for v in asset.hulls(link))  # lowest collision point, asset frame
    assets.load_pybullet(asset, (0.0, 0.0, -lo + 0.5 * MM), client=cid)
    out = step_cost(cid, steps)
    pb.disconnect(cid)
    return out


def in_counterpart(part, counter, origin_mm, steps: int) -> tuple[float, int]:
    cid = world()
    assets.load_pybullet(counter, (0.0, 0.0, 0.0), fixed_base=True, client=cid)
    assets.load_pybullet(part, np.asarray(origin_mm, float) * MM, client=cid)
    out = step_cost(cid, steps)
    pb.disconnect(cid)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--names", nargs="*", default=list(assets.ASSETS))
    args = ap.parse_args()

    cid = pb.connect(pb.DIRECT)
    empty_us, _ = step_cost(cid, args.steps)
    pb.disconnect(cid)
    cid = world()
    box = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.02] * 3, physicsClientId=cid)
    pb.createMultiBody(0.1, box, basePosition=[0, 0, 0.0201], physicsClientId=cid)
    box_us, _ = step_cost(cid, args.steps)
    pb.disconnect(cid)
    print(json.dumps({"reference": True, "empty_world_step_us": round(empty_us, 1),
                      "box_on_ground_step_us": round(box_us, 1), "machine": platform.processor() or platform.machine(),
                      "python": platform.python_version(), "pybullet_steps": args.steps}), flush=True)

    with tempfile.TemporaryDirectory() as cache:
        built, cold, cached = {}, {}, {}
        for name in args.names:  # every cold build first, into the empty cache
            t = time.perf_counter()
            built[name] = assets.build_asset(name, cache_dir=cache)
            cold[name] = time.perf_counter() - t
            assert not built[name].cache_hit
        for name in args.names:
            t = time.perf_counter()
            assert assets.build_asset(name, cache_dir=cache).cache_hit
            cached[name] = time.perf_counter() - t
        for name in args.names:
            b = built[name]
            row = {"name": name, "cold_s": round(cold[name], 3), "cached_s": round(cached[name], 4),
                   "hulls": b.hull_count}
            us, n = on_ground(b, args.steps)
            row |= {"step_us_on_ground": round(us, 1), "contacts_on_ground": n}
            pair = next((p for p in PAIRS if p.part == name), None)
            if pair is not None:
                counter = built.get(pair.counterpart) or assets.build_asset(pair.counterpart, cache_dir=cache)
                z = pair.inserted_origin_mm(pair.params_cls())
                start = (z[0], z[1], pair.blocked_origin_z_mm(pair.params_cls()) + 1.0)
                us, n = in_counterpart(b, counter, start, args.steps)
                row |= {"in": pair.counterpart, "step_us_in_counterpart": round(us, 1), "contacts_in_counterpart": n}
            if name == "wiping_tool":
                plate = built.get("plate") or assets.build_asset("plate", cache_dir=cache)
                z = plate.facts["wipe_surface_z_mm"] + 0.5
                us, n = in_counterpart(b, plate, (0.0, 0.0, z), args.steps)
                row |= {"in": "plate", "step_us_in_counterpart": round(us, 1), "contacts_in_counterpart": n}
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
