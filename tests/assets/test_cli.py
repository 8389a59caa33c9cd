"""``tacsim assets build | list | show | add``, and user meshes: repair, refusal, units."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import trimesh

import assets
from assets import cli
from assets import geometry as g
from assets.errors import AssetFileNotFoundError, AssetParameterError, MeshCheckError


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="tacsim")
    cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def _dumbbell_m() -> trimesh.Trimesh:
    """A dumbbell (concave: two 30 mm balls on a waist), in metres, 30 x 30 x 60 mm."""
    pts = [[0.0, 0.0]]
    pts += [[15 * np.cos(a), 15 + 15 * np.sin(a)] for a in np.linspace(-np.pi / 2, np.pi / 2 - 0.41, 10)[1:]]
    pts += [[15 * np.cos(a), 45 + 15 * np.sin(a)] for a in np.linspace(-np.pi / 2 + 0.41, np.pi / 2, 10)[:-1]]
    pts.append([0.0, 60.0])
    cup = g.revolve(np.array(pts), 24)
    cup.apply_scale(1e-3)
    return cup


EXTENTS_MM = [30.0, 30.0, 60.0]


def _finned_dumbbell_m() -> trimesh.Trimesh:
    """The dumbbell with a stray triangle glued to one edge: a non-manifold edge that no hole filling
    fixes."""
    cup = _dumbbell_m()
    a, b = cup.faces[100][:2]
    tip = cup.vertices[a] + np.array([0.0, 0.0, 0.0005])
    verts = np.vstack([cup.vertices, tip])
    return trimesh.Trimesh(verts, np.vstack([cup.faces, [[a, b, len(verts) - 1]]]), process=False)


def test_build_list_show(tmp_path, capsys):
    cache = str(tmp_path / "cache")
    assert run(["assets", "build", "peg_round", "hole_board", "--cache-dir", cache]) == 0
    out = capsys.readouterr().out
    assert "peg_round" in out and "built" in out and "37 hulls" in out
    assert run(["assets", "build", "peg_round", "--cache-dir", cache]) == 0
    assert "cached" in capsys.readouterr().out
    assert run(["assets", "list", "--cache-dir", cache]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()[1:]}
    assert set(assets.ASSETS) <= set(rows)
    assert rows["hole_board"].split()[-1] == "cached" and " 37 " in rows["hole_board"]
    assert "120.0 x 60.0 x 25.0" in rows["hole_board"]
    assert rows["lightbulb"].split()[-1] == "missing" and "4-11" in rows["lightbulb"]

    png = tmp_path / "board.png"
    assert run(["assets", "show", "hole_board", "--out", str(png), "--cache-dir", cache]) == 0
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"))
    h, w, _ = img.shape
    left, right = img[:, : w // 2].reshape(-1, 3), img[:, w // 2:].reshape(-1, 3)

    def hues(px):
        px = px[(px.max(1) - px.min(1)) > 40]  # saturated pixels only
        return len(np.unique((px // 32), axis=0))

    # the visual is one colour (shaded), the 37 parts are drawn in many distinct colours
    assert hues(right) > 3 * max(hues(left), 1)
    from assets.outputs import is_tacsim_file
    assert is_tacsim_file(png)  # marked: a re-run may replace it
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"the user's own picture")
    with pytest.raises(ValueError, match="exists and tacsim did not write it"):  # issue 33 item 1
        run(["assets", "show", "hole_board", "--out", str(mine), "--cache-dir", cache])
    assert mine.read_bytes() == b"the user's own picture"


def test_build_with_parameter_override(tmp_path, capsys):
    cache = str(tmp_path / "cache")
    assert run(["assets", "build", "peg_round", "hole_board", "--set", "clearance_mm=0.25", "--cache-dir", cache]) == 0
    capsys.readouterr()
    board = assets.build_asset("hole_board", assets.PegParams(clearance_mm=0.25), cache_dir=cache)
    assert board.cache_hit and board.facts["clearance_mm"] == 0.25
    with pytest.raises(AssetParameterError, match="PegParams.clearance_mm=-0.1"):
        run(["assets", "build", "peg_round", "--set", "clearance_mm=-0.1", "--cache-dir", cache])
    with pytest.raises(ValueError, match="needs the asset names"):
        run(["assets", "build", "--set", "clearance_mm=0.3", "--cache-dir", cache])


def test_main_reports_errors_in_one_line(tmp_path, capsys):
    from tacsim.cli.main import main

    assert main(["assets", "build", "teapot", "--cache-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown asset 'teapot'" in err[0]


def test_add_user_mesh(tmp_path, capsys):
    cache = str(tmp_path / "cache")
    path = tmp_path / "cup.obj"
    _dumbbell_m().export(path)
    assert run(["assets", "add", str(path), "--name", "cup", "--mass-g", "150", "--cache-dir", cache]) == 0
    capsys.readouterr()
    cup = assets.build_asset("cup", cache_dir=cache)
    assert cup.cache_hit and 2 <= cup.hull_count <= 16  # concave: more than one part
    assert cup.meta["links"][0]["mass_kg"] == pytest.approx(0.150)
    assert cup.meta["extents_mm"] == pytest.approx(EXTENTS_MM, abs=0.2)
    assert run(["assets", "list", "--cache-dir", cache]) == 0
    assert any(line.startswith("cup ") and line.endswith("cached") for line in capsys.readouterr().out.splitlines())


def test_user_mesh_repair_and_refusals(tmp_path):
    cache = tmp_path / "cache"
    inverted = _dumbbell_m()
    inverted.invert()
    path = tmp_path / "inverted.stl"
    inverted.export(path)
    built = assets.add_user_asset(path, "inverted-cup", cache, coacd_max_hulls=8)
    assert any("flipped" in r for r in built.facts["repairs"])
    assert built.meta["visual_volume_mm3"] > 0

    holed = _dumbbell_m()
    holed = trimesh.Trimesh(holed.vertices, holed.faces[20:], process=False)  # 20 faces missing
    hpath = tmp_path / "holed.obj"
    holed.export(hpath)
    filled = assets.add_user_asset(hpath, "holed-cup", cache, coacd_max_hulls=8)
    assert any("filled holes" in r for r in filled.facts["repairs"]) and filled.facts["closed"]

    bpath = tmp_path / "broken.obj"
    _finned_dumbbell_m().export(bpath)
    with pytest.raises(MeshCheckError, match=r"not closed after repair \(\d+ open edges, 1 non-manifold.*--remesh"):
        assets.add_user_asset(bpath, "broken-cup", cache)
    assert "broken-cup" not in {r.name for r in assets.list_assets(cache)}

    mm = _dumbbell_m()
    mm.apply_scale(1000.0)  # coordinates in mm, declared as metres
    mpath = tmp_path / "cup_mm.obj"
    mm.export(mpath)
    with pytest.raises(MeshCheckError, match="implausible size"):
        assets.add_user_asset(mpath, "cup-mm", cache, units="m")
    ok = assets.add_user_asset(mpath, "cup-mm", cache, units="mm", coacd_max_hulls=8)
    assert ok.meta["extents_mm"] == pytest.approx(EXTENTS_MM, abs=0.2)

    with pytest.raises(AssetFileNotFoundError):
        assets.add_user_asset(tmp_path / "nope.obj", "nope", cache)
    with pytest.raises(AssetParameterError, match="taken by a generated asset"):
        assets.add_user_asset(path, "lightbulb", cache)
    with pytest.raises(AssetParameterError, match="lowercase"):
        assets.add_user_asset(path, "Bad Name", cache)


@pytest.mark.slow
def test_remesh_rescues_an_open_mesh(tmp_path):
    bpath = tmp_path / "broken.obj"
    _finned_dumbbell_m().export(bpath)
    built = assets.add_user_asset(bpath, "broken-cup", tmp_path, remesh=True, coacd_max_hulls=8)
    assert not built.facts["closed"] and 1 <= built.hull_count <= 8
    ext = np.asarray(built.meta["extents_mm"])
    assert np.all(np.abs(ext - EXTENTS_MM) < 3.0)
