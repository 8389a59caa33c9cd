"""Fingerprints of what `tacsim generate`, `tacsim eval` and `tacsim press` write for one seed each
(issue 34 requirement 6, the test is tests/test_outputs_unchanged.py).

A fingerprint is the sha256 of canonicalised content, one per stream: every parquet column's values
(not the file's bytes), every video's decoded frames, the eval records without their wall-clock and
path fields, press's decoded images and arrays. Left out, as not behaviour: the manifests and
info.json (file lists, hashes, seconds, the out path), the pose record (record/poses, new in #32),
the eval summary's Wilson bounds (the exact z since #34) and wall seconds, the eval records' fields added since
(EVAL_ADDED), press's contact sheet (a drawing of the other outputs).

The stored fingerprints (tests/data/outputs_unchanged.json) were computed on commit 3bd8726, the tree
before the house refactors. To compute them again, on a new platform or after a deliberate change
of behaviour, from a tree you trust (its CLI must accept the same flags):

    git worktree add /tmp/before 3bd8726
    .venv/bin/python -m tests.outputs_fingerprint --regenerate --tree /tmp/before
    git worktree remove --force /tmp/before

`--tree` defaults to this checkout; without `--regenerate` it prints which streams differ from the
stored fingerprints (exit 1 if any).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STORED = ROOT / "tests" / "data" / "outputs_unchanged.json"
SENSOR_YAML = "tacsim/gelsight/configs/gelsight_mini.yaml"  # relative to the tree that runs

# One seed each, tiny: a 40-step PegInHole episode (a timeout; kept, not replaced by further draws).
COMMANDS: dict[str, list[str]] = {
    "generate": ["generate", "--task", "PegInHole", "--episodes", "1", "--seed", "0", "--mode", "full",
                 "--camera-size", "32", "--tactile-scale", "0.25", "--max-steps", "40", "--keep-failures"],
    "eval": ["eval", "--policy", "expert", "--task", "PegInHole", "--episodes", "1", "--seed", "1000",
             "--max-steps", "40", "--quiet"],
    # The sensor passed explicitly: before #34 item 1 PressConfig() defaulted to the analytic optics.
    "press": ["press", "--depth-mm", "1.0", "--shear-mm", "0.5", "0.0", "--twist-deg", "2.0",
              "--sensor", "{tree}/" + SENSOR_YAML],
}
# Eval record fields that are wall-clock time or paths, not behaviour.
EVAL_VOLATILE = frozenset({"wall_s", "seconds", "video", "out", "path", "timestamp", "started", "finished"})
# Eval record fields added after the stored fingerprints: diagnostics of behaviour the other fields already fix
# (gripper_runs: the gripper command each step sent, 2026-12-24). Left out, as the pose record is.
EVAL_ADDED = frozenset({"gripper_runs"})
# Versions whose floats or pixels the fingerprints depend on (pinned in requirements.lock).
PACKAGES = ("numpy", "pybullet", "sapien", "numba", "torch", "av", "opencv-python-headless", "pyarrow")


# -- canonical content -------------------------------------------------------------------------------

def _sha(parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
        h.update(b"\0")
    return h.hexdigest()


def _finite(obj):
    """JSON content with non-finite numbers as None (older trees wrote NaN, newer ones null)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


def _json_sha(obj) -> str:
    return _sha([json.dumps(_finite(obj), sort_keys=True, allow_nan=False)])


def _array_parts(arr):
    """An Arrow array as (type, lengths..., value bytes): lists by their lengths and flat values."""
    import pyarrow as pa
    parts = [str(arr.type), len(arr), arr.null_count]
    if arr.null_count:
        parts.append(np.asarray(arr.is_null().to_numpy(zero_copy_only=False), bool).tobytes())
    t = arr.type
    if pa.types.is_list(t) or pa.types.is_large_list(t) or pa.types.is_fixed_size_list(t):
        lengths = np.asarray(arr.value_lengths().fill_null(0).to_numpy(zero_copy_only=False), np.int64)
        return parts + [lengths.tobytes(), *_array_parts(arr.flatten())]
    if pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_binary(t):
        return parts + [json.dumps(arr.to_pylist()).encode()]
    return parts + [np.ascontiguousarray(arr.to_numpy(zero_copy_only=False)).tobytes()]


def _parquet_streams(root: Path, folder: str, name: str) -> dict[str, str]:
    import pyarrow as pa
    import pyarrow.parquet as pq
    files = sorted((root / folder).glob("chunk-*/file-*.parquet")) if (root / folder).is_dir() else []
    if folder.endswith(".parquet"):
        files = [root / folder]
    if not files:
        return {}
    table = pa.concat_tables([pq.read_table(f) for f in files])
    return {f"{name}/{col}": _sha(_array_parts(table.column(col).combine_chunks())) for col in table.column_names}


def _video_sha(path: Path) -> str:
    import av
    parts = []
    with av.open(str(path)) as c:
        for frame in c.decode(video=0):
            a = frame.to_ndarray(format="rgb24")
            parts += [a.shape, a.tobytes()]
    return _sha(parts)


