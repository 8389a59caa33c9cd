"""The asset cache: where an entry lives and its key, reading a verified entry as a ``BuiltAsset``, the
atomic install of a finished entry (and sweeping what killed builds left), and meta.json's writer."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import AssetError
from .files import cache_home, sha256_file
from .mesh_io import read_obj

FORMAT_VERSION = 2


def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """The asset cache: ``cache_dir``, else ``assets/`` under the tacsim cache root (``files.cache_home``:
    ``$TACSIM_CACHE_DIR``, else ``~/.cache/tacsim``)."""
    if cache_dir is not None:
        return Path(cache_dir).expanduser()
    return cache_home() / "assets"


@dataclass(frozen=True)
class BuiltAsset:
    """A built (or cached) asset. Paths are absolute; meshes and URDF are in metres.

    Attributes:
        name: registry name.
        key: cache key (hash of name, parameters, generator, CoACD and format versions).
        directory: the cache entry.
        urdf: the URDF (load with ``loaders.load_pybullet`` / ``load_sapien``, which zero PyBullet's
            collision margin, use the URDF inertia and let SAPIEN split the multi-part collision OBJ).
        visual: every visual piece in one OBJ, in the asset frame (for viewing and checks).
        collision: per link, one OBJ holding that link's convex parts as separate objects (link
            frame). The URDF references it, except for links that collide as box primitives, where
            it is a copy of the boxes for inspection.
        meta: the parsed meta.json (params, facts, links, hull counts, checks, file hashes).
        cache_hit: True when loaded from the cache without rebuilding.
        seconds: wall time of this call (load or build).
        rebuilt_reason: why an existing entry was rebuilt (corrupt / forced), else None.
    """

    name: str
    key: str
    directory: Path
    urdf: Path
    visual: Path
    collision: tuple[Path, ...]
    meta: dict[str, Any] = field(repr=False)
    cache_hit: bool = False
    seconds: float = 0.0
    rebuilt_reason: str | None = None

    @property
    def hull_count(self) -> int:
        return int(self.meta["hull_count"])

    @property
    def links(self) -> list[str]:
        return [link["name"] for link in self.meta["links"]]

    @property
    def facts(self) -> dict[str, Any]:
        return self.meta["facts"]

    def link_in_asset(self, link: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pose (position m, quaternion xyzw) of a link frame (default: the root) in the asset frame."""
        info = self._link(link)
        pose = info["link_in_asset"]
        return np.asarray(pose["position_m"], float), np.asarray(pose["quaternion_xyzw"], float)

    def hulls(self, link: str | None = None) -> list[np.ndarray]:
        """Vertices (metres, link frame) of each convex part of a link, read from its collision OBJ."""
        info = self._link(link)
        return [v for _, v, _ in read_obj(self.directory / info["collision"])]

    def _link(self, link: str | None) -> dict[str, Any]:
        links = self.meta["links"]
        if link is None:
            return links[0]
        for info in links:
            if info["name"] == link:
                return info
        raise AssetError(f"asset {self.name!r} has no link {link!r}; links: {self.links}")


def cache_key(name: str, spec: Any, params: Any) -> str:
    from .decompose import coacd_version
    from .spec import params_to_dict

    payload = {
        "format": FORMAT_VERSION,
        "name": name,
        "family": spec.family,
        "generator_version": spec.generator_version,
        "params_class": type(params).__name__,
        "params": params_to_dict(params),
        "coacd": coacd_version(),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def _verify_entry(entry: Path) -> tuple[dict[str, Any] | None, str | None]:
    """(meta, None) if the entry is complete and every file matches its hash, else (None, reason)."""
    meta_path = entry / "meta.json"
    if not meta_path.is_file():
        return None, "meta.json missing"
    try:
        meta = json.loads(meta_path.read_text())
        files = meta["files"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return None, f"meta.json unreadable ({exc.__class__.__name__})"
    for rel, digest in files.items():
        path = entry / rel
        if not path.is_file():
            return None, f"{rel} missing"
        if sha256_file(path) != digest:
            return None, f"{rel} does not match its sha256"
    return meta, None


def _asset_from_meta(entry: Path, meta: dict[str, Any], hit: bool, seconds: float,
                     reason: str | None) -> BuiltAsset:
    return BuiltAsset(
        name=meta["name"], key=meta["key"], directory=entry.resolve(), urdf=(entry / meta["urdf"]).resolve(),
        visual=(entry / meta["visual"]).resolve(),
        collision=tuple((entry / link["collision"]).resolve() for link in meta["links"]),
        meta=meta, cache_hit=hit, seconds=seconds, rebuilt_reason=reason)


def entry_state(name: str, spec: Any, params: Any, cache_dir: str | os.PathLike | None = None) -> tuple[str, dict | None]:
    """('cached' | 'missing' | 'corrupt: reason', meta or None) for an asset's cache entry."""
    entry = cache_root(cache_dir) / name / cache_key(name, spec, params)
    if not entry.exists():
        return "missing", None
    meta, reason = _verify_entry(entry)
    return ("cached", meta) if meta is not None else (f"corrupt: {reason}", None)


def _sweep_stale(folder: Path, max_age_s: float = 3600.0) -> None:
    """Remove temporary folders left by killed builds (older than ``max_age_s``)."""
    if not folder.is_dir():
        return
    now = time.time()
    for child in folder.iterdir():
        if child.name.startswith((".tmp-", ".trash-")):
            try:
                if now - child.stat().st_mtime > max_age_s:
                    shutil.rmtree(child, ignore_errors=True)
            except OSError:
                pass



def _install(tmp: Path, entry: Path, folder: Path, key: str) -> None:
    """Rename the finished temporary folder into place (replacing a stale or forced entry)."""
    if entry.exists():
        trash = folder / f".trash-{key}-{uuid.uuid4().hex[:8]}"
        try:
            os.rename(entry, trash)
        except FileNotFoundError:
            trash = None  # a concurrent build removed it
        os.rename(tmp, entry)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)
        return
    try:
        os.rename(tmp, entry)
    except OSError:
        # A concurrent build finished first; keep whichever entry verifies.
        meta, _ = _verify_entry(entry)
        if meta is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            _install(tmp, entry, folder, key)


def _write_meta(folder: Path, meta: dict[str, Any]) -> None:
    path = folder / "meta.json"
    with open(path, "w") as fh:
        json.dump(meta, fh, indent=1, sort_keys=True, default=_json_default)
        fh.flush()
        os.fsync(fh.fileno())


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
