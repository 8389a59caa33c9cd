"""CLI verbs of the randomization package: `tacsim generate` and `tacsim dataset ...`."""

from __future__ import annotations

import json

from tacsim.view_cameras import DEFAULT_CAMERA_SIZE


def register(sub) -> None:
    g = sub.add_parser("generate", help="generate a randomized visuo-tactile dataset (LeRobot v3 layout)")
    g.add_argument("--task", required=True, help="a task id or short name, a comma list, or 'all'")
    g.add_argument("--episodes", type=int, required=True,
                   help="demonstrations kept per task (failed draws are replaced, see --max-draws)")
    g.add_argument("--perturb", default="",
                   help="comma list of grasp,target,height (default: the --spec's groups; none without one)")
    g.add_argument("--dr", default="",
                   help="comma list of visual,physics,tactile (default: the --spec's groups; none without one)")
    g.add_argument("--spec", default=None,
                   help="a preset (none, dr, paper-grasp, paper-target, paper-height, full) or a randomization YAML "
                        "(ranges); --perturb/--dr, when given, pick the groups (default: none, the nominal tasks)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--workers", type=int, default=1)
    g.add_argument("--backend", choices=("local", "ray"), default="local")
    g.add_argument("--mode", choices=("full", "cmp"), default="full",
                   help="full: every stream; cmp: what CMP pre-training needs (wrist view, touch, state, ...)")
    g.add_argument("--views", default="wrist", help="cmp mode: camera views to keep (comma list)")
    g.add_argument("--shard-size", type=int, default=4, help="episodes per shard (the unit of crash safety)")
    g.add_argument("--camera-size", type=int, default=DEFAULT_CAMERA_SIZE, help="RGB camera size (square, pixels)")
    g.add_argument("--tactile-scale", type=float, default=1.0, help="GelSight image size relative to 240x320")
    g.add_argument("--tactile-compression", choices=("fast", "small"), default="fast",
                   help="lossless video (touch, and the cameras): fast (x264 ultrafast, ~4x quicker to encode "
                        "touch) or small (~13 %% fewer bytes)")
    g.add_argument("--max-steps", type=int, default=None, help="cap on control steps per episode (default: the task's)")
    g.add_argument("--max-draws", type=int, default=None,
                   help="draws per task at most: failed expert episodes are replaced by further draws until "
                        "--episodes are kept (default: 2 x episodes + 5)")
    g.add_argument("--keep-failures", action="store_true",
                   help="store failed expert episodes too, flagged (success false, a failure reason), instead of "
                        "drawing replacements: --episodes draws per task (useful for CMP corpora)")
    g.add_argument("--sensor", default=None,
                   help="a sensor YAML (default: the shipped GelSight Mini, tacsim/gelsight/configs/gelsight_mini.yaml)")
    g.add_argument("--no-touch-record", dest="touch_record", action="store_false",
                   help="do not store the touch record (per frame, what the sensor's optics were given: the "
                        "indentation, shear, twist, forces; docs/factory.md), which lets a corpus be re-touched "
                        "without simulating it again; on by default (3-10 kB per frame in contact, ~3-9 %% of a corpus)")
    g.add_argument("--no-pose-record", dest="pose_record", action="store_false",
                   help="do not store the pose record (per frame, every rendered link's and camera's pose; "
                        "docs/factory.md), which lets `tacsim dataset rerender` render the cameras again without "
                        "simulating; on by default (~0.3 kB a frame)")
    g.add_argument("--placement-scale", type=float, default=1.0,
                   help="spread of the tasks' initial placements (target pose, hand start) relative to their own "
                        "ranges, in [0, 1]; the grasp offsets still vary")
    g.add_argument("--out", required=True,
                   help="dataset folder: new, empty, or this command's earlier folder (resumed)")
    g.set_defaults(func=run_generate)

    d = sub.add_parser("dataset", help="validate, inspect, merge, upgrade, re-touch, re-render or view a dataset")
    dsub = d.add_subparsers(dest="dataset_command", metavar="VERB", required=True)
    v = dsub.add_parser("validate", help="check structure, counts, timestamps and hashes")
    v.add_argument("dir")
    v.add_argument("--fast", action="store_true", help="sizes only, no sha256")
    v.set_defaults(func=run_validate)
    i = dsub.add_parser("info", help="episodes, tasks, success and the perturbations drawn; exit 1 if a quick "
                                     "check (validate --fast) finds a problem")
    i.add_argument("dir")
    i.set_defaults(func=run_info)
    m = dsub.add_parser("merge", help="merge datasets into a new one",
                        description="Merge DIR... into a new dataset --out OUT (renumbered, validated first). The "
                                    "older spelling `merge OUT DIR...` still works, with a note.")
    m.add_argument("dirs", nargs="+", metavar="DIR", help="datasets to merge")
    m.add_argument("--out", default=None, help="the merged dataset: a new or empty folder (required)")
    m.set_defaults(func=run_merge)
    u = dsub.add_parser("upgrade", help="rewrite an older tacsim dataset's metadata in the current format (LeRobot-"
                                        "loadable), in place; frame data is not touched")
    u.add_argument("dir")
    u.set_defaults(func=run_upgrade)
    r = dsub.add_parser("retouch", help="a corpus's touch made again from its touch record with another sensor, "
                                        "calibration or tactile draws, without simulating it",
                        description="Re-touch SRC into a new dataset --out DST: its touch streams (image, markers) "
                                    "rendered again from SRC's touch record, --variants K per episode; every other "
                                    "stream carried over. Resumable; with the source's own sensor and draws it "
                                    "reproduces SRC's touch exactly (docs/factory.md).")
    r.add_argument("src", metavar="SRC", help="a dataset `tacsim generate` made (with its touch record)")
    r.add_argument("--out", required=True, help="the new dataset: a new or empty folder, or this command's earlier one")
    which = r.add_mutually_exclusive_group()
    which.add_argument("--sensor", default=None, help="a sensor YAML for the new touch (default: the source's sensor)")
    which.add_argument("--calibration", default=None,
                       help="a calibration .npz (`tacsim sensor calibrate`) in place of the source sensor's optics")
    r.add_argument("--dr", default=None, help="tactile: new tactile draws (default: each episode keeps its own)")
    r.add_argument("--spec", default=None, help="the tactile draws' ranges: a preset or YAML (its tactile part)")
    r.add_argument("--seed", type=int, default=None, help="the draws' seed (default: the source's)")
    r.add_argument("--variants", type=int, default=1, help="re-touched copies per source episode (needs --dr tactile)")
    r.add_argument("--workers", type=int, default=1)
    r.set_defaults(func=run_retouch)
    rr = dsub.add_parser("rerender", help="a corpus's cameras rendered again from its pose record with new visual "
                                          "draws, another size or other views, without simulating it",
                         description="Re-render SRC into a new dataset --out DST: its camera streams rendered again "
                                     "from SRC's pose record (no physics); every other stream carried over. "
                                     "Resumable; with the source's own visual draws and size it reproduces SRC's "
                                     "cameras exactly (docs/factory.md).")
    rr.add_argument("src", metavar="SRC", help="a dataset `tacsim generate` made (with its pose record)")
    rr.add_argument("--out", required=True, help="the new dataset: a new or empty folder, or this command's earlier one")
    rr.add_argument("--dr", default=None, help="visual: new visual draws (default: each episode keeps its own)")
    rr.add_argument("--spec", default=None, help="the visual draws' ranges: a preset or YAML (its visual part)")
    rr.add_argument("--seed", type=int, default=None, help="the draws' seed (default: the source's)")
    rr.add_argument("--camera-size", type=int, default=None, help="camera size, square pixels (default: the source's)")
    rr.add_argument("--views", default=None, help="camera views to render, a comma list of base, side, wrist "
                                                   "(default: the source's)")
    rr.add_argument("--workers", type=int, default=1)
    rr.set_defaults(func=run_rerender)
    ct = dsub.add_parser("compare-touch", help="a re-touched episode's touch beside its source's (and real presses), "
                                               "as a PNG")
    ct.add_argument("dir", help="the re-touched corpus (`tacsim dataset retouch --out`)")
    ct.add_argument("--episode", type=int, required=True, help="episode index (`dataset info` lists them)")
    ct.add_argument("--out", required=True, help="FILE.png; new, or one tacsim wrote")
    ct.add_argument("--source", default=None,
                    help="the corpus it was re-touched from (default: its meta/info.json retouched_from)")
    ct.add_argument("--real", default=None,
                    help="a press folder of the real sensor (as `sensor calibrate --frames`) to show beside them "
                         "(default: none)")
    ct.add_argument("--frames", type=int, default=4, help="rows: the episode's hardest-pressing frames (default: 4)")
    ct.set_defaults(func=run_compare_touch)
    w = dsub.add_parser("view", help="one episode's streams side by side, as MP4 or a PNG contact sheet")
    w.add_argument("dir")
    w.add_argument("--episode", type=int, required=True, help="episode index (`dataset info` lists them)")
    w.add_argument("--out", required=True,
                   help="FILE.mp4 (every frame) or FILE.png (six frames); new, or one tacsim wrote")
    w.set_defaults(func=run_view)


