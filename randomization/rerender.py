"""`tacsim dataset rerender`: a recorded corpus's cameras rendered again from its pose record, without physics.

The cameras only read the world: nothing they see feeds back into a trajectory. So the camera streams of
a corpus (`observation.images.*`) can be rendered again from its pose record
(randomization.dataset.pose_record: per frame, every drawing entity's and view camera's pose, the
visibilities, the colours no body owns) with new visual randomization, at another camera size or with
other views; every other stream (state, actions, touch, labels) is carried over, and so are the touch and
pose records. The env is built (the scene's bodies, as `generate` built them) but never stepped: each
frame's recorded state is put back into its SAPIEN scene and the cameras take their pictures. The output
has the source's layout, shard by shard (destination shard i holds the i-th source shard with frames),
written atomically by the factory's writer, so a killed run resumes where it stopped and the result
validates like a generated corpus. With the source's own visual draws and camera size it reproduces the
source's camera streams bit for bit (tests/randomization/test_rerender.py).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, finalize, list_manifests, shard_is_complete, write_shard
from randomization.derived_corpus import claim_out, generated_source_info, run_shards
from randomization.specs import RandomizationSpec
from tacsim.view_cameras import CAMERA_VIEWS, check_camera_size

# Written first into a new output folder (as generate's and retouch's markers): the folder is rerender's
# from then on, and a rerun with the same arguments resumes it.
OWNER_MARKER = "meta/tacsim-rerender.json"
VIEWS = CAMERA_VIEWS
IMAGE_PREFIX = "observation.images."


class RerenderError(ValueError):
    """The source cannot be re-rendered as asked (no pose record, unknown views, a foreign --out)."""


@dataclass(frozen=True)
class RerenderConfig:
    """Everything that determines a re-rendered dataset (stored in its manifests and meta/info.json).

    dr_visual: new visual draws (from `spec`'s visual ranges and `seed`: lights, colours, camera pose
        jitter; randomization.scene_dr); without it every episode keeps the source's own.
    seed: the draws' global seed (None: the source's); the source's seed and spec draw what a source made
        with visual randomization drew.
    camera_size: the cameras' size in pixels (square; None: the source's).
    views: the camera views to render, of base, side, wrist (None: the source's).
    """

    src: str
    out: str
    dr_visual: bool = False
    spec: RandomizationSpec = dataclasses.field(default_factory=RandomizationSpec)
    seed: int | None = None
    camera_size: int | None = None
    views: tuple[str, ...] | None = None
    workers: int = 1

    def __post_init__(self) -> None:
        for name in ("src", "out"):
            object.__setattr__(self, name, str(Path(getattr(self, name)).expanduser().resolve()))
        if self.views is not None:
            views = tuple(self.views)
            bad = [v for v in views if v not in VIEWS]
            if bad or not views:
                raise RerenderError(f"--views: unknown camera view(s) {bad}; use a comma list of {', '.join(VIEWS)}"
                                    if bad else "--views: name at least one camera view")
            if len(set(views)) < len(views):
                raise RerenderError(f"--views names a view twice ({','.join(views)}); name each once")
            object.__setattr__(self, "views", tuple(v for v in VIEWS if v in views))  # the factory's order
        if self.camera_size is not None:
            try:
                check_camera_size(self.camera_size, "--camera-size")
            except ValueError as exc:
                raise RerenderError(str(exc)) from None
        if not isinstance(self.workers, int) or self.workers < 1:
            raise RerenderError(f"--workers must be a positive integer, got {self.workers!r}")
        if self.seed is not None and (not isinstance(self.seed, int) or self.seed < 0):
            raise RerenderError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if Path(self.out) == Path(self.src):
            raise RerenderError("--out must be a new folder: rerender never writes into its source")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["spec"] = self.spec.to_dict()
        d["views"] = list(self.views) if self.views is not None else None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RerenderConfig":
        return cls(**{**d, "spec": RandomizationSpec.from_dict(d["spec"]),
                      "views": tuple(d["views"]) if d.get("views") is not None else None})


# --- the source -------------------------------------------------------------------------------------

def source_info(src: str | Path) -> dict:
    """The source's meta/info.json, checked for what a re-render needs.

    Raises:
        RerenderError: not a finalized dataset, not made by `tacsim generate`, or without a pose record.
    """
    info = generated_source_info(src, RerenderError, "the pose record a re-render draws from")
    if not info.get("tacsim_pose_record"):
        raise RerenderError(f"{src} has no pose record (made before issue 32's pose record, or with "
                            "--no-pose-record): its cameras cannot be rendered again without simulating it; make it "
                            "with `tacsim generate` (the record is on by default)")
    return info


def source_views(info: dict) -> tuple[str, ...]:
    return tuple(v for v in VIEWS if IMAGE_PREFIX + v in info["features"])


def source_camera_size(info: dict) -> int:
    for v in source_views(info):
        return int(info["features"][IMAGE_PREFIX + v]["shape"][0])
    # 96: generate's default when the source was made (corpora that do not record their size predate any
    # other), a fact about those corpora, not today's DEFAULT_CAMERA_SIZE.
    return int(info["tacsim_generate"].get("camera_size", 96))


def rendered_visual(meta: dict):
    """The visual draw a source episode's cameras show: a re-rendered episode's own, else its draw's."""
    if "rerender" in meta:
        return meta["rerender"]["visual"]
    return meta.get("draw", {}).get("values", {}).get("visual")


def visual_draw(cfg: RerenderConfig, info: dict, task: str, draw_index: int, meta: dict):
    """One episode's visual draw: the source's own without --dr visual; with it, from the visual stream of
    (seed, task, draw) that `generate` draws from (the source's when seed and spec are the source's)."""
    from randomization.sampling import draw_episode
    if not cfg.dr_visual:
        return rendered_visual(meta)
    seed = info["tacsim_generate"]["seed"] if cfg.seed is None else cfg.seed
    return draw_episode(cfg.spec.replace(perturb=(), dr=("visual",)), seed, task, draw_index).values["visual"]


def _build_env(info: dict, task: str, size: int, views: tuple[str, ...]):
    """The source command's scene (its task options, sensor and tactile scale), cameras at `size`; no touch
    (the touch is carried over, and the gel's depth camera makes no view)."""
    from randomization.episode_env import env_spec
    from tacsim.gelsight.config import SensorConfig
    gen = info["tacsim_generate"]
    spec = env_spec(task, tuple(gen["spec"].get("dr", ())), gen.get("placement_scale", 1.0), camera_size=size,
                    views=views, cameras=True, tactile=False, tactile_scale=gen.get("tactile_scale", 1.0))
    return spec.make(SensorConfig.from_dict(info["tacsim_sensor"]["config"]))


def render_episode(env, recorder, randomizer, states: np.ndarray, views: tuple[str, ...], source_visual,
                   visual) -> dict[str, np.ndarray]:
    """Every frame of one episode rendered from its recorded scene states, under the visual draw `visual`.

    With the source's draw the view cameras are put where they were recorded; with another, a fixed camera
    stands where the new draw's jitter puts it and a mounted one (the wrist) moves with its link as
    recorded, its mount jittered anew. Returns {image key: (T, H, W, 3) uint8}."""
    randomizer.apply({"visual": visual})  # lights, ambient, bodies' colours, camera jitter
    same = visual == source_visual
    moved = {} if same else {
        name: randomizer.camera_pose(name, source_visual).inv() * cam.mount[2]
        for name, cam in env.cameras.items() if cam.mount is not None}
    out: dict[str, list] = {IMAGE_PREFIX + v: [] for v in views}
    for state in states:
        recorder.apply(state, cameras=same)
        for name, local in moved.items():
            env.cameras[name].set_pose(recorder.camera_pose(state, name) * local)
        env.world.update_render()
        for v in views:
            cam = env.cameras[v]
            cam.take_picture()
            out[IMAGE_PREFIX + v].append(cam.rgb())
    return {k: np.stack(v) for k, v in out.items()}


# --- one shard ----------------------------------------------------------------------------------------

def _features(m: dict, views: tuple[str, ...], size: int) -> list[layout.Feature]:
    """The source shard's features with its camera views replaced by `views` at `size` (the factory's order:
    numeric streams, cameras, touch)."""
    numeric = [layout.Feature(k, f["dtype"], tuple(f["shape"]), tuple(f["names"]) if f.get("names") else None)
               for k, f in m["features"].items() if f["dtype"] != "video"]
    cams = [layout.Feature(IMAGE_PREFIX + v, "video", (size, size, 3)) for v in views]
    touch = [layout.Feature(k, "video", tuple(f["shape"])) for k, f in m["features"].items()
             if f["dtype"] == "video" and not k.startswith(IMAGE_PREFIX)]
    return numeric + cams + touch


def rerender_shard(cfg_dict: dict, src_shard: int, dst_shard: int) -> dict:
    """Re-render one source shard into destination shard `dst_shard` (any process)."""
    from randomization.dataset import touch_record
    from randomization.dataset.pose_record import PoseTrack, read_states
    from randomization.shard_provenance import shard_versions
    from randomization.retouch import _source_episodes
    from randomization.scene_dr import SceneRandomizer
    from tacsim.gelsight.config import SensorConfig
    from tacsim.scene_record import SceneRecorder
    t0 = time.perf_counter()
    cfg = RerenderConfig.from_dict(cfg_dict)
    src, out = Path(cfg.src), Path(cfg.out)
    info = source_info(src)
    views = cfg.views or source_views(info)
    size = cfg.camera_size or source_camera_size(info)
    m = next(x for x in list_manifests(src) if x["shard"] == src_shard)
    if not m.get("pose_record"):
        raise RerenderError(f"{src}: shard {src_shard} has no pose record; make the corpus with `tacsim generate`")
    lay, states = read_states(src / m["pose_record"]["path"])
    listed = {e["episode_index"]: e for e in m["episodes"]}
    records = []
    env = _build_env(info, m["task"], size, views)
    try:
        recorder = SceneRecorder(env.world, env.cameras)
        recorder.check(lay)
        randomizer = SceneRandomizer(env)
        for row, frames, touch in _source_episodes(src, m):
            meta = json.loads(row["meta/json"])
            lo, hi = row["dataset_from_index"] - m["index_offset"], row["dataset_to_index"] - m["index_offset"]
            source_visual = rendered_visual(meta)
            visual = visual_draw(cfg, info, m["task"], row["draw_index"], meta)
            frames.update(render_episode(env, recorder, randomizer, states[lo:hi], views, source_visual, visual))
            meta["rerender"] = {"source_episode": row["episode_index"], "visual": visual, "camera_size": size,
                                "views": list(views)}
            records.append(EpisodeRecord(row["episode_index"], listed[row["episode_index"]]["task_index"],
                                         row["tasks"][0], frames, meta, draw_index=row.get("draw_index"),
                                         touch=None if touch is None else [touch_record.encode(r) for r in touch],
                                         poses=PoseTrack(lay, states[lo:hi])))
    finally:
        env.close()
    gen = info["tacsim_generate"]
    extra = {k: m[k] for k in ("task", "task_index", "seeds") if k in m}
    # The touch streams are the source's: copied file by file (a shard's episodes and frames do not change).
    copied = {k: (src / layout.video_path(k, m["shard"]), m["stats"][k]) for k, f in m["features"].items()
              if f["dtype"] == "video" and not k.startswith(IMAGE_PREFIX)}
    write_shard(out, dst_shard, records, _features(m, views, size), m["fps"], {
        **extra, "planned_episodes": [r.draw_index for r in records], "failed": [],
        "config": cfg.to_dict(), "rerender": {"source_shard": src_shard},
        "versions": shard_versions(SensorConfig.from_dict(info["tacsim_sensor"]["config"])),
        "seconds": time.perf_counter() - t0,
    }, tactile_compression=gen.get("tactile_compression", "fast"), copied_videos=copied)
    return {"shard": dst_shard, "episodes": len(records), "frames": sum(r.length for r in records),
            "seconds": time.perf_counter() - t0}


# --- the command ------------------------------------------------------------------------------------

def plan(cfg: RerenderConfig) -> list[tuple[int, int]]:
    """(source shard, destination shard) for every source shard with frames."""
    shards = [m["shard"] for m in list_manifests(Path(cfg.src)) if m["frames"]]
    return [(s, i) for i, s in enumerate(shards)]


def rerender(cfg: RerenderConfig, progress: bool = True) -> dict:
    """Run (or resume) every destination shard, finalize, validate. Returns a summary.

    Raises:
        RerenderError: the source has no pose record, or --out is foreign or another rerender's.
        ValueError: the source does not validate (its first problem is named).
    """
    from randomization.dataset.validate import validate
    info = source_info(cfg.src)
    problems = validate(cfg.src, check_hash=False)
    if problems:
        raise ValueError(f"{cfg.src} does not validate ({problems[0]}); fix or regenerate it before a rerender")
    claim_out(cfg.out, OWNER_MARKER, "rerender", cfg.to_dict(), RerenderError)
    out = Path(cfg.out)
    jobs = [(cfg.to_dict(), s, d) for s, d in plan(cfg) if not shard_is_complete(out, d)]
    t0 = time.perf_counter()
    stats = run_shards(jobs, rerender_shard, cfg.workers, progress, "rerendering")
    carried = {k: info[k] for k in ("tacsim_retouch", "retouched_from") if k in info}
    finalized = finalize(out, {"tacsim_generate": info["tacsim_generate"], **carried, "tacsim_rerender": cfg.to_dict(),
                               "rerendered_from": cfg.src, "tacsim_sensor": info["tacsim_sensor"]})
    problems = validate(out)
    if problems:
        raise RuntimeError(f"the re-rendered dataset {out} does not validate ({problems[0]}); this is a bug: please "
                           "report it with the command")
    seconds = time.perf_counter() - t0
    return {"out": str(out), "episodes": finalized["total_episodes"], "frames": finalized["total_frames"],
            "new_frames": stats["frames"], "seconds": round(seconds, 2),
            "frames_per_s": round(stats["frames"] / seconds, 1) if stats["frames"] and seconds > 0 else None}
