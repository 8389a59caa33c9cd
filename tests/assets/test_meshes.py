"""The cached meshes pass the checks when read back, the hull counts stay within their documented
bounds, every part is convex, the parts cover the visual, and broken meshes are refused."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import assets
from assets import geometry as g
from assets.check import check_mesh
from assets.errors import MeshCheckError
from assets.mesh_io import read_obj
from assets.registry import ASSETS

# Documented hull bounds (docs/assets.md), default parameters.
DOCUMENTED_BOUNDS = {
    "lightbulb": (4, 11), "bulb_socket": (49, 49), "plug": (4, 13), "plug_socket": (49, 49),
    "peg_round": (1, 1), "peg_square": (1, 1), "hole_board": (37, 37), "peg_transfer_board": (13, 13),
    "transfer_ring": (16, 16), "plate": (33, 33), "wiping_tool": (2, 7), "gelsight_fingertip": (2, 2),
}
NAMES = list(ASSETS)


def test_documented_bounds_cover_every_asset():
    assert set(DOCUMENTED_BOUNDS) == set(ASSETS)
    for name, spec in ASSETS.items():
        assert spec.hull_bounds(spec.params_cls()) == DOCUMENTED_BOUNDS[name]


@pytest.mark.parametrize("name", NAMES)
def test_hull_count_within_bounds(name, built):
    b = built[name]
    lo, hi = DOCUMENTED_BOUNDS[name]
    parts = sum(len(b.hulls(link)) for link in b.links)
    assert lo <= parts == b.hull_count <= hi


@pytest.mark.parametrize("name", NAMES)
def test_visual_pieces_pass_checks_when_read_back(name, built):
    b = built[name]
    for link in b.meta["links"]:
        for vis in link["visual_entries"]:
            ((_, v, f),) = read_obj(b.directory / vis["file"])  # positions shared, normals per corner
            mesh = trimesh.Trimesh(v * 1e3, f, process=False)
            facts = check_mesh(mesh, vis["file"])  # raises on failure
            assert facts["volume_mm3"] == pytest.approx(b.meta["checks"][f"{link['name']}/{vis['name']}"]["volume_mm3"],
                                                        rel=1e-5)
            # trimesh (a third-party reader) agrees on the volume
            assert trimesh.load(b.directory / vis["file"], force="mesh").volume * 1e9 == pytest.approx(
                facts["volume_mm3"], rel=1e-4)
    ext = np.asarray(b.meta["extents_mm"])
    assert np.all(ext > 1.0) and np.all(ext < 300.0)


@pytest.mark.parametrize("name", NAMES)
def test_parts_are_convex_and_cover_the_visual(name, built):
    b = built[name]
    for link in b.meta["links"]:
        for obj, v, f in read_obj(b.directory / link["collision"]):
            part = trimesh.Trimesh(v * 1e3, f, process=True)
            assert part.is_watertight and part.is_convex and part.volume > 0, f"{link['name']}/{obj}"
    vis_volume = b.meta["visual_volume_mm3"]
    hull_volume = sum(link["hull_volume_mm3"] for link in b.meta["links"])
    assert 0.9 * vis_volume <= hull_volume <= 1.25 * vis_volume, (hull_volume, vis_volume)


@pytest.mark.parametrize("name", [n for n in NAMES if any(ASSETS[n].generate(ASSETS[n].params_cls()).links[0].coacd
                                                         for _ in [0])])
def test_coacd_parts_recorded(name, built):
    links = built[name].meta["links"]
    jobs = [job for link in links for job in link["coacd"]]
    assert jobs and all(1 <= j["parts"] <= j["settings"]["max_convex_hull"] for j in jobs)
    assert all(0.85 <= j["volume_ratio"] <= 1.5 for j in jobs)


def test_check_rejects_open_inverted_and_tiny_meshes():
    box = g.box((0, 0, 0), (10, 10, 10))
    with pytest.raises(MeshCheckError, match="not watertight"):
        check_mesh(trimesh.Trimesh(box.vertices, box.faces[:-2], process=False), "open")
    inverted = box.copy()
    inverted.invert()
    with pytest.raises(MeshCheckError, match="not positive"):
        check_mesh(inverted, "inverted")
    with pytest.raises(MeshCheckError, match="implausible size"):
        check_mesh(g.box((0, 0, 0), (1e4, 10, 10)), "huge")
    mixed = trimesh.Trimesh(box.vertices, np.vstack([box.faces[:6], box.faces[6:, ::-1]]), process=False)
    with pytest.raises(MeshCheckError, match="winding"):
        check_mesh(mixed, "mixed")


def test_hole_wedges_tile_the_cell_exactly():
    hole = g.polygon_by_apothem(32, 6.4, 0.0, (1.0, -2.0))
    pieces = g.hole_cell_wedges((-20, -25), (18, 15), (1.0, -2.0), hole, 0.0, 10.0)
    hole_area = 0.5 * abs(np.sum(hole[:, 0] * np.roll(hole[:, 1], -1) - np.roll(hole[:, 0], -1) * hole[:, 1]))
    assert len(pieces) == 32 and all(p.is_convex and p.is_watertight for p in pieces)
    assert sum(p.volume for p in pieces) == pytest.approx((38 * 40 - hole_area) * 10, rel=1e-9)


def test_revolve_makes_closed_solids_and_rings():
    solid = g.revolve(np.array([[0, 0], [5, 0], [5, 10], [0, 10]]), 64)
    ring = g.revolve(np.array([[5, 0], [8, 0], [8, 3], [5, 3]]), 64)
    for m in (solid, ring):
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    n = 64
    assert solid.volume == pytest.approx(0.5 * n * 25 * np.sin(2 * np.pi / n) * 10)


def test_visual_pieces_do_not_overlap(built):
    """Composite objects are touching shells, not overlapping ones (so the volume and mass add up)."""
    b = built["lightbulb"]
    names = [v["name"] for v in b.meta["links"][0]["visual_entries"]]
    assert names == ["glass", "shell", "insulator", "contact"]
    objs = read_obj(b.visual)
    zs = {name: (v[:, 2].min(), v[:, 2].max()) for name, v, _ in objs}
    order = ["bulb_contact", "bulb_insulator", "bulb_shell", "bulb_glass"]
    for lower, upper in zip(order, order[1:]):
        assert zs[lower][1] == pytest.approx(zs[upper][0], abs=1e-9)


def test_masses_match_parameters(built):
    assert built["lightbulb"].meta["links"][0]["mass_kg"] == pytest.approx(0.030)
    assert built["plug"].meta["links"][0]["mass_kg"] == pytest.approx(assets.PlugParams().plug_mass_g / 1e3)
    tip = built["gelsight_fingertip"].meta["links"]
    assert [link["mass_kg"] for link in tip] == pytest.approx([0.020, 0.002])