def resolve_tasks(text: str, flag: str = "--task") -> tuple[str, ...]:
    """A --task value as task ids, in order: 'all', or a comma list of ids or short names. A task named twice
    (`PegInHole,tacsim/PegInHole-v0`) is kept once, with a note: twice would store the same draws twice."""
    import sys

    import tasks  # noqa: F401
    from tasks.base import TASKS, resolve_task
    if text == "all":
        return tuple(TASKS)
    names = [t.strip() for t in text.split(",") if t.strip()]
    ids = [resolve_task(t) for t in names]
    once = tuple(dict.fromkeys(ids))
    if len(once) < len(ids):
        twice = [i for i in once if ids.count(i) > 1]
        print(f"tacsim: note: {flag} names {', '.join(twice)} more than once; each task is kept once", file=sys.stderr)
    return once


def run_generate(args) -> int:
    from randomization.factory import GenerateConfig, generate
    from randomization.specs import DR_GROUPS, PERTURBATIONS, RandomizationSpec, load_spec, parse_groups
    spec = load_spec(args.spec) if args.spec else RandomizationSpec()
    spec = spec.replace(perturb=parse_groups(args.perturb, PERTURBATIONS, "perturbation") or spec.perturb,
                        dr=parse_groups(args.dr, DR_GROUPS, "randomization group") or spec.dr)
    cfg = GenerateConfig(tasks=resolve_tasks(args.task), episodes=args.episodes, out=args.out, seed=args.seed,
                         spec=spec, mode=args.mode, workers=args.workers, backend=args.backend,
                         shard_size=args.shard_size, camera_size=args.camera_size,
                         tactile_scale=args.tactile_scale, tactile_compression=args.tactile_compression,
                         max_steps=args.max_steps, max_draws=args.max_draws, keep_failures=args.keep_failures,
                         cmp_views=tuple(v.strip() for v in args.views.split(",") if v.strip()), sensor=args.sensor,
                         placement_scale=args.placement_scale, touch_record=args.touch_record,
                         pose_record=args.pose_record)
    summary = generate(cfg)
    print(json.dumps(summary))
    return 0


