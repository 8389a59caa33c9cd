"""The asset files: OBJ meshes (named objects, metres, optionally in a link frame with smooth normals),
read back, and the URDF (one visual per piece, a multi-part collision OBJ or box primitives per link,
fixed joints)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

MM = 1e-3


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
