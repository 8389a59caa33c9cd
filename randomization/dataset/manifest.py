"""Shard manifests and atomic file writes: what makes a run crash-safe and resumable."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path


def sha256_file(path: Path, bufsize: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(bufsize):
            h.update(chunk)
    return h.hexdigest()


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_replace(tmp: Path, final: Path) -> None:
    """fsync tmp, rename it over final, fsync the folder: after this, final is whole or old."""
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, final)
    fsync_dir(final.parent)


def write_json_atomic(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{path.name}")
    tmp.write_text(json.dumps(obj, indent=1, sort_keys=True))
    atomic_replace(tmp, path)


def file_entry(root: Path, rel: str) -> dict:
    p = root / rel
    return {"path": rel, "size": p.stat().st_size, "sha256": sha256_file(p)}


def verify_files(root: Path, entries: list[dict], check_hash: bool = True) -> list[str]:
    """Problems with the listed files, each naming the file; empty when all is intact."""
    problems = []
    for e in entries:
        p = root / e["path"]
        if not p.is_file():
            problems.append(f"{e['path']}: missing")
            continue
        size = p.stat().st_size
        if size != e["size"]:
            problems.append(f"{e['path']}: size {size} != {e['size']} in the manifest (truncated or modified)")
        elif check_hash and sha256_file(p) != e["sha256"]:
            problems.append(f"{e['path']}: sha256 differs from the manifest (modified)")
    return problems


def load_manifest(root: Path, rel: str) -> dict | None:
    p = root / rel
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError:
        return None
