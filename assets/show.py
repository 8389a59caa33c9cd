"""``tacsim assets show``: the visual mesh beside its convex parts, each part in its own colour.

Drawn with matplotlib (software, no GPU or Vulkan needed), flat-shaded by face normal.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

MAX_FACES = 60000  # above this the visual is drawn with a random subset of faces (never the parts)


def _asset_frame_parts(asset: Any) -> list[np.ndarray]:
    """Convex parts as (vertices, faces) in the asset frame, metres."""
    from scipy.spatial import ConvexHull
    from scipy.spatial.transform import Rotation

    from .mesh_io import read_obj

    out = []
    for info in asset.meta["links"]:
        pose = info["link_in_asset"]
        rot = Rotation.from_quat(pose["quaternion_xyzw"]).as_matrix()
        pos = np.asarray(pose["position_m"], float)
        for _, v, f in read_obj(asset.directory / info["collision"]):
            w = v @ rot.T + pos
            f = f if len(f) else ConvexHull(w).simplices
            out.append((w, f))
    return out


def _fine(v: np.ndarray, f: np.ndarray, max_edge: float) -> np.ndarray:
    """Triangles split until no edge exceeds ``max_edge`` (matplotlib sorts whole polygons by depth,
    so long thin triangles, as on a prism's sides, would be drawn in front of what hides them)."""
    import trimesh

    v2, f2 = trimesh.remesh.subdivide_to_size(v, f, max_edge, max_iter=8)
    return v2[f2]


def _shade(tris: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-18
    light = np.array([0.4, -0.5, 0.77])
    light /= np.linalg.norm(light)
    k = 0.35 + 0.65 * np.abs(n @ light)
    rgb = np.broadcast_to(np.asarray(rgb, float)[..., :3], (len(tris), 3))
    return np.clip(rgb * k[:, None], 0, 1)


def render_png(asset: Any, out: str | Path, dpi: int = 110) -> Path:
    """Write a PNG with the visual mesh (left) and the convex parts (right) of a ``BuiltAsset``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from .mesh_io import read_obj

    from assets.outputs import MARK, check_out_file
    out = check_out_file(out, (".png",))
    out.parent.mkdir(parents=True, exist_ok=True)
    colours = {}
    for info in asset.meta["links"]:
        for vis in info["visual_entries"]:
            colours[f"{info['name']}_{vis['name']}"] = np.asarray(vis["rgba"][:3], float)
    objs = read_obj(asset.visual)
    size = float(np.ptp(np.vstack([v for _, v, _ in objs]), axis=0).max())
    vis_tris, vis_rgb = [], []
    for name, v, f in objs:
        tris = _fine(v, f, size / 25)
        vis_tris.append(tris)
        vis_rgb.append(np.broadcast_to(colours.get(name, np.array([0.7, 0.7, 0.7])), (len(tris), 3)))
    vt = np.concatenate(vis_tris)
    vc = np.concatenate(vis_rgb)
    if len(vt) > MAX_FACES:
        keep = np.random.default_rng(0).choice(len(vt), MAX_FACES, replace=False)
        vt, vc = vt[keep], vc[keep]
    parts = [_fine(v, f, size / 25) for v, f in _asset_frame_parts(asset)]
    cmap = plt.get_cmap("tab20")

    lo = np.min([vt.reshape(-1, 3).min(0)] + [p.reshape(-1, 3).min(0) for p in parts], axis=0)
    hi = np.max([vt.reshape(-1, 3).max(0)] + [p.reshape(-1, 3).max(0) for p in parts], axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05

    part_tris = np.concatenate(parts)
    part_rgb = np.concatenate([np.broadcast_to(np.asarray(cmap(j % 20))[:3], (len(p), 3)) for j, p in enumerate(parts)])
    fig = plt.figure(figsize=(10, 5))
    for i, (title, tris, rgb) in enumerate([("visual mesh", vt, vc),
                                            (f"{len(parts)} convex parts", part_tris, part_rgb)]):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        # One collection per panel: mplot3d depth-sorts the polygons within a collection only.
        tris_mm = tris * 1e3
        ax.add_collection3d(Poly3DCollection(tris_mm, facecolors=_shade(tris_mm, rgb), edgecolors="none"))
        c, h = centre * 1e3, half * 1e3
        ax.set_xlim(c[0] - h, c[0] + h)
        ax.set_ylim(c[1] - h, c[1] + h)
        ax.set_zlim(c[2] - h, c[2] + h)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=25, azim=-60)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_zlabel("z (mm)")
        ax.set_title(title)
    ext = asset.meta.get("extents_mm") or [0, 0, 0]
    fig.suptitle(f"{asset.name}  ({ext[0]:.1f} x {ext[1]:.1f} x {ext[2]:.1f} mm, {asset.hull_count} hulls)")
    fig.tight_layout()
    fig.savefig(out, dpi=dpi, metadata={"Software": MARK})  # a re-run may replace it (assets.outputs)
    plt.close(fig)
    return out
