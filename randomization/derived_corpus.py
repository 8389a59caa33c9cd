"""What `dataset retouch` and `dataset rerender` share: both make a new corpus from a finished `tacsim generate`
corpus without simulating it again, shard for shard, in an --out folder they own.

- `generated_source_info`: the source's meta/info.json, refused unless `tacsim generate` made it;
- `claim_out`: the --out folder, new or empty (then marked as this command's) or this command's earlier one;
- `run_shards`: every unfinished destination shard, in worker processes or here, with a progress bar;
- `command_identity`: what makes two such commands the same (where they run and how many workers do not).
Each verb keeps its own checks of the record it renders from, and its own messages' words.
"""

from __future__ import annotations

import json
from pathlib import Path

from assets.files import write_json_atomic

NOT_IDENTITY = ("out", "workers")


def command_identity(d: dict) -> dict:
    """What makes two retouch (or rerender) commands the same (where they run does not)."""
    return {k: v for k, v in d.items() if k not in NOT_IDENTITY}


def generated_source_info(src: str | Path, error: type[Exception], needs: str) -> dict:
    """The source's meta/info.json, made by `tacsim generate` (a recorded command and sensor).

    Args:
        error: the verb's error class; needs: what only a simulated corpus has, for the message
            (e.g. "the touch record a retouch renders from").
    """
    src = Path(src)
    path = src / "meta" / "info.json"
    if not path.is_file():
        raise error(f"{src} is not a tacsim dataset (no meta/info.json); make one with `tacsim generate`")
    info = json.loads(path.read_text())
    if "tacsim_generate" not in info or "tacsim_sensor" not in info:
        raise error(f"{src} was not made by `tacsim generate` (no recorded command or sensor): only a "
                    f"simulated corpus has {needs}")
    return info


def claim_out(out: str | Path, marker: str, verb: str, cfg_dict: dict, error: type[Exception]) -> None:
    """The --out folder: new or empty (then marked as this `verb`'s, e.g. "retouch", in `marker`, a path
    relative to it), or this command's earlier one."""
    from assets.outputs import check_out_dir
    out = Path(out)
    marker = out / marker
    key = f"tacsim_{verb}"
    if marker.is_file():
        stored = json.loads(marker.read_text())[key]
        if command_identity(stored) != command_identity(cfg_dict):
            diff = sorted(k for k in stored.keys() | cfg_dict.keys()
                          if k not in NOT_IDENTITY and stored.get(k) != cfg_dict.get(k))
            raise error(f"{out} holds another {verb} (differs in {', '.join(diff)}); use another --out, or "
                        "the same arguments to resume")
        return
    check_out_dir(out, writer=f"of no tacsim {verb}")
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(marker, {key: cfg_dict})


def run_shards(jobs: list[tuple], shard_fn, workers: int, progress: bool, desc: str) -> dict:
    """Run `shard_fn(*job)` for every job (in `workers` processes when more than one job and worker), with a
    progress bar. Returns the episodes and frames the shards report."""
    from tqdm import tqdm
    stats = {"episodes": 0, "frames": 0}
    bar = tqdm(total=len(jobs), unit="shard", disable=not progress, desc=desc)

    def on_result(r: dict) -> None:
        stats["episodes"] += r["episodes"]
        stats["frames"] += r["frames"]
        bar.update(1)

    try:
        if workers > 1 and len(jobs) > 1:
            from randomization.local_backend import WorkerPool
            pool = WorkerPool(workers, shard_fn)
            try:
                pool.run(jobs, on_result)
            finally:
                pool.close()
        else:
            for j in jobs:
                on_result(shard_fn(*j))
    finally:
        bar.close()
    return stats
