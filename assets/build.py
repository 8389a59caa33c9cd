"""Builder: generate -> check -> decompose -> write (metres) -> measure -> meta -> atomic rename.

Cache layout (``cache_root()`` = argument, else ``$TACSIM_CACHE_DIR/assets``, else ``~/.cache/tacsim/assets``)::

    <root>/<name>/<key>/<name>.urdf
                       visual.obj                    all visual pieces, asset frame
                       links/<link>/visual_<piece>.obj   link frame (what the URDF references)
                       links/<link>/collision.obj    one ``o hull_NNN`` object per convex part
                       meta.json                     parameters, facts, sha256 of every file

``key`` hashes the asset name, its parameters, the generator version, the CoACD version and this
file format's version. An entry is written into a temporary folder and renamed into place, so a
killed build never leaves a half entry; on load every file's sha256 is verified and a mismatch (or a
missing or unreadable file) triggers a rebuild.

Link frames sit at each link's centre of mass (axes parallel to the asset frame unless the link's
inertia is far from diagonal, then principal axes), because PyBullet (a) reports and sets a base's
pose at its inertial frame and (b) cannot zero the collision margin of hulls nested under an
inertial or collision offset (its default URDF margin is 1 mm, more than the clearances here).
Every OBJ is therefore written in its link frame with no ``<origin>`` offsets; ``BuiltAsset`` and
``loaders`` convert between the documented asset frame and the link frames.

This module runs the build (``build_spec``, ``_write_entry`` in named steps); its parts live in
``asset_cache`` (cache entries, ``BuiltAsset``), ``mesh_io`` (OBJ and URDF files) and ``mass_frames``
(mass properties and link frames), and the names other code imports are re-exported from here.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
import time
import uuid
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .asset_cache import (FORMAT_VERSION, BuiltAsset, _asset_from_meta, _install, _sweep_stale, _verify_entry,
                          _write_meta, cache_key, cache_root, entry_state)
from .errors import AssetError, MeshCheckError
from .files import sha256_file
from .mass_frames import OFFDIAG_LIMIT, link_frame, mass_props, rotation_quat_xyzw, rotation_rpy
from .mesh_io import MM, read_obj, write_obj, write_urdf

__all__ = ["FORMAT_VERSION", "MM", "OFFDIAG_LIMIT", "BuiltAsset", "Progress", "build_spec", "cache_key", "cache_root",
           "entry_state", "read_obj", "write_obj", "write_urdf"]

Progress = Callable[[str], None]


def build_spec(spec: Any, params: Any, cache_dir: str | os.PathLike | None = None, force: bool = False,
               progress: Progress | None = None) -> BuiltAsset:
    """Build (or load from the cache) one asset from its registry spec and parameters."""
    t0 = time.perf_counter()
    name = spec.name
    key = cache_key(name, spec, params)
    folder = cache_root(cache_dir) / name
    entry = folder / key
    reason = None
    if entry.exists():
        if force:
            reason = "forced"
        else:
            meta, reason = _verify_entry(entry)
            if meta is not None:
                return _asset_from_meta(entry, meta, True, time.perf_counter() - t0, None)
            reason = f"corrupt cache entry ({reason})"
    folder.mkdir(parents=True, exist_ok=True)
    _sweep_stale(folder)
    tmp = folder / f".tmp-{key}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        meta = _write_entry(tmp, spec, params, key, progress)
        meta["build_seconds"] = time.perf_counter() - t0
        meta["rebuilt_reason"] = reason
        _write_meta(tmp, meta)
        _install(tmp, entry, folder, key)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    meta, bad = _verify_entry(entry)
    if meta is None:  # pragma: no cover - only if the disk lies to us
        raise AssetError(f"cache entry {entry} failed verification right after writing: {bad}")
    return _asset_from_meta(entry, meta, False, time.perf_counter() - t0, reason)


def _write_entry(folder: Path, spec: Any, params: Any, key: str, progress: Progress | None) -> dict[str, Any]:
    """Generate, check, decompose, write and measure one asset into ``folder``; returns its meta."""
    say = progress or (lambda _msg: None)
    name = spec.name
    say("generate")
    geo = spec.generate(params)

    say("check")
    checks, vis_all = _check_geometry(name, geo)
    coacd_info, hulls_by_link = _decompose(name, geo, say)
    if vis_all is not None:
        _check_hulls_inside(name, vis_all, hulls_by_link)

    say("write")
    link_entries, files = _write_links(folder, geo, hulls_by_link, coacd_info)
    urdf_rel = _write_urdf_and_visual(folder, name, geo, link_entries, files)

    say("measure")
    facts, total_hulls, bounds = _measure(name, spec, params, geo, link_entries)
    return _entry_meta(folder, spec, params, key, geo, urdf_rel, link_entries, total_hulls, bounds, vis_all, checks,
                       facts, files)


def _check_geometry(name: str, geo: Any) -> tuple[dict[str, Any], Any]:
    """Check every visual piece, CoACD input and hull, and the links' collision rules; returns the per-piece
    checks and all visual pieces as one mesh (None without any), its extents checked."""
    from . import check as chk
    from . import geometry as g

    checks: dict[str, Any] = {}
    all_vis = []
    for link in geo.links:
        for piece in link.visuals:
            checks[f"{link.name}/{piece.name}"] = chk.check_mesh(piece.mesh, f"{name}/{link.name}/{piece.name}")
            all_vis.append(piece.mesh)
        for job in link.coacd:
            chk.check_mesh(job.mesh, f"{name}/{link.name}/{job.label} (CoACD input)")
        for i, hull in enumerate(link.hulls + [b.mesh() for b in link.boxes]):
            chk.check_mesh(hull, f"{name}/{link.name}/hull {i}", convex=True)
        if link.boxes and (link.hulls or link.coacd):
            raise AssetError(f"{name}/{link.name}: a link collides either with boxes or with hulls, not both")
        if link.parent is not None and (link.hulls or link.coacd):
            raise AssetError(f"{name}/{link.name}: child links must collide with box primitives "
                             "(PyBullet cannot zero a child link's hull margin)")
    vis_all = g.concatenate(all_vis) if all_vis else None
    if vis_all is not None and geo.expected_extents_mm is not None:
        chk.check_extents(vis_all.extents, geo.expected_extents_mm, f"{name} visual")
    return checks, vis_all


def _decompose(name: str, geo: Any, say: Progress) -> tuple[dict[str, list[dict[str, Any]]], dict[str, list[Any]]]:
    """Run CoACD on every link's jobs (each part checked convex, their volume checked); returns what each
    job gave (coacd_info) and every link's hulls: analytic, boxes, then CoACD parts."""
    from . import check as chk
    from .decompose import run_coacd
    from .spec import params_to_dict

    coacd_info: dict[str, list[dict[str, Any]]] = {}
    hulls_by_link: dict[str, list[Any]] = {}
    n_jobs = sum(len(link.coacd) for link in geo.links)
    job_i = 0
    for link in geo.links:
        hulls = list(link.hulls) + [b.mesh() for b in link.boxes]
        coacd_info[link.name] = []
        for job in link.coacd:
            job_i += 1
            say(f"coacd {link.name}/{job.label} ({job_i}/{n_jobs})")
            tj = time.perf_counter()
            parts = run_coacd(job.mesh, job.settings)
            for i, part in enumerate(parts):
                chk.check_mesh(part, f"{name}/{link.name}/{job.label} CoACD part {i}", convex=True)
            ratio = sum(pt.volume for pt in parts) / job.mesh.volume
            coacd_info[link.name].append({
                "label": job.label, "parts": len(parts), "seconds": time.perf_counter() - tj,
                "volume_ratio": ratio, "settings": params_to_dict(job.settings)})
            if not 0.85 <= ratio <= 1.5:
                raise MeshCheckError(f"{name}/{link.name}/{job.label}: CoACD parts hold {ratio:.2f} x the "
                                     "mesh volume (expected 0.85..1.5); adjust the CoACD settings")
            hulls += parts
        hulls_by_link[link.name] = hulls
    return coacd_info, hulls_by_link


