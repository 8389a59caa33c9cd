"""User meshes (``tacsim assets add PATH --name NAME``): load, repair, check, decompose with CoACD.

Repair, applied to every user mesh (documented in docs/assets.md): merge duplicate vertices, drop
degenerate and duplicate faces and unreferenced vertices, make the winding consistent and
outward (``trimesh.repair.fix_normals``), fill small holes (``trimesh.repair.fill_holes``). A mesh
still not closed after that is refused with the count of open edges, unless ``remesh`` is asked for:
then CoACD's voxel preprocessing (``preprocess_mode="on"``) rebuilds a manifold for the collision
parts, and the visual and the mass properties are those parts (the open mesh itself is not cached).

Registered user meshes live in ``<cache>/user_assets.json`` (name -> parameters including the
file's sha256, so an edited file gets a new cache key).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .files import sha256_file
from .errors import AssetFileNotFoundError, AssetParameterError, MeshCheckError
from .parametric import ASSETS
from .spec import (AssetGeometry, AssetSpec, CoacdJob, CoacdSettings, LinkGeometry, VisualPiece, check,
                   check_int_range, check_positive, rgba)

GENERATOR_VERSION = 1
UNITS_TO_MM = {"m": 1000.0, "cm": 10.0, "mm": 1.0, "in": 25.4}
NAME_RE = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,63}$")
REGISTRY_FILE = "user_assets.json"


@dataclass(frozen=True)
class UserMeshParams:
    """A user's mesh file and how to turn it into an asset.

    Attributes:
        path: absolute path of the mesh file (any format trimesh reads: OBJ, STL, PLY, GLB, OFF).
        file_sha256: hash of the file when it was added (part of the cache key).
        units: units of the file's coordinates: m, cm, mm or in.
        mass_g: mass in grams.
        coacd_threshold, coacd_max_hulls: CoACD settings (documented bound: 1..coacd_max_hulls parts).
        remesh: let CoACD rebuild a manifold when the repaired mesh is still open.
    """

    path: str
    file_sha256: str
    units: str = "m"
    mass_g: float = 100.0
    coacd_threshold: float = 0.05
    coacd_max_hulls: int = 16
    remesh: bool = False

    def __post_init__(self) -> None:
        check(self, "units", self.units in UNITS_TO_MM, f"must be one of {sorted(UNITS_TO_MM)}")
        check_positive(self, "mass_g", "coacd_threshold")
        check_int_range(self, "coacd_max_hulls", 1, 64)


def load_and_repair(path: str | Path, units: str = "m", remesh: bool = False) -> tuple[Any, list[str], bool]:
    """Load a mesh, scale it to millimetres and repair it.

    Returns:
        (mesh in mm, list of repairs applied, closed) where ``closed`` says whether it is watertight.
    Raises:
        AssetFileNotFoundError, MeshCheckError.
    """
    import numpy as np
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise AssetFileNotFoundError(f"mesh file not found: {path}")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshCheckError(f"{path}: cannot read as a mesh ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshCheckError(f"{path}: no triangles found")
    mesh.apply_scale(UNITS_TO_MM[units])
    repairs = []
    n_v, n_f = len(mesh.vertices), len(mesh.faces)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.vertices) != n_v or len(mesh.faces) != n_f:
        repairs.append(f"merged/removed {n_v - len(mesh.vertices)} vertices and {n_f - len(mesh.faces)} "
                       "degenerate or duplicate faces")
    if not mesh.is_watertight:
        before = len(mesh.faces)
        trimesh.repair.fill_holes(mesh)
        if len(mesh.faces) != before:
            repairs.append(f"filled holes with {len(mesh.faces) - before} faces")
    was_consistent = mesh.is_winding_consistent
    vol_before = mesh.volume if mesh.is_watertight else None
    trimesh.repair.fix_normals(mesh)
    if not was_consistent:
        repairs.append("made the face winding consistent")
    if vol_before is not None and vol_before < 0:
        repairs.append("flipped inward-facing faces")
    if mesh.is_watertight and mesh.volume < 0:
        mesh.invert()
        repairs.append("flipped inward-facing faces")
    closed = bool(mesh.is_watertight and mesh.is_winding_consistent)
    if not closed and not remesh:
        _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
        raise MeshCheckError(
            f"{path}: the mesh is not closed after repair ({int(np.sum(counts == 1))} open edges, "
            f"{int(np.sum(counts > 2))} non-manifold edges); close it in a mesh editor, or pass "
            "--remesh to let CoACD rebuild a manifold for the collision parts")
    return mesh, repairs, closed


def generate_user(p: UserMeshParams) -> AssetGeometry:
    from . import geometry as g

    if sha256_file(Path(p.path)) != p.file_sha256:
        raise MeshCheckError(f"{p.path} changed since it was added; run `tacsim assets add` again")
    mesh, repairs, closed = load_and_repair(p.path, p.units, p.remesh)
    lo, hi = mesh.bounds
    settings = CoacdSettings(threshold=p.coacd_threshold, max_convex_hull=p.coacd_max_hulls,
                             preprocess_mode="auto" if closed else "on")
    if closed:
        visuals = [VisualPiece("mesh", mesh, rgba("a0a0a8"), p.mass_g)]
        link = LinkGeometry("body", visuals, [], [CoacdJob("mesh", mesh, settings)],
                            decomposition="CoACD on the (repaired) user mesh")
    else:
        # The open mesh cannot be checked or weighed: CoACD's remeshed parts stand in for both.
        from .decompose import run_coacd

        parts = run_coacd(mesh, settings)
        visuals = [VisualPiece("mesh_parts", g.concatenate(parts), rgba("a0a0a8"), p.mass_g)]
        link = LinkGeometry("body", visuals, parts, [],
                            decomposition="CoACD with voxel remeshing (the mesh was open); the visual "
                                          "is the union of the parts")
    facts = {"frame": "the user mesh's own frame, scaled to millimetres", "source": p.path,
             "repairs": repairs, "closed": closed}
    return AssetGeometry([link], facts, tuple((hi - lo).tolist()), frame_doc=facts["frame"])


def _hull_bounds(p: UserMeshParams) -> tuple[int, int]:
    return (1, p.coacd_max_hulls)


def _registry_path(cache_dir: Any) -> Path:
    from .asset_cache import cache_root

    return cache_root(cache_dir) / REGISTRY_FILE


def read_registry(cache_dir: Any = None) -> dict[str, dict[str, Any]]:
    path = _registry_path(cache_dir)
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except ValueError:
        return {}


def _write_registry(cache_dir: Any, reg: dict[str, dict[str, Any]]) -> None:
    path = _registry_path(cache_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(reg, indent=1, sort_keys=True))
    os.replace(tmp, path)


def make_spec(name: str) -> AssetSpec:
    return AssetSpec(name, UserMeshParams, generate_user, "user mesh", _hull_bounds, "user_mesh",
                     GENERATOR_VERSION)


def user_spec(name: str, cache_dir: Any = None) -> tuple[AssetSpec, UserMeshParams] | None:
    entry = read_registry(cache_dir).get(name)
    if entry is None:
        return None
    return make_spec(name), UserMeshParams(**entry)


def user_params(path: str | Path, name: str, *, units: str = "m", mass_g: float = 100.0,
                coacd_threshold: float = 0.05, coacd_max_hulls: int = 16, remesh: bool = False) -> UserMeshParams:
    """Validate the name and the file (it must load and pass repair), return the parameters."""
    if not NAME_RE.match(name):
        raise AssetParameterError(f"name={name!r}: use 1-64 lowercase letters, digits, '_' or '-'")
    if name in ASSETS:
        raise AssetParameterError(f"name={name!r}: taken by a generated asset; choose another name")
    path = Path(path).expanduser().resolve()
    if not path.is_file():
        raise AssetFileNotFoundError(f"mesh file not found: {path}")
    params = UserMeshParams(str(path), sha256_file(path), units, mass_g, coacd_threshold, coacd_max_hulls, remesh)
    load_and_repair(path, units, remesh)  # fail early, before any CoACD run
    return params


def record_user_asset(name: str, params: UserMeshParams, cache_dir: Any = None) -> None:
    """Add (or replace) ``name`` in the user registry of ``cache_dir``."""
    reg = read_registry(cache_dir)
    reg[name] = asdict(params)
    _write_registry(cache_dir, reg)
