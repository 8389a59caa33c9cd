"""Procedural, CoACD-decomposed meshes for the tasks (lightbulb, sockets, plug, pegs, boards).

Public API (imported lazily, so ``import assets`` stays cheap for the CLI):

* ``build_asset(name, params=None, cache_dir=None, force=False, progress=None) -> BuiltAsset``
* ``build_assets(names=None, ...) -> list[BuiltAsset]``
* ``list_assets(cache_dir=None) -> list[AssetStatus]``
* ``add_user_asset(path, name, ...) -> BuiltAsset``
* ``load_pybullet(asset, position_m, orientation_xyzw, fixed_base=..., client=...) -> int``
* ``load_sapien(asset, scene, position_m, orientation_xyzw, fixed_base=...)``
* ``ASSETS`` (name -> AssetSpec), ``PAIRS`` (insertion pairs), ``BuiltAsset``, ``cache_root``,
  the parameter classes and the errors.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "build_asset": "api", "build_assets": "api", "list_assets": "api", "add_user_asset": "api",
    "AssetStatus": "api",
    "BuiltAsset": "asset_cache", "cache_root": "asset_cache", "ENV_CACHE_DIR": "files",
    "load_pybullet": "loaders", "load_sapien": "loaders", "asset_to_base": "loaders",
    "base_to_asset": "loaders", "pybullet_link_index": "loaders", "PYBULLET_COLLISION_MARGIN_M": "loaders",
    "ASSETS": "parametric", "resolve": "registry",
    "PAIRS": "pairs", "InsertionPair": "pairs",
    "CoacdSettings": "spec",
    "LightbulbParams": "lightbulb", "PlugParams": "plug", "PegParams": "peg",
    "PegTransferParams": "peg_transfer", "PlateParams": "wiping", "WipingToolParams": "wiping",
    "FingertipParams": "fingertip", "UserMeshParams": "user_mesh",
    "AssetError": "errors", "AssetParameterError": "errors", "UnknownAssetError": "errors",
    "MeshCheckError": "errors", "AssetFileNotFoundError": "errors",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'assets' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value