def _check_hulls_inside(name: str, vis_all: Any, hulls_by_link: dict[str, list[Any]]) -> None:
    """The hulls must lie within the visual's bounds (a tolerance of 0.5 mm or 1 % of its size)."""
    from . import check as chk
    from . import geometry as g

    hull_all = g.concatenate([h for hs in hulls_by_link.values() for h in hs])
    lo_h, hi_h = hull_all.bounds
    lo_v, hi_v = vis_all.bounds
    chk.check_hulls_inside(lo_h, hi_h, lo_v, hi_v, f"{name}", tol_mm=max(0.5, 0.01 * float(np.max(hi_v - lo_v))))


def _write_links(folder: Path, geo: Any, hulls_by_link: dict[str, list[Any]],
                 coacd_info: dict[str, list[dict[str, Any]]]) -> tuple[list[dict[str, Any]], list[str]]:
    """Each link's visual and collision OBJs in its frame; returns the links' meta entries (what the URDF is
    written from) and the files written."""
    link_entries = []
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    files: list[str] = []
    for link in geo.links:
        hulls = hulls_by_link[link.name]
        mass_kg, com, inertia = _link_mass(link, hulls)
        rot, diag, off = link_frame(inertia)
        poses[link.name] = (rot, com)
        rel = f"links/{link.name}"
        visual_entries = []
        for piece in link.visuals:
            f = f"{rel}/visual_{piece.name}.obj"
            write_obj(folder / f, [(piece.name, piece.mesh)], normals=True, transform=(rot, com))
            visual_entries.append({"name": piece.name, "file": f, "rgba": list(piece.rgba), "mass_g": piece.mass_g})
            files.append(f)
        cfile = f"{rel}/collision.obj"
        write_obj(folder / cfile, [(f"hull_{i:03d}", h) for i, h in enumerate(hulls)], transform=(rot, com))
        files.append(cfile)
        boxes = []
        for b in link.boxes:
            brot = rot.T @ np.asarray(b.rotation, float)
            boxes.append({"xyz_m": (rot.T @ (np.asarray(b.center_mm) - com) * MM).tolist(),
                          "rpy": rotation_rpy(brot).tolist(), "size_m": (2 * np.asarray(b.half_mm) * MM).tolist()})
        entry = {
            "name": link.name, "parent": link.parent, "mass_kg": mass_kg,
            "com_in_asset_mm": com.tolist(),
            "link_in_asset": {"position_m": (com * MM).tolist(), "quaternion_xyzw": rotation_quat_xyzw(rot).tolist()},
            "inertia_diag_kgm2": (np.asarray(diag) * 1e-6).tolist(),
            "inertia_offdiag_ratio": float(off),
            "hull_count": len(hulls), "hulls_analytic": len(link.hulls),
            "hulls_coacd": len(hulls) - len(link.hulls), "coacd": coacd_info[link.name],
            "decomposition": link.decomposition, "collision": cfile, "visual_entries": visual_entries,
            "collision_boxes": boxes,
            "hull_volume_mm3": float(sum(h.volume for h in hulls)),
        }
        if link.parent is not None:
            prot, pcom = poses[link.parent]
            rel_rot = prot.T @ rot
            entry["joint_xyz_m"] = (prot.T @ (com - pcom) * MM).tolist()
            entry["joint_rpy"] = rotation_rpy(rel_rot).tolist()
        link_entries.append(entry)
    return link_entries, files


