"""Who owns an output folder: a new or empty one is claimed with a marker before the first shard, one
holding another command's shards (or older code's, or other versions') is refused, and what a run that
finished no shard wrote is taken back."""

from __future__ import annotations

from pathlib import Path

from assets.files import write_json_atomic
from randomization.dataset.validate import lossy_camera_shards
from randomization.dataset.writer import list_manifests
from randomization.generate_config import GenerateConfig, command_identity, stored_draw_budget
from randomization.shard_provenance import shard_versions

# Written first into a new output folder: from then on the folder is tacsim's, even before its first
# shard's manifest lands (a run killed that early leaves data files that the rerun overwrites).
OWNER_MARKER = "meta/tacsim-generate.json"


def check_resumable(cfg: GenerateConfig) -> None:
    """A folder from another command must not be mixed into: compare the stored command's content
    (tasks, counts, spec, sizes, seed, mode, ...), the package versions that wrote its shards and whether
    they record the streams this factory records."""
    import json

    from tacsim.obs_keys import CONTROLLER_TARGET
    want = command_identity(json.loads(json.dumps(cfg.to_dict())))  # as stored: tuples become lists
    versions = json.loads(json.dumps(shard_versions(cfg.sensor_config())))
    marker = Path(cfg.out) / OWNER_MARKER
    started = [{"config": json.loads(marker.read_text())["tacsim_generate"]}] if marker.is_file() else []
    manifests = list_manifests(Path(cfg.out))
    for m in started + manifests:
        stored = m.get("config")
        if stored and command_identity(stored) != want:
            stored = command_identity(stored)
            diff = sorted(k for k in stored.keys() | want.keys() if stored.get(k) != want.get(k))
            what = "holds shards of" if manifests else "was started by (no shard finished: a run killed early)"
            raise ValueError(f"{cfg.out} {what} a different generate command (differs in {', '.join(diff)}); "
                             "use another --out, or the same arguments to resume")
        if stored and stored_draw_budget(stored) > cfg.draw_budget:
            # A larger budget only adds later draws; a smaller one would leave shards the plan no longer has.
            raise ValueError(f"{cfg.out} was started with --max-draws {stored_draw_budget(stored)}; resume it "
                             "with at least that many (a larger budget adds draws, a smaller one cannot take any back)")
        have = m.get("versions")
        if have and have != versions:
            diff = sorted(k for k in have.keys() | versions.keys() if have.get(k) != versions.get(k))
            shown = ", ".join(f"{k} {have.get(k)} (now {versions.get(k)})" for k in diff)
            raise ValueError(f"{cfg.out} holds shards written with other package versions or another sensor model: "
                             f"{shown}; mixing them would "
                             "give a dataset whose episodes differ in how they were made: use another --out, or "
                             "resume with those versions")
    if any(CONTROLLER_TARGET not in m.get("features", {}) for m in manifests):
        # The same command and versions, older code: resumed, its finished shards would be kept beside new
        # ones that record the target, a corpus LeRobot cannot load (validate names it).
        raise ValueError(f"{cfg.out} holds shards made before {CONTROLLER_TARGET} was recorded (issue 30); use "
                         "another --out (new shards would record it, these do not)")
    if lossy_camera_shards(manifests):
        # Resumed, its lossy camera shards would sit beside lossless ones: a corpus that trains on two kinds
        # of pixels (validate notes it).
        raise ValueError(f"{cfg.out} holds shards whose camera video is lossy H.264 (made before issue 30); use "
                         "another --out (new shards store lossless camera video, these do not)")


def claim_out_dir(cfg: GenerateConfig) -> None:
    """Refuse a folder tacsim did not write: only a missing or empty folder, or one holding this
    factory's own shards (or its marker), may be written into. Nothing else is ever overwritten: a
    LeRobot dataset uses the same file names as ours."""
    import json

    from assets.outputs import check_out_dir
    root = Path(cfg.out)
    ours = root.is_dir() and ((root / OWNER_MARKER).is_file() or bool(list_manifests(root)))
    if not ours:
        check_out_dir(root, writer="of no tacsim dataset")
    try:
        root.mkdir(parents=True, exist_ok=True)
        if not (root / OWNER_MARKER).is_file():
            write_json_atomic(root / OWNER_MARKER, {"tacsim_generate": json.loads(json.dumps(cfg.to_dict()))})
    except OSError as exc:
        raise ValueError(f"cannot write --out {root}: {exc.strerror or exc}; choose a writable folder") from None


def take_back(root: Path, created: Path | None, before: set[Path] | None) -> None:
    """Remove what a run that finished no shard wrote: the folder it created (and any parents it made),
    or what it added to a folder that held only `before`."""
    import shutil
    if created is not None:
        shutil.rmtree(created, ignore_errors=True)
        return
    for p in sorted(set(root.rglob("*")) - before, key=lambda q: len(q.parts), reverse=True):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
