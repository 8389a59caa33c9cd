"""`tacsim dataset retouch`: a recorded corpus re-touched with another sensor, without simulating it.

Nothing a sensor's optics change feeds back into a trajectory, so the touch streams of a corpus
(`observation.tactile.image`, and `observation.tactile.markers` in full mode) can be made again from
its touch record (randomization.dataset.touch_record) with another sensor description, another
calibration or new tactile draws, `--variants K` times per source episode; every other stream (state,
actions, cameras, labels, the forces, which are the physics') is carried over. The output has the
source's layout and features, shard by shard: destination shard s * K + k holds variant k of source
shard s, written atomically by the factory's writer, so a killed run resumes where it stopped and the
result validates like a generated corpus. With the source's own sensor and draws it reproduces the
source's touch streams bit for bit (tests/randomization/test_retouch.py).

Mechanics stay the source's: the record holds the indentation, shear and twist the source sensor's gel
took, so a sensor whose gel geometry differs (image size, scale, depth render) is refused; its optics,
markers and noise may differ freely.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, finalize, list_manifests, shard_is_complete, write_shard
from randomization.derived_corpus import claim_out, generated_source_info, run_shards
from randomization.specs import RandomizationSpec

# Written first into a new output folder (as generate's meta/tacsim-generate.json): the folder is
# retouch's from then on, and a rerun with the same arguments resumes it.
OWNER_MARKER = "meta/tacsim-retouch.json"
TOUCH_KEYS = (layout.TACTILE_VIDEO_KEY, "observation.tactile.markers")


class RetouchError(ValueError):
    """The source cannot be re-touched as asked (no record, another geometry, a foreign --out)."""


@dataclass(frozen=True)
class RetouchConfig:
    """Everything that determines a re-touched dataset (stored in its manifests and meta/info.json).

    sensor: a sensor YAML for the new touch (None: the source's own sensor).
    calibration: a calibration .npz (`tacsim sensor calibrate`) replacing that sensor's optics.
    dr_tactile: new tactile draws (from `spec`'s tactile ranges and `seed`); without it every variant
        keeps the source episode's own draw.
    seed: the draws' global seed (None: the source's); variant 0 with the source's seed and spec
        draws what the source drew.
    """

    src: str
    out: str
    sensor: str | None = None
    calibration: str | None = None
    dr_tactile: bool = False
    spec: RandomizationSpec = dataclasses.field(default_factory=RandomizationSpec)
    seed: int | None = None
    variants: int = 1
    workers: int = 1

    def __post_init__(self) -> None:
        for name in ("src", "out", "sensor", "calibration"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, str(Path(v).expanduser().resolve()))
        if self.sensor is not None and self.calibration is not None:
            raise RetouchError("give --sensor YAML or --calibration NPZ, not both (a YAML names its own calibration)")
        if not isinstance(self.variants, int) or self.variants < 1:
            raise RetouchError(f"--variants must be a positive integer, got {self.variants!r}")
        if self.variants > 1 and not self.dr_tactile:
            raise RetouchError("--variants K > 1 needs --dr tactile: without new draws every variant is the same")
        if not isinstance(self.workers, int) or self.workers < 1:
            raise RetouchError(f"--workers must be a positive integer, got {self.workers!r}")
        if self.seed is not None and (not isinstance(self.seed, int) or self.seed < 0):
            raise RetouchError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if Path(self.out) == Path(self.src):
            raise RetouchError("--out must be a new folder: retouch never writes into its source")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["spec"] = self.spec.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RetouchConfig":
        return cls(**{**d, "spec": RandomizationSpec.from_dict(d["spec"])})


# --- the source -------------------------------------------------------------------------------------

def source_info(src: str | Path) -> dict:
    """The source's meta/info.json, checked for what a retouch needs.

    Raises:
        RetouchError: not a finalized dataset, not made by `tacsim generate`, or without a touch record.
    """
    info = generated_source_info(src, RetouchError, "the touch record a retouch renders from")
    if not info.get("tacsim_touch_record"):
        raise RetouchError(f"{src} has no touch record (made before issue 32, or with --no-touch-record): its touch "
                           "cannot be re-made without simulating it again; make it with `tacsim generate` (the "
                           "record is on by default)")
    return info


def source_sensor(info: dict):
    """The nominal sensor the source was made with, at its tactile scale (the env's)."""
    from tacsim.gelsight.config import SensorConfig, scaled_sensor_config
    return scaled_sensor_config(SensorConfig.from_dict(info["tacsim_sensor"]["config"]),
                                info["tacsim_generate"].get("tactile_scale", 1.0))


def target_sensor(cfg: RetouchConfig, info: dict):
    """The nominal sensor of the new touch, at the source's tactile scale; refused if the record
    cannot serve it (another image size, scale or depth render)."""
    from tacsim.gelsight.config import SensorConfig, load_sensor_config, scaled_sensor_config
    if cfg.sensor is not None:
        base = load_sensor_config(cfg.sensor)
        what = f"--sensor {cfg.sensor}"
    else:
        base = SensorConfig.from_dict(info["tacsim_sensor"]["config"])
        what = "the source's sensor"
    calibration = None
    if cfg.calibration is not None:
        from tacsim.gelsight.calibration import load_calibration
        calibration = load_calibration(cfg.calibration)  # a bad file is refused here, with its own message
        base = base.replace(optics=dataclasses.replace(base.optics, calibration=cfg.calibration))
        what = f"the source's sensor with --calibration {cfg.calibration}"
    scale = info["tacsim_generate"].get("tactile_scale", 1.0)
    new, old = scaled_sensor_config(base, scale), source_sensor(info)
    if calibration is not None:
        check_calibration_window(calibration, new, cfg.calibration)
    geometry = lambda c: (c.width_px, c.height_px, c.mm_per_px, c.depth_render_scale)  # noqa: E731
    if not all(math.isclose(a, b, rel_tol=1e-9) for a, b in zip(geometry(new), geometry(old))):
        raise RetouchError(
            f"the record serves a {old.width_px} x {old.height_px} px sensor at {old.mm_per_px:.4g} mm/px whose depth "
            f"renders at {old.depth_render_scale:g} of that; {what} is {new.width_px} x {new.height_px} px at "
            f"{new.mm_per_px:.4g} mm/px, depth at {new.depth_render_scale:g} (at the source's tactile scale {scale:g}): "
            "give it the source's size, mm_per_px and depth_render_scale (the optics may differ)")
    return new


# The least share of the record's gel window, per axis, a calibration's frames must cover: beyond them the
# optics replicate the frames' edge (constants.resample_to_sensor), so a small calibration would paint most of
# the gel with one edge row. The `taxim` GelSight Mini frames cover 93 % of the Mini's window (18.9 x 14.2 of
# 20.3 x 15.2 mm).
MIN_CALIBRATION_COVER = 0.8


def check_calibration_window(calibration, sensor, path) -> None:
    """Refuse a calibration whose frames cover too little of the sensor's gel window (RetouchError)."""
    h, w = calibration.background.shape[:2]
    cal_mm = (w * calibration.mm_per_px, h * calibration.mm_per_px)
    gel_mm = (sensor.width_px * sensor.mm_per_px, sensor.height_px * sensor.mm_per_px)
    if min(c / g for c, g in zip(cal_mm, gel_mm)) < MIN_CALIBRATION_COVER:
        raise RetouchError(
            f"--calibration {path} was fitted on {w} x {h} px frames at {calibration.mm_per_px:.4g} mm/px "
            f"({cal_mm[0]:.1f} x {cal_mm[1]:.1f} mm), which cover less than {MIN_CALIBRATION_COVER:.0%} of the "
            f"record's {gel_mm[0]:.1f} x {gel_mm[1]:.1f} mm gel window: calibrate from frames of the whole window "
            "(`tacsim sensor calibrate` on full-size presses)")


def tactile_draw(cfg: RetouchConfig, info: dict, task: str, draw_index: int, variant: int,
                 source_draw: dict) -> dict | None:
    """The tactile draw of one variant of one episode: the source's own without --dr tactile; with it,
    variant 0 from the draws' own stream for (seed, task, draw) (the source's when seed and spec are
    the source's) and variant k > 0 from SeedSequence([seed, task, draw, k])."""
    from randomization.sampling import draw_episode, draw_tactile, task_key
    if not cfg.dr_tactile:
        return source_draw.get("values", {}).get("tactile")
    seed = info["tacsim_generate"]["seed"] if cfg.seed is None else cfg.seed
    spec = cfg.spec.replace(perturb=(), dr=("tactile",))
    if variant == 0:
        return draw_episode(spec, seed, task, draw_index).values["tactile"]
    return draw_tactile(spec.tactile, np.random.default_rng(
        np.random.SeedSequence([int(seed), task_key(task), int(draw_index), int(variant)])))


# --- one shard ----------------------------------------------------------------------------------------

def _features(manifest: dict) -> list[layout.Feature]:
    return [layout.Feature(k, f["dtype"], tuple(f["shape"]), None if f["dtype"] == "video" else
                           (tuple(f["names"]) if f.get("names") else None))
            for k, f in manifest["features"].items()]


def _source_episodes(src: Path, m: dict):
    """(episodes table rows, frame arrays per episode, touch records per episode or None when the shard has
    no touch record) of one source shard."""
    from randomization.dataset.touch_record import read_records
    data = pq.read_table(src / layout.data_path(m["shard"]))
    eps = pq.read_table(src / layout.episodes_path(m["shard"])).to_pylist()
    feats = m["features"]
    cols = {}
    for k, f in feats.items():
        if f["dtype"] == "video":
            continue
        col = data.column(k)
        flat = col.combine_chunks().flatten().to_numpy() if f["shape"] != [1] else col.to_numpy()
        cols[k] = flat.reshape(data.num_rows, *f["shape"]) if f["shape"] != [1] else flat.reshape(-1, 1)
    # The camera streams are copied file by file (retouch_shard), not decoded.
    records = read_records(src / m["touch_record"]["path"]) if m.get("touch_record") else None
    out = []
    for row in eps:
        lo, hi = row["dataset_from_index"] - m["index_offset"], row["dataset_to_index"] - m["index_offset"]
        frames = {k: v[lo:hi] for k, v in cols.items()}
        out.append((row, frames, None if records is None else records[lo:hi]))
    return out


def retouch_shard(cfg_dict: dict, src_shard: int, variant: int, dst_shard: int) -> dict:
    """Re-touch variant `variant` of one source shard into destination shard `dst_shard` (any process)."""
    from randomization.shard_provenance import shard_versions
    from randomization.sensor_dr import randomized_sensor_config
    from tacsim.gelsight.config import sensor_model_id
    from tacsim.gelsight.constants import build_constants
    from tacsim.gelsight.record import render_record
    t0 = time.perf_counter()
    cfg = RetouchConfig.from_dict(cfg_dict)
    src, out = Path(cfg.src), Path(cfg.out)
    info = source_info(src)
    base = target_sensor(cfg, info)
    m = next(x for x in list_manifests(src) if x["shard"] == src_shard)
    features = _features(m)
    listed = {e["episode_index"]: e for e in m["episodes"]}
    # The touch record is the new touch's input, unchanged, and the pose record travels with the cameras it can
    # re-render (randomization.rerender): both are copied file by file, as the cameras are.
    copied = {k: (src / m[k]["path"], m[k]) for k in ("touch_record", "pose_record") if m.get(k)}
    records = []
    for row, frames, touch in _source_episodes(src, m):
        meta = json.loads(row["meta/json"])
        draw = tactile_draw(cfg, info, m["task"], row["draw_index"], variant, meta.get("draw", {}))
        const = build_constants(randomized_sensor_config(base, draw))
        rendered = [render_record(r, const) for r in touch]
        frames[layout.TACTILE_VIDEO_KEY] = np.stack([f.image for f in rendered])
        if "observation.tactile.markers" in m["features"]:
            frames["observation.tactile.markers"] = np.stack([f.markers_current.reshape(-1) for f in rendered])
        meta["retouch"] = {"source_episode": row["episode_index"], "variant": variant,
                           "tactile": draw, "sensor_model": sensor_model_id(base)}
        # Provisional numbers, unique and in the source's order; finalize makes them 0..N-1.
        records.append(EpisodeRecord(row["episode_index"] * cfg.variants + variant,
                                     listed[row["episode_index"]]["task_index"], row["tasks"][0], frames, meta,
                                     draw_index=row.get("draw_index")))
    gen = info["tacsim_generate"]
    extra = {k: m[k] for k in ("task", "task_index", "seeds") if k in m}
    # The shard's episodes in the source's order: its camera files hold exactly their frames.
    cameras = {k: (src / layout.video_path(k, m["shard"]), m["stats"][k]) for k, f in m["features"].items()
               if f["dtype"] == "video" and k not in TOUCH_KEYS}
    write_shard(out, dst_shard, records, features, m["fps"], {
        **extra, "planned_episodes": [r.draw_index for r in records], "failed": [],
        "config": cfg.to_dict(), "retouch": {"source_shard": src_shard, "variant": variant},
        "versions": shard_versions(base), "seconds": time.perf_counter() - t0,
    }, tactile_compression=gen.get("tactile_compression", "fast"), copied_videos=cameras, copied_records=copied)
    return {"shard": dst_shard, "episodes": len(records), "frames": sum(r.length for r in records),
            "seconds": time.perf_counter() - t0}


# --- the command ------------------------------------------------------------------------------------

def plan(cfg: RetouchConfig) -> list[tuple[int, int, int]]:
    """(source shard, variant, destination shard) for every source shard with frames."""
    shards = [m["shard"] for m in list_manifests(Path(cfg.src)) if m["frames"]]
    return [(s, k, i * cfg.variants + k) for i, s in enumerate(shards) for k in range(cfg.variants)]


def retouch(cfg: RetouchConfig, progress: bool = True) -> dict:
    """Run (or resume) every destination shard, finalize, validate. Returns a summary.

    Raises:
        RetouchError: the source has no touch record, the sensor does not fit it, --out is foreign.
        ValueError: the source does not validate (its first problem is named).
    """
    from randomization.dataset.validate import validate
    from tacsim.gelsight.config import sensor_model_id
    info = source_info(cfg.src)
    sensor = target_sensor(cfg, info)
    problems = validate(cfg.src, check_hash=False)
    if problems:
        raise ValueError(f"{cfg.src} does not validate ({problems[0]}); fix or regenerate it before a retouch")
    claim_out(cfg.out, OWNER_MARKER, "retouch", cfg.to_dict(), RetouchError)
    out = Path(cfg.out)
    jobs = [(cfg.to_dict(), s, k, d) for s, k, d in plan(cfg) if not shard_is_complete(out, d)]
    t0 = time.perf_counter()
    stats = run_shards(jobs, retouch_shard, cfg.workers, progress, "retouching")
    carried = {k: info[k] for k in ("tacsim_rerender", "rerendered_from") if k in info}  # a re-rendered source's
    finalized = finalize(out, {"tacsim_generate": info["tacsim_generate"], **carried, "tacsim_retouch": cfg.to_dict(),
                               "retouched_from": cfg.src,
                               "tacsim_sensor": {"id": sensor_model_id(sensor), "config": sensor.to_dict()}})
    problems = validate(out)
    if problems:
        raise RuntimeError(f"the retouched dataset {out} does not validate ({problems[0]}); this is a bug: please "
                           "report it with the command")
    seconds = time.perf_counter() - t0
    return {"out": str(out), "episodes": finalized["total_episodes"], "frames": finalized["total_frames"],
            "new_frames": stats["frames"], "variants": cfg.variants, "seconds": round(seconds, 2),
            "frames_per_s": round(stats["frames"] / seconds, 1) if stats["frames"] and seconds > 0 else None}