def run_validate(args) -> int:
    from randomization.dataset.validate import notes, validate
    problems = validate(args.dir, check_hash=not args.fast)
    for p in problems:
        print(p)
    # Notes do not fail it: a valid dataset that lacks what some use needs (validate.notes says why).
    found = notes(args.dir)
    for n in found:
        print(f"note: {n}")
    print(json.dumps({"dir": args.dir, "valid": not problems, "problems": len(problems), "notes": len(found)}))
    return 0 if not problems else 1


def run_info(args) -> int:
    from randomization.dataset.info import dataset_info
    info = dataset_info(args.dir)
    for line in info.pop("lines"):
        print(line)
    print(json.dumps(info))
    return 0 if info["valid"] else 1


def run_merge(args) -> int:
    import sys

    from randomization.dataset.merge import merge
    out, dirs = args.out, list(args.dirs)
    if out is None:  # the older spelling, `merge OUT DIR...`
        if len(dirs) < 2:
            raise ValueError("name the merged dataset with --out OUT (tacsim dataset merge DIR... --out OUT)")
        out, dirs = dirs[0], dirs[1:]
        print(f"tacsim dataset merge: note: `merge OUT DIR...` is deprecated; use `merge {' '.join(dirs)} --out {out}`",
              file=sys.stderr)
    print(json.dumps(merge(out, dirs)))
    return 0


