"""`tacsim experiment run|status|report`: run an experiment's stages in an experiment folder.

An experiment folder holds `experiment.json` (format, preset, the resolved preset config, which
experiments were asked for with how many seeds, and the commands), the stage cache under `stages/`
and the write-ups (`<name>.md`, `.csv`, `.json`, figures). One folder is bound to one preset; a
non-empty folder without `experiment.json` is refused, so nothing tacsim did not write is touched.
Several experiments run into one folder share their stages (`all` is the five of them).
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

from assets.files import write_json_atomic
from experiments import plan as P
from experiments.config import ExperimentConfig, load_preset
from experiments.folder import (FORMAT, MARKER, ExperimentFolderError, folder_state, folder_versions, read_marker,
                                requested)
from experiments.lanes import run_stages
from experiments.stages import STAGE_VERSIONS, StageStore
from experiments.thinning import thin_file


def _check_foreign(root: Path, flag: str, what: str) -> None:
    """A folder without the marker must be new or empty (assets.outputs.check_out_dir, the check every verb makes)."""
    from assets.outputs import check_out_dir
    try:
        check_out_dir(root, writer=f"tacsim did not write there (it is not {what})", flag=flag)
    except ValueError as exc:
        raise ExperimentFolderError(str(exc)) from None


def open_folder(out: str | Path, cfg: ExperimentConfig) -> dict:
    """Create or reopen the experiment folder for `cfg`; returns its marker."""
    root = Path(out)
    marker = read_marker(root) if root.exists() else None
    if marker is None:
        _check_foreign(root, "--out", "an experiment folder")
        root.mkdir(parents=True, exist_ok=True)
        marker = {"format": FORMAT, "preset": cfg.preset, "config": cfg.to_dict(), "experiments": {},
                  "commands": [], "created": time.time(), "stage_versions": dict(STAGE_VERSIONS)}
        write_json_atomic(root / MARKER, marker)
        return marker
    if marker.get("results_only"):
        raise ExperimentFolderError(f"{root} holds exported results (no corpora or checkpoints to run from); run "
                                    "into another --out, then `tacsim experiment export` that folder here")
    old = folder_versions(marker)
    if old != STAGE_VERSIONS:
        changed = ", ".join(f"{k} {old.get(k)} -> {v}" for k, v in STAGE_VERSIONS.items() if old.get(k) != v)
        raise ExperimentFolderError(f"{root} was made by an older tacsim whose stages differ ({changed}: e.g. corpora "
                                    "from another sensor model); its write-ups stay readable (`report`, `export`), "
                                    "but run into a new --out")
    if marker["preset"] != cfg.preset:
        raise ExperimentFolderError(f"{root} holds a {marker['preset']!r} experiment; use another --out for "
                                    f"preset {cfg.preset!r}")
    if _identity(marker["config"]) != _identity(json.loads(json.dumps(cfg.to_dict()))):
        # The preset file changed since: stages keyed by new inputs would sit beside the old ones and the
        # write-up could not say which config it reports. Keep one folder per config.
        raise ExperimentFolderError(f"experiments/configs/{cfg.preset}.yaml changed since {root} was started; "
                                    "use a new --out (or restore the file)")
    if marker["config"] != json.loads(json.dumps(cfg.to_dict())):  # new estimates or worker counts: keep them
        marker["config"] = cfg.to_dict()
        write_json_atomic(root / MARKER, marker)
    return marker


# Fields added to a section after folders were made, with the value those folders ran: a folder whose marker
# lacks one ran at that value, so the two spellings are one config.
ADDED_LATER = {"eval": {"end_lost_part": False}}


def _identity(cfg, section: str | None = None):
    """The config without what does not change results (description, time estimates, worker and thread counts)."""
    if isinstance(cfg, dict):
        later = ADDED_LATER.get(section, {})
        return {k: _identity(v, k) for k, v in cfg.items() if k not in ("description", "estimates", "workers", "threads")
                and not (k in later and v == later[k])}
    return cfg


@contextmanager
def _lock(root: Path):
    f = open(root / ".lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ExperimentFolderError(f"another `tacsim experiment run` is running in {root}; wait for it or "
                                    "use another --out") from None
    try:
        yield
    finally:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


def run(name: str, preset: str, out: str | Path, seeds: int | None = None, progress: bool = True,
        functions: dict | None = None, log=print, command: str | None = None, first_seed: int = 0,
        cores: int = 1) -> dict:
    """Run (or resume) experiment `name` for training seeds first_seed .. first_seed + seeds - 1; then
    rebuild the write-ups. Returns {"stages", "ran", "seconds", "written"}.

    A later seed can run in another folder (another session, another machine) with `first_seed`, and
    `export` then gathers the folders' results into one for the write-up.
    functions: stage functions by kind (default experiments.steps.STAGE_FUNCTIONS; tests pass doubles).
    cores: how many cores' worth of stages run at once (experiments.lanes; 1: one stage at a time, in this
    process; the CLI's default is experiments.lanes.default_cores()).
    """
    from experiments import steps

    if name not in P.NAMES:
        raise ValueError(f"unknown experiment {name!r}; use one of {', '.join(P.NAMES)}")
    cfg = load_preset(preset)
    seeds = cfg.seeds if seeds is None else seeds
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    if first_seed < 0:
        raise ValueError(f"--first-seed must be >= 0, got {first_seed}")
    if cores < 1:
        raise ValueError(f"--cores must be >= 1, got {cores}")
    seed_set = tuple(range(first_seed, first_seed + seeds))
    fns = functions or steps.STAGE_FUNCTIONS
    steps.PROGRESS["on"] = progress
    marker = open_folder(out, cfg)
    root = Path(out)
    store = StageStore(root)
    with _lock(root):
        marker = read_marker(root)
        marker["experiments"][name] = list(P.seed_union(marker["experiments"].get(name, 0), seed_set))
        command = command or (f"experiments.runner.run({name!r}, {preset!r}, {str(out)!r}, seeds={seeds}, "
                              f"first_seed={first_seed})")
        marker["commands"].append({"argv": command, "name": name, "preset": preset, "seeds": list(seed_set),
                                   "started": time.time()})
        write_json_atomic(root / MARKER, marker)
        stages = P.plan(name, cfg, seed_set)
        todo = [s for s in stages if not store.is_done(s)]
        log(f"experiment {name} (preset {preset}, seed{'s' * (seeds > 1)} {_seeds_text(seed_set)}): {len(stages)} stages, "
            f"{len(stages) - len(todo)} done, {len(todo)} to run in {root}")
        t0 = time.perf_counter()
        from experiments.report import write_reports

        def announce(k, st):
            est = estimate(store, cfg, st)
            log(f"[{k}/{len(todo)}] {st.kind} {st.label} ({st.key})" + (f", ~{_fmt_s(est)}" if est else ""))

        def finished(k, st, seconds):
            log(f"[{k}/{len(todo)}] {st.kind} {st.label} done in {_fmt_s(seconds)}")

        try:
            run_stages(todo, store, fns, cores, log, announce, finished, progress)
        except Exception:
            # A failed stage stops the run; the write-ups still show everything finished before it.
            try:
                write_reports(root)
            except Exception as exc:  # never hide the stage's own error behind a report problem
                log(f"(the write-ups could not be rebuilt: {type(exc).__name__}: {exc})")
            raise
        finally:
            steps.close_pools()
        written = write_reports(root)
    return {"stages": len(stages), "ran": len(todo), "seconds": time.perf_counter() - t0, "written": written}


# -- time estimates --------------------------------------------------------------------------------
def estimate(store: StageStore, cfg: ExperimentConfig, st, records: list[dict] | None = None) -> float | None:
    """Seconds a stage should take: from this folder's finished stages of its kind (and group) per unit
    of work, else the preset's measured `estimates` (seconds per unit by kind, optionally by group)."""
    records = store.done_records() if records is None else records
    same = [r for r in records if r["kind"] == st.kind and r.get("group", "") == st.group and r.get("units")]
    if not same:
        same = [r for r in records if r["kind"] == st.kind and r.get("units")]
    if same:
        rates = sorted((r["seconds"] + r.get("seconds_earlier_attempts", 0.0)) / r["units"] for r in same)
        return rates[len(rates) // 2] * st.units
    prior = cfg.estimates.get(st.kind)
    if isinstance(prior, dict):
        prior = prior.get(st.group, prior.get("default"))
    return None if prior is None else float(prior) * st.units


def _seeds_text(seeds) -> str:
    return ", ".join(map(str, seeds)) or "none"


def _fmt_s(s: float | None) -> str:
    if s is None or (isinstance(s, float) and math.isnan(s)):
        return "?"
    s = float(s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def status(out: str | Path) -> dict:
    """Every stage the folder's experiments need: done (wall time), running (elapsed), left (estimate)."""
    root, marker, cfg = folder_state(out)
    store = StageStore(root)
    records = store.done_records()
    stages = P.plan(list(requested(marker)), cfg, requested(marker), folder_versions(marker))
    rows, totals = [], {"done": 0, "running": 0, "left": 0}
    left_s, known = 0.0, True
    for st in stages:
        rec = store.record(st)
        if rec is not None:
            state, secs = "done", rec["seconds"] + rec.get("seconds_earlier_attempts", 0.0)
        else:
            run_info = store.running(st)
            est = estimate(store, cfg, st, records)
            if run_info is not None:
                state, secs = "running", time.time() - run_info["started"]
                if est is not None:
                    left_s += max(0.0, est - secs)
            else:
                state, secs = "left", est
                if est is None:
                    known = False
                else:
                    left_s += est
        totals[state] += 1
        rows.append({"kind": st.kind, "label": st.label, "key": st.key, "state": state, "seconds": secs,
                     "partial": (not store.is_done(st)) and store.partial(st).exists()})
    return {"dir": str(root), "preset": marker["preset"], "experiments": requested(marker), "stages": rows,
            "totals": totals, "left_seconds": left_s, "left_estimate_complete": known}


def format_status(s: dict) -> str:
    lines = [f"{s['dir']}: preset {s['preset']}, experiments "
             + ", ".join(f"{k} (seed{'s' * (len(v) > 1)} {_seeds_text(v)})" for k, v in s["experiments"].items())]
    for r in s["stages"]:
        what = {"done": f"done in {_fmt_s(r['seconds'])}", "running": f"running for {_fmt_s(r['seconds'])}",
                "left": f"left, ~{_fmt_s(r['seconds'])}" + (" (resumes a partial run)" if r["partial"] else "")}[r["state"]]
        lines.append(f"  {r['state']:<7} {r['kind']:<10} {r['label']:<44} {what}")
    t = s["totals"]
    lines.append(f"{t['done']} done, {t['running']} running, {t['left']} left; about {_fmt_s(s['left_seconds'])} to go"
                 + ("" if s["left_estimate_complete"] else " (some stages have no estimate yet)"))
    return "\n".join(lines)


def report(out: str | Path) -> list[str]:
    """Rebuild every write-up of the folder from the finished stages; returns the files written."""
    from experiments.report import write_reports

    root, _, _ = folder_state(out)
    return write_reports(root)


# -- gathering runs ----------------------------------------------------------------------------------
# What of a finished stage an exported folder keeps: its record, and the products the write-ups read
# (an evaluation's records, thinned by experiments.thinning, and its summary.json, the t-SNE points); never corpora,
# checkpoints or videos, nor an evaluation's summary.md (summary.json in Markdown: 55 more files a seed, which on
# disk cost as much as the summaries themselves).
EXPORTED_FILES = {"eval": ("eval/episodes.jsonl", "eval/summary.json"),
                  "primitives": ("primitives.npz",)}


def export(src: str | Path, into: str | Path) -> dict:
    """Copy the results of run folder `src` into the results folder `into` (created if new): every
    finished stage's stage.json and the small files the write-ups read, then rebuild the write-ups
    there. Several runs of one preset (e.g. one seed per session, `--first-seed`) gather into one
    folder this way; a stage two runs share (the demos, the CMP) is kept from the first exported. A seed the
    write-ups show is one whose stages are all done in `src`; the finished stages of one still running are copied
    and join the write-ups when a later export finds the seed whole.
    Returns {"copied", "kept", "seeds", "written"}."""
    from experiments.report import write_reports

    root, marker, cfg = folder_state(src)
    if marker.get("results_only"):
        raise ExperimentFolderError(f"{root} is itself an exported results folder; export the run folder it came from")
    dest = Path(into)
    dmarker = read_marker(dest) if dest.is_dir() else None
    if dmarker is None:
        _check_foreign(dest, "--into", "an experiment results folder")
        dest.mkdir(parents=True, exist_ok=True)
        dmarker = {"format": FORMAT, "preset": marker["preset"], "config": marker["config"], "experiments": {},
                   "commands": [], "created": time.time(), "results_only": True, "sources": [],
                   "stage_versions": folder_versions(marker)}
        write_json_atomic(dest / MARKER, dmarker)
    elif not dmarker.get("results_only"):
        raise ExperimentFolderError(f"{dest} is a run folder, not a results folder; export into a new --into")
    elif dmarker["preset"] != marker["preset"] or _identity(dmarker["config"]) != _identity(marker["config"]) \
            or folder_versions(dmarker) != folder_versions(marker):
        raise ExperimentFolderError(f"{root} was run with another preset, config or tacsim than the results in {dest}; "
                                    "export it into another --into")
    copied = kept = 0
    with _lock(dest):
        for rec_path in sorted((root / "stages").glob("*/*/stage.json")):
            folder = rec_path.parent
            if folder.name.startswith("."):
                continue
            target = dest / "stages" / folder.parent.name / folder.name
            if (target / "stage.json").is_file():
                kept += 1
                continue
            kind = folder.parent.name
            work = target.with_name(f".{target.name}.partial")
            if work.exists():
                shutil.rmtree(work)
            for rel in EXPORTED_FILES.get(kind, ()):
                if (folder / rel).is_file():
                    (work / rel).parent.mkdir(parents=True, exist_ok=True)
                    if rel.endswith("episodes.jsonl"):  # per-step series summarised (experiments.thinning)
                        thin_file(folder / rel, work / rel)
                    else:
                        shutil.copy2(folder / rel, work / rel)
            work.mkdir(parents=True, exist_ok=True)
            shutil.copy2(rec_path, work / "stage.json")
            os.rename(work, target)  # the commit point, as StageStore.execute's
            copied += 1
        dmarker = read_marker(dest)
        src_store = StageStore(root)
        for name, seeds in marker["experiments"].items():
            # Only the seeds whose stages are all done: a seed still running in `src` (its folder takes seeds one
            # after another) is exported with the next export, not shown as a table of missing cells now.
            whole = [s for s in P.seed_list(seeds) if all(
                src_store.is_done(st) for st in P.plan(name, cfg, (s,), folder_versions(marker)))]
            dmarker["experiments"][name] = list(P.seed_union(dmarker["experiments"].get(name, 0), whole))
        dmarker["commands"] += [c for c in marker.get("commands", []) if c not in dmarker["commands"]]
        dmarker["sources"].append({"dir": str(root.resolve()), "exported": time.time(), "copied": copied,
                                   "kept": kept})
        write_json_atomic(dest / MARKER, dmarker)
        written = write_reports(dest)
    return {"copied": copied, "kept": kept, "seeds": requested(dmarker), "written": written}
