"""Builder and cache: generate -> check -> decompose -> write (metres) -> meta -> atomic rename.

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
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import shutil
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .errors import AssetError, MeshCheckError
from .files import cache_home, sha256_file

FORMAT_VERSION = 2
MM = 1e-3
# Above this ratio of off-diagonal to diagonal inertia a link frame takes the principal axes;
# below it the (tiny) products of inertia are dropped and the link keeps the asset's axes.
OFFDIAG_LIMIT = 0.02
Progress = Callable[[str], None]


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


# ------------------------------------------------------------------------------------ file I/O


def write_obj(path: Path, objects: list[tuple[str, Any]], scale: float = MM, normals: bool = False,
              transform: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Write meshes as named OBJ objects. ``transform`` = (R, t) maps asset mm -> file frame
    (v' = R^T (v - t)) before scaling to metres. With ``normals``, corners get smooth normals
    except across edges sharper than 35 degrees (vertex positions stay shared)."""
    lines = []
    off = 1
    noff = 1
    for name, mesh in objects:
        v = np.asarray(mesh.vertices, float)
        rot = np.eye(3)
        if transform is not None:
            rot, t = transform
            v = (v - t) @ rot
        lines.append(f"o {name}\n")
        lines.extend("v %.8g %.8g %.8g\n" % tuple(x) for x in v * scale)
        f = np.asarray(mesh.faces) + off
        if normals:
            fn = np.asarray(mesh.face_normals) @ rot
            vn = np.asarray(mesh.vertex_normals) @ rot
            corner = vn[np.asarray(mesh.faces)]  # (F, 3, 3)
            sharp = np.einsum("fcj,fj->fc", corner, fn) < np.cos(np.radians(35))
            corner = np.where(sharp[..., None], fn[:, None, :], corner).reshape(-1, 3)
            corner /= np.linalg.norm(corner, axis=1, keepdims=True)
            uniq, inv = np.unique(np.round(corner, 4), axis=0, return_inverse=True)
            lines.extend("vn %.4f %.4f %.4f\n" % tuple(x) for x in uniq)
            ni = inv.reshape(-1, 3) + noff
            lines.extend(f"f {a}//{na} {b}//{nb} {c}//{nc}\n" for (a, b, c), (na, nb, nc) in zip(f, ni))
            noff += len(uniq)
        else:
            lines.extend("f %d %d %d\n" % tuple(x) for x in f)
        off += len(v)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        fh.writelines(lines)
        fh.flush()
        os.fsync(fh.fileno())


def read_obj(path: Path) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Read an OBJ written by ``write_obj``: [(object name, vertices (V,3), faces (F,3) 0-based)]."""
    objects: list[tuple[str, list, list]] = []
    verts: list[list[float]] = []
    name = "default"
    cur_faces: list[list[int]] | None = None
    with open(path) as fh:
        for line in fh:
            if line.startswith("o "):
                name = line[2:].strip()
                cur_faces = []
                objects.append((name, [], cur_faces))
            elif line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                if cur_faces is None:
                    cur_faces = []
                    objects.append((name, [], cur_faces))
                cur_faces.append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:4]])
    allv = np.asarray(verts, float)
    out = []
    for name, _, faces in objects:
        f = np.asarray(faces, int)
        used = np.unique(f)
        remap = np.full(len(allv), -1)
        remap[used] = np.arange(len(used))
        out.append((name, allv[used], remap[f]))
    return out


def _fmt(v: Any) -> str:
    return " ".join("%.9g" % float(x) for x in np.ravel(v))


def _rpy(rot: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_euler("xyz")


def _quat(rot: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_quat()


def write_urdf(path: Path, robot: str, links: list[dict[str, Any]]) -> None:
    """URDF with one <visual> per piece and, per link, one <collision> (the multi-part OBJ) or one
    <box> collision per box primitive."""
    out = [f'<?xml version="1.0"?>\n<robot name="{robot}">\n']
    for link in links:
        inertia = link["inertia_diag_kgm2"]
        out.append(f'  <link name="{link["name"]}">\n')
        out.append('    <inertial>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                   f'      <mass value="{link["mass_kg"]:.9g}"/>\n'
                   f'      <inertia ixx="{inertia[0]:.9g}" ixy="0" ixz="0" iyy="{inertia[1]:.9g}" iyz="0" '
                   f'izz="{inertia[2]:.9g}"/>\n    </inertial>\n')
        for vis in link["visual_entries"]:
            out.append(f'    <visual name="{vis["name"]}">\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                       f'      <geometry><mesh filename="{vis["file"]}" scale="1 1 1"/></geometry>\n'
                       f'      <material name="{robot}_{link["name"]}_{vis["name"]}"><color rgba="{_fmt(vis["rgba"])}"/>'
                       '</material>\n    </visual>\n')
        if link["collision_boxes"]:
            for i, b in enumerate(link["collision_boxes"]):
                out.append(f'    <collision name="box_{i:03d}">\n'
                           f'      <origin xyz="{_fmt(b["xyz_m"])}" rpy="{_fmt(b["rpy"])}"/>\n'
                           f'      <geometry><box size="{_fmt(b["size_m"])}"/></geometry>\n    </collision>\n')
        else:
            out.append('    <collision name="convex_parts">\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                       f'      <geometry><mesh filename="{link["collision"]}" scale="1 1 1"/></geometry>\n'
                       '    </collision>\n')
        out.append('  </link>\n')
    for link in links:
        if link["parent"] is None:
            continue
        out.append(f'  <joint name="{link["parent"]}_to_{link["name"]}" type="fixed">\n'
                   f'    <parent link="{link["parent"]}"/>\n    <child link="{link["name"]}"/>\n'
                   f'    <origin xyz="{_fmt(link["joint_xyz_m"])}" rpy="{_fmt(link["joint_rpy"])}"/>\n'
                   '  </joint>\n')
    out.append("</robot>\n")
    with open(path, "w") as fh:
        fh.write("".join(out))
        fh.flush()
        os.fsync(fh.fileno())


# --------------------------------------------------------------------------------- mass props


def _mass_props(meshes: list[Any], masses_g: list[float]) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass (kg), centre of mass (mm) and inertia about it (kg mm^2, asset axes)."""
    total = sum(masses_g) * 1e-3
    if total <= 0:
        raise AssetError("link mass must be positive")
    coms, inertias, ms = [], [], []
    for mesh, m_g in zip(meshes, masses_g):
        m = m_g * 1e-3
        mesh = mesh.copy()
        mesh.density = m / mesh.volume
        coms.append(np.asarray(mesh.center_mass, float))
        inertias.append(np.asarray(mesh.moment_inertia, float))
        ms.append(m)
    com = sum(m * c for m, c in zip(ms, coms)) / total
    inertia = np.zeros((3, 3))
    for m, c, i in zip(ms, coms, inertias):
        d = c - com
        inertia += i + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return total, com, inertia