def run_retouch(args) -> int:
    from randomization.retouch import RetouchConfig, retouch
    from randomization.specs import RandomizationSpec, load_spec
    groups = [g.strip() for g in (args.dr or "").split(",") if g.strip()]
    if any(g != "tactile" for g in groups):
        raise ValueError(f"--dr: a retouch draws only tactile randomization, got {args.dr!r}")
    if args.spec and not groups:
        raise ValueError("--spec sets the ranges of new tactile draws: give it with --dr tactile")
    cfg = RetouchConfig(src=args.src, out=args.out, sensor=args.sensor, calibration=args.calibration,
                        dr_tactile=bool(groups), spec=load_spec(args.spec) if args.spec else RandomizationSpec(),
                        seed=args.seed, variants=args.variants, workers=args.workers)
    print(json.dumps(retouch(cfg)))
    return 0


def run_rerender(args) -> int:
    from randomization.rerender import RerenderConfig, rerender
    from randomization.specs import RandomizationSpec, load_spec
    groups = [g.strip() for g in (args.dr or "").split(",") if g.strip()]
    if any(g != "visual" for g in groups):
        raise ValueError(f"--dr: a rerender draws only visual randomization, got {args.dr!r}")
    if args.spec and not groups:
        raise ValueError("--spec sets the ranges of new visual draws: give it with --dr visual")
    views = None if args.views is None else tuple(v.strip() for v in args.views.split(",") if v.strip())
    cfg = RerenderConfig(src=args.src, out=args.out, dr_visual=bool(groups),
                         spec=load_spec(args.spec) if args.spec else RandomizationSpec(), seed=args.seed,
                         camera_size=args.camera_size, views=views, workers=args.workers)
    print(json.dumps(rerender(cfg)))
    return 0


def run_upgrade(args) -> int:
    from randomization.dataset.upgrade import upgrade
    out = upgrade(args.dir)
    if out["upgraded"]:
        print(f"{args.dir}: upgraded from tacsim dataset format {out['from_format']} to {out['to_format']} "
              "(metadata rewritten; frame data untouched)")
    else:
        print(f"{args.dir}: already in tacsim dataset format {out['to_format']}; nothing to do")
    print(json.dumps(out))
    return 0


def run_compare_touch(args) -> int:
    from randomization.dataset.view import compare_touch
    if args.frames < 1:
        raise ValueError(f"--frames must be >= 1, got {args.frames}")
    path = compare_touch(args.dir, args.episode, args.out, before=args.source, real=args.real, frames=args.frames)
    print(f"wrote {path}")
    return 0


def run_view(args) -> int:
    from randomization.dataset.view import view_episode
    path = view_episode(args.dir, args.episode, args.out)
    print(f"wrote {path}")
    return 0