def generate_fingerprints(out: Path) -> dict[str, str]:
    """Per stream: data/<column>, episodes/<column>, tasks/<column>, touch_record/<column>, stats,
    video/<key> (decoded frames of every chunk, in order)."""
    fp = {}
    fp.update(_parquet_streams(out, "data", "data"))
    fp.update(_parquet_streams(out, "meta/episodes", "episodes"))
    fp.update(_parquet_streams(out, "meta/tasks.parquet", "tasks"))
    fp.update(_parquet_streams(out, "record", "touch_record"))  # record/poses/ is a sibling, not globbed
    fp["stats"] = _json_sha(json.loads((out / "meta" / "stats.json").read_text()))
    for key in sorted(p.name for p in (out / "videos").iterdir()):
        parts = [_video_sha(f) for f in sorted((out / "videos" / key).glob("chunk-*/file-*.mp4"))]
        fp[f"video/{key}"] = _sha(parts)
    return fp


def eval_fingerprints(out: Path) -> dict[str, str]:
    """Per episode: its record without EVAL_VOLATILE and EVAL_ADDED; the summary's counts and rates (no Wilson bounds)."""
    fp = {}
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines() if line.strip()]
    for r in sorted(records, key=lambda r: (r["task"], r["episode"])):
        fp[f"episode/{r['task']}/{r['episode']}"] = _json_sha({k: v for k, v in r.items() if k not in EVAL_VOLATILE | EVAL_ADDED})

    def rates(obj):
        if isinstance(obj, dict):
            return {k: rates(v) for k, v in obj.items() if k not in ("lo", "hi", "mean_wall_s")}
        return obj
    s = json.loads((out / "summary.json").read_text())
    fp["summary/rates"] = _json_sha(rates({k: s[k] for k in ("tasks", "columns", "average")}))
    return fp


def press_fingerprints(out: Path) -> dict[str, str]:
    """tactile.png, reference.png (decoded pixels), indentation.npy, markers.npz/<key>, frame.json."""
    import cv2
    fp = {}
    for name in ("tactile.png", "reference.png"):
        a = cv2.imread(str(out / name), cv2.IMREAD_UNCHANGED)
        fp[name] = _sha([a.shape, a.dtype, a.tobytes()])
    a = np.load(out / "indentation.npy")
    fp["indentation.npy"] = _sha([a.shape, a.dtype, a.tobytes()])
    with np.load(out / "markers.npz") as z:
        for k in sorted(z.files):
            fp[f"markers.npz/{k}"] = _sha([z[k].shape, z[k].dtype, z[k].tobytes()])
    fp["frame.json"] = _json_sha(json.loads((out / "frame.json").read_text()))
    return fp


FINGERPRINTS = {"generate": generate_fingerprints, "eval": eval_fingerprints, "press": press_fingerprints}


# -- running the commands ----------------------------------------------------------------------------

def run_command(name: str, tree: Path, out: Path, timeout: float = 600) -> dict[str, str]:
    """Run one of COMMANDS with `tree` first on PYTHONPATH (cwd `tree`) into `out`; its fingerprints.

    Raises:
        RuntimeError: the command failed (its stderr's tail in the message).
    """
    tree = Path(tree).resolve()
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join(p for p in (str(tree), os.environ.get("PYTHONPATH", "")) if p))
    args = [a.format(tree=tree) for a in COMMANDS[name]] + ["--out", str(out)]
    r = subprocess.run([sys.executable, "-m", "tacsim.cli.main", *args], cwd=tree, env=env,
                       capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"tacsim {' '.join(args)} exited {r.returncode}:\n{r.stderr[-2000:]}")
    return FINGERPRINTS[name](out)


def current_platform() -> dict:
    """What the floats and pixels depend on: the machine, the CPU numba compiles the touch kernels for (its
    fastmath reductions may vectorise differently on another CPU), the render device, the pinned packages."""
    try:
        from tacsim.render_device import probe_render_device
        device = probe_render_device().name
    except Exception as exc:  # no device: generate cannot run either; say so in the record
        device = f"none ({exc})"
    import llvmlite.binding
    return {"machine": platform.machine(), "cpu": llvmlite.binding.get_host_cpu_name(), "system": platform.system(),
            "python": ".".join(platform.python_version_tuple()[:2]), "render_device": device,
            "packages": {p: version(p) for p in PACKAGES}}


def diff(stored: dict[str, str], current: dict[str, str]) -> list[str]:
    """The streams whose fingerprints differ or that are missing now (new streams are not compared)."""
    return [f"{k} ({'missing' if k not in current else 'differs'})" for k in sorted(stored)
            if current.get(k) != stored[k]]


def _commit(tree: Path) -> str:
    r = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True)
    return r.stdout.strip() or "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", type=Path, default=ROOT, help="the checkout whose CLI runs (default: this one)")
    ap.add_argument("--regenerate", action="store_true", help=f"write {STORED.relative_to(ROOT)}")
    ap.add_argument("--only", nargs="*", choices=sorted(COMMANDS), default=sorted(COMMANDS))
    args = ap.parse_args(argv)
    found = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only:
            found[name] = run_command(name, args.tree, Path(tmp) / name)
    if args.regenerate:
        if set(args.only) != set(COMMANDS):
            ap.error("--regenerate computes every command (drop --only)")
        STORED.write_text(json.dumps({
            "recorded_on": {"commit": _commit(args.tree), "platform": current_platform()},
            "commands": COMMANDS, "fingerprints": found}, indent=1, sort_keys=True) + "\n")
        print(f"wrote {STORED} ({sum(len(v) for v in found.values())} streams)")
        return 0
    stored = json.loads(STORED.read_text())["fingerprints"]
    bad = {name: diff(stored[name], found[name]) for name in found}
    for name, streams in bad.items():
        print(f"{name}: " + ("unchanged" if not streams else "differs in " + ", ".join(streams)))
    return 1 if any(bad.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
