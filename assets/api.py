"""Public functions: build, list, add user meshes."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from .asset_cache import BuiltAsset, entry_state
from .build import Progress, build_spec
from .registry import ASSETS, resolve


def build_asset(name: str, params: Any = None, cache_dir: str | os.PathLike | None = None,
                force: bool = False, progress: Progress | None = None) -> BuiltAsset:
    """Build one asset, or load it from the cache.

    Args:
        name: a registry name (``ASSETS``) or a user mesh added with ``add_user_asset``.
        params: the asset's parameter dataclass (default: its defaults / the recorded user params).
        cache_dir: asset cache (default ``$TACSIM_CACHE_DIR/assets``, else ``~/.cache/tacsim/assets``).
        force: rebuild even if a valid cache entry exists.
        progress: called with a short stage name ("generate", "check", "coacd ...", "write",
            "measure") as a build proceeds.

    Returns:
        The ``BuiltAsset`` (``cache_hit`` tells whether it was loaded without building).

    Raises:
        UnknownAssetError, AssetParameterError, MeshCheckError.
    """
    spec, params = resolve(name, params, cache_dir)
    return build_spec(spec, params, cache_dir=cache_dir, force=force, progress=progress)


def build_assets(names: Iterable[str] | None = None, cache_dir: str | os.PathLike | None = None,
                 force: bool = False) -> list[BuiltAsset]:
    """Build several assets (default: every generated asset) with default parameters."""
    return [build_asset(n, cache_dir=cache_dir, force=force) for n in (names or list(ASSETS))]


@dataclass(frozen=True)
class AssetStatus:
    """One row of ``list_assets``: name, description, size (mm), hull count and cache state.

    ``hulls`` is the count in the cached entry, or the documented bounds "lo-hi" when not cached.
    ``state`` is "cached", "missing" or "corrupt: <reason>".
    """

    name: str
    description: str
    extents_mm: tuple[float, float, float]
    hulls: str
    state: str
    key: str


def list_assets(cache_dir: str | os.PathLike | None = None) -> list[AssetStatus]:
    """Status of every generated asset (default parameters) and every registered user mesh."""
    from .asset_cache import cache_key
    from .user_mesh import read_registry

    names = list(ASSETS) + sorted(read_registry(cache_dir))
    rows = []
    for name in names:
        spec, params = resolve(name, None, cache_dir)
        state, meta = entry_state(name, spec, params, cache_dir)
        if meta is not None:
            ext = tuple(float(x) for x in meta["extents_mm"])
            hulls = str(meta["hull_count"])
        else:
            lo, hi = spec.hull_bounds(params)
            hulls = f"{lo}" if lo == hi else f"{lo}-{hi}"
            ext = tuple(float(x) for x in spec.generate(params).expected_extents_mm) if spec.family != "user_mesh" \
                else (float("nan"),) * 3
        rows.append(AssetStatus(name, spec.description, ext, hulls, state, cache_key(name, spec, params)))
    return rows


def add_user_asset(path: str | os.PathLike, name: str, cache_dir: str | os.PathLike | None = None, *,
                   units: str = "m", mass_g: float = 100.0, coacd_threshold: float = 0.05,
                   coacd_max_hulls: int = 16, remesh: bool = False, force: bool = False,
                   progress: Progress | None = None) -> BuiltAsset:
    """Register a user's mesh file under ``name`` and build it (repair, check, CoACD, cache).

    Raises:
        AssetFileNotFoundError: the file does not exist.
        MeshCheckError: the mesh is unreadable, or still open after repair (without ``remesh``),
            or of implausible size for ``units``.
        AssetParameterError: bad name or settings.
    """
    from .user_mesh import make_spec, record_user_asset, user_params

    params = user_params(Path(path), name, units=units, mass_g=mass_g, coacd_threshold=coacd_threshold,
                         coacd_max_hulls=coacd_max_hulls, remesh=remesh)
    built = build_spec(make_spec(name), params, cache_dir=cache_dir, force=force, progress=progress)
    record_user_asset(name, params, cache_dir)  # only once it built: no broken names in `list`
    return built