# ------------------------------------------------------------------------------------- build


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


def _write_entry(folder: Path, spec: Any, params: Any, key: str, progress: Progress | None) -> dict[str, Any]:
    from . import check as chk
    from . import geometry as g
    from .decompose import coacd_version, run_coacd
    from .spec import params_to_dict

    say = progress or (lambda _msg: None)
    name = spec.name
    say("generate")
    geo = spec.generate(params)

    say("check")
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

    if vis_all is not None:
        hull_all = g.concatenate([h for hs in hulls_by_link.values() for h in hs])
        lo_h, hi_h = hull_all.bounds
        lo_v, hi_v = vis_all.bounds
        chk.check_hulls_inside(lo_h, hi_h, lo_v, hi_v, f"{name}", tol_mm=max(0.5, 0.01 * float(np.max(hi_v - lo_v))))

    say("write")
    link_entries = []
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    files: list[str] = []
    for link in geo.links:
        hulls = hulls_by_link[link.name]
        if link.visuals:
            mass_kg, com, inertia = _mass_props([p.mesh for p in link.visuals], [p.mass_g for p in link.visuals])
        else:
            vols = [h.volume for h in hulls]
            mass_kg, com, inertia = _mass_props(hulls, [link.mass_g * v / sum(vols) for v in vols])
        diag = np.diag(inertia)
        off = np.abs(inertia - np.diag(diag)).max() / max(diag.max(), 1e-18)
        if off > OFFDIAG_LIMIT:
            evals, evecs = np.linalg.eigh(inertia)
            if np.linalg.det(evecs) < 0:
                evecs[:, 0] = -evecs[:, 0]
            rot, diag = evecs, evals
        else:
            rot = np.eye(3)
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
                          "rpy": _rpy(brot).tolist(), "size_m": (2 * np.asarray(b.half_mm) * MM).tolist()})
        entry = {
            "name": link.name, "parent": link.parent, "mass_kg": mass_kg,
            "com_in_asset_mm": com.tolist(),
            "link_in_asset": {"position_m": (com * MM).tolist(), "quaternion_xyzw": _quat(rot).tolist()},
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
            entry["joint_rpy"] = _rpy(rel_rot).tolist()
        link_entries.append(entry)
    urdf_rel = f"{name}.urdf"
    write_urdf(folder / urdf_rel, name, link_entries)
    files.append(urdf_rel)
    pieces = [(f"{link.name}_{p.name}", p.mesh) for link in geo.links for p in link.visuals]
    if not pieces:
        raise AssetError(f"{name}: an asset needs at least one visual piece")
    write_obj(folder / "visual.obj", pieces)
    files.append("visual.obj")

    say("measure")
    facts = dict(geo.facts)
    if spec.measure is not None:
        facts.update(spec.measure(params))
    total_hulls = sum(e["hull_count"] for e in link_entries)
    lo_b, hi_b = spec.hull_bounds(params)
    if not lo_b <= total_hulls <= hi_b:
        raise MeshCheckError(f"{name}: {total_hulls} convex parts, outside the documented bounds [{lo_b}, {hi_b}]")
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
