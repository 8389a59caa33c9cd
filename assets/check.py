"""Mesh checks run on every generated (or user) mesh before it is decomposed and cached."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .errors import MeshCheckError

# Plausible sizes for tabletop objects and their parts, millimetres.
MIN_EXTENT_MM = 0.2
MAX_EXTENT_MM = 1500.0


def check_mesh(mesh: Any, label: str, *, convex: bool = False) -> dict[str, Any]:
    """Check that ``mesh`` (mm) is closed, consistently wound outward, of positive volume and of
    plausible size; with ``convex`` also that it is convex.

    Returns:
        The measured facts (volume, extents, face count).
    Raises:
        MeshCheckError: naming ``label`` and the failed property.
    """
    v = np.asarray(mesh.vertices)
    if len(mesh.faces) < 4 or not np.all(np.isfinite(v)):
        raise MeshCheckError(f"{label}: empty mesh or non-finite vertices")
    if not mesh.is_winding_consistent:
        raise MeshCheckError(f"{label}: inconsistent face winding")
    if not mesh.is_watertight:
        edges = mesh.edges_sorted
        _, counts = np.unique(edges, axis=0, return_counts=True)
        open_edges = int(np.sum(counts == 1))
        raise MeshCheckError(f"{label}: not watertight ({open_edges} open edges)")
    vol = float(mesh.volume)
    if not vol > 0:
        raise MeshCheckError(f"{label}: volume {vol:.3g} mm^3 is not positive (faces wound inward?)")
    ext = np.asarray(mesh.extents, float)
    if ext.min() < MIN_EXTENT_MM or ext.max() > MAX_EXTENT_MM:
        raise MeshCheckError(
            f"{label}: implausible size {np.round(ext, 3).tolist()} mm (each extent must be within "
            f"[{MIN_EXTENT_MM}, {MAX_EXTENT_MM}] mm; wrong units?)")
    area = mesh.area_faces
    if np.any(area <= 0):
        raise MeshCheckError(f"{label}: {int(np.sum(area <= 0))} degenerate (zero-area) faces")
    if convex and not mesh.is_convex:
        raise MeshCheckError(f"{label}: collision part is not convex")
    return {"volume_mm3": vol, "extents_mm": ext.tolist(), "faces": int(len(mesh.faces))}


def check_extents(actual: Sequence[float], expected: Sequence[float], label: str,
                  rel: float = 0.02, abs_mm: float = 0.1) -> None:
    """The generated bounding box must match the one the parameters imply."""
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    if np.any(np.abs(a - e) > rel * e + abs_mm):
        raise MeshCheckError(f"{label}: bounding box {np.round(a, 2).tolist()} mm does not match the "
                             f"parameters' {np.round(e, 2).tolist()} mm")


def check_hulls_inside(hull_lo: np.ndarray, hull_hi: np.ndarray, vis_lo: np.ndarray, vis_hi: np.ndarray,
                       label: str, tol_mm: float = 0.5) -> None:
    """The collision parts' bounding box must agree with the visual's (catches scale/offset bugs)."""
    if np.any(np.abs(hull_lo - vis_lo) > tol_mm) or np.any(np.abs(hull_hi - vis_hi) > tol_mm):
        raise MeshCheckError(
            f"{label}: collision bounding box {np.round(hull_lo, 2).tolist()}..{np.round(hull_hi, 2).tolist()}"
            f" mm differs from the visual's {np.round(vis_lo, 2).tolist()}..{np.round(vis_hi, 2).tolist()} mm"
            f" by more than {tol_mm} mm")