def _link_mass(link: Any, hulls: list[Any]) -> tuple[float, np.ndarray, np.ndarray]:
    """A link's mass properties: from its visual pieces' masses, else its mass spread over its hulls by volume."""
    if link.visuals:
        return mass_props([p.mesh for p in link.visuals], [p.mass_g for p in link.visuals])
    vols = [h.volume for h in hulls]
    return mass_props(hulls, [link.mass_g * v / sum(vols) for v in vols])


def _write_urdf_and_visual(folder: Path, name: str, geo: Any, link_entries: list[dict[str, Any]],
                           files: list[str]) -> str:
    """The URDF and the all-pieces visual OBJ (asset frame); returns the URDF's file name."""
    urdf_rel = f"{name}.urdf"
    write_urdf(folder / urdf_rel, name, link_entries)
    files.append(urdf_rel)
    pieces = [(f"{link.name}_{p.name}", p.mesh) for link in geo.links for p in link.visuals]
    if not pieces:
        raise AssetError(f"{name}: an asset needs at least one visual piece")
    write_obj(folder / "visual.obj", pieces)
    files.append("visual.obj")
    return urdf_rel


def _measure(name: str, spec: Any, params: Any, geo: Any,
             link_entries: list[dict[str, Any]]) -> tuple[dict[str, Any], int, tuple[Any, Any]]:
    """The asset's facts (the generator's and the spec's measurements) and its convex part count, checked
    against the documented bounds."""
    facts = dict(geo.facts)
    if spec.measure is not None:
        facts.update(spec.measure(params))
    total_hulls = sum(e["hull_count"] for e in link_entries)
    lo_b, hi_b = spec.hull_bounds(params)
    if not lo_b <= total_hulls <= hi_b:
        raise MeshCheckError(f"{name}: {total_hulls} convex parts, outside the documented bounds [{lo_b}, {hi_b}]")
    return facts, total_hulls, (lo_b, hi_b)


def _entry_meta(folder: Path, spec: Any, params: Any, key: str, geo: Any, urdf_rel: str,
                link_entries: list[dict[str, Any]], total_hulls: int, bounds: tuple[Any, Any], vis_all: Any,
                checks: dict[str, Any], facts: dict[str, Any], files: list[str]) -> dict[str, Any]:
    """meta.json's content: what was built from what, the links, checks, facts and every file's sha256."""
    from .decompose import coacd_version
    from .spec import params_to_dict

    name = spec.name
    lo_b, hi_b = bounds
    ext = vis_all.extents.tolist()
    return {
        "format_version": FORMAT_VERSION,
        "name": name,
        "key": key,
        "family": spec.family,
        "generator_version": spec.generator_version,
        "coacd_version": coacd_version(),
        "description": spec.description,
        "params_class": type(params).__name__,
        "params": params_to_dict(params),
        "built_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "units": "URDF and OBJ in metres; *_mm facts in millimetres in the asset frame",
        "frame": geo.frame_doc,
        "urdf": urdf_rel,
        "visual": "visual.obj",
        "links": link_entries,
        "hull_count": total_hulls,
        "hull_bounds": [lo_b, hi_b],
        "extents_mm": ext,
        "visual_volume_mm3": float(sum(c["volume_mm3"] for c in checks.values())),
        "checks": checks,
        "facts": facts,
        "files": {f: sha256_file(folder / f) for f in files},
    }
