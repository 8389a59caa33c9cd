"""Benchmark: what one camera picture costs in a task scene (peg-in-hole, the arm in view).

    .venv/bin/python bench/bench_render.py [--sizes 96,128,224]

Two measures the renders of every env step depend on, each A/B in this run (subprocesses, one core):
- the wrist RGB picture with the arm's decimated visuals (the default) and with PyBullet's
  full-detail meshes (``VISUAL_FACES_PER_LINK`` set huge);
- the gel's depth picture drawing every body versus only the links in contact
  (``GelSightSensor.capture_indentation(contacts)``, what the sensor does).
Times include ``update_render``, ``take_picture`` and reading the picture back. The
``env_start`` rows time building an env and its first reset (first pictures included): the first
env of a process creates a SAPIEN render system, the later ones reuse the closed env's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def child(faces: int, sizes: list[int]) -> None:
    from bench._common import emit, pin_one_core, timeit
    pin_one_core()
    import tacsim.robot as robot
    robot.VISUAL_FACES_PER_LINK = faces
    import tasks  # noqa: F401
    from randomization.episode_env import env_spec
    label = "decimated" if faces < 10 ** 6 else "full-detail"
    import time
    for i, size in enumerate(sizes):
        t0 = time.perf_counter()
        env = env_spec("tacsim/PegInHole-v0", camera_size=size, views=("wrist",)).make()
        env.reset(seed=0)  # renders the first pictures
        start = time.perf_counter() - t0
        print(json.dumps({"name": f"render/env_start/{'new_render_system' if i == 0 else 'reused_render_system'}/{label}",
                          "seconds": round(start, 2)}), flush=True)
        w, cam = env.world, env.world.cameras["wrist"]

        def rgb():
            w.update_render()
            cam.take_picture()
            cam.rgb()
        emit(f"render/wrist_rgb/{size}px/{label}", timeit(rgb), arm_triangles=_triangles(w, "robot"))
        if size == sizes[0]:
            s = env.robot.sensor
            contacts = s.contacts()
            assert contacts, "the held peg must touch the gel at reset"
            emit(f"render/gel_depth/all_bodies/{label}", timeit(s.capture_indentation))
            emit(f"render/gel_depth/contact_links_only/{label}", timeit(lambda: s.capture_indentation(contacts)))
        env.close()


def _triangles(world, body: str) -> int:
    import sapien
    n = 0
    for entity in world.bodies[body].render_entities.values():
        comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
        for shape in comp.render_shapes:
            n += sum(p.get_triangles().shape[0] for p in shape.parts)
    return n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="96,128,224")
    ap.add_argument("--child-faces", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    if args.child_faces is not None:
        child(args.child_faces, sizes)
        return
    import tacsim.robot as robot
    rows = {}
    for faces in (robot.VISUAL_FACES_PER_LINK, 10 ** 9):
        out = subprocess.run([sys.executable, __file__, "--sizes", args.sizes, "--child-faces", str(faces)],
                             capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("{"):
                rec = json.loads(line)
                rows[rec["name"]] = rec
                print(line, flush=True)
    for size in sizes:
        a, b = rows[f"render/wrist_rgb/{size}px/decimated"], rows[f"render/wrist_rgb/{size}px/full-detail"]
        print(json.dumps({"name": f"render/wrist_rgb/{size}px/speedup", "ratio": round(b["ms_per_frame"] / a["ms_per_frame"], 2)}))
    a, b = rows["render/gel_depth/contact_links_only/decimated"], rows["render/gel_depth/all_bodies/full-detail"]
    print(json.dumps({"name": "render/gel_depth/speedup_vs_before", "ratio": round(b["ms_per_frame"] / a["ms_per_frame"], 2)}))


if __name__ == "__main__":
    main()
