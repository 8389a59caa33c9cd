"""Shard manifests: the file list (sizes, sha256) that makes a run resumable and a dataset checkable.

The crash-safe writes they rely on (`atomic_replace`, `write_json_atomic`) and the file hash live in
``assets.files``, the one home every layer shares.
"""

from __future__ import annotations

import json
from pathlib import Path

from assets.files import sha256_file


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
